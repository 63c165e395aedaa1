"""Timing statistics of the real-time loop: lateness of each cycle against its deadline."""

from __future__ import annotations

import math
from dataclasses import dataclass, field


@dataclass(slots=True)
class LatenessStats:
    """Keeps every lateness sample up to ``capacity`` (then a reservoir), plus exact max."""

    capacity: int = 1_000_000
    samples: list[float] = field(default_factory=list)
    count: int = 0
    max_s: float = 0.0
    overruns: int = 0  # cycles whose deadline passed before the previous cycle finished

    def add(self, lateness_s: float) -> None:
        self.count += 1
        if lateness_s > self.max_s:
            self.max_s = lateness_s
        if len(self.samples) < self.capacity:
            self.samples.append(lateness_s)
        else:  # deterministic thinning keeps the distribution's shape
            self.samples[self.count % self.capacity] = lateness_s

    def percentile(self, q: float) -> float:
        """The q-th percentile (0..100) of the kept samples, in seconds."""
        if not self.samples:
            return math.nan
        ordered = sorted(self.samples)
        k = min(len(ordered) - 1, max(0, math.ceil(q / 100.0 * len(ordered)) - 1))
        return ordered[k]

    def summary(self) -> dict[str, float]:
        return {
            "cycles": float(self.count),
            "overruns": float(self.overruns),
            "lateness_p50_ms": 1000.0 * self.percentile(50.0),
            "lateness_p99_ms": 1000.0 * self.percentile(99.0),
            "lateness_max_ms": 1000.0 * self.max_s,
        }
