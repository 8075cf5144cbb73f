"""One router: every public call on a model decides where it runs in one place,
:func:`dqgravity.calls.route` (NumPy, a plain PyTorch CPU tensor through the C core, or
another library's arrays), and no other module of the package makes that decision."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

import dqgravity as dqg
from dqgravity import calls

SRC = Path(__file__).resolve().parents[1] / "src" / "dqgravity"

#: Calls that run through the router, with the keyword arguments they take.
ROUTED = (
    "gravity_torques",
    "centroids",
    "local_gravity",
    "potential_energy",
    "center_of_mass",
    "gravity_regressor",
)


def _counting(monkeypatch: pytest.MonkeyPatch) -> list[str]:
    seen: list[str] = []
    real = calls.route

    def route(*args: Any, **kwargs: Any) -> str:
        where = real(*args, **kwargs)
        seen.append(where)
        return where

    monkeypatch.setattr(calls, "route", route)
    return seen


@pytest.mark.parametrize("name", ROUTED)
def test_every_call_asks_the_router_once(name: str, monkeypatch: pytest.MonkeyPatch) -> None:
    robot = dqg.load("ur5")
    seen = _counting(monkeypatch)
    gravity = (0.0, 0.0, -9.8)  # not the default: the common call's shortcut is not taken
    found = getattr(robot, name)(np.full((2, 6), 0.3), gravity=gravity)
    assert seen == [calls.NUMPY]
    assert np.asarray(found).shape[0] == 2


@pytest.mark.parametrize("name", ROUTED)
def test_a_plain_cpu_tensor_is_routed_by_the_one_router(
    name: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    torch = pytest.importorskip("torch")
    robot = dqg.load("ur5")
    seen = _counting(monkeypatch)
    q = torch.full((6,), 0.3, dtype=torch.float64)
    found = getattr(robot, name)(q)
    on_core = name in ("gravity_torques", "centroids", "local_gravity")
    want = calls.TENSOR if on_core and dqg.fast_path_available() else calls.ARRAYS
    assert seen == [want]
    assert isinstance(found, torch.Tensor)
    reference = getattr(robot, name)(q.numpy())
    np.testing.assert_allclose(found.numpy(), reference, rtol=1e-12, atol=1e-12)


def test_the_common_call_goes_straight_to_the_kernel(monkeypatch: pytest.MonkeyPatch) -> None:
    robot = dqg.load("ur5")
    seen = _counting(monkeypatch)
    robot.gravity_torques(np.zeros(6))
    robot.gravity_torques(np.zeros((3, 6)), payload=None)
    assert seen == ([] if dqg.fast_path_available() else [calls.NUMPY, calls.NUMPY])


def test_no_other_module_chooses_the_route() -> None:
    deciders = ("foreign_call(", "plain_cpu_tensor(")
    found = sorted(
        str(path.relative_to(SRC))
        for path in SRC.rglob("*.py")
        if path.name != "_dispatch.py"
        and any(d in path.read_text(encoding="utf-8") for d in deciders)
    )
    assert found == ["calls.py"]
