"""``dqgravity codegen MODEL -o file.c``: dependency-free C for a microcontroller."""

from __future__ import annotations

import argparse
import sys

from ..fast.codegen import generate_c
from ._common import load_model, model_command

__all__ = ["register"]


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = model_command(
        sub,
        "codegen",
        """write one C99 file computing the model's gravity torques (needs only <math.h>)

        Write a C99 file exposing void gravity_torques(const double *q, const double
        *gravity, double *tau): the gravity algorithm unrolled for MODEL with its constant
        transforms folded in. gravity is in the base frame; q and tau follow the model's
        joint order, listed in the file's header comment.""",
    )
    p.add_argument(
        "-o", "--output", metavar="FILE", help="the C file to write (default: standard output)"
    )
    p.add_argument(
        "--float",
        action="store_true",
        help="float instead of double throughout (sinf, cosf), for processors without a "
        "double-precision unit",
    )
    p.add_argument(
        "--prefix",
        default="",
        metavar="P",
        help="prefix of the function name, e.g. ur5_ gives ur5_gravity_torques",
    )
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    source = generate_c(load_model(args.model), float32=args.float, prefix=args.prefix)
    if args.output is None:
        sys.stdout.write(source)
    else:
        with open(args.output, "w", encoding="utf-8") as f:
            f.write(source)
    return 0
