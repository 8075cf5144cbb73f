"""A payload, parsed once: the one value every consumer of a ``payload=`` argument takes.

A payload argument is a mapping ``{link_name: Centroid}`` (or a list of centroids per link;
a :class:`~dqgravity.RigidBody` wherever a centroid may stand, its inertia for the dynamics),
each centroid's com in its link's frame, or None. :func:`payload_value` checks it once
(the form, the link names against the model, the centroids) and returns a :class:`Payload`:
immutable, with each centroid's link index, so that the C core's plan, the plain-Python
fallback, the NumPy reference, the array-API passes, the code generator, the calibration
and the compiled kernel all read the same entries and raise the same errors. A
:class:`Payload` may also be passed wherever a payload mapping is accepted.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from .._errors import InputError, quoted
from .._typing import Array
from ..algebra.centroid import Centroid, centroid_transform
from ..algebra.inertia import RigidBody, inertia_about_origin

if TYPE_CHECKING:
    from .model import Model

__all__ = [
    "Payload",
    "payload_bodies",
    "payload_centroids",
    "payload_entries",
    "payload_inertias",
    "payload_value",
]

_PAYLOAD_FORM = "a mapping {link_name: Centroid}, e.g. {'flange': Centroid(2.0, (0, 0, 0.05))}"


def _given(value: object) -> str:
    """What a caller gave, for an error message: its type and (cut) repr."""
    return f"{type(value).__name__} {quoted(value)}"


@dataclass(frozen=True, eq=False)
class Payload:
    """A payload checked against one model: ``entries`` holds, in the order given, each
    centroid as ``(link name, link index, Centroid)``; ``mapping`` is a private copy of the
    mapping it was made from (what :attr:`dqgravity.CompiledGravity.payload` returns)."""

    link_names: tuple[str, ...]
    entries: tuple[tuple[str, int, Centroid | RigidBody], ...]
    mapping: Mapping[str, Any]

    def as_mapping(self) -> dict[str, Any]:
        """A copy of the mapping the payload was made from."""
        return _copied(self.mapping)


def _copied(mapping: Mapping[str, Any]) -> dict[str, Any]:
    """``mapping`` with its lists of centroids copied (the centroids are immutable), so that
    later changes on either side cannot reach the other."""
    return {
        name: (type(value)(value) if isinstance(value, (list, tuple)) else value)
        for name, value in mapping.items()
    }


def payload_entries(payload: Any, what: str = "payload") -> list[tuple[str, Centroid | RigidBody]]:
    """``(link name, centroid)`` of every centroid of a payload mapping ``{link: Centroid
    or list of Centroids}`` (or of a :class:`Payload`), in order; anything else is an
    :class:`InputError` that says what was given and the form expected (``what`` names the
    argument)."""
    if payload is None:
        return []
    if isinstance(payload, Payload):
        return [(name, c) for name, _, c in payload.entries]
    if not isinstance(payload, Mapping):
        raise InputError(f"{what} must be {_PAYLOAD_FORM}; got the {_given(payload)}")
    out = []
    for link, value in payload.items():
        if not isinstance(link, str):
            raise InputError(f"{what} keys must be link names, got {quoted(link)}")
        items = value if isinstance(value, (list, tuple)) else [value]
        for c in items:
            if not isinstance(c, (Centroid, RigidBody)):
                raise InputError(
                    f"{what} on link {quoted(link)} must be a Centroid or a RigidBody, or a "
                    "list of them, "
                    f"as in {{{link!r}: Centroid(2.0, (0, 0, 0.05))}}; got the {_given(value)}"
                )
            out.append((link, c))
    return out


def payload_value(model: Model, payload: Any, what: str = "payload") -> Payload | None:
    """``payload`` checked once against ``model``: a :class:`Payload`, or None for None.

    A :class:`Payload` made for a model with the same links is returned as it is.
    """
    if payload is None:
        return None
    if isinstance(payload, Payload):
        if payload.link_names is not model.link_names and payload.link_names != model.link_names:
            raise InputError(
                f"{what} was made for another model's links; make it for {model.name!r}"
            )
        return payload
    entries = tuple((link, model.link_index(link), c) for link, c in payload_entries(payload, what))
    return Payload(model.link_names, entries, _copied(payload))


def payload_centroids(model: Model, payload: Any) -> tuple[Array, Array]:
    """Payload centroids summed per body: ``(extra_body (n, 4), extra_base (4,))``.

    Each centroid, given in its link's frame, is moved into the frame of the joint that
    carries the link (eq. 24) and added there (eq. 19).
    """
    extra = np.zeros((model.n + 1, 4))
    value = payload_value(model, payload)
    for _, index, c in () if value is None else value.entries:
        moved = centroid_transform(model.link_placement[index], c.as_compact())
        extra[model.link_joint[index] + 1] += moved
    return extra[1:], extra[0]


def payload_inertias(model: Model, payload: Any) -> tuple[Array, Array]:
    """The rigid bodies of a payload summed per body, for the dynamics.

    Returns ``(centroid (n + 1, 4), inertia (n + 1, 6))``, row 0 the base and row ``i + 1``
    body ``i``: each entry's centroid moved into its joint frame (eq. 24) and its inertia
    about that frame's origin (:func:`~dqgravity.algebra.inertia.inertia_about_origin`). A
    :class:`Centroid` is a point mass; a :class:`RigidBody` brings its inertia.
    """
    centroid = np.zeros((model.n + 1, 4))
    inertia = np.zeros((model.n + 1, 6))
    value = payload_value(model, payload)
    for _, index, c in () if value is None else value.entries:
        compact = c.as_compact()
        six = c.as_inertia() if isinstance(c, RigidBody) else np.zeros(6)
        placement = model.link_placement[index]
        body = model.link_joint[index] + 1
        centroid[body] += centroid_transform(placement, compact)
        inertia[body] += inertia_about_origin(placement, compact, six)
    return centroid, inertia


def payload_bodies(model: Model, payload: Any) -> Array:
    """The body centroids ``C_i`` (n, 4) with the payload's added (:func:`payload_centroids`)."""
    extra, _ = payload_centroids(model, payload)
    return model.body_centroid + extra
