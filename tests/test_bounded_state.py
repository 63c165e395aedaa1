"""State that lives as long as the gateway stays bounded: the timing histograms, the
event log and the watchdog's events (a run of hours must not grow with uptime)."""

from __future__ import annotations

import json
import math
import random
import sys

import pytest

from hilgw.errors import ConfigError
from hilgw.runtime.events import EventLog
from hilgw.runtime.timing import BINS, LatenessStats
from test_commands import _state


@pytest.mark.parametrize("seed", [1, 2, 3])
@pytest.mark.parametrize("q", [50.0, 90.0, 99.0, 99.9])
def test_histogram_percentiles_agree_with_sorting_within_a_bin(seed: int, q: float) -> None:
    rng = random.Random(seed)
    # lateness as a loop sees it: most cycles sub-µs, a tail of µs, rare stalls of ms
    samples = [rng.expovariate(1 / 2e-7) for _ in range(20_000)]
    samples += [rng.uniform(2e-6, 60e-6) for _ in range(800)]
    samples += [rng.uniform(1e-3, 20e-3) for _ in range(30)]
    stats = LatenessStats()
    for x in samples:
        stats.add(x)
    ordered = sorted(samples)
    exact = ordered[min(len(ordered) - 1, math.ceil(q / 100 * len(ordered)) - 1)]
    assert exact <= stats.percentile(q) <= exact * 1.021
    assert stats.max_s == max(samples)
    assert stats.count == len(samples)


def test_histogram_memory_does_not_grow_with_samples() -> None:
    stats = LatenessStats()
    for k in range(200_000):
        stats.add((k % 977) * 1e-7)
    size = sys.getsizeof(stats.bins)
    for k in range(200_000):
        stats.add((k % 991) * 1e-6)
    assert sys.getsizeof(stats.bins) == size and len(stats.bins) == BINS + 1
    assert len(stats.trace) == 0  # no trace unless a benchmark asks for one
    assert stats.count == 400_000
    assert stats.percentile(50.0) > 0.0


def test_histogram_copy_and_merge() -> None:
    a, b = LatenessStats(trace_capacity=3), LatenessStats()
    for x in (1e-6, 2e-6, 3e-6, 4e-6):
        a.add(x)
    a.overruns = 2
    b.add(1e-3)
    b.overruns = 5
    snapshot = a.copy()
    a.merge(b)
    assert (a.count, a.overruns, a.max_s) == (5, 7, 1e-3)
    assert list(a.trace) == [1e-6, 2e-6, 3e-6]
    assert (snapshot.count, snapshot.overruns, snapshot.max_s) == (4, 2, 4e-6)
    summary = a.summary()
    assert summary["cycles"] == 5 and isinstance(summary["cycles"], int)
    assert math.isnan(LatenessStats().percentile(50.0))


def test_histogram_survives_json_and_pools_runs() -> None:
    """The end-of-run status file carries the histogram, so a benchmark pools its runs
    (as benchmarks/loop.py merges rounds) rather than taking the median of their p99s."""
    quiet, noisy = LatenessStats(), LatenessStats()
    for k in range(10_000):
        quiet.add(2e-7)
        noisy.add(15e-6 if k % 50 == 0 else 2e-7)  # 2 % of cycles late by 15 µs
    noisy.overruns = 3
    back = [
        LatenessStats.from_histogram(json.loads(json.dumps(s.histogram()))) for s in (quiet, noisy)
    ]
    assert [b.summary() for b in back] == [quiet.summary(), noisy.summary()]
    assert noisy.percentile(99.0) > 10e-6  # this run alone: its p99 is in the late tail
    pooled = LatenessStats()
    for run in (*back, LatenessStats.from_histogram(quiet.histogram())):
        pooled.merge(run)
    assert pooled.count == 30_000 and pooled.overruns == 3
    assert pooled.percentile(99.0) < 1e-6  # 200 late of 30,000 cycles: under 1 %
    cut = {k: v for k, v in quiet.histogram().items() if k != "max_s"}
    with pytest.raises(ConfigError, match="lateness_histogram: missing max_s"):
        LatenessStats.from_histogram(cut)  # type: ignore[arg-type]
    other = quiet.histogram() | {"ratio": 1.05}
    with pytest.raises(ConfigError, match=r"lateness_histogram: bins of .* not this version's"):
        LatenessStats.from_histogram(other)
    for counts in ({str(BINS + 1): 1}, {"-3": 1}, {"x": 1}, {"5": -1}, {"5": 1.5}):
        with pytest.raises(ConfigError, match=r"lateness_histogram: bin .* no count"):
            LatenessStats.from_histogram(quiet.histogram() | {"counts": counts})


def test_event_log_rate_limits_each_kind_and_summarises() -> None:
    log = EventLog(capacity=1000, burst=5, window_s=1.0)
    logged = [log.add(k * 0.0006, "watchdog", f"fired {k}") for k in range(1500)]
    assert sum(event is not None for event in logged) == 5
    assert log.add(0.5, "mode", "governor off") is not None  # another kind has its own
    assert log.suppressed == 1495
    assert log.due_summaries(0.95) == []  # the window is still open
    [summary] = log.due_summaries(1.0)
    assert summary.kind == "watchdog" and summary.text.startswith("1,495 more 'watchdog'")
    assert "fired 1499" in summary.text  # what the last suppressed one said
    assert log.due_summaries(2.0) == []
    assert len(log) == 7 and log.total == 7


def test_event_log_is_a_ring_and_readers_skip_what_fell_out() -> None:
    log = EventLog(capacity=10, burst=10**9)
    events, seen = log.since(0)
    assert events == [] and seen == 0
    for k in range(25):
        log.add(float(k), "mark", str(k))
    assert len(log) == 10 and log.total == 25 and log.evicted == 15
    events, seen = log.since(0)  # fell behind: gets what is left
    assert [e.text for e in events] == [str(k) for k in range(15, 25)] and seen == 25
    log.add(25.0, "mark", "25")
    events, seen = log.since(seen)
    assert [e.text for e in events] == ["25"] and seen == 26
    assert [e.text for e in log.tail(2)] == ["24", "25"]


def test_a_reset_held_while_the_heartbeat_is_lost_does_not_flap_the_watchdog() -> None:
    state = _state("trip")
    state.receive({"heartbeat": 1, "governor_mode": 3, "power_setpoint_kw": 12000.0}, 0.0)
    state.apply(0.0)
    state.receive({"trip_reset": 1.0}, 0.1)  # the reset, but no heartbeat after it
    for k in range(1, 5000):  # 5 s of cycles with the reset held at 1
        state.apply(k * 0.001)
    watchdog = state.watchdog
    assert watchdog.fired and watchdog.fired_at_s == pytest.approx(0.501)
    assert watchdog.events_total == 2, list(watchdog.events)
    assert "refused" in watchdog.events[-1]
    state.receive({"heartbeat": 2}, 5.0)  # the heartbeat is back: the held reset acts
    state.apply(5.0)
    assert not watchdog.fired and watchdog.events[-1].endswith("watchdog trip reset")
    for k in range(5001, 5400):  # beating again; the reset still held: nothing more
        state.receive({"heartbeat": float(k)}, k * 0.001)
        state.apply(k * 0.001)
    assert watchdog.events_total == 3 and not watchdog.fired
    json.dumps(list(watchdog.events))


@pytest.mark.parametrize("max_rows", [0, 25, None])
def test_a_live_scenario_keeps_at_most_max_rows(max_rows: int | None) -> None:
    from hilgw.launch import build_gateway

    gateway = build_gateway(
        None,
        time_mode="fast",
        can_interface="virtual",
        can_channel=f"rows-{max_rows}",
        socketcand_port=0,
        modbus_port=-1,
        zenoh_listen="off",
        scenario="table2-acceptance",
        max_rows=max_rows,
        opcua_port=-1,
    )
    gateway.run(6.0)
    record = gateway.program.record  # type: ignore[union-attr]
    assert record.rows_saved == 60  # a row every 0.1 s of bench time
    assert len(record.rows) == (60 if max_rows is None else max_rows)
    assert record.rows_dropped == record.rows_saved - len(record.rows)
    assert record.end_s == pytest.approx(5.9)
    if record.rows:
        assert record.rows[-1][0] == record.end_s
