"""Timing statistics of the real-time loop in bounded memory, at any uptime.

A bench runs for hours, and its health is queried while it runs, so the statistics of
the cycle (how late each cycle started, how long its work took) are kept in a fixed
log-spaced histogram: adding a sample is O(1), a percentile is one pass over the bins
(a few thousand, whatever the uptime), and the memory is a few tens of KB from the first
cycle on. The bins are 2 % wide from 10 ns to 10 s, so a percentile is exact to 2 %
(the maximum is kept exactly). Keeping every sample and sorting them per query, as an
earlier version did, cost 32 bytes per cycle and a sort of up to a million samples in
the cycle thread per health query.

Benchmarks that need the samples in order (noise bursts per second) ask for a bounded
``trace``.
"""

from __future__ import annotations

import math
from array import array
from bisect import bisect_left
from itertools import accumulate
from typing import TypedDict

from hilgw.errors import ConfigError

MIN_S = 1e-8
RATIO = 1.02
MAX_S = 10.0
_INV_LOG_RATIO = 1.0 / math.log(RATIO)
_LOG_MIN = math.log(MIN_S)
BINS = math.ceil(math.log(MAX_S / MIN_S) * _INV_LOG_RATIO) + 1  # bin 0: at most MIN_S


class LatenessSummary(TypedDict):
    """The clock's summary: counts are ints (a count printed or sent as 52814.0 reads as
    a measurement), durations floats in ms (NaN before the first cycle)."""

    cycles: int
    overruns: int
    lateness_p50_ms: float
    lateness_p99_ms: float
    lateness_max_ms: float


class DurationStats:
    """A histogram of durations (seconds) with their count and exact maximum."""

    __slots__ = ("bins", "count", "max_s", "trace", "trace_capacity")

    def __init__(self, trace_capacity: int = 0) -> None:
        self.bins: list[int] = [0] * (BINS + 1)
        self.count: int = 0  # samples: a count, never a float
        self.max_s = 0.0
        #: the first ``trace_capacity`` samples in order (benchmarks only; 0: none kept)
        self.trace_capacity = trace_capacity
        self.trace: array[float] = array("d")

    def add(self, duration_s: float) -> None:
        self.count += 1
        if duration_s > self.max_s:
            self.max_s = duration_s
        if duration_s <= MIN_S:  # also NaN-safe: a NaN lands here rather than raising
            self.bins[0] += 1
        else:
            k = int((math.log(duration_s) - _LOG_MIN) * _INV_LOG_RATIO) + 1
            self.bins[k if k < BINS else BINS] += 1
        if len(self.trace) < self.trace_capacity:
            self.trace.append(duration_s)

    def percentile(self, q: float) -> float:
        """The q-th percentile (0..100) in seconds: the upper edge of the bin that holds
        it (within 2 %), never above the exact maximum; NaN without samples."""
        if self.count == 0:
            return math.nan
        rank = min(self.count, max(1, math.ceil(q / 100.0 * self.count)))
        k = bisect_left(list(accumulate(self.bins)), rank)
        upper = MIN_S if k == 0 else MIN_S * RATIO**k
        return min(upper, self.max_s)

    def merge(self, other: DurationStats) -> None:
        """Add ``other``'s samples (benchmarks pool their rounds)."""
        self.bins = [a + b for a, b in zip(self.bins, other.bins, strict=True)]
        self.count += other.count
        self.max_s = max(self.max_s, other.max_s)
        room = self.trace_capacity - len(self.trace)
        if room > 0:
            self.trace.extend(other.trace[:room])

    def copy(self) -> DurationStats:
        """A snapshot another thread may summarise while this one goes on counting."""
        twin = type(self)()
        twin.bins = self.bins.copy()
        twin.count, twin.max_s = self.count, self.max_s
        return twin


class Histogram(TypedDict):
    """A :class:`LatenessStats` as JSON (the end-of-run status file): the non-empty bins
    by index, so runs can be pooled afterwards (a pooled percentile is not the median of
    the runs' percentiles). Bin k > 0 holds durations up to ``min_s * ratio**k``."""

    min_s: float
    ratio: float
    counts: dict[str, int]
    max_s: float
    overruns: int


class LatenessStats(DurationStats):
    """How late each cycle started against its deadline, and the deadlines missed."""

    __slots__ = ("overruns",)

    def __init__(self, trace_capacity: int = 0) -> None:
        super().__init__(trace_capacity)
        self.overruns: int = 0  # cycles whose deadline passed before the previous cycle finished

    def merge(self, other: DurationStats) -> None:
        super().merge(other)
        self.overruns += getattr(other, "overruns", 0)

    def copy(self) -> LatenessStats:
        twin = LatenessStats()
        twin.bins = self.bins.copy()
        twin.count, twin.max_s, twin.overruns = self.count, self.max_s, self.overruns
        return twin

    def histogram(self) -> Histogram:
        """The bins that hold samples, for a JSON record (:meth:`from_histogram` reads it)."""
        return Histogram(
            min_s=MIN_S,
            ratio=RATIO,
            counts={str(k): n for k, n in enumerate(self.bins) if n},
            max_s=self.max_s,
            overruns=self.overruns,
        )

    @classmethod
    def from_histogram(cls, record: Histogram) -> LatenessStats:
        """The statistics :meth:`histogram` wrote. A missing field, other bins (another
        version's), a bin index out of range or a negative count raise a ConfigError
        naming the field."""
        field = "lateness_histogram"
        missing = sorted(set(Histogram.__annotations__) - set(record))
        if missing:
            raise ConfigError(f"missing {', '.join(missing)}", field=field)
        if record["min_s"] != MIN_S or record["ratio"] != RATIO:
            raise ConfigError(
                f"bins of {record['min_s']} s x {record['ratio']} are not this version's "
                f"{MIN_S} s x {RATIO}",
                field=field,
            )
        stats = cls()
        for key, n in record["counts"].items():
            k = int(key) if key.isdigit() else -1
            if not 0 <= k <= BINS or not isinstance(n, int) or n < 0:
                raise ConfigError(f"bin {key!r}: {n!r} is no count of bin 0..{BINS}", field=field)
            stats.bins[k] = n
        stats.count = sum(stats.bins)
        stats.max_s, stats.overruns = float(record["max_s"]), int(record["overruns"])
        return stats

    def summary(self) -> LatenessSummary:
        """Counts as integers, durations in ms (the status record and the end-of-run line)."""
        return LatenessSummary(
            cycles=self.count,
            overruns=self.overruns,
            lateness_p50_ms=1000.0 * self.percentile(50.0),
            lateness_p99_ms=1000.0 * self.percentile(99.0),
            lateness_max_ms=1000.0 * self.max_s,
        )


def work_summary(stats: DurationStats, name: str = "work") -> dict[str, float]:
    """The cycle's own work (from its start to the end of its publishing), in ms."""
    return {
        f"{name}_p50_ms": 1000.0 * stats.percentile(50.0),
        f"{name}_p99_ms": 1000.0 * stats.percentile(99.0),
        f"{name}_max_ms": 1000.0 * stats.max_s,
    }
