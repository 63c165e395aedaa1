"""Arguments several subcommands share, and the types that check numbers as they are parsed.

Every numeric option goes through :func:`number` or :func:`integer`, so ``nan``, ``inf``
and values outside what the option can mean (a port of 70000, a solver step of 0) are
refused by argparse with one line naming the option, before anything starts.
"""

from __future__ import annotations

import argparse
import math
import re
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

from hilgw.limits import AMBIENT_C, BENCH_ID_PATTERN

if TYPE_CHECKING:
    from hilgw.profile.schema import Profile

BENCH_ID = re.compile(BENCH_ID_PATTERN)


def number(
    low: float | None = None,
    high: float | None = None,
    *,
    low_open: bool = False,
) -> Callable[[str], float]:
    """An argparse type: a finite float within [low, high] (``(low, high]`` with
    ``low_open``); the error names the accepted interval."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
        if not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
        too_low = low is not None and (value <= low if low_open else value < low)
        if too_low or (high is not None and value > high):
            span = _interval(low, high, low_open)
            raise argparse.ArgumentTypeError(f"{text.strip()} is outside {span}")
        return value

    return parse


def bench_id(text: str) -> str:
    """An argparse type: a bench id as a profile's ``bench.id`` must be."""
    if not BENCH_ID.fullmatch(text):  # full: "$" alone would let a trailing newline in
        raise argparse.ArgumentTypeError(
            f"{text!r} is not a bench id (1-32 of a-z, 0-9, _ and -, starting with a "
            "letter or digit)"
        )
    return text


def _interval(low: float | None, high: float | None, low_open: bool) -> str:
    if high is None:
        return f"{'>' if low_open else '>='} {low:g}"
    if low is None:
        return f"<= {high:g}"
    return f"{'(' if low_open else '['}{low:g}, {high:g}]"


def positive(high: float | None = None) -> Callable[[str], float]:
    """A finite number > 0 (a duration, a step, a period), at most ``high``."""
    return number(0.0, high, low_open=True)


def load_checked_profile(name_or_path: str | None) -> Profile:
    """The profile, with every generated view checked (CAN layout, register map, keys),
    so a problem names the file before a gateway is built (the gateway reports it too,
    but without knowing which file the profile came from)."""
    from hilgw.profile.artifacts import build_artifacts
    from hilgw.profile.loader import DEFAULT_PROFILE, load_profile, resolve

    source = str(resolve(name_or_path, "device_profiles", DEFAULT_PROFILE))
    profile = load_profile(source)
    build_artifacts(profile, source).raise_problems(source)
    return profile


def add_profile_argument(parser: argparse.ArgumentParser) -> None:
    """The optional positional PROFILE (a path or a bundled profile's name)."""
    parser.add_argument(
        "profile",
        nargs="?",
        default=None,
        metavar="PROFILE",
        help="device profile: a YAML path or a bundled name (default: gpu12-hydrobrake)",
    )


def add_ambient_argument(parser: argparse.ArgumentParser) -> None:
    """``--ambient-c``, the engine inlet temperature."""
    parser.add_argument(
        "--ambient-c",
        type=number(*AMBIENT_C),
        default=None,
        metavar="T",
        help="engine inlet temperature in °C (default: the scenario's, else the profile's)",
    )


def add_record_arguments(parser: argparse.ArgumentParser) -> None:
    """``--record DIR`` and its rotation, shared by ``run`` and ``simulate``."""
    parser.add_argument(
        "--record",
        type=Path,
        default=None,
        metavar="DIR",
        help="record the run continuously to DIR: run.tdms (SCP, RCP, commands, events), "
        "scp.csv, commands.csv, events.csv, audit.csv (every command taken or refused, "
        "with its source) and can.log (candump), flushed every second",
    )
    parser.add_argument(
        "--record-rotate-s",
        type=positive(),
        default=None,
        metavar="S",
        help="start a new numbered part (run-0002.tdms ...) every S seconds of bench time",
    )
    parser.add_argument(
        "--record-rotate-mb",
        type=positive(),
        default=None,
        metavar="MB",
        help="start a new numbered part when a part's files reach MB megabytes",
    )


def add_security_argument(parser: argparse.ArgumentParser, what: str) -> None:
    """``--security DIR``: the hall's certificates (``hilgw security init``), used for
    ``what``."""
    parser.add_argument(
        "--security",
        type=Path,
        default=None,
        metavar="DIR",
        help=f"a secured hall (hilgw security init DIR): mutual TLS, {what}",
    )


def add_identity_argument(parser: argparse.ArgumentParser, default: str) -> None:
    """``--identity NAME``: which of the hall's certificates a tool presents."""
    parser.add_argument(
        "--identity",
        default=None,
        metavar="NAME",
        help=f"with --security: the certificate to present (default {default})",
    )
