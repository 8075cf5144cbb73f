"""URDF copies that MuJoCo, PyBullet and the Robotics Toolbox read alike.

Shared by ``bench_gravity.py`` and the MJCF tests (which load this file by path).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

__all__ = ["peer_urdf_tree", "stripped_urdf"]


def peer_urdf_tree(path: Path) -> ET.Element:
    """The ``<robot>`` of ``path`` without what the peers would trip on.

    No visuals or collisions (their meshes would be opened), a diagonal inertia everywhere
    (gravity does not depend on it; some files have none MuJoCo accepts), no ``<gazebo>``,
    ``<transmission>`` or ``<mujoco>`` elements, and MuJoCo compiler options: ``boundmass``
    gives the massless moving links the tiny mass MuJoCo requires (1e-9 kg: differences of
    about 1e-8 N m).
    """
    robot = ET.parse(path).getroot()
    for link in robot.iter("link"):
        for tag in ("visual", "collision"):
            for element in link.findall(tag):
                link.remove(element)
    for inertia in robot.iter("inertia"):
        inertia.attrib.update(ixx="1e-3", iyy="1e-3", izz="1e-3", ixy="0", ixz="0", iyz="0")
    for element in list(robot):
        if element.tag in ("gazebo", "transmission", "mujoco"):
            robot.remove(element)
    extension = ET.SubElement(robot, "mujoco")
    ET.SubElement(
        extension,
        "compiler",
        discardvisual="true",
        fusestatic="false",
        boundmass="1e-9",
        boundinertia="1e-12",
    )
    return robot


def stripped_urdf(path: Path, out: Path) -> Path:
    """:func:`peer_urdf_tree` of ``path`` written to ``out``."""
    ET.ElementTree(peer_urdf_tree(path)).write(out)
    return out
