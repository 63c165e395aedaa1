"""Assertions checked while a scenario runs: one verdict (one JUnit test case) each.

An assertion samples its value every cycle inside its window and keeps only running
statistics (count, mean, min, max, samples inside, first violation), so a long run needs
no stored history to be judged. ``always`` fails at the first sample outside the band,
``mean`` judges the window's mean at its end, ``at_most`` the window's maximum.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Literal

from hilgw.scenarios.conditions import Reader, inside


@dataclass(slots=True)
class AssertionResult:
    """The verdict of one assertion."""

    name: str
    step: str
    passed: bool
    message: str
    details: dict[str, Any] = field(default_factory=dict)


class BandAssertion:
    """``value`` against a band over [start_s, end_s) of bench time."""

    def __init__(
        self,
        name: str,
        step: str,
        value: str,
        read: Reader,
        *,
        above: float | None = None,
        below: float | None = None,
        within: tuple[float, float] | None = None,
        how: Literal["always", "mean", "at_most"] = "always",
        band_text: str = "",
    ) -> None:
        self.name = name
        self.step = step
        self.value = value
        self.read = read
        self.above = above
        self.below = below
        self.within = within
        self.how = how
        self.band_text = band_text
        self.start_s = 0.0
        self.end_s = math.inf
        self.count = 0
        self.total = 0.0
        self.low = math.inf
        self.high = -math.inf
        self.inside = 0
        self.first_violation: tuple[float, float] | None = None

    def open(self, start_s: float, end_s: float) -> None:
        """Set the window once the step's start is known."""
        self.start_s = start_s
        self.end_s = end_s

    def sample(self, t_s: float) -> None:
        """Take this cycle's value if ``t_s`` lies in the window."""
        if t_s + 1e-9 < self.start_s or t_s >= self.end_s - 1e-9:
            return
        value = self.read()
        self.count += 1
        if math.isfinite(value):
            self.total += value
            self.low = min(self.low, value)
            self.high = max(self.high, value)
        ok = inside(value, self.above, self.below, self.within)
        if ok:
            self.inside += 1
        elif self.first_violation is None:
            self.first_violation = (t_s, value)

    def result(self, end_s: float | None = None) -> AssertionResult:
        """The verdict; ``end_s`` is where the window really ended (a wait ends early)."""
        if end_s is not None:
            self.end_s = min(self.end_s, end_s)
        details: dict[str, Any] = {
            "value": self.value,
            "how": self.how,
            "band": self.band_text,
            "window_s": [round(self.start_s, 3), round(self.end_s, 3)],
            "samples": self.count,
        }
        if self.count == 0:
            return AssertionResult(
                self.name,
                self.step,
                False,
                "no samples in its window (the step ended first)",
                details,
            )
        finite = self.low <= self.high
        mean = self.total / self.count if finite else math.nan
        details.update(
            mean=mean,
            min=self.low if finite else math.nan,
            max=self.high if finite else math.nan,
            share_inside=self.inside / self.count,
        )
        if self.how == "mean":
            passed = inside(mean, self.above, self.below, self.within)
            message = (
                f"mean of {self.value} {mean:.6g} {'is' if passed else 'is not'} {self.band_text}"
            )
        elif self.how == "at_most":
            peak = self.high if finite else math.nan
            passed = math.isfinite(peak) and self.below is not None and peak <= self.below
            verb = "keeps" if passed else "exceeds"
            message = f"maximum of {self.value} {peak:.6g} {verb} {self.band_text}"
        else:
            passed = self.first_violation is None
            if passed:
                message = f"{self.value} stayed {self.band_text} ({self.count} samples)"
            else:
                t_s, value = self.first_violation or (math.nan, math.nan)
                message = (
                    f"{self.value} left {self.band_text} at t={t_s:.3f} s: {value:.6g} "
                    f"({self.count - self.inside} of {self.count} samples outside)"
                )
                details["first_violation"] = {"t_s": t_s, "value": value}
        return AssertionResult(self.name, self.step, passed, message, details)


def fixed(name: str, step: str, passed: bool, message: str, **details: Any) -> AssertionResult:
    """A verdict decided outright (a wait that timed out, a fault that could not start)."""
    return AssertionResult(name, step, passed, message, dict(details))
