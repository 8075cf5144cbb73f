"""Built-in models.

``ur5`` is the paper's example (section V): neutral transforms ``N_1 .. N_6`` exactly as
equation (37) writes them, lengths, masses and centroids from Table III. Joint ``i`` turns
about the z axis of ``O_i`` (eq. 36); link ``link{i}`` is the frame ``O_i``; the massless
link ``flange`` sits at ``l6`` along the z axis of ``O_6`` (row e of Table II). With
``q_i = 0.1 i`` it reproduces every digit of Table IV.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from .builder import Builder
from .model import Model

__all__ = ["BUILTIN_MODELS", "UR5_LENGTHS", "UR5_LINKS", "ur5"]

#: Table III: l_i [m].
UR5_LENGTHS = (0.089159, 0.425, 0.39225, 0.10915, 0.09465, 0.0823)

#: Table III: (m_i [kg], c_i [m] in O_i) for links 1 .. 6.
UR5_LINKS = (
    (3.7, (0.0, 0.00193, 0.063549)),
    (8.393, (0.0, 0.2125, 0.11336)),
    (2.33, (0.24225, 0.0, -0.0265)),
    (1.219, (0.01634, 0.0, 0.10735)),
    (1.219, (0.0, 0.01634, 0.09285)),
    (0.1879, (0.0, 0.0, 0.081141)),
)


def ur5_neutral_transforms() -> list[tuple[float, ...]]:
    """``N_1 .. N_6`` of equation (37), each ``(direct w, x, y, z, dual w, x, y, z)``."""
    l1, l2, l3, l4, l5, _ = UR5_LENGTHS
    h = math.sqrt(2.0) / 2.0
    f = math.sqrt(2.0) / 4.0
    return [
        (1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
        (0.0, 0.0, h, h, -f * l1, -f * l1, 0.0, 0.0),
        (0.0, h, h, 0.0, -f * l2, 0.0, 0.0, -f * l2),
        (0.0, 1.0, 0.0, 0.0, -0.5 * l3, 0.0, 0.0, 0.0),
        (0.5, 0.5, 0.5, 0.5, -0.25 * l4, -0.25 * l4, 0.25 * l4, 0.25 * l4),
        (0.0, 0.0, h, h, -f * l5, -f * l5, 0.0, 0.0),
    ]


def ur5() -> Model:
    """The paper's UR5 (eq. 37, Table III); joint limits +-2 pi as on the real arm."""
    b = Builder("ur5")
    b.add_link("base")
    for i, (mass, com) in enumerate(UR5_LINKS, start=1):
        b.add_link(f"link{i}", mass=mass, com=com)
    b.add_link("flange")
    parent = "base"
    for i, n_i in enumerate(ur5_neutral_transforms(), start=1):
        b.add_joint(
            f"joint{i}",
            parent,
            f"link{i}",
            "revolute",
            origin=n_i,
            axis=(0, 0, 1),
            lower=-2 * math.pi,
            upper=2 * math.pi,
        )
        parent = f"link{i}"
    b.add_joint("flange_joint", "link6", "flange", "fixed", xyz=(0, 0, UR5_LENGTHS[5]))
    return b.build()


#: Built-in model names and their constructors.
BUILTIN_MODELS: dict[str, Callable[[], Model]] = {"ur5": ur5}
