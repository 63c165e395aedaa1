"""Arguments several subcommands share."""

from __future__ import annotations

import argparse
from pathlib import Path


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
        type=float,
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
        "scp.csv, commands.csv, events.csv and can.log (candump), flushed every second",
    )
    parser.add_argument(
        "--record-rotate-s",
        type=float,
        default=None,
        metavar="S",
        help="start a new numbered part (run-0002.tdms ...) every S seconds of bench time",
    )
    parser.add_argument(
        "--record-rotate-mb",
        type=float,
        default=None,
        metavar="MB",
        help="start a new numbered part when a part's files reach MB megabytes",
    )
