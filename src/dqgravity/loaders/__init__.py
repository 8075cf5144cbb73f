"""Loaders: robot files and parameter tables turned into :class:`~dqgravity.Model` objects.

Every loader goes through :class:`~dqgravity.Builder`, so every model obeys the same checks.
"""
