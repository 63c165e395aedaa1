"""Command-line value types shared by the CLI and the endpoint kinds' own options.

An endpoint kind adds its ``hilgw run`` options (:attr:`EndpointKind.add_options`), so the
argparse types it uses sit here, at the bottom beside :mod:`hilgw.errors`, not in the CLI
package above it.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable


def integer(low: int, high: int | None = None, *, note: str = "") -> Callable[[str], int]:
    """An argparse type: an integer within [low, high]; ``note`` explains special values."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
        if value < low or (high is not None and value > high):
            span = f"{low}..{high}" if high is not None else f">= {low}"
            raise argparse.ArgumentTypeError(f"{text.strip()} is outside {span}{note}")
        return value

    return parse


def port(low: int = 1, *, note: str = "") -> Callable[[str], int]:
    """An argparse type: a TCP port (``low`` 0 or -1 when the option gives them a meaning)."""
    return integer(low, 65535, note=note)
