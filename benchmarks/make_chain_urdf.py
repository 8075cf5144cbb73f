"""Write an N-joint serial-chain URDF, for scale tests and benchmarks.

    python benchmarks/make_chain_urdf.py 100000 chain.urdf

Each joint is revolute, turns about y, z or x in turn, and sits ``length`` along x of the
previous link's frame with a small rpy; every link has a mass, an inertial origin, an
inertia tensor, a visual mesh behind ``package://`` (never opened by the loader), and
every joint a ``<limit>``, as in real robot files. Other benchmarks and the tests import
:func:`write_chain_urdf`, or :func:`chain_model` for the same chain built in memory.
"""

from __future__ import annotations

import math
import os
import sys

import dqgravity as dqg

__all__ = ["chain_model", "write_chain_urdf"]

_AXES = ("0 1 0", "0 0 1", "1 0 0")
_INERTIA_KEYS = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
_INERTIA = (1e-3, 0.0, 0.0, 1e-3, 0.0, 1e-3)  # [kg m^2], in the order of _INERTIA_KEYS


def write_chain_urdf(
    path: str | os.PathLike[str], n_joints: int, *, length: float = 0.1, mass: float = 1.0
) -> None:
    """Write a chain of ``n_joints`` revolute joints and ``n_joints + 1`` links to ``path``.

    Link ``link{k}`` (k = 0 .. n) has ``mass`` at ``(length / 2, 0, 0)``; joint ``joint{k}``
    (k = 1 .. n) joins ``link{k-1}`` to ``link{k}`` at ``(length, 0, 0)`` with rpy
    ``(0.01, 0, 0)``, axis cycling through y, z, x.
    """
    half = length / 2
    inertia = " ".join(f'{k}="{v}"' for k, v in zip(_INERTIA_KEYS, _INERTIA, strict=True))
    with open(path, "w", encoding="utf-8") as f:
        w = f.write
        w('<?xml version="1.0"?>\n<robot name="chain">\n')
        for k in range(n_joints + 1):
            w(
                f'  <link name="link{k}">\n'
                f"    <inertial>\n"
                f'      <origin xyz="{half} 0 0" rpy="0 0 0"/>\n'
                f'      <mass value="{mass}"/>\n'
                f"      <inertia {inertia}/>\n"
                f"    </inertial>\n"
                f'    <visual><geometry><mesh filename="package://chain/link.stl"/></geometry>'
                f"</visual>\n"
                f"  </link>\n"
            )
            if k < n_joints:
                w(
                    f'  <joint name="joint{k + 1}" type="revolute">\n'
                    f'    <parent link="link{k}"/>\n'
                    f'    <child link="link{k + 1}"/>\n'
                    f'    <origin xyz="{length} 0 0" rpy="0.01 0 0"/>\n'
                    f'    <axis xyz="{_AXES[k % 3]}"/>\n'
                    f'    <limit lower="-3.14" upper="3.14" effort="10" velocity="1"/>\n'
                    f"  </joint>\n"
                )
        w("</robot>\n")


def chain_model(n_joints: int, *, length: float = 0.1, mass: float = 1.0) -> dqg.Model:
    """The chain of :func:`write_chain_urdf` built with :class:`dqgravity.Builder`, no file:
    the same links, joints, masses and inertias; the limits are ``[-pi, pi]``."""
    b = dqg.Builder(f"chain{n_joints}")
    for k in range(n_joints + 1):
        b.add_link(f"link{k}", mass=mass, com=(length / 2, 0.0, 0.0), inertia=_INERTIA)
        if k:
            b.add_joint(
                f"joint{k}",
                f"link{k - 1}",
                f"link{k}",
                xyz=(length, 0.0, 0.0),
                rpy=(0.01, 0.0, 0.0),
                axis=[float(c) for c in _AXES[(k - 1) % 3].split()],
                lower=-math.pi,
                upper=math.pi,
            )
    return b.build()


def main(argv: list[str]) -> int:
    if len(argv) != 2:
        print(__doc__, file=sys.stderr)
        return 2
    write_chain_urdf(argv[1], int(argv[0]))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
