"""MJCF text for the tests' MuJoCo scenes: the document around the bodies, and a serial
chain of bodies written from a table."""

from __future__ import annotations

from collections.abc import Iterable


def document(bodies: str, head: str = "", model: str | None = None) -> str:
    """An MJCF document: ``head`` (``<option>``, ``<default>``, ...) and then ``bodies``, the
    ``<worldbody>``'s content; ``model`` names it."""
    name = "" if model is None else f' model="{model}"'
    return f"<mujoco{name}>{head}<worldbody>{bodies}</worldbody></mujoco>"


def chain(bodies: Iterable[tuple[str, str]], inside: str = "") -> str:
    """Bodies nested each in the one before, as MJCF writes a serial chain: each entry is a
    body's attributes and its own elements (joint, geom, inertial); ``inside`` goes into
    the last body (a further element or body)."""
    xml = inside
    for attributes, elements in reversed(list(bodies)):
        xml = f"<body {attributes}>{elements}{xml}</body>"
    return xml


def three_links(b_ref: float = 0.0, box: str = "0.1 0.02 0", inside: str = "") -> str:
    """The arm of the actuator and coupling tests: links l1, l2, l3 on hinges a, b (about y)
    and c (about x + z), capsules of 1.2 and 0.8 kg and a box of 0.5 kg at ``box`` in l3;
    ``b_ref`` is joint b's reference position, ``inside`` goes into l3."""
    return chain(
        (
            (
                'name="l1"',
                '<joint name="a" type="hinge" axis="0 1 0"/>'
                '<geom type="capsule" fromto="0 0 0 0.5 0 0" size="0.03" mass="1.2"/>',
            ),
            (
                'name="l2" pos="0.5 0 0"',
                f'<joint name="b" type="hinge" axis="0 1 0" ref="{b_ref}"/>'
                '<geom type="capsule" fromto="0 0 0 0.4 0 0.05" size="0.03" mass="0.8"/>',
            ),
            (
                'name="l3" pos="0.4 0 0.05"',
                '<joint name="c" type="hinge" axis="1 0 1"/>'
                f'<geom type="box" pos="{box}" size="0.05 0.02 0.03" mass="0.5"/>',
            ),
        ),
        inside,
    )
