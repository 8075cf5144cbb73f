"""One payload value: a payload mapping is parsed once (form, link names, centroids) into
an immutable :class:`~dqgravity.model.payload.Payload` that every consumer reads; a
Payload is accepted wherever a mapping is, and gives the same efforts."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

import dqgravity as dqg
from dqgravity.model import payload as payload_module
from dqgravity.model.payload import Payload, payload_value
from dqgravity.reference import gravity as reference

from ..conftest import assert_close

LOAD = {"flange": dqg.Centroid(2.0, (0.0, 0.01, 0.05)), "link3": [dqg.Centroid(0.5, (0.1, 0, 0))]}


def test_a_payload_value_gives_the_efforts_of_its_mapping() -> None:
    robot = dqg.load("ur5")
    q = np.random.default_rng(0).uniform(-2, 2, (5, 6))
    value = payload_value(robot, LOAD)
    assert isinstance(value, Payload)
    want = reference.gravity_torques(robot, q, payload=LOAD)
    for call in (robot.gravity_torques, lambda q, payload: robot.compile(payload=payload)(q)):
        assert_close(call(q, payload=value), want, 1e-12)
        assert_close(call(q, payload=LOAD), want, 1e-12)
    assert [(name, index) for name, index, _ in value.entries] == [
        ("flange", robot.link_index("flange")),
        ("link3", robot.link_index("link3")),
    ]


def test_a_kernel_parses_its_payload_once(monkeypatch: pytest.MonkeyPatch) -> None:
    robot = dqg.load("ur5")
    calls: list[Any] = []
    real = payload_module.payload_entries

    def counting(payload: Any, what: str = "payload") -> Any:
        calls.append(payload)
        return real(payload, what)

    monkeypatch.setattr(payload_module, "payload_entries", counting)
    kernel = robot.compile(payload=LOAD)
    assert len(calls) == 1
    kernel.set(gravity=(0, 0, -9.8))
    assert len(calls) == 1  # the payload kept, not parsed again
    kernel.payload = {"flange": dqg.Centroid(1.0, (0, 0, 0.1))}
    assert len(calls) == 2


def test_the_kernel_keeps_a_private_copy_of_the_mapping() -> None:
    robot = dqg.load("ur5")
    given = {"flange": [dqg.Centroid(2.0, (0, 0, 0.05))]}
    kernel = robot.compile(payload=given)
    given["flange"].append(dqg.Centroid(5.0, (0, 0, 0)))
    shown = kernel.payload
    assert shown is not None and len(shown["flange"]) == 1
    shown["flange"].append(dqg.Centroid(7.0, (0, 0, 0)))
    again = kernel.payload
    assert again is not None and len(again["flange"]) == 1


def test_a_payload_of_another_model_is_refused() -> None:
    ur5 = dqg.load("ur5")
    b = dqg.Builder("other")
    b.add_link("base")
    b.add_link("flange", mass=1.0)
    b.add_joint("j", "base", "flange", "revolute", axis=(0, 1, 0))
    other = b.build()
    value = payload_value(other, {"flange": dqg.Centroid(1.0, (0, 0, 0))})
    with pytest.raises(dqg.InputError, match="another model"):
        ur5.gravity_torques(np.zeros(6), payload=value)


def test_errors_are_the_same_for_every_consumer() -> None:
    robot = dqg.load("ur5")
    bad = {"flange": (1.0, (0, 0, 0.05))}
    messages = set()
    for call in (
        lambda: robot.gravity_torques(np.zeros(6), payload=bad),
        lambda: robot.compile(payload=bad),
        lambda: reference.gravity_torques(robot, np.zeros(6), payload=bad),
        lambda: robot.potential_energy(np.zeros(6), payload=bad),
        lambda: payload_value(robot, bad),
    ):
        with pytest.raises(dqg.InputError) as info:
            call()
        messages.add(str(info.value))
    assert len(messages) == 1, messages
