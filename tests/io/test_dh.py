"""``dqg.from_dh`` against three oracles that share no code with it.

- The paper's UR5: the rows of equation (37), read as standard DH, give the built-in
  ``ur5`` (built from eq. 37's dual quaternions) back.
- Robotics Toolbox for Python: its published Puma 560, Stanford arm, UR5, IRB 140 (standard)
  and Panda (modified) models, with their masses and centres of mass, and its ``gravload``.
- The gradient of the potential energy by complex-step differentiation of 4x4 matrices
  written from the textbook formulas, on random tables with prismatic joints, both
  conventions.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

import dqgravity as dqg
from dqgravity.algebra.inertia import inertia_matrix
from dqgravity.analysis.diagnostics import unphysical_inertias
from dqgravity.io.dh import DH_INERTIA_KEYS
from dqgravity.model.builtin import UR5_LENGTHS, UR5_LINKS

from ..conftest import assert_close, random_unit_quaternion

# -- homogeneous matrices, written from the formulas (complex entries allowed) ----------


def rot_z(t: Any) -> np.ndarray:
    c, s = np.cos(t), np.sin(t)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]], dtype=complex)


def rot_x(t: Any) -> np.ndarray:
    c, s = np.cos(t), np.sin(t)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1]], dtype=complex)


def trans(x: Any, y: Any, z: Any) -> np.ndarray:
    m = np.eye(4, dtype=complex)
    m[:3, 3] = [x, y, z]
    return m


def dh_matrix(convention: str, d: Any, theta: Any, a: Any, alpha: Any) -> np.ndarray:
    """``frame(i-1)_from_frame(i)`` of one row, the joint variable already added."""
    if convention == "standard":
        return rot_z(theta) @ trans(0, 0, d) @ trans(a, 0, 0) @ rot_x(alpha)
    return rot_x(alpha) @ trans(a, 0, 0) @ rot_z(theta) @ trans(0, 0, d)


def potential_energy(
    rows: list[dict[str, Any]], convention: str, q: np.ndarray, gravity: np.ndarray
) -> Any:
    """``V = -sum m_i g . p_i`` with ``p_i`` the centre of mass of link i in the base frame."""
    pose = np.eye(4, dtype=complex)
    energy: Any = 0.0
    for row, qi in zip(rows, q, strict=True):
        d, theta = row["d"], row["theta"]
        if row.get("joint", "revolute") == "prismatic":
            d = d + qi
        else:
            theta = theta + qi
        pose = pose @ dh_matrix(convention, d, theta, row["a"], row["alpha"])
        p = pose @ np.append(np.asarray(row["com"], dtype=complex), 1.0)
        energy = energy - row["mass"] * gravity @ p[:3]
    return energy


def complex_step_gradient(
    rows: list[dict[str, Any]], convention: str, q: np.ndarray, gravity: np.ndarray
) -> np.ndarray:
    """``dV/dq`` to machine precision: ``Im V(q + i h e_k) / h`` has no cancellation."""
    h = 1e-30
    grad = np.empty(len(q))
    for k in range(len(q)):
        qk = q.astype(complex)
        qk[k] += 1j * h
        grad[k] = potential_energy(rows, convention, qk, gravity).imag / h
    return grad


# -- the paper's UR5 ------------------------------------------------------------------


def ur5_eq37_rows() -> list[dict[str, Any]]:
    """Equation (37) as a standard DH table, centres of mass moved into frame i.

    Eq. (37)'s ``N_1`` is the identity and ``N_2 .. N_6`` are ``Rz Tz Tx Rx`` with the
    parameters below (rows 2 and 6 as NOTES.md corrects Table II). The standard
    convention turns joint i at the start of row i, the paper at the end of ``N_i``, so
    DH row i is eq. (37)'s ``N_{i+1}`` and the last row is the flange, ``l6`` along z of
    ``O_6`` (Table II, row e). Table III gives ``c_i`` in ``O_i``, the joint frame, which
    at ``q_i = 0`` is DH frame i-1: in frame i it is ``T_i^{-1} c_i``.
    """
    l1, l2, l3, l4, l5, l6 = UR5_LENGTHS
    pi = math.pi
    params = [  # (d, theta, a, alpha)
        (l1, pi, 0.0, pi / 2),
        (0.0, pi / 2, l2, pi),
        (0.0, 0.0, l3, pi),
        (l4, pi / 2, 0.0, pi / 2),
        (l5, pi, 0.0, pi / 2),
        (l6, 0.0, 0.0, 0.0),
    ]
    rows = []
    for (d, theta, a, alpha), (mass, com) in zip(params, UR5_LINKS, strict=True):
        frame_from_joint = np.linalg.inv(dh_matrix("standard", d, theta, a, alpha).real)
        c = frame_from_joint @ np.append(com, 1.0)
        rows.append({"d": d, "theta": theta, "a": a, "alpha": alpha, "mass": mass, "com": c[:3]})
    return rows


def test_ur5_from_equation_37_rows_equals_builtin() -> None:
    rng = np.random.default_rng(37)
    paper = dqg.load("ur5")
    dh = dqg.from_dh(ur5_eq37_rows(), name="ur5-dh")
    assert dh.joint_names == paper.joint_names
    assert dh.link_names[:3] == ("base", "joint1_frame", "link1")
    q = rng.uniform(-math.pi, math.pi, (16, 6))
    gravity = rng.normal(size=3) * 5.0
    base = random_unit_quaternion(rng)
    # joint frames coincide, so the accumulated centroids and local gravity do too; the
    # paper's link{i} (O_i) is the DH model's joint{i}_frame and its flange is link6.
    payload_paper = {
        "link3": dqg.Centroid(1.5, (0.1, -0.2, 0.05)),
        "flange": dqg.Centroid(2.0, (0, 0, 0.05)),
    }
    payload_dh = {"joint3_frame": payload_paper["link3"], "link6": payload_paper["flange"]}
    for method in ("gravity_torques", "centroids", "local_gravity"):
        for p_paper, p_dh in ((None, None), (payload_paper, payload_dh)):
            kwargs = {"gravity": gravity, "base_orientation": base}
            ours = getattr(dh, method)(q, payload=p_dh, **kwargs)
            theirs = getattr(paper, method)(q, payload=p_paper, **kwargs)
            np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-12)
    # Table IV, printed digits
    tau = dh.gravity_torques(0.1 * np.arange(1, 7))
    np.testing.assert_allclose(tau, [0, -6.29883, -1.28212, -0.27943, 0.089465, 0], atol=5e-6)


# -- Robotics Toolbox for Python ------------------------------------------------------


def rtb_rows(robot: Any) -> list[dict[str, Any]]:
    """Our rows from a toolbox ``DHRobot``: its parameters, joint offsets, m, r, the
    inertia ``I`` about the com (the six columns) and the motor's ``Jm G^2``."""
    rows = []
    for link in robot.links:
        prismatic = bool(link.isprismatic)
        inertia = np.asarray(link.I, dtype=float).reshape(3, 3)
        row = {
            "d": float(link.d) + (float(link.offset) if prismatic else 0.0),
            "theta": float(link.theta) + (0.0 if prismatic else float(link.offset)),
            "a": float(link.a),
            "alpha": float(link.alpha),
            "mass": float(link.m),
            "com": np.asarray(link.r, dtype=float).reshape(3),
            "joint": "prismatic" if prismatic else "revolute",
            "armature": float(link.Jm) * float(link.G) ** 2,
        }
        for key, (r, c) in zip(DH_INERTIA_KEYS, INERTIA_ENTRIES, strict=True):
            row[key] = float(inertia[r, c])
        rows.append(row)
    return rows


#: Where each inertia column sits in the 3x3 tensor.
INERTIA_ENTRIES = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))


@pytest.mark.parametrize("model", ["Puma560", "Stanford", "UR5", "IRB140", "Panda"])
def test_against_robotics_toolbox_gravload(rtb: Any, model: str) -> None:
    robot = getattr(rtb.models.DH, model)()
    assert all(not link.isflip for link in robot.links)
    assert np.allclose(robot.base.A, np.eye(4))
    convention = "modified" if robot.mdh else "standard"
    ours = dqg.from_dh(rtb_rows(robot), convention, name=model)
    rng = np.random.default_rng(len(model))
    prismatic = np.array([bool(link.isprismatic) for link in robot.links])
    for _ in range(4):
        q = rng.uniform(-math.pi, math.pi, robot.n)
        q[prismatic] = rng.uniform(0.0, 0.5, int(prismatic.sum()))
        gravity = rng.normal(size=3) * 5.0
        theirs = np.asarray(robot.gravload(q, gravity=gravity), dtype=float)
        assert_close(ours.gravity_torques(q, gravity=gravity), theirs, 1e-9)
    assert (model == "Panda") == (convention == "modified")


needs_dynamics = pytest.mark.skipif(
    not hasattr(dqg, "inverse_dynamics"), reason="dqg.inverse_dynamics is not built yet"
)


@needs_dynamics
@pytest.mark.parametrize("model", ["Puma560", "Stanford", "UR5", "IRB140", "Panda"])
def test_against_robotics_toolbox_rne(rtb: Any, model: str) -> None:
    """The toolbox's recursive Newton-Euler ``rne`` (friction off; its motor inertia
    ``Jm G^2 qdd`` is our armature) at random q, qd, qdd and gravity."""
    robot = getattr(rtb.models.DH, model)().nofriction(coulomb=True, viscous=True)
    convention = "modified" if robot.mdh else "standard"
    ours = dqg.from_dh(rtb_rows(robot), convention, name=model)
    rng = np.random.default_rng(len(model) + 1)
    for _ in range(4):
        q, qd, qdd = rng.uniform(-2.0, 2.0, (3, robot.n))
        gravity = rng.normal(size=3) * 5.0
        theirs = np.asarray(robot.rne(q, qd, qdd, gravity=gravity), dtype=float)
        assert_close(dqg.inverse_dynamics(ours, q, qd, qdd, gravity=gravity), theirs, 1e-9)


@pytest.mark.parametrize("model", ["Puma560", "Stanford", "IRB140", "Panda"])
def test_inertia_columns_are_the_toolbox_links_inertia(rtb: Any, model: str) -> None:
    """The six columns are the link's inertia about its com in frame i (the toolbox's
    ``I``); the published values that no rigid body has are kept and reported."""
    robot = getattr(rtb.models.DH, model)()
    convention = "modified" if robot.mdh else "standard"
    ours = dqg.from_dh(rtb_rows(robot), convention, name=model)
    for i, link in enumerate(robot.links):
        six = ours.link_inertia[ours.link_index(f"link{i + 1}")]
        np.testing.assert_array_equal(inertia_matrix(six), np.asarray(link.I, dtype=float))
        assert ours.joint_armature[i] == float(link.Jm) * float(link.G) ** 2
    reported = unphysical_inertias(ours)
    expected = {"Puma560": ["link1", "link3"], "Stanford": ["link5"]}.get(model, [])
    assert [s.split("'")[1] for s in reported] == expected


def test_inertia_columns_and_armature() -> None:
    """Absent columns are 0, no column is a point mass, and the link's inertia about
    the joint origin (the modified convention: frame i is O_i) is the parallel-axis
    theorem's; the armature reaches the joint."""
    row = dict(GOOD, ixx=0.02, iyy=0.03, izz=0.04, ixy=-0.001, armature=0.5)
    arm = dqg.from_dh([row, dict(GOOD)], "modified")
    np.testing.assert_array_equal(arm.link_inertia[1], [0.02, -0.001, 0.0, 0.03, 0.0, 0.04])
    np.testing.assert_array_equal(arm.link_inertia[2], np.zeros(6))
    assert arm.joint_armature.tolist() == [0.5, 0.0]
    c = np.asarray(GOOD["com"])
    shifted = inertia_matrix(arm.link_inertia[1]) + GOOD["mass"] * (
        c @ c * np.eye(3) - np.outer(c, c)
    )
    np.testing.assert_allclose(inertia_matrix(arm.body_inertia[0]), shifted, rtol=0, atol=1e-15)
    standard = dqg.from_dh([row], "standard")
    assert standard.joint_armature.tolist() == [0.5]


# -- potential energy, both conventions, prismatic joints ------------------------------


def random_rows(rng: np.random.Generator, n: int) -> list[dict[str, Any]]:
    return [
        {
            "d": float(rng.normal() * 0.3),
            "theta": float(rng.uniform(-math.pi, math.pi)),
            "a": float(rng.normal() * 0.3),
            "alpha": float(rng.uniform(-math.pi, math.pi)),
            "mass": float(rng.uniform(0.0, 3.0)),
            "com": rng.normal(size=3) * 0.2,
            "joint": "prismatic" if rng.uniform() < 0.35 else "revolute",
        }
        for _ in range(n)
    ]


@pytest.mark.parametrize("convention", ["standard", "modified"])
@pytest.mark.parametrize("seed", range(6))
def test_torques_are_the_energy_gradient(convention: str, seed: int) -> None:
    rng = np.random.default_rng(seed)
    rows = random_rows(rng, int(rng.integers(1, 8)))
    robot = dqg.from_dh(rows, convention)
    assert robot.joint_kinds == tuple(row["joint"] for row in rows)
    q = rng.uniform(-2.0, 2.0, len(rows))
    gravity = rng.normal(size=3) * 5.0
    expected = complex_step_gradient(rows, convention, q, gravity)
    assert_close(robot.gravity_torques(q, gravity=gravity), expected, 1e-12)


@pytest.mark.parametrize("convention", ["standard", "modified"])
def test_link_frames_are_the_dh_frames(convention: str) -> None:
    """A payload on link i at p in frame i weighs as a point mass there, on every joint."""
    rng = np.random.default_rng(11)
    rows = random_rows(rng, 5)
    for row in rows:
        row["mass"] = 0.0
    robot = dqg.from_dh(rows, convention)
    q = rng.uniform(-2.0, 2.0, 5)
    gravity = np.array([0.0, 0.0, -9.81])
    for k in range(5):
        point = rng.normal(size=3) * 0.3
        carrying = [dict(row) for row in rows]
        carrying[k].update(mass=2.5, com=point)
        tau = robot.gravity_torques(q, payload={f"link{k + 1}": dqg.Centroid(2.5, point)})
        assert_close(tau, complex_step_gradient(carrying, convention, q, gravity), 1e-12)


def test_names_limits_and_frames() -> None:
    rows = [
        {"d": 0.1, "theta": 0, "a": 0, "alpha": 0, "mass": 1, "com": (0, 0, 0), "name": "yaw"},
        {
            "d": 0,
            "theta": 0,
            "a": 0.3,
            "alpha": 0,
            "mass": 1,
            "com": (0, 0, 0),
            "joint": "prismatic",
            "link": "slider",
            "lower": 0.0,
            "upper": 0.5,
        },
    ]
    standard = dqg.from_dh(rows, name="two")
    assert standard.name == "two"
    assert standard.joint_names == ("yaw", "joint2")
    assert standard.link_names == ("base", "yaw_frame", "link1", "joint2_frame", "slider")
    assert standard.joint_kinds == ("revolute", "prismatic")
    np.testing.assert_array_equal(standard.joint_lower, [-math.inf, 0.0])
    np.testing.assert_array_equal(standard.joint_upper, [math.inf, 0.5])
    modified = dqg.from_dh(rows, "modified")
    assert modified.link_names == ("base", "link1", "slider")


# -- errors -----------------------------------------------------------------------------

GOOD = {"d": 0.1, "theta": 0.0, "a": 0.2, "alpha": 0.5, "mass": 1.0, "com": (0.0, 0.0, 0.1)}


def with_row(**changes: Any) -> list[dict[str, Any]]:
    bad = dict(GOOD)
    for key, value in changes.items():
        if value is KeyError:
            del bad[key]
        else:
            bad[key] = value
    return [dict(GOOD), bad]


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"alpha": KeyError}, r"DH row 2 \(rows\[1\]\) is missing key 'alpha'"),
        ({"com": KeyError}, r"DH row 2 \(rows\[1\]\) is missing key 'com'"),
        ({"alfa": 0.1}, r"DH row 2 \(rows\[1\]\) has unknown key 'alfa'"),
        (
            {"joint": "spherical"},
            r"DH row 2 \(rows\[1\]\), key 'joint': unknown joint type 'spherical'",
        ),
        ({"d": math.nan}, r"DH row 2 \(rows\[1\]\), key 'd': must be finite, got nan"),
        ({"theta": math.inf}, r"DH row 2 \(rows\[1\]\), key 'theta': must be finite, got inf"),
        ({"a": "0.3"}, r"DH row 2 \(rows\[1\]\), key 'a': must be a number, got '0.3'"),
        ({"a": True}, r"key 'a': must be a number, got True"),
        ({"mass": -1.0}, r"DH row 2 \(rows\[1\]\), key 'mass': must be >= 0, got -1.0"),
        ({"mass": math.inf}, r"key 'mass': must be finite, got inf"),
        ({"com": (0.0, 1.0)}, r"DH row 2 \(rows\[1\]\), key 'com': must be 3 numbers, got 2"),
        ({"com": (0.0, math.nan, 1.0)}, r"key 'com': must be finite, got \[0.0, nan, 1.0\]"),
        ({"com": 5.0}, r"key 'com': must be 3 numbers, got 5.0"),
        ({"lower": math.nan}, r"key 'lower': must be a number or \+-inf, got nan"),
        ({"lower": 1.0, "upper": 0.0}, r"key 'lower': lower limit 1.0 > upper limit 0.0"),
        ({"name": ""}, r"DH row 2 \(rows\[1\]\), key 'name': must be a non-empty string"),
        ({"ixy": math.nan}, r"DH row 2 \(rows\[1\]\), key 'ixy': must be finite, got nan"),
        ({"izz": "0.1"}, r"key 'izz': must be a number, got '0.1'"),
        ({"ixx": 2e15}, r"key 'ixx..izz': \(2e\+15, 0, 0, 0, 0, 0\) is beyond 1e\+15 kg m\^2"),
        ({"armature": -0.5}, r"DH row 2 \(rows\[1\]\), key 'armature': must be >= 0, got -0.5"),
        ({"armature": math.inf}, r"key 'armature': must be finite, got inf"),
        ({"Ixx": 0.1}, r"has unknown key 'Ixx'; keys are .*ixx, ixy, ixz, iyy, iyz, izz, armature"),
    ],
)
def test_bad_rows(changes: dict[str, Any], message: str) -> None:
    with pytest.raises(dqg.ModelError, match=message):
        dqg.from_dh(with_row(**changes))


def test_bad_tables() -> None:
    with pytest.raises(dqg.ModelError, match="unknown DH convention 'craig'; expected one of"):
        dqg.from_dh([GOOD], "craig")
    with pytest.raises(dqg.ModelError, match="the DH table has no rows"):
        dqg.from_dh([])
    with pytest.raises(dqg.ModelError, match="must be a sequence of mappings, got dict"):
        dqg.from_dh(GOOD)  # type: ignore[arg-type]
    with pytest.raises(dqg.ModelError, match=r"DH row 1 \(rows\[0\]\) must be a mapping, got list"):
        dqg.from_dh([[0.1, 0.0, 0.2, 0.5]])  # type: ignore[list-item]
    with pytest.raises(
        dqg.ModelError, match=r"DH row 2 \(rows\[1\]\), key 'name': duplicate name 'j'"
    ):
        dqg.from_dh([dict(GOOD, name="j"), dict(GOOD, name="j")])
    with pytest.raises(
        dqg.ModelError, match=r"row 1 \(rows\[0\]\), key 'link': duplicate name 'base'"
    ):
        dqg.from_dh([dict(GOOD, link="base")])
    assert issubclass(dqg.ModelError, ValueError)
