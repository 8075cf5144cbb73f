"""Every example of README.md runs as written.

The rules, so that the README cannot drift from the library:

- The README is cut into its ``## `` sections. Each section runs on its own, in a fresh
  temporary directory and a fresh namespace, so that a reader can copy any one section.
  Within a section, the examples run in document order and continue each other: a
  ```` ```python ```` block sees the names of the blocks above it in the same section,
  and a shell command sees the files they wrote.
- Shell commands are the lines of indented code blocks that start with ``dqgravity `` or
  ``pip ``, and the lines of fenced ``sh``, ``bash``, ``shell`` and ``console`` blocks
  (``$ `` prompts taken off). ``dqgravity ...`` runs the command line in-process,
  ``dqgravity.cli.main(argv)``, with a ``> FILE`` redirection of standard output honoured
  and a ``# ...`` comment dropped; any other shell syntax fails the test, so that nothing
  the README shows goes unchecked. A command must exit with status 0, or with the status
  its comment states (``# exit status 1``). Outputs the README shows are not compared.
- A line whose first command is ``pip`` is skipped as a whole, and nothing else is: it
  installs (the package under test is installed already), and what it chains with ``&&``
  depends on that install (the quick start's first command, repeated in "Usage from the
  shell", and ``pytest``, this suite).
- The files the README refers to are prepared in each section's directory, as a user
  would have them: ``panda.urdf`` and ``ur5_robot.urdf`` copied from example-robot-data,
  ``motors.toml`` holding the README's own TOML example, ``arm.urdf`` (the UR5 of
  example-robot-data) with a ``data.csv`` recorded from a simulated real robot for the
  calibration, a ``data.csv`` of measured efforts for ``identify-payload``, and a small
  floating ``humanoid.xml`` for MuJoCo.
- A section that imports a library that is not installed (``torch``, ``jax``, ``mujoco``)
  is skipped; every such library is installed where the full suite runs.
"""

from __future__ import annotations

import contextlib
import io
import re
import shlex
import shutil
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest

import dqgravity as dqg
from dqgravity.cli import main

from .conftest import UR5_URDF, example_robot

README = Path(__file__).resolve().parents[1] / "README.md"
PANDA_URDF = "panda_description/urdf/panda.urdf"

SHELL_FENCES = ("sh", "bash", "shell", "console")


@dataclass
class Example:
    kind: str  # "python" or "shell"
    text: str
    line: int  # where it starts in README.md (1-based)


@dataclass
class Section:
    title: str
    line: int
    examples: list[Example] = field(default_factory=list)
    fences: dict[str, list[str]] = field(default_factory=dict)  # other fenced blocks by language


def sections(text: str) -> list[Section]:
    """The ``## `` sections of a Markdown text with their examples, in document order."""
    out: list[Section] = [Section("(top)", 1)]
    lines = text.splitlines()
    i = 0
    while i < len(lines):
        line = lines[i]
        fence = re.match(r"^(\s*)```(\S*)\s*$", line)
        if line.startswith("## "):
            out.append(Section(line[3:].strip(), i + 1))
        elif fence:
            indent, lang = fence.groups()
            body: list[str] = []
            start = i + 1
            i += 1
            while not lines[i].strip().startswith("```"):
                body.append(lines[i][len(indent) :])
                i += 1
            if lang == "python":
                out[-1].examples.append(Example("python", "\n".join(body) + "\n", start + 1))
            elif lang in SHELL_FENCES:
                for k, command in enumerate(body):
                    command = command.strip()
                    if lang == "console":
                        if not command.startswith("$ "):
                            continue  # output
                        command = command[2:]
                    if command and not command.startswith("#"):
                        out[-1].examples.append(Example("shell", command, start + 1 + k))
            else:
                out[-1].fences.setdefault(lang, []).append("\n".join(body) + "\n")
        elif re.match(r"^ {4,}(dqgravity|pip) ", line):
            out[-1].examples.append(Example("shell", line.strip(), i + 1))
        i += 1
    return [s for s in out if s.examples]


SECTIONS = sections(README.read_text(encoding="utf-8"))

#: Sections that take more than about 1.5 s (the calibration fits twice, the envelope
#: searches 2,000 poses twice, JAX compiles a batch of 100,000 poses).
SLOW = {"Calibrating a real robot", "Motor sizing", "Arrays from JAX and PyTorch"}


def test_the_extraction_finds_every_example() -> None:
    """Every ```python fence and every indented ``dqgravity``/``pip`` line is an example:
    a change of the README's layout cannot hide an example from the tests."""
    text = README.read_text(encoding="utf-8")
    found = [e for s in SECTIONS for e in s.examples]
    assert sum(e.kind == "python" for e in found) == len(re.findall(r"^\s*```python", text, re.M))
    indented = re.findall(r"^ {4,}(?:dqgravity|pip) ", text, re.M)
    assert sum(e.kind == "shell" for e in found) >= len(indented) > 10
    assert {s.title for s in SECTIONS} >= SLOW


# -- the files the README refers to ----------------------------------------------------------
def _common_files(where: Path) -> None:
    shutil.copy(example_robot(PANDA_URDF), where / "panda.urdf")
    shutil.copy(example_robot(UR5_URDF), where / "ur5_robot.urdf")


def _write_csv(path: Path, header: list[str], rows: np.ndarray) -> None:
    lines = [",".join(header)] + [",".join(repr(float(v)) for v in row) for row in rows]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


def _payload_recording(where: Path, section: Section) -> None:
    """``data.csv`` for ``identify-payload ur5``: the poses of ``suggest-poses`` with the
    efforts a 1.2 kg tool puts on the UR5 there, 0.02 N m of noise on every joint."""
    robot = dqg.load("ur5")
    q = dqg.suggest_poses(robot, 20, link="flange", seed=0)
    tool = dqg.Centroid(1.2, (0.01, 0.0, 0.08))
    noise = np.random.default_rng(0).normal(0.0, 0.02, q.shape)
    tau = robot.gravity_torques(q, payload={"flange": tool}) + noise
    header = [f"q_{j}" for j in robot.joint_names] + [f"tau_{j}" for j in robot.joint_names]
    _write_csv(where / "data.csv", header, np.hstack([q, tau]))


def _calibration_recording(where: Path, section: Section) -> None:
    """``arm.urdf`` (the UR5 of example-robot-data) and ``data.csv``: what its drives report
    on the calibration experiment, from a simulated real robot with other masses, gains,
    offsets and friction, the README's known payload (2 kg at (0.10, 0.05, 0.08) m on
    ``tool0``) mounted on half of the rows."""
    from .identification._real_robot import simulate

    shutil.copy(example_robot(UR5_URDF), where / "arm.urdf")
    sim = simulate(dqg.load(where / "arm.urdf"), "tool0", k=200, seed=0)
    names = sim.prior.joint_names
    header = [f"{kind}_{j}" for kind in ("q", "qd", "tau") for j in names] + ["payload"]
    rows = np.hstack([sim.q, sim.qd, sim.signal, sim.mounted[:, None].astype(float)])
    _write_csv(where / "data.csv", header, rows)


def _motors_file(where: Path, section: Section) -> None:
    """``motors.toml``: the README's own example of a motors file."""
    (toml,) = section.fences["toml"]
    (where / "motors.toml").write_text(toml, encoding="utf-8")


def _humanoid(where: Path, section: Section) -> None:
    """``humanoid.xml``: a small floating humanoid (a free torso, two legs of hinges)."""
    legs = "".join(
        f"""
      <body name="{side}_thigh" pos="0 {y} -0.1">
        <joint name="{side}_hip" axis="0 1 0" range="-90 45"/>
        <geom type="capsule" fromto="0 0 0 0 0 -0.4" size="0.06"/>
        <body name="{side}_shin" pos="0 0 -0.4">
          <joint name="{side}_knee" axis="0 1 0" range="0 150"/>
          <geom type="capsule" fromto="0 0 0 0 0 -0.4" size="0.05"/>
        </body>
      </body>"""
        for side, y in (("left", 0.1), ("right", -0.1))
    )
    (where / "humanoid.xml").write_text(
        f"""<mujoco model="humanoid">
  <worldbody>
    <body name="torso" pos="0 0 1.2">
      <freejoint name="root"/>
      <geom type="box" size="0.1 0.15 0.25"/>{legs}
    </body>
  </worldbody>
</mujoco>
""",
        encoding="utf-8",
    )


#: Files each section needs beyond the common ones.
PREPARE: dict[str, list[Callable[[Path, Section], None]]] = {
    "Loading robots": [_humanoid],
    "Identification": [_payload_recording],
    "Calibrating a real robot": [_calibration_recording],
    "Motors": [_motors_file],
}


# -- running the examples ----------------------------------------------------------------------
def _run_python(example: Example, namespace: dict[str, object]) -> None:
    # blank lines in front, so that a traceback's line numbers are the README's
    code = compile("\n" * (example.line - 1) + example.text, str(README), "exec")
    exec(code, namespace)


def _run_shell(example: Example) -> None:
    """One command line as the README writes it (see the module's rules)."""
    where = f"README.md:{example.line}: {example.text}"
    tokens = shlex.split(example.text, comments=True)
    if tokens[0] == "pip":
        return
    comment = re.search(r"#.*exit status (\d+)", example.text)
    expected = int(comment.group(1)) if comment else 0
    output: str | None = None
    if ">" in tokens:
        k = tokens.index(">")
        assert k == len(tokens) - 2, f"{where}: only a final '> FILE' is supported"
        output = tokens[k + 1]
        tokens = tokens[:k]
    unsupported = {"|", "&&", "||", ";", "<", ">>", "2>", "&"} & set(tokens)
    assert not unsupported, f"{where}: unsupported shell syntax {sorted(unsupported)}"
    assert tokens[0] == "dqgravity", f"{where}: not a dqgravity command"
    out, err = io.StringIO(), io.StringIO()
    with contextlib.ExitStack() as stack:
        target = stack.enter_context(open(output, "w", encoding="utf-8")) if output else out
        stack.enter_context(contextlib.redirect_stdout(target))
        stack.enter_context(contextlib.redirect_stderr(err))
        try:
            status = main(tokens[1:])
        except SystemExit as exc:  # --help
            status = exc.code if isinstance(exc.code, int) else 1
    assert status == expected, f"{where}: exit status {status}, not {expected}\n{err.getvalue()}"


def _needed_imports(section: Section) -> None:
    for example in section.examples:
        if example.kind == "python":
            for name in re.findall(r"^\s*import (torch|jax|mujoco)\b", example.text, re.M):
                pytest.importorskip(name)


@pytest.mark.parametrize(
    "section",
    [
        pytest.param(s, id=s.title, marks=[pytest.mark.slow] if s.title in SLOW else [])
        for s in SECTIONS
    ],
)
def test_the_readme_section_runs_as_written(
    section: Section, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    _needed_imports(section)
    monkeypatch.chdir(tmp_path)
    _common_files(tmp_path)
    for prepare in PREPARE.get(section.title, []):
        prepare(tmp_path, section)
    namespace: dict[str, object] = {"__name__": "__readme__"}
    for example in section.examples:
        if example.kind == "python":
            _run_python(example, namespace)
        else:
            _run_shell(example)
