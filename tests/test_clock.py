"""The runtime's clocks: absolute deadlines, stall skipping without bursts, lockstep grants."""

from __future__ import annotations

import threading

import pytest

from hilgw.runtime import clock as clock_module
from hilgw.runtime.clock import FastClock, LockstepClock, RealtimeClock, make_clock


class FakeTime:
    """perf_counter that moves only when the clock sleeps or spins, plus injected stalls."""

    def __init__(self) -> None:
        self.now = 100.0

    def perf_counter(self) -> float:
        self.now += 1e-6  # every look at the clock costs a microsecond
        return self.now


@pytest.fixture()
def fake(monkeypatch: pytest.MonkeyPatch) -> FakeTime:
    fake = FakeTime()
    monkeypatch.setattr(clock_module.time, "perf_counter", fake.perf_counter)
    return fake


class FakeStop(threading.Event):
    def __init__(self, fake: FakeTime) -> None:
        super().__init__()
        self.fake = fake

    def wait(self, timeout: float | None = None) -> bool:
        self.fake.now += timeout or 0.0
        return False


def test_realtime_keeps_absolute_deadlines(fake: FakeTime) -> None:
    clock = RealtimeClock(0.001)
    stop = FakeStop(fake)
    start = fake.now
    for _ in range(10_000):
        assert clock.wait(stop) == 1
    # 10 s of bench time took 10 s of (fake) wall time: no drift from the work per cycle
    assert clock.bench_time_s == pytest.approx(10.0)
    assert fake.now - start == pytest.approx(10.0, abs=0.002)
    assert clock.stats.overruns == 0
    assert clock.stats.max_s < 1e-4


def test_a_stall_is_skipped_not_replayed(fake: FakeTime) -> None:
    clock = RealtimeClock(0.001)
    stop = FakeStop(fake)
    for _ in range(100):
        clock.wait(stop)
    fake.now += 0.0205  # the hypervisor stalls the process for 20.5 ms
    periods = clock.wait(stop)
    assert periods == 20  # one cycle that advances bench time by every missed period
    assert clock.stats.overruns == 19
    assert abs(clock.drift_s()) < 0.001  # bench time within one cycle of wall time
    assert [clock.wait(stop) for _ in range(5)] == [1] * 5  # then back on the 1 ms grid


def test_drift_is_read_at_the_last_cycle_not_when_reported(fake: FakeTime) -> None:
    """A report read after the run stopped (the end-of-run status JSON, a health query
    during shutdown) shows the drift the run had, not the shutdown's seconds."""
    clock = RealtimeClock(0.001)
    stop = FakeStop(fake)
    for _ in range(1000):
        clock.wait(stop)
    fake.now += 0.012  # a 12 ms stall: skipped, and bench time is back within a cycle
    clock.wait(stop)
    for _ in range(10):
        clock.wait(stop)
    worst_s = clock.max_drift_s
    assert 0.0 < worst_s < 0.001
    fake.now += 1.3  # the run has stopped; the shutdown takes 1.3 s before the report
    assert abs(clock.drift_s()) < 0.001
    assert clock.max_drift_s == worst_s


def test_lockstep_runs_only_granted_cycles() -> None:
    clock = LockstepClock(0.001)
    stop = threading.Event()
    grants = iter([3, 0, 2])
    clock.idle = lambda timeout_s: clock.grant(next(grants, 0)) if not stop.is_set() else None
    ran = 0
    for _ in range(5):
        ran += clock.wait(stop)
    assert ran == 5 and clock.cycle == 5
    stop.set()
    assert clock.wait(stop) == 0


def test_fast_clock_and_factory() -> None:
    clock = make_clock("fast", 0.001)
    assert isinstance(clock, FastClock)
    assert clock.wait(threading.Event()) == 1
    with pytest.raises(ValueError, match="unknown time mode 'slow'"):
        make_clock("slow", 0.001)
