"""PyTorch: autograd through every function, the device kept, and ``torch.compile``."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

import dqgravity as dqg

from ..conftest import assert_close, central_differences
from ._backends import FUNCTIONS, random_q, tree_robots

torch = pytest.importorskip("torch")


def _tensor(a: Any, **kw: Any) -> Any:
    return torch.asarray(np.array(a), dtype=torch.float64, **kw)


@pytest.mark.parametrize("robot", [dqg.load("ur5"), *tree_robots((0, 2))], ids=lambda r: r.name)
def test_autograd_jacobian_equals_the_analytic_one(robot: dqg.Model) -> None:
    q = random_q(np.random.default_rng(0), robot)
    g = np.array([1.0, -2.0, -9.0])
    jac = torch.autograd.functional.jacobian(
        lambda x: robot.gravity_torques(x, gravity=_tensor(g)), _tensor(q)
    )
    assert_close(jac.numpy(), robot.gravity_jacobian(q, gravity=g), rtol=1e-10)


def test_backward_through_every_function_and_into_gravity_and_payload(ur5: dqg.Model) -> None:
    q = random_q(np.random.default_rng(1), ur5, (3,))
    for name in FUNCTIONS:
        qt = _tensor(q).requires_grad_()
        g = _tensor([0.0, 0.5, -9.81]).requires_grad_()
        kw: dict[str, Any] = {"gravity": g}
        mass = _tensor(1.5).requires_grad_()
        if name != "gravity_regressor":
            kw["payload"] = {"flange": dqg.Centroid(mass, _tensor([0.0, 0.0, 0.1]))}
        out = getattr(ur5, name)(qt, **kw)
        out.sum().backward()
        assert qt.grad is not None, name
        if name not in ("centroids", "center_of_mass"):  # these do not depend on gravity
            assert g.grad is not None, name
        assert qt.grad.shape == qt.shape
    # d tau / d gravity against central differences of the NumPy path
    g0 = np.array([0.0, 0.5, -9.81])
    jac = torch.autograd.functional.jacobian(
        lambda g: ur5.gravity_torques(_tensor(q[0]), gravity=g), _tensor(g0)
    )
    fd = central_differences(
        lambda gs: np.stack([ur5.gravity_torques(q[0], gravity=x) for x in gs]), g0
    )
    assert_close(jac.numpy(), fd, rtol=1e-7)


def test_the_device_and_dtype_stay() -> None:
    model = dqg.load("ur5")
    devices = ["cpu"] + (["cuda"] if torch.cuda.is_available() else [])
    for device in devices:
        for dtype in (torch.float64, torch.float32):
            q = torch.zeros((2, 6), dtype=dtype, device=device)
            for name in FUNCTIONS:
                out = getattr(model, name)(q)
                assert out.device == q.device and out.dtype == dtype, (name, device, dtype)


@pytest.mark.slow
def test_torch_compile(ur5: dqg.Model) -> None:
    q = _tensor(random_q(np.random.default_rng(2), ur5, (16,)))
    compiled = torch.compile(ur5.gravity_torques)
    assert_close(compiled(q).numpy(), ur5.gravity_torques(q.numpy()))


@pytest.mark.parametrize("robot", [dqg.load("ur5"), *tree_robots((0, 2))], ids=lambda r: r.name)
def test_plain_cpu_tensors_take_the_c_core_with_the_level_passes_result(robot: dqg.Model) -> None:
    """A CPU tensor nothing differentiates runs the C core; the level passes (which a
    tensor with requires_grad takes) give the same efforts, centroids and gravity."""
    from dqgravity._dispatch import plain_cpu_tensor
    from dqgravity.arrays import api

    q = random_q(np.random.default_rng(3), robot, (4,))
    plain = _tensor(q)
    assert plain_cpu_tensor(plain, None, None, None)
    assert not plain_cpu_tensor(_tensor(q).requires_grad_(), None, None, None)
    assert not plain_cpu_tensor(plain, _tensor([0.0, 0.0, -9.81]), None, None)
    for name in ("gravity_torques", "centroids", "local_gravity"):
        fast = getattr(robot, name)(plain)
        level = getattr(api, name)(robot, plain)
        assert type(fast) is torch.Tensor and fast.dtype == torch.float64
        assert_close(fast.numpy(), level.numpy(), rtol=1e-12, what=name)
        assert_close(fast.numpy(), getattr(robot, name)(q), rtol=1e-12, what=name)
    single = robot.gravity_torques(plain.to(torch.float32))
    assert single.dtype == torch.float32
    assert_close(single.numpy(), robot.gravity_torques(q), rtol=1e-5)
    # under torch.func the tensors are wrapped: the level passes run, and differentiate
    jac = torch.func.jacrev(robot.gravity_torques)(plain[0])
    assert_close(jac.numpy(), robot.gravity_jacobian(q[0]), rtol=1e-10)
