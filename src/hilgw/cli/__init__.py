"""The ``hilgw`` command line; one module per subcommand, registered explicitly below."""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence
from typing import NoReturn

from hilgw import __version__
from hilgw.cli import (
    compare,
    controller,
    identify,
    profile,
    protocol,
    replay,
    router,
    run,
    runs,
    security,
    simulate,
    steady,
    ui,
    watch,
)
from hilgw.errors import HilgwError

SUBCOMMANDS = (
    simulate,
    steady,
    run,
    controller,
    router,
    profile,
    watch,
    ui,
    compare,
    replay,
    identify,
    runs,
    protocol,
    security,
)


class Parser(argparse.ArgumentParser):
    """argparse with a one-line error: ``hilgw run: error: argument --x: ...`` and exit 2.

    The stock parser prints the whole usage first, a dozen lines for ``run``, which buries
    the one line that says what is wrong; ``--help`` still shows the usage. Subcommand
    parsers are of the same class (argparse creates them with ``type(parent)``).
    """

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    """The top-level parser with every subcommand."""
    parser = Parser(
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
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # a usage error (2) or --help/--version (0): a code, as below
        return exc.code if isinstance(exc.code, int) else 0 if exc.code is None else 2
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
