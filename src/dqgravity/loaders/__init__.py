"""The loaders' name of version 0.1, kept so that code importing it keeps working.

The loaders live in :mod:`dqgravity.io` (URDF, MJCF, Denavit-Hartenberg tables, ``load``).
"""

from ..io.dh import from_dh
from ..io.mjcf import from_mujoco, load_mjcf
from ..io.urdf.reader import URDF_JOINT_TYPES, load_urdf

__all__ = ["URDF_JOINT_TYPES", "from_dh", "from_mujoco", "load_mjcf", "load_urdf"]
