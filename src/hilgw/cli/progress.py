"""A small progress bar on stderr (redrawn in place on a terminal, a few lines otherwise)."""

from __future__ import annotations

import sys
from typing import TextIO


class ProgressBar:
    """Call with the done fraction 0..1."""

    def __init__(self, label: str, stream: TextIO | None = None, width: int = 30) -> None:
        self.label = label
        self.stream = stream or sys.stderr
        self.width = width
        self.interactive = self.stream.isatty()
        self._last_decile = -1

    def __call__(self, fraction: float) -> None:
        fraction = min(max(fraction, 0.0), 1.0)
        if not self.interactive:
            decile = int(fraction * 10)
            if decile > self._last_decile:
                self._last_decile = decile
                self.stream.write(f"{self.label}: {fraction:4.0%}\n")
            return
        filled = round(fraction * self.width)
        bar = "#" * filled + "-" * (self.width - filled)
        self.stream.write(f"\r{self.label} [{bar}] {fraction:4.0%}")
        if fraction >= 1.0:
            self.stream.write("\n")
        self.stream.flush()
