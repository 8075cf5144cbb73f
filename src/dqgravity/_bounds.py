"""Bounds on physical values, checked where the values enter (files, builders, arguments).

Within them every product the algorithms form stays far from overflow (1e9 kg x 1e6 m x
1e6 m/s^2 x 1e5 joints is about 1e26), so that finite inputs give finite efforts; beyond
them a value is a mistake (a unit, a typo, an attack), and it is refused naming where it
came from instead of giving NaN torques.
"""

from __future__ import annotations

__all__ = ["MAX_GRAVITY", "MAX_LENGTH", "MAX_MASS"]

#: Largest coordinate of a placement, centre of mass or axis offset [m]: 1,000 km.
MAX_LENGTH = 1.0e6
#: Largest mass of a link or payload [kg].
MAX_MASS = 1.0e9
#: Largest gravity component [m/s^2]: 100,000 g.
MAX_GRAVITY = 1.0e6
