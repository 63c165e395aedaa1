"""Arguments several subcommands share."""

from __future__ import annotations

import argparse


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
