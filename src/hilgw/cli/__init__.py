"""The ``hilgw`` command line; one module per subcommand, registered explicitly below."""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence

from hilgw import __version__
from hilgw.cli import (
    compare,
    controller,
    identify,
    profile,
    replay,
    router,
    run,
    simulate,
    steady,
    watch,
)
from hilgw.errors import HilgwError

SUBCOMMANDS = (simulate, steady, run, controller, router, profile, watch, compare, replay, identify)


def build_parser() -> argparse.ArgumentParser:
    """The top-level parser with every subcommand."""
    parser = argparse.ArgumentParser(
        prog="hilgw",
        description="Fieldbus gateway emulator for controller-in-the-loop testing of "
        "gas-turbine test benches.",
    )
    parser.add_argument("--version", action="version", version=f"hilgw {__version__}")
    subparsers = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for module in SUBCOMMANDS:
        module.add_parser(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the console script; returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        code: int = args.run(args)
    except HilgwError as exc:
        print(f"hilgw {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"hilgw {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # `hilgw ... | head`: the reader left; end quietly, as cat does
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())  # the interpreter's final flush must not fail
        return 141
    return code
