"""Files the command line writes (codegen -o, calibrate -o, --plot): on failure one error
line naming the file, exit status 2, and nothing changed at the destination."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

import dqgravity as dqg
from dqgravity.cli import main
from tests.cli.test_calibrate_cli import _write_csv


def _error_line(capsys: pytest.CaptureFixture[str]) -> str:
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    assert err.startswith("dqgravity: error: ")
    return err


def _disk_full_at_the_end(monkeypatch: pytest.MonkeyPatch) -> None:
    real_fsync = os.fsync

    def full(fd: int) -> None:
        real_fsync(fd)
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "fsync", full)


def test_codegen_writes_the_c_file_and_its_header_or_neither(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "arm.h").mkdir()  # the header cannot be written
    assert main(["codegen", "ur5", "-o", str(tmp_path / "arm.c")]) == 2
    err = _error_line(capsys)
    assert f"{tmp_path / 'arm.h'}: cannot write it: it is a directory" in err
    assert sorted(os.listdir(tmp_path)) == ["arm.h"]  # no arm.c either
    os.rmdir(tmp_path / "arm.h")
    assert main(["codegen", "ur5", "-o", str(tmp_path / "arm.c")]) == 0
    assert "gravity_torques" in (tmp_path / "arm.h").read_text()
    assert "gravity_torques" in (tmp_path / "arm.c").read_text()


def test_codegen_into_a_missing_folder_or_a_device(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    target = tmp_path / "missing" / "arm.c"
    assert main(["codegen", "ur5", "-o", str(target)]) == 2
    assert f"{target}: cannot write it: its folder does not exist" in _error_line(capsys)
    assert main(["codegen", "ur5", "-o", "/dev/stdout"]) == 2
    assert "/dev/stdout: cannot write it: it is a device" in _error_line(capsys)
    assert os.listdir(tmp_path) == []


def test_calibrate_output_to_a_full_disk_keeps_the_old_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    ur5 = dqg.load("ur5")
    q = np.random.default_rng(3).uniform(-3, 3, (40, 6))
    data = tmp_path / "data.csv"
    _write_csv(data, ur5, {"q": q, "tau": ur5.gravity_torques(q)})
    out = tmp_path / "ur5.json"
    out.write_bytes(b"the previous calibration")
    argv = ["calibrate", "ur5", str(data), "--no-gains", "--no-friction", "-o", str(out)]
    assert main([*argv[:-2], "-o", "/dev/full"]) == 2
    assert "/dev/full: cannot write it: it is a device" in _error_line(capsys)
    _disk_full_at_the_end(monkeypatch)
    assert main(argv) == 2
    err = _error_line(capsys)
    assert f"{out}: cannot write it: No space left on device; nothing was written" in err
    assert out.read_bytes() == b"the previous calibration"
    assert sorted(os.listdir(tmp_path)) == ["data.csv", "ur5.json"]


def test_a_plot_that_cannot_be_written_is_one_error_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    pytest.importorskip("matplotlib")
    out = tmp_path / "peaks.png"
    out.write_bytes(b"the previous plot")
    _disk_full_at_the_end(monkeypatch)
    argv = ["envelope", "ur5", "--samples", "20", "--plot", str(out)]
    assert main(argv) == 2
    assert f"{out}: cannot write it: No space left on device" in _error_line(capsys)
    assert out.read_bytes() == b"the previous plot"
    assert os.listdir(tmp_path) == ["peaks.png"]
