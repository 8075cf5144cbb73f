"""Loaders: robot files and parameter tables turned into :class:`~dqgravity.Model` objects.

Every loader goes through :class:`~dqgravity.Builder`, so every model obeys the same checks.
"""

from ..io.dh import from_dh
from ..io.mjcf import from_mujoco, load_mjcf
from ..io.urdf.reader import URDF_JOINT_TYPES, load_urdf

__all__ = ["URDF_JOINT_TYPES", "from_dh", "from_mujoco", "load_mjcf", "load_urdf"]
