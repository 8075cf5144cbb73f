"""Generated C, compiled with the system compiler, against the library."""

from __future__ import annotations

import ctypes
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

import dqgravity as dqg
from dqgravity.cli import main
from dqgravity.fast import codegen
from dqgravity.fast.codegen import steps_source
from dqgravity.fast.symbolic import Poly, full_angle, half_angle, read_steps

from .._trees import KINDS, random_tree
from ..conftest import example_robot

CC = shutil.which("cc")
#: The warnings the generated C compiles without.
STRICT = ("-Wall", "-Wextra", "-pedantic", "-Werror")
pytestmark = pytest.mark.skipif(CC is None, reason="no C compiler on PATH")


def compile_shared(source: str, directory: Path, stem: str) -> ctypes.CDLL:
    c_file = directory / f"{stem}.c"
    c_file.write_text(source)
    lib = directory / f"lib{stem}.so"
    subprocess.run(
        [
            CC,
            "-std=c99",
            *STRICT,
            "-O2",
            "-shared",
            "-fPIC",
            str(c_file),
            "-o",
            str(lib),
            "-lm",
        ],
        check=True,
        capture_output=True,
        text=True,
    )
    return ctypes.CDLL(str(lib))


def call(
    lib: ctypes.CDLL, name: str, q: np.ndarray, gravity: np.ndarray, dtype: type
) -> np.ndarray:
    fn = getattr(lib, name)
    fn.restype = None
    real = ctypes.c_float if dtype is np.float32 else ctypes.c_double
    fn.argtypes = [ctypes.POINTER(real)] * 3
    qa = np.ascontiguousarray(q, dtype=dtype)
    ga = np.ascontiguousarray(gravity, dtype=dtype)
    tau = np.zeros(len(q), dtype=dtype)
    fn(
        qa.ctypes.data_as(ctypes.POINTER(real)),
        ga.ctypes.data_as(ctypes.POINTER(real)),
        tau.ctypes.data_as(ctypes.POINTER(real)),
    )
    return tau.astype(float)


def every_kind_tree() -> dqg.Model:
    """A random tree with revolute, continuous, prismatic, helical and fixed joints."""
    rng = np.random.default_rng(11)
    while True:
        spec = random_tree(rng, n_links=14)
        if {j.kind for j in spec.joints} == set(KINDS):
            return spec.build("every_kind")


def urdf_robot() -> dqg.Model:
    return dqg.load(example_robot("panda_description/urdf/panda.urdf"))


@pytest.fixture(scope="module")
def build_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("codegen")


def humanoid() -> dqg.Model:
    return dqg.load(example_robot("talos_data/robots/talos_full_v2.urdf"))


MODELS = {
    "ur5": lambda: dqg.load("ur5"),
    "every_kind": every_kind_tree,
    "panda": urdf_robot,
    "talos": humanoid,
}


@pytest.mark.parametrize("which", list(MODELS))
def test_double_matches_the_library(which: str, build_dir: Path) -> None:
    robot = MODELS[which]()
    lib = compile_shared(dqg.generate_c(robot, prefix=f"{which}_"), build_dir, which)
    rng = np.random.default_rng(1)
    lower = np.where(np.isfinite(robot.joint_lower), robot.joint_lower, -np.pi)
    upper = np.where(np.isfinite(robot.joint_upper), robot.joint_upper, np.pi)
    for _ in range(25):
        q = rng.uniform(lower, upper)
        gravity = rng.normal(size=3) * 5
        expected = robot.gravity_torques(q, gravity=gravity)
        got = call(lib, f"{which}_gravity_torques", q, gravity, np.float64)
        np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12 * np.abs(expected).max())


def test_float_is_close_and_uses_float_throughout(build_dir: Path) -> None:
    robot = dqg.load("ur5")
    source = dqg.generate_c(robot, float32=True)
    assert "void gravity_torques(const float *q, const float *gravity, float *tau);" in source
    assert "double" not in source
    assert re.search(r"\bsin\(|\bcos\(", source) is None
    assert "cosf(q[0])" in source
    # every literal is a float literal
    body = re.sub(r"/\*.*?\*/", "", source.split("\n{\n", 1)[1], flags=re.DOTALL)
    literals = re.findall(r"(?<![\w\[.])\d+\.\d*(?:e[-+]?\d+)?f?", body)
    assert literals and all(x.endswith("f") for x in literals)
    lib = compile_shared(source, build_dir, "ur5_float")
    rng = np.random.default_rng(2)
    worst = 0.0
    for q in rng.uniform(-np.pi, np.pi, (200, 6)):
        expected = robot.gravity_torques(q)
        got = call(lib, "gravity_torques", q, np.array([0, 0, -9.81]), np.float32)
        worst = max(worst, float(np.abs(got - expected).max() / np.abs(expected).max()))
    assert worst < 1e-5


def test_source_needs_only_math_h_and_folds_the_constants() -> None:
    """The file includes <math.h> only and holds values, not the text of the steps, with
    no product of an exact 0 or 1, for double and for float."""
    for float32 in (False, True):
        source = dqg.generate_c(every_kind_tree(), float32=float32)
        assert re.findall(r"#include\s*<[^>]+>", source) == ["#include <math.h>"]
        code = re.sub(r"/\*.*?\*/", "", source, flags=re.DOTALL)
        assert "DQG_" not in code and "struct" not in code
        assert re.search(r"(?<![\d.e-])[01]\.0f?\*", code) is None
    source = dqg.generate_c(dqg.load("ur5"))
    assert "void gravity_torques(const double *q, const double *gravity, double *tau);" in source
    # 17 significant digits: l1 = 0.089159 is written so that it reads back exactly
    assert all(float(x) == float(f"{float(x):.17g}") for x in re.findall(r"\d+\.\d+", source))


@pytest.mark.parametrize("which", ["ur5", "every_kind"])
def test_the_steps_as_read_compute_what_the_core_computes(which: str) -> None:
    """joint_steps.h as dqgravity.fast.symbolic reads it, run on numbers in the order of
    the generated code (codegen.run_passes), gives the compiled core's efforts: the
    reader takes the text as the C compiler does, so the generated C, computed from the
    same reading, follows the core."""
    robot = MODELS[which]()
    joints = codegen._joints(robot, robot.body_centroid)
    steps = read_steps(steps_source())
    rng = np.random.default_rng(4)
    s = float(np.sqrt(0.5))
    for base in (None, (s, 0.0, s, 0.0)):
        for q in rng.uniform(-3, 3, (10, robot.n)):
            g = rng.normal(size=3) * 5
            half = [0.5 * (j.weight("turn") * q[j.index]) for j in joints]
            angles = [(float(np.cos(x)), float(np.sin(x))) for x in half]
            got = codegen.run_passes(steps, joints, q.tolist(), angles, g.tolist(), base)
            expected = (
                robot.gravity_torques(q, gravity=g)
                if base is None
                else robot.gravity_torques(q, gravity=g, base_orientation=base)
            )
            np.testing.assert_allclose(got, expected, rtol=0, atol=1e-13 * np.abs(expected).max())


def test_a_changed_step_changes_the_generated_code(
    build_dir: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The generated C follows the text of the steps: with the sign of the force flipped
    in dqg_effort, the force of a slide comes out negated and the torque of a turn, which
    does not read it, unchanged."""
    text = steps_source()
    flipped = text.replace("DQG_REAL force = -a.w *", "DQG_REAL force = a.w *")
    assert flipped != text
    b = dqg.Builder("slider")
    b.add_link("base")
    b.add_link("arm", mass=2.0, com=(0.3, 0.0, 0.1))
    b.add_link("carriage", mass=1.5, com=(0.05, 0.02, 0.0))
    b.add_joint("turn", "base", "arm", "revolute", axis=(0, 1, 0))
    b.add_joint("slide", "arm", "carriage", "prismatic", xyz=(0.4, 0, 0), axis=(1, 0, 0))
    robot = b.build()
    monkeypatch.setattr(codegen, "_steps", lambda: read_steps(flipped))
    lib = compile_shared(dqg.generate_c(robot, prefix="flipped_"), build_dir, "flipped")
    q, g = np.array([0.7, 0.2]), np.array([0.0, 0.0, -9.81])
    got = call(lib, "flipped_gravity_torques", q, g, np.float64)
    expected = robot.gravity_torques(q)
    assert abs(expected[1]) > 1.0
    np.testing.assert_allclose(got, [expected[0], -expected[1]], rtol=1e-12)


@pytest.mark.parametrize(
    ("body", "what"),
    [
        ("return x / y;", "line 3 of the steps: a character"),
        ("return 0.5 * x;", "line 3 of the steps: a character"),
        ("for (;;) x = y;", "line 3 of the steps: expected"),
        ("return sqrt(x);", "f calls sqrt, which is not a step"),
    ],
)
def test_the_reader_refuses_c_the_steps_do_not_use(body: str, what: str) -> None:
    """A construct outside the steps' part of C is an error naming the line, never a
    generated file that computes something else than the core."""
    text = f"DQG_INLINE DQG_REAL f(DQG_REAL x, DQG_REAL y)\n{{\n    {body}\n}}\n"
    with pytest.raises(SyntaxError, match=re.escape(what)):
        read_steps(text)


def test_a_condition_on_a_real_value_is_refused() -> None:
    steps = read_steps("DQG_INLINE DQG_REAL f(DQG_REAL x)\n{\n    return x ? x : -x;\n}\n")
    with pytest.raises(SyntaxError, match="a condition on a real value"):
        steps.call("f", Poly.var("x"), real=Poly.of)


def test_half_angle_products_become_the_angle() -> None:
    """c, s = cos, sin(q / 2): c^2 + s^2 = 1, c^2 - s^2 = cos q, 2 c s = sin q, also inside
    longer products, and a value of the expansion equals the product of the values."""
    c, s = (Poly.var(x) for x in half_angle(3))
    cos, sin = full_angle(3)
    x = Poly.var("x")
    assert (c * c + s * s).terms == {(): 1.0}
    assert (c * c - s * s).terms == {(cos,): 1.0}
    assert (c * s * 2).terms == {(sin,): 1.0}
    assert (x * c * (s * x) * 2).terms == {tuple(sorted((sin, "x", "x"))): 1.0}
    q, v = 0.8, -1.3
    values = {cos: np.cos(q), sin: np.sin(q), "x": v, "hc3": np.cos(q / 2), "hs3": np.sin(q / 2)}
    e = (c * 3 - s * x + 0.5) * (c * x + s) * (s - c)
    value = sum(k * np.prod([values[n] for n in m]) for m, k in e.terms.items())
    c3, s3 = np.cos(q / 2), np.sin(q / 2)
    assert value == pytest.approx((3 * c3 - s3 * v + 0.5) * (c3 * v + s3) * (s3 - c3), rel=1e-14)


def test_the_core_compiles_the_same_steps() -> None:
    """steps.h, which the core's passes use, takes the steps from joint_steps.h and defines
    no step arithmetic of its own: the generated C and the core cannot drift apart."""
    # the C sources are in the source tree (an installed wheel carries the compiled core)
    csrc = Path(__file__).resolve().parents[2] / "src" / "dqgravity" / "fast" / "csrc"
    steps_h = (csrc / "steps.h").read_text()
    assert '#include "../joint_steps.h"' in steps_h
    for name in ("dqg_rotation_at", "dqg_translation_at", "dqg_gravity_in", "dqg_effort"):
        assert name in steps_h
    assert "DQG_PRISMATIC" not in steps_h and "DQG_HELICAL" not in steps_h


@pytest.mark.parametrize("float32", [False, True])
def test_a_model_without_joints_compiles(build_dir: Path, float32: bool) -> None:
    """No joint: the function reads nothing and writes nothing, without a warning."""
    b = dqg.Builder("still")
    b.add_link("base", mass=1.0)
    source = dqg.generate_c(b.build(), float32=float32)
    compile_shared(source, build_dir, f"still_{int(float32)}")


def test_prefix_must_be_an_identifier() -> None:
    robot = dqg.load("ur5")
    assert "void ur5_gravity_torques(const double *q" in dqg.generate_c(robot, prefix="ur5_")
    with pytest.raises(dqg.InputError, match="prefix '1x'"):
        dqg.generate_c(robot, prefix="1x")
    with pytest.raises(dqg.InputError, match="prefix 'a b'"):
        dqg.generate_c(robot, prefix="a b")


def test_cli_writes_a_file_that_compiles(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "arm.c"
    assert main(["codegen", "ur5", "-o", str(out), "--float", "--prefix", "arm_"]) == 0
    text = out.read_text()
    assert "void arm_gravity_torques(const float *q, const float *gravity, float *tau);" in text
    obj = tmp_path / "arm.o"
    subprocess.run([CC, "-std=c99", *STRICT, "-Os", "-c", str(out), "-o", str(obj)], check=True)
    assert obj.stat().st_size > 0
    assert main(["codegen", "ur5"]) == 0
    assert "void gravity_torques(const double *q" in capsys.readouterr().out
    assert main(["codegen", "no_such_robot", "-o", str(tmp_path / "x.c")]) == 2
    assert "unknown model 'no_such_robot'" in capsys.readouterr().err


@pytest.mark.parametrize("prefix", ["é_", "٣x", "a\nb", "x-", "ｘ", "a$"])
def test_prefix_is_ascii_identifier_only(prefix: str) -> None:
    with pytest.raises(dqg.InputError, match=r"\[A-Za-z_\]\[A-Za-z0-9_\]\*"):
        dqg.generate_c(dqg.load("ur5"), prefix=prefix)


HOSTILE = 'x */\n__attribute__((constructor)) static void own(void) { __builtin_trap(); }\n/* "'


def test_hostile_names_stay_inside_the_comments(build_dir: Path) -> None:
    """A joint or robot name with ``*/``, newlines, ``/*`` and control codes cannot end the
    header comment and inject code: the file compiles with -Werror (no nested comment),
    the injected function does not exist, and the library's results come out."""
    b = dqg.Builder(HOSTILE + "robot\x1b[2J")
    b.add_link("base")
    b.add_link("arm", mass=2.0, com=(0.3, 0.0, 0.0))
    b.add_link("fore", mass=1.0, com=(0.2, 0.0, 0.1))
    b.add_joint(HOSTILE, "base", "arm", "revolute", axis=(0, 1, 0))
    b.add_joint("j2 /* nested", "arm", "fore", "revolute", xyz=(0.4, 0, 0), axis=(0, 1, 0))
    robot = b.build()
    source = dqg.generate_c(robot, prefix="evil_")
    code = re.sub(r"/\*.*?\*/", "", source, flags=re.DOTALL)  # C's comment rule
    assert "__attribute__" not in code and re.search(r"\bown\b|nested", code) is None
    assert "\x1b" not in source
    lib = compile_shared(source, build_dir, "hostile")
    assert not hasattr(lib, "own")
    q = np.array([0.3, -0.7])
    g = np.array([0.0, 0.0, -9.81])
    np.testing.assert_allclose(
        call(lib, "evil_gravity_torques", q, g, np.float64), robot.gravity_torques(q), atol=1e-12
    )


def test_payload_and_base_orientation_are_folded_in(build_dir: Path) -> None:
    """The generated function with a payload and a wall mount folded in equals the library
    with the same payload and base orientation, gravity then given in the world frame."""
    robot = dqg.load("ur5")
    s = float(np.sqrt(0.5))
    base = (s, s, 0.0, 0.0)
    payload = {"flange": dqg.Centroid(2.0, (0, 0, 0.05)), "link3": [dqg.Centroid(0.4)]}
    source = dqg.generate_c(robot, prefix="wall_", payload=payload, base_orientation=base)
    lib = compile_shared(source, build_dir, "wall")
    rng = np.random.default_rng(3)
    for _ in range(5):
        q = rng.uniform(-3, 3, 6)
        g = rng.normal(size=3) * 5
        expected = robot.gravity_torques(q, gravity=g, base_orientation=base, payload=payload)
        got = call(lib, "wall_gravity_torques", q, g, np.float64)
        scale = max(1.0, float(np.abs(expected).max()))
        np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12 * scale)


def test_cli_writes_a_header_beside_the_source(tmp_path: Path) -> None:
    out = tmp_path / "arm.c"
    args = [
        "codegen",
        "ur5",
        "-o",
        str(out),
        "--prefix",
        "arm_",
        "--payload",
        "flange",
        "1",
        "0",
        "0",
        "0.1",
    ]
    assert main([*args, "--base-quat", "0", "1", "0", "0"]) == 0
    header = (tmp_path / "arm.h").read_text()
    assert (
        "void arm_gravity_torques(const double *q, const double *gravity, double *tau);" in header
    )
    assert "#ifndef ARM_GRAVITY_TORQUES_H" in header and "q[5]  joint6" in header
    user = tmp_path / "user.c"
    user.write_text(
        '#include "arm.h"\nint main(void) { double q[6] = {0}, g[3] = {0, 0, -9.81}, t[6];\n'
        "arm_gravity_torques(q, g, t); return t[0] != t[0]; }\n"
    )
    subprocess.run(
        [
            str(CC),
            "-std=c99",
            *STRICT,
            str(user),
            str(out),
            "-o",
            str(tmp_path / "a.out"),
            "-lm",
        ],
        check=True,
        capture_output=True,
        text=True,
    )
    assert "gravity is in the world frame" in out.read_text()
    assert "The payload on flange is folded in." in out.read_text()
