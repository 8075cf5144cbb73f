"""The command line's rooms: one module a sub-command, functions a reader can hold."""

from __future__ import annotations

import argparse
import ast
from pathlib import Path

from dqgravity.cli import build_parser

CLI = Path(__file__).resolve().parents[2] / "src" / "dqgravity" / "cli"
MAX_FUNCTION_LINES = 100


def _sub_commands() -> dict[str, argparse.ArgumentParser]:
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(sub.choices)


def test_every_sub_command_has_a_module_of_its_own() -> None:
    modules = {name: p.get_default("handler").__module__ for name, p in _sub_commands().items()}
    assert len(modules) >= 8, modules
    assert len(set(modules.values())) == len(modules), modules
    for name, module in modules.items():
        assert module == "dqgravity.cli._" + name.replace("-", "_"), (name, module)


def test_no_function_of_the_command_line_is_over_100_lines() -> None:
    long = {
        f"{path.name}:{node.name}": node.end_lineno - node.lineno + 1
        for path in sorted(CLI.glob("*.py"))
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8")))
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef)
        and node.end_lineno is not None
        and node.end_lineno - node.lineno + 1 > MAX_FUNCTION_LINES
    }
    assert len(list(CLI.glob("*.py"))) >= 9
    assert not long, long
