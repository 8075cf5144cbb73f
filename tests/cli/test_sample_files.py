"""Sample files as spreadsheets write them, and files read in blocks."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import dqgravity as dqg
from dqgravity.cli import main
from dqgravity.io import samples as _samples
from dqgravity.io.samples import read_samples, read_table

ROBOT = dqg.load("ur5")
NAMES = [f"{kind}_{j}" for kind in ("q", "tau") for j in ROBOT.joint_names]


def _values(k: int = 5, seed: int = 0) -> np.ndarray:
    return np.round(np.random.default_rng(seed).uniform(-3, 3, (k, 12)), 6)


@pytest.mark.parametrize("quote_numbers", [False, True])
@pytest.mark.parametrize("newline", ["\n", "\r\n"])
def test_a_spreadsheet_file_with_a_byte_order_mark_and_quotes_is_read(
    tmp_path: Path, quote_numbers: bool, newline: str
) -> None:
    values = _values()
    q = '"' if quote_numbers else ""
    lines = [",".join(f'"{c}"' for c in NAMES)]
    lines += [",".join(f"{q}{v!r}{q}" for v in row) for row in values.tolist()]
    path = tmp_path / "export.csv"
    path.write_bytes(b"\xef\xbb\xbf" + newline.join(lines).encode() + newline.encode())
    got_q, got_tau = read_samples(path, ROBOT)
    np.testing.assert_array_equal(got_q, values[:, :6])
    np.testing.assert_array_equal(got_tau, values[:, 6:])


def test_a_byte_order_mark_before_a_plain_header_is_read(tmp_path: Path) -> None:
    values = _values(3)
    path = tmp_path / "bom.csv"
    text = ",".join(NAMES) + "\n" + "\n".join(",".join(map(repr, r)) for r in values.tolist())
    path.write_text("\ufeff" + text, encoding="utf-8")
    np.testing.assert_array_equal(read_samples(path, ROBOT)[0], values[:, :6])


def test_a_quoted_field_that_is_no_number_names_line_and_column(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "bad.csv"
    rows = [",".join(f'"{c}"' for c in NAMES), ",".join(['"0"'] * 11 + ['"1,5"'])]
    path.write_text("\n".join(rows) + "\n")
    assert main(["identify-payload", "ur5", str(path), "--link", "flange"]) == 2
    err = capsys.readouterr().err
    assert "bad.csv:2: column 12 (tau_joint6): '1,5' is not a finite number" in err, err


@pytest.mark.parametrize(
    ("bad", "message"),
    [
        ("1e", r":(\d+): column 3 \(q_joint3\): '1e' is not a finite number"),
        ("1,,", r":(\d+): row has 21 columns, expected 19"),
        ("1e999", r":(\d+): column 3 \(q_joint3\): '1e999' is not a finite number"),
        ("# note", None),
    ],
)
def test_blocks_read_at_once_name_the_line_of_a_bad_field(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, bad: str, message: str | None
) -> None:
    monkeypatch.setattr(_samples, "_BLOCK", 512)  # many blocks, most of plain numbers
    values = np.round(np.random.default_rng(1).uniform(-3, 3, (400, 19)), 4)
    values[:, -1] = np.arange(400) % 2
    names = [f"{k}_{j}" for k in ("q", "tau", "qd") for j in ROBOT.joint_names] + ["payload"]
    lines = [",".join(names)] + [",".join(map(repr, r)) for r in values.tolist()]
    at = 300  # line 301 of the file
    fields = lines[at].split(",")
    lines[at] = ",".join([*fields[:2], bad, *fields[3:]])
    if message is None:  # a comment among the data: that line is left out
        lines[at] = bad
    path = tmp_path / "many.csv"
    path.write_text("\n".join(lines) + "\n")
    if message is None:
        table = read_table(path, ROBOT)
        keep = np.arange(400) != at - 1
        np.testing.assert_array_equal(table.q, values[keep, :6])
        assert table.qd is not None and table.payload is not None
        np.testing.assert_array_equal(table.qd, values[keep, 12:18])
        np.testing.assert_array_equal(table.payload, values[keep, 18])
        return
    with pytest.raises(dqg.ParseError, match=message) as caught:
        read_table(path, ROBOT)
    assert caught.value.line == at + 1


def test_more_numbers_than_the_cap_are_refused(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(_samples, "MAX_SAMPLE_VALUES", 12 * 40)
    path = tmp_path / "long.csv"
    path.write_text("\n".join(",".join(["0"] * 12) for _ in range(41)) + "\n")
    with pytest.raises(dqg.ParseError, match=r"long\.csv:41: more than 480 numbers"):
        read_samples(path, ROBOT)
