"""The ``dqgravity`` command line.

Each sub-command lives in its own module with a ``register(subparsers)`` function that
adds its parser and sets ``handler``. Errors print one line on stderr and exit with
status 2; no traceback reaches the user.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence
from typing import NoReturn

from .._errors import DQGravityError
from . import _codegen, _envelope, _identify, _info, _torques

__all__ = ["main"]

_COMMANDS = [_torques, _info, _envelope, _codegen, _identify]


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line on stderr and exit status 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    """The top-level parser with every sub-command."""
    parser = _Parser(
        prog="dqgravity",
        description="Gravity compensation torques and forces for robots, with dual-quaternion "
        "centroids. MODEL is a built-in name (ur5) or a robot file.",
    )
    from .. import __version__

    parser.add_argument("--version", action="version", version=f"dqgravity {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    for command in _COMMANDS:
        command.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        status: int = args.handler(args)
    except DQGravityError as exc:
        print(f"dqgravity: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:
        # the reader went away (``dqgravity ... | head``): not an error of ours; point
        # stdout at /dev/null so that the interpreter's final flush stays quiet
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0
    except OSError as exc:
        print(f"dqgravity: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    return status


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
