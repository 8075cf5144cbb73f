"""Motors files, TOML and JSON: what they give, and errors naming file, joint, key, value."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

import dqgravity as dqg
from dqgravity.io import motors as motors_file
from dqgravity.io.motors import MAX_MOTORS_FILE, load_motors, write_motors
from dqgravity.model.motors import Motor

TOML = """\
# the UR5's shoulder and elbow
[joint2]
gear_ratio = 100
torque_constant = 0.1      # N m/A
efficiency = 0.9
direction = -1
offset = 0.05
current_limit = 4.0
torque_limit = 30.0
units_per_amp = 1000

[joint3]
gain = -12.5
offset = 0.02
"""

EXPECTED = (
    None,
    Motor(100, 0.1, 0.9, -1, 0.05, 4.0, 30.0, units_per_amp=1000.0),
    Motor(1.0, 12.5, 1.0, -1, 0.02),
    None,
    None,
    None,
)


@pytest.fixture(scope="module")
def robot() -> dqg.Model:
    return dqg.load("ur5")


def test_toml_and_json_give_the_same_motors(tmp_path: Path, robot: dqg.Model) -> None:
    toml = tmp_path / "motors.toml"
    toml.write_text(TOML)
    assert load_motors(toml, robot) == EXPECTED
    doc = {
        "joint2": {
            "gear_ratio": 100,
            "torque_constant": 0.1,
            "efficiency": 0.9,
            "direction": -1,
            "offset": 0.05,
            "current_limit": 4,
            "torque_limit": 30,
            "units_per_amp": 1000,
        },
        "joint3": {"gain": -12.5, "offset": 0.02},
    }
    for name in ("motors.json", "motors.cfg"):  # another suffix: JSON by its first "{"
        path = tmp_path / name
        path.write_text(json.dumps(doc, indent=1))
        assert load_motors(path, robot) == EXPECTED
    plain = tmp_path / "motors.txt"  # another suffix, not starting with "{": TOML
    plain.write_text(TOML)
    assert load_motors(str(plain), robot) == EXPECTED


@pytest.mark.parametrize("suffix", [".toml", ".json"])
def test_written_files_read_back(tmp_path: Path, robot: dqg.Model, suffix: str) -> None:
    b = dqg.Builder("odd names")
    b.add_link("base")
    b.add_link("arm", mass=1.0, com=(0.1, 0, 0))
    b.add_link("slide", mass=1.0)
    b.add_joint('j "1"\\ \x7f é', "base", "arm", "revolute", axis=(0, 1, 0))
    b.add_joint("j2", "arm", "slide", "prismatic", axis=(1, 0, 0))
    odd = b.build()
    motors = (Motor(2 * 3.14159 / 0.005, 0.03, 0.7, -1, 1e-5, torque_limit=1e3), None)
    path = tmp_path / f"out{suffix}"
    write_motors(path, odd, motors)
    assert load_motors(path, odd) == motors
    write_motors(path, robot, EXPECTED)
    assert load_motors(path, robot) == EXPECTED


def _error(tmp_path: Path, robot: dqg.Model, text: str, name: str = "m.toml") -> str:
    path = tmp_path / name
    path.write_text(text)
    with pytest.raises(dqg.ParseError) as info:
        load_motors(path, robot)
    message = str(info.value)
    assert message.startswith(str(path)), message
    return message


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("[joint_2]\ngear_ratio = 1\ntorque_constant = 1\n", "unknown joint 'joint_2'"),
        ("[joint2]\ngear_ration = 100\ntorque_constant = 1\n", "joint 'joint2': unknown key"),
        ("[joint2]\ngear_ratio = -100\ntorque_constant = 0.1\n", "joint 'joint2': gear_ratio"),
        ("[joint2]\ngear_ratio = 100\ntorque_constant = 0\n", "joint 'joint2': torque_constant"),
        ("[joint2]\ngear_ratio = 1\ntorque_constant = 1\nefficiency = 1.5\n", "efficiency"),
        ("[joint2]\ngear_ratio = 1\ntorque_constant = 1\ndirection = 2\n", "direction"),
        ("[joint2]\ngear_ratio = 1\ntorque_constant = 1\noffset = inf\n", "offset"),
        ("[joint2]\ngear_ratio = 1\ntorque_constant = 1\ncurrent_limit = 0\n", "current_limit"),
        ("[joint2]\ngear_ratio = 1\ntorque_constant = 1\ntorque_limit = -1\n", "torque_limit"),
        ("[joint2]\ngear_ratio = '100'\ntorque_constant = 1\n", "gear_ratio must be a number"),
        ("[joint2]\ngear_ratio = true\ntorque_constant = 1\n", "gear_ratio must be a number"),
        ("[joint2]\ngear_ratio = 100\n", "joint 'joint2': missing torque_constant"),
        ("[joint2]\ngain = 0.0\n", "joint 'joint2': gain must be nonzero"),
        ("[joint2]\ngain = 5\ngear_ratio = 2\n", "give it or gear_ratio, not both"),
        ("joint2 = 5\n", "joint 'joint2': must be a table"),
        ("[joint2\n", "not valid TOML"),
        ("[joint2]\ngain = " + "[" * 100_000 + "]" * 100_000 + "\n", "nested too deeply"),
    ],
)
def test_toml_errors_name_file_joint_key_and_value(
    tmp_path: Path, robot: dqg.Model, text: str, expected: str
) -> None:
    assert expected in _error(tmp_path, robot, text)


def test_messages_carry_the_bad_value_and_a_close_match(tmp_path: Path, robot: dqg.Model) -> None:
    message = _error(tmp_path, robot, "[joint_2]\ngear_ratio = 1\ntorque_constant = 1\n")
    assert "(did you mean 'joint2'?)" in message and "model 'ur5'" in message
    message = _error(tmp_path, robot, "[joint2]\ngear_ration = 100\ntorque_constant = 1\n")
    assert "'gear_ration' (did you mean 'gear_ratio'?)" in message
    message = _error(tmp_path, robot, "[joint2]\ngear_ratio = -100\ntorque_constant = 0.1\n")
    assert "got -100.0" in message
    message = _error(
        tmp_path, robot, "[joint2]\ngear_ratio = 1\ntorque_constant = 1\ndirection = 2"
    )
    assert "direction must be 1 or -1, got 2" in message


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ('{"joint2": {"gear_ratio": NaN, "torque_constant": 1}}', "gear_ratio must be finite"),
        ('{"joint2": {"gear_ratio": 1e999, "torque_constant": 1}}', "gear_ratio must be finite"),
        ('{"joint2": {"gear_ratio": 1, "torque_constant": 1', "not valid JSON"),
        ('{"joint2": {"gain": 1}, "joint2": {"gain": 2}}', "duplicate key 'joint2'"),
        ('{"joint2": {"gain": 1, "gain": 2}}', "duplicate key 'gain'"),
        ('{"joint2": {"gain": null}}', "joint 'joint2': gain must be a number, got None"),
        ('{"joint2": [1, 2]}', "joint 'joint2': must be a table"),
        ("[1, 2]", "must be a table keyed by joint name, got list"),
        ('{"joint2": ' + "[" * 200_000 + "]" * 200_000 + "}", "nested too deeply"),
    ],
)
def test_json_errors(tmp_path: Path, robot: dqg.Model, text: str, expected: str) -> None:
    assert expected in _error(tmp_path, robot, text, "m.json")


def test_files_that_cannot_be_motors_files(
    tmp_path: Path, robot: dqg.Model, monkeypatch: pytest.MonkeyPatch
) -> None:
    with pytest.raises(dqg.ParseError, match="cannot read it"):
        load_motors(tmp_path / "missing.toml", robot)
    with pytest.raises(dqg.ParseError, match="not a regular file"):
        load_motors(tmp_path, robot)
    big = tmp_path / "big.toml"
    big.write_bytes(b"#" * (MAX_MOTORS_FILE + 1))
    with pytest.raises(dqg.ParseError, match="more than the 1,048,576"):
        load_motors(big, robot)
    latin = tmp_path / "latin.toml"
    latin.write_bytes(b"# \xe9\n")
    with pytest.raises(dqg.ParseError, match="not UTF-8"):
        load_motors(latin, robot)
    monkeypatch.setattr(motors_file, "MAX_MOTORS_FILE", 10)
    small = tmp_path / "small.toml"
    small.write_text(TOML)
    with pytest.raises(dqg.ParseError, match="more than the 10"):
        load_motors(small, robot)


def test_toml_without_tomllib_says_to_use_json(
    tmp_path: Path, robot: dqg.Model, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Python 3.10 has no tomllib: a clear error that suggests JSON, which still works."""
    monkeypatch.setitem(sys.modules, "tomllib", None)  # import tomllib now fails
    path = tmp_path / "m.toml"
    path.write_text(TOML)
    with pytest.raises(dqg.ParseError, match=r"Python 3\.11 or newer.*as JSON"):
        load_motors(path, robot)
    path = tmp_path / "m.json"
    path.write_text('{"joint3": {"gain": -12.5, "offset": 0.02}}')
    assert load_motors(path, robot) == (None, None, Motor.from_gain(-12.5, 0.02), None, None, None)
