"""The runtime's clocks: ``realtime`` (wall clock, absolute deadlines), ``fast`` (no
waiting) and ``lockstep`` (the external controller grants cycles with sync frames).

Realtime waits by sleeping until shortly before the deadline and spinning the rest, the
bare loop the benchmarks compare against. After a stall the clock does not replay the
missed cycles: :meth:`RealtimeClock.wait` reports how many deadlines were skipped, the
runtime advances bench time by all of them in one go (physics only) and counts them as
overruns, so bench time stays within one cycle of wall time and the endpoints never see a
burst of catch-up work.
"""

from __future__ import annotations

import math
import threading
import time
from abc import ABC, abstractmethod
from collections import deque
from collections.abc import Callable

from hilgw.runtime.timing import LatenessStats

SPIN_MARGIN_S = 0.0005


class Clock(ABC):
    """Decides when the next cycle runs; returns how many cycle periods it advances."""

    mode = ""

    def __init__(self, period_s: float) -> None:
        self.period_s = period_s
        self.stats = LatenessStats()
        self.cycle = 0

    @abstractmethod
    def wait(self, stop: threading.Event) -> int:
        """Block until the next cycle may run; 0 means stop. Returns periods to advance."""

    @property
    def bench_time_s(self) -> float:
        return self.cycle * self.period_s


class FastClock(Clock):
    """As fast as possible: offline runs."""

    mode = "fast"

    def wait(self, stop: threading.Event) -> int:
        if stop.is_set():
            return 0
        self.cycle += 1
        return 1


class RealtimeClock(Clock):
    """Absolute deadlines start + k*period on the monotonic clock: no drift over hours."""

    mode = "realtime"

    def __init__(self, period_s: float) -> None:
        super().__init__(period_s)
        self.start_s: float | None = None
        self.max_drift_s = 0.0  # largest |bench - wall| at the start of a cycle
        #: bench minus wall time at the start of the newest cycle (positive: bench ahead)
        self._drift_s = 0.0

    def wait(self, stop: threading.Event) -> int:
        if stop.is_set():
            return 0
        now = time.perf_counter()
        if self.start_s is None:
            self.start_s = now
            self.cycle += 1
            return 1
        deadline = self.start_s + (self.cycle + 1) * self.period_s
        if now <= deadline:
            remaining = deadline - now - SPIN_MARGIN_S
            if remaining > 0:
                stop.wait(remaining)
                if stop.is_set():
                    return 0
            while time.perf_counter() < deadline:
                pass
            now = time.perf_counter()
        if now - deadline < self.period_s:  # on time, or late by less than a cycle
            self.stats.add(now - deadline)
            self.cycle += 1
            self._note_drift(now)
            return 1
        # a stall (before or during the wait): skip to the newest deadline that has passed
        newest = math.floor((now - self.start_s) / self.period_s)
        behind = newest - self.cycle
        self.stats.overruns += behind - 1
        self.stats.add(now - deadline)  # how late the missed deadline was: the stall itself
        self.cycle = newest
        self._note_drift(now)
        return behind

    def _note_drift(self, now: float) -> None:
        start = self.start_s if self.start_s is not None else now
        self._drift_s = self.cycle * self.period_s - (now - start)
        drift = abs(self._drift_s)
        if drift > self.max_drift_s:
            self.max_drift_s = drift

    def drift_s(self) -> float:
        """Bench time minus wall time since start at the start of the newest cycle
        (positive: bench ahead). Taken when the cycle starts, not when asked, so a report
        read after the run has stopped does not count the shutdown as drift."""
        return self._drift_s


#: grants whose completion is still to be reported; beyond it a grant joins the last one
GRANTS_PENDING_MAX = 256
GRANT_CYCLES_MAX = 0xFFFF  # a joined grant's cycle count saturates at the SYNC field's


class LockstepClock(Clock):
    """Cycles run only when granted, so a run is reproducible bit for bit.

    Single-threaded: while it waits, it calls ``idle(timeout_s)``, which the gateway sets
    to poll its endpoints; a sync frame received there calls :meth:`grant`.

    Every grant completes: when its cycles, and those of every grant before it, have run
    (the cycle thread has returned from the last of them, so that cycle's outputs are
    published) and before the next cycle starts, :meth:`wait` calls
    ``on_grant_done(cycles, cycle)`` once for it, with the cycles it granted and the bench
    cycle now. A grant of 0 cycles completes at once (after the grants before it): a
    controller's way to ask which cycle the bench is at. Grants are reported in the order
    they came; more than :data:`GRANTS_PENDING_MAX` outstanding ones are joined into the
    newest (its count the sum, saturated at 65,535), so a flood of SYNCs costs bounded memory.
    """

    mode = "lockstep"

    def __init__(self, period_s: float) -> None:
        super().__init__(period_s)
        self.granted = 0
        self.idle: Callable[[float], None] | None = None
        #: called with (cycles granted, bench cycle) when a grant's cycles have all run
        self.on_grant_done: Callable[[int, int], None] | None = None
        #: outstanding grants, oldest first: [bench cycle at which it is done, its cycles]
        self._pending: deque[list[int]] = deque()

    def grant(self, cycles: int) -> None:
        """Allow ``cycles`` more cycles."""
        cycles = max(0, cycles)
        self.granted += cycles
        done_at = self.cycle + self.granted
        pending = self._pending
        if len(pending) >= GRANTS_PENDING_MAX:
            newest = pending[-1]
            newest[0] = done_at
            newest[1] = min(GRANT_CYCLES_MAX, newest[1] + cycles)
        else:
            pending.append([done_at, cycles])

    def _report_done(self) -> None:
        """Report every grant whose last cycle has run (oldest first)."""
        pending = self._pending
        while pending and pending[0][0] <= self.cycle:
            _, cycles = pending.popleft()
            if self.on_grant_done is not None:
                self.on_grant_done(cycles, self.cycle)

    def wait(self, stop: threading.Event) -> int:
        while not stop.is_set():
            if self._pending and self._pending[0][0] <= self.cycle:
                self._report_done()
            if self.granted > 0:
                self.granted -= 1
                self.cycle += 1
                return 1
            if self.idle is not None:
                self.idle(0.005)
            else:
                stop.wait(0.005)
        return 0


def make_clock(mode: str, period_s: float) -> Clock:
    """The clock for a time mode name."""
    if mode == "realtime":
        return RealtimeClock(period_s)
    if mode == "fast":
        return FastClock(period_s)
    if mode == "lockstep":
        return LockstepClock(period_s)
    raise ValueError(f"unknown time mode '{mode}' (realtime, fast, lockstep)")
