"""Zenoh streaming benchmark: the gateway's full acquisition to a subscriber in another process,
beside bare zenoh-python measured in the same run.

The stream (the issue's load): 24 RCP channels at 102.4 kS/s (PXI-4472 class: 1024-sample
float32 blocks of ~4,128 bytes, 2,400 blocks/s, 9.9 MB/s) plus the default bench's 200 SCP
analog and discrete channels all at 100 Hz (20,000 samples/s of 24 bytes) and the all-SCP
snapshot every cycle (1,000/s of 2,014 bytes), from the gateway running at 1 kHz in real
time (plant, channels, CAN on the virtual bus, raised to 1 Mbit/s because 200 channels at
100 Hz need 57 % of it) to a subscriber process over loopback TCP, for ``--seconds`` (60).
The profile is the default one with ``rcp_sample_rate_hz: 102400`` and every SCP channel at
``rate_hz: 100`` (the four 1 kHz loop channels too), written to a temporary YAML file.

Measured, over a window of ``--seconds`` of bench time:
* samples lost (goal 0): RCP blocks missing from each channel's sequence (x 1024 samples);
  SCP samples and snapshots published in the window (counted on the cycle thread, by a
  wrapper of the endpoint's ``publish``) minus those received. Besides, what the source
  never sent: RCP samples the block time stamps skip (start of block k+1 != end of block
  k) and SCP/snapshot points missing from each channel's time grid (after a deadline miss
  the gateway samples once and goes on, by design: compare with the deadline misses);
* publish -> receive latency p50/p99/max: the subscriber's receive time minus the sample's
  bench time mapped to wall time (bench time t is the gateway's clock start + t on
  CLOCK_MONOTONIC, which ``time.perf_counter`` is in both processes; checked and printed).
  SCP samples and snapshots: the cycle that sampled them. RCP blocks: the block's end,
  ``start_time_s + n * sample_period_s``, the earliest a real DAQ could hand it over (the
  emulator generates a block's last share up to one cycle before that, so the first
  channels of a block may arrive a little "before" their end: min can be negative);
* CPU, as % of one core: the gateway's process (``getrusage``: Zenoh's Rust threads count
  too), its cycle thread alone (which spins up to 0.5 ms of every cycle to the deadline),
  the gateway with nobody subscribed, and the subscriber process;
* the gateway clock's deadline misses and cycle lateness while streaming and in the first
  ``--idle-seconds`` (nobody subscribed), beside the bare loop (sleep-then-spin to 1 ms
  deadlines, no work) measured before it and the bare zenoh loop below.

Bare zenoh-python in the same run, two sessions over loopback TCP like the gateway's:
* paced: the same messages on the same number of keys at the same rates and spread over
  the cycles (20 SCP samples, 1 snapshot and up to 4 RCP blocks every 1 ms), from a
  1 kHz loop with no plant or channels, to the same subscriber: loss, latency and CPU;
* flat out, for ``--flat-seconds`` per size: puts of 4,128, 2,014 and 24 bytes as fast as
  one Python thread can, messages/s and MB/s received, against what the gateway needs.

Run: ``python benchmarks/zenoh_stream.py [--seconds 60] [--rt-priority 50]`` (SCHED_FIFO for the
cycle thread and for both bare loops).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import queue
import resource
import subprocess
import sys
import tempfile
import threading
import time
from array import array
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from hilgw.channels.scp import next_slot
from hilgw.endpoints.zenoh.codec import (
    PayloadError,
    RcpBlock,
    ScpSample,
    Snapshot,
    decode,
    encode_rcp,
    encode_scp,
    encode_snapshot,
)
from hilgw.endpoints.zenoh.params import ZenohParams
from hilgw.endpoints.zenoh.session import open_session
from hilgw.launch import build_gateway
from hilgw.profile.loader import DEFAULT_PROFILE, resolve, resolve_profile
from hilgw.runtime.clock import RealtimeClock
from hilgw.runtime.scheduling import bare_loop, set_fifo_priority
from hilgw.runtime.timing import LatenessStats
from hilgw.security.zenoh_access import tool_params

RCP_RATE_HZ = 102400.0
SCP_RATE_HZ = 100.0
BLOCK = 1024
RCP_CHANNELS = 24
PUTS_PER_CYCLE = 4  # the gateway's rcp_puts_per_cycle default
BARE_ROOT = "bench/bare"
FLAT_ROOT = "bench/flat"


# -- both processes --


def clock_offset_s() -> float:
    """perf_counter minus CLOCK_MONOTONIC in this process (0 when they are the same clock)."""
    best, offset = float("inf"), 0.0
    for _ in range(20):
        a = time.perf_counter()
        m = time.clock_gettime(time.CLOCK_MONOTONIC)
        b = time.perf_counter()
        if b - a < best:
            best, offset = b - a, (a + b) / 2 - m
    return offset


def cpu_s() -> float:
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def loopback(port: int, *, listen: bool) -> ZenohParams:
    """A peer on 127.0.0.1 only, scouting off (ZenohParams' default)."""
    endpoint = f"tcp/127.0.0.1:{port}"
    return ZenohParams(
        mode="peer", listen=[endpoint] if listen else [], connect=[] if listen else [endpoint]
    )


def _stdin_lines() -> queue.Queue[str]:
    """Lines of stdin on a queue ('' at EOF: the parent went away)."""
    lines: queue.Queue[str] = queue.Queue()

    def read() -> None:
        for line in sys.stdin:
            lines.put(line)
        lines.put("")

    threading.Thread(target=read, daemon=True).start()
    return lines


# -- the subscriber process --


class Recorder:
    """What one subscriber saw, one compact record per message (filled on Zenoh's thread)."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.rcp_channels: dict[str, int] = {}
        self.scp_channels: dict[str, int] = {}
        self.rcp = {name: array("d") for name in ("ch", "seq", "t0", "end", "n", "recv")}
        self.scp = {name: array("d") for name in ("ch", "t", "recv")}
        self.snap = {name: array("d") for name in ("t", "recv")}
        self.errors = 0

    @staticmethod
    def channel(channels: dict[str, int], key: str) -> int:
        index = channels.get(key)
        if index is None:
            index = channels[key] = len(channels)
        return index

    def on_sample(self, sample: Any) -> None:
        now = time.perf_counter()
        try:
            item = decode(sample.payload.to_bytes())
        except PayloadError:
            self.errors += 1
            return
        with self.lock:
            if isinstance(item, RcpBlock):
                n = len(item.samples)
                r = self.rcp
                r["ch"].append(self.channel(self.rcp_channels, str(sample.key_expr)))
                r["seq"].append(item.sequence)
                r["t0"].append(item.start_time_s)
                r["end"].append(item.start_time_s + n * item.sample_period_s)
                r["n"].append(n)
                r["recv"].append(now)
            elif isinstance(item, ScpSample):
                s = self.scp
                s["ch"].append(self.channel(self.scp_channels, str(sample.key_expr)))
                s["t"].append(item.time_s)
                s["recv"].append(now)
            elif isinstance(item, Snapshot):
                if str(sample.key_expr).endswith("/overview"):
                    return  # the 50 Hz copy for operator stations: not the 1 kHz stream
                self.snap["t"].append(item.time_s)
                self.snap["recv"].append(now)


def _latency_ms(latency_s: np.ndarray) -> dict[str, float]:
    if latency_s.size == 0:
        return {"p50": float("nan"), "p99": float("nan"), "max": float("nan"), "min": float("nan")}
    p50, p99 = np.percentile(latency_s, [50, 99])
    return {
        "p50": 1000 * float(p50),
        "p99": 1000 * float(p99),
        "max": 1000 * float(latency_s.max()),
        "min": 1000 * float(latency_s.min()),
    }


def _grid_gaps(t: np.ndarray, period_s: float) -> int:
    """Points of the grid t0 + k*period missing between the first and last of ``t``."""
    if t.size < 2:
        return 0
    steps = np.rint(np.diff(np.sort(t)) / period_s)
    return int(np.sum(np.maximum(steps - 1, 0)))


def summarize(rec: Recorder, start: float, w0: float, w1: float) -> dict[str, Any]:
    """Counts, losses and latencies; ``start`` is bench time 0 in this process's perf_counter."""
    span = w1 - w0
    out: dict[str, Any] = {"window_s": span, "decode_errors": rec.errors}
    r = {k: np.frombuffer(v, dtype=np.float64) for k, v in rec.rcp.items()}
    ch = r["ch"].astype(np.int64)
    lost = reordered = skipped = pairs = 0
    per_channel = []
    n_rcp = int(ch.max()) + 1 if ch.size else 0
    for c in range(n_rcp):
        mine = ch == c
        seq = r["seq"][mine].astype(np.int64)
        reordered += int(np.sum(np.diff(seq) <= 0))
        order = np.argsort(seq, kind="stable")
        seq, t0, n = seq[order], r["t0"][mine][order], r["n"][mine][order]
        unique = np.unique(seq)
        lost += int(unique[-1] - unique[0] + 1 - unique.size)  # anywhere in the subscription
        follows = np.diff(seq) == 1
        period = 1.0 / RCP_RATE_HZ
        jump = np.rint((t0[1:] - (t0[:-1] + n[:-1] * period)) / period)[follows]
        skipped += int(np.sum(np.abs(jump)))
        pairs += jump.size
        inside = (t0 >= w0) & (t0 < w1)
        per_channel.append(float(n[inside].sum()) / span)
    inside = (r["t0"] >= w0) & (r["t0"] < w1)
    out["rcp"] = {
        "channels": n_rcp,
        "samples_per_s_min": min(per_channel, default=0.0),
        "samples_per_s_mean": float(np.mean(per_channel)) if per_channel else 0.0,
        "blocks_per_s": float(inside.sum()) / span,
        "block_samples": sorted({int(v) for v in r["n"]}),
        "blocks_lost": lost,
        "reordered": reordered,
        "samples_skipped_in_time": skipped,
        "skipped_per_block": skipped / pairs if pairs else 0.0,
        "latency_ms": _latency_ms((r["recv"] - start - r["end"])[inside]),
    }
    s = {k: np.frombuffer(v, dtype=np.float64) for k, v in rec.scp.items()}
    sch = s["ch"].astype(np.int64)
    gaps = 0
    n_scp = int(sch.max()) + 1 if sch.size else 0
    for c in range(n_scp):
        gaps += _grid_gaps(s["t"][sch == c], 1.0 / SCP_RATE_HZ)
    inside = (s["t"] >= w0) & (s["t"] < w1)
    out["scp"] = {
        "channels": n_scp,
        "received": int(inside.sum()),
        "samples_per_s": float(inside.sum()) / span,
        "grid_gaps": gaps,
        "latency_ms": _latency_ms((s["recv"] - start - s["t"])[inside]),
    }
    n = {k: np.frombuffer(v, dtype=np.float64) for k, v in rec.snap.items()}
    inside = (n["t"] >= w0) & (n["t"] < w1)
    out["snapshot"] = {
        "received": int(inside.sum()),
        "per_s": float(inside.sum()) / span,
        "grid_gaps": _grid_gaps(n["t"], 0.001),
        "latency_ms": _latency_ms((n["recv"] - start - n["t"])[inside]),
    }
    return out


def subscriber_main(
    port: int, seconds: float, root: str, router: str = "", security: str = ""
) -> None:
    """Subscribe to ``<root>/rcp/**`` and ``<root>/scp/**`` and account for every message.

    Protocol on stdin: ``start <CLOCK_MONOTONIC of bench time 0>``, then ``stop <w0> <w1>``
    (the bench-time window); prints one JSON line. Gives up after ``seconds``. With
    ``router`` a client of that router instead of a peer of the gateway, and with
    ``security`` (a hall's folder) the hall's observer over mutual TLS.
    """
    offset = clock_offset_s()
    rec = Recorder()
    if router:
        params = tool_params([router], Path(security) if security else None, "observer")
    else:
        params = loopback(port, listen=False)
    session = open_session(params)
    subs = [session.declare_subscriber(f"{root}/{k}/**", rec.on_sample) for k in ("rcp", "scp")]
    lines = _stdin_lines()
    print("ready", repr(offset), flush=True)
    deadline = time.monotonic() + seconds
    start_mono, window, cpu0, wall0 = None, (0.0, 0.0), 0.0, 0.0
    while time.monotonic() < deadline:
        try:
            words = lines.get(timeout=max(0.01, deadline - time.monotonic())).split()
        except queue.Empty:
            break
        if not words:
            break
        if words[0] == "start":
            start_mono, cpu0, wall0 = float(words[1]), cpu_s(), time.perf_counter()
        elif words[0] == "stop":
            window = (float(words[1]), float(words[2]))
            break
    cpu, wall = cpu_s() - cpu0, time.perf_counter() - wall0
    for sub in subs:
        sub.undeclare()
    session.close()
    result: dict[str, Any] = {"clock_offset_s": offset, "cpu_percent": 100 * cpu / wall}
    if start_mono is not None and window[1] > window[0]:
        with rec.lock:
            result.update(summarize(rec, start_mono + offset, *window))
    print(json.dumps(result), flush=True)


def flat_subscriber_main(port: int, seconds: float) -> None:
    """Count-only subscriber of the flat-out phases: messages, bytes, first and last receive."""
    counts: dict[str, list[float]] = {}
    session = open_session(loopback(port, listen=False))

    def counter(name: str) -> Any:
        tally = counts[name] = [0, 0, 0.0, 0.0]

        def on_sample(sample: Any) -> None:
            now = time.perf_counter()
            if not tally[0]:
                tally[2] = now
            tally[0] += 1
            tally[1] += len(sample.payload)
            tally[3] = now

        return on_sample

    subs = [
        session.declare_subscriber(f"{FLAT_ROOT}/{name}", counter(name))
        for name in ("rcp", "snapshot", "scp")
    ]
    lines = _stdin_lines()
    print("ready", flush=True)
    with contextlib.suppress(queue.Empty):
        lines.get(timeout=seconds)
    for sub in subs:
        sub.undeclare()
    session.close()
    print(json.dumps(counts), flush=True)


# -- the benchmark process --


def _self(*args: object) -> list[str]:
    return [sys.executable, os.path.abspath(__file__), *map(str, args)]


def _spawn(*args: object) -> tuple[subprocess.Popen[str], str]:
    proc = subprocess.Popen(_self(*args), stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    assert proc.stdout is not None
    ready = proc.stdout.readline()
    if not ready.startswith("ready"):
        proc.kill()
        raise RuntimeError(f"subscriber did not start: {ready!r}")
    return proc, ready


def _send(proc: subprocess.Popen[str], line: str) -> None:
    assert proc.stdin is not None
    proc.stdin.write(line + "\n")
    proc.stdin.flush()


def _finish(proc: subprocess.Popen[str], line: str) -> dict[str, Any]:
    out, _ = proc.communicate(line + "\n", timeout=120)
    result: dict[str, Any] = json.loads(out.strip().splitlines()[-1])
    return result


def _end(proc: subprocess.Popen[str] | None) -> None:
    if proc is not None and proc.poll() is None:
        proc.kill()
        proc.wait(10)


def stream_profile(folder: str) -> str:
    """The default profile at the issue's rates, as a YAML file in ``folder``."""
    data = resolve_profile(resolve(None, "device_profiles", DEFAULT_PROFILE)).data
    acquisition = data["acquisition"]
    acquisition["rcp_sample_rate_hz"] = RCP_RATE_HZ
    for channel in acquisition["scp"] + acquisition.get("discrete", []):
        channel["rate_hz"] = SCP_RATE_HZ
    data["endpoints"]["can"]["bitrate"] = 1_000_000  # 200 x 100 Hz: 113 % of 500 kbit/s
    path = Path(folder) / "zenoh-bench.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    return str(path)


class Window:
    """Wraps the gateway's Zenoh ``publish`` (as benchmarks/loop.py wraps its endpoints) to mark
    the window ``k0 <= cycle < k1`` on the cycle thread itself: resets the clock's lateness
    statistics, reads the CPU clocks and counts what is published in it, per kind."""

    def __init__(self, gateway: Any, endpoint: Any) -> None:
        self.k0: int | None = None
        self.k1 = 0
        self.w0: float | None = None
        self.w1: float | None = None
        self.cpu = (0.0, 0.0, 0.0)  # process CPU, cycle thread CPU, wall
        self.lateness = LatenessStats()
        self.published = {"scp": 0, "snapshot": 0, "rcp": 0}
        clock, scp, publish = gateway.clock, gateway.acquisition.scp, endpoint.publish

        def marks() -> tuple[float, float, float]:
            return cpu_s(), time.thread_time(), time.perf_counter()

        def windowed(t_s: float) -> int:
            if self.k0 is None or clock.cycle < self.k0 or self.w1 is not None:
                return publish(t_s)
            if self.w0 is None:
                clock.stats = LatenessStats()
                self.w0, self.cpu = t_s, marks()
            elif clock.cycle >= self.k1:
                self.w1 = t_s
                self.cpu = tuple(b - a for a, b in zip(self.cpu, marks(), strict=True))
                self.lateness, clock.stats = clock.stats, LatenessStats()
                return publish(t_s)
            snapshot, status = endpoint._next_snapshot_s, endpoint._next_status_s
            events = len(endpoint._pending_events)
            sent = publish(t_s)
            n_scp = len(scp.last_sampled)
            n_snapshot = int(endpoint._next_snapshot_s != snapshot)
            others = n_scp + n_snapshot + int(endpoint._next_status_s != status) + events
            self.published["scp"] += n_scp
            self.published["snapshot"] += n_snapshot
            self.published["rcp"] += sent - others
            return sent

        endpoint.publish = windowed


def gateway_stream(
    seconds: float,
    idle_seconds: float,
    port: int,
    priority: int | None,
    router: Router | None = None,
) -> dict[str, Any]:
    """The gateway alone for ``idle_seconds``, then streaming to a subscriber process for
    ``seconds`` of bench time; with ``router``, both are the router's clients (and with
    its hall, behind mutual TLS and access control)."""
    via: dict[str, Any] = {}
    if router is not None:
        via = {"zenoh_connect": [router.endpoint], "security": router.security}
    with tempfile.TemporaryDirectory() as folder:
        gateway = build_gateway(
            stream_profile(folder),
            time_mode="realtime",
            can_interface="virtual",
            can_channel=f"zbench-{os.getpid()}",
            socketcand_port=0,
            modbus_port=-1,
            zenoh_listen=f"tcp/127.0.0.1:{port}",
            start_speed_rpm=6500,
            start_power_kw=12000,
            realtime_priority=priority,
            opcua_port=-1,
            **via,
        )
    endpoint = next(e for e in gateway.endpoints if e.kind == "zenoh")
    clock = gateway.clock
    assert isinstance(clock, RealtimeClock)
    window = Window(gateway, endpoint)
    runner = threading.Thread(target=gateway.run, daemon=True)
    result: dict[str, Any] = {
        "scp_channels": len(gateway.acquisition.scp.specs),
        "rcp_channels": len(gateway.acquisition.rcp.specs),
        "block_samples": gateway.acquisition.block_samples,
    }
    sub = None
    runner.start()
    try:
        give_up = time.monotonic() + 30
        while not endpoint.running or clock.start_s is None:
            if time.monotonic() > give_up or not runner.is_alive():
                raise RuntimeError("the gateway did not start")
            time.sleep(0.01)
        time.sleep(0.5)
        clock.stats = LatenessStats()
        cpu0, wall0 = cpu_s(), time.perf_counter()
        time.sleep(idle_seconds)  # nobody subscribed yet: the gateway and its puts alone
        result["cpu_unsubscribed"] = 100 * (cpu_s() - cpu0) / (time.perf_counter() - wall0)
        result["lateness_unsubscribed"], clock.stats = clock.stats, LatenessStats()
        offset = clock_offset_s()
        extra = [] if router is None else [router.endpoint, router.security or ""]
        sub, ready = _spawn("--subscriber", port, seconds + 120, endpoint.root, *extra)
        result["clock_offsets_s"] = (offset, float(ready.split()[1]))
        _send(sub, f"start {clock.start_s - offset!r}")
        time.sleep(1.0)  # the subscriber's declarations reach the gateway
        skipped0 = endpoint.counters["rcp_blocks_skipped"]
        window.k1 = clock.cycle + 100 + round(seconds / clock.period_s)
        window.k0 = clock.cycle + 100
        give_up = time.monotonic() + 2 * seconds + 30
        router_cpu = [0.0, 0.0]  # the router process's CPU seconds at the window's ends
        while window.w1 is None and runner.is_alive() and time.monotonic() < give_up:
            if router is not None and window.w0 is not None and not router_cpu[0]:
                router_cpu[0] = router.cpu_s()
            time.sleep(0.05)
        if router is not None:
            router_cpu[1] = router.cpu_s()
            result["cpu_router"] = 100 * (router_cpu[1] - router_cpu[0]) / (seconds or 1.0)
        if window.w0 is None or window.w1 is None:
            raise RuntimeError("the gateway stopped before the window's end")
        process, thread, wall = window.cpu
        result["cpu"], result["cpu_cycle_thread"] = 100 * process / wall, 100 * thread / wall
        result["lateness"] = window.lateness
        result["published"] = window.published
        result["skipped_at_gateway"] = endpoint.counters["rcp_blocks_skipped"] - skipped0
        time.sleep(1.0)  # a loss at the window's end is followed by later blocks
        result["received"] = _finish(sub, f"stop {window.w0!r} {window.w1!r}")
    finally:
        _end(sub)
        gateway.stop_event.set()
        runner.join(10)
    return result


def bare_paced(session: Any, port: int, seconds: float, priority: int | None) -> dict[str, Any]:
    """The gateway's messages at the gateway's rates from a bare 1 kHz loop, same subscriber.

    Each SCP rate group samples on its grid as the gateway's do (once after a stall), every
    cycle puts a snapshot, and each 10 ms block is put 4 channels per cycle once its end has
    passed; no plant, no channels, the payloads precomputed but encoded per put.
    """
    rng = np.random.default_rng(1)
    n_scp, scp_period = 200, 1.0 / SCP_RATE_HZ
    scp = [session.declare_publisher(f"{BARE_ROOT}/scp/ch{k:03d}") for k in range(n_scp)]
    rcp = [session.declare_publisher(f"{BARE_ROOT}/rcp/ch{k:02d}") for k in range(RCP_CHANNELS)]
    snapshot = session.declare_publisher(f"{BARE_ROOT}/scp/snapshot")
    values = [float(v) for v in rng.normal(100, 10, n_scp)]
    values_np, status_np = np.array(values), np.zeros(n_scp, dtype=np.uint16)
    block = rng.normal(0, 1, BLOCK).astype(np.float32)
    groups = [list(range(slot, n_scp, 10)) for slot in range(10)]  # 100 Hz over 10 cycles
    due = [slot * 0.001 for slot in range(10)]
    period = 1.0 / RCP_RATE_HZ
    clock = RealtimeClock(0.001)
    stop = threading.Event()
    k0 = 500
    k1, end = k0 + round(seconds * 1000), k0 + round(seconds * 1000) + 1000
    published = {"scp": 0, "snapshot": 0, "rcp": 0}
    result: dict[str, Any] = {"published": published}
    sub = None
    try:
        offset = clock_offset_s()
        sub, _ = _spawn("--subscriber", port, seconds + 120, BARE_ROOT)
        time.sleep(1.0)
        restore = set_fifo_priority(priority) if priority else None
        try:
            pending: list[tuple[int, int]] = []
            blocks = 0
            marks = (0.0, 0.0)
            while clock.cycle < end:
                clock.wait(stop)
                t, cycle = clock.bench_time_s, clock.cycle
                if cycle == 1:
                    _send(sub, f"start {clock.start_s - offset!r}")
                sent = 0
                for g, members in enumerate(groups):
                    if t + 1e-9 >= due[g]:
                        for k in members:
                            scp[k].put(encode_scp(t, values[k], 0, 0))
                        due[g] = next_slot(t, scp_period, g * 0.001)
                        sent += len(members)
                snapshot.put(encode_snapshot(t, values_np, status_np))
                while t + 1e-9 >= (blocks + 1) * BLOCK * period:  # a block's end has passed
                    pending.extend((blocks, k) for k in range(RCP_CHANNELS))
                    blocks += 1
                n_rcp = min(PUTS_PER_CYCLE, len(pending))
                for sequence, k in pending[:n_rcp]:
                    rcp[k].put(encode_rcp(sequence, sequence * BLOCK * period, period, "g", block))
                del pending[:n_rcp]
                if k0 <= cycle < k1:
                    if "window" not in result:
                        result["window"] = [t, t]
                        clock.stats = LatenessStats()
                        marks = (cpu_s(), time.perf_counter())
                    published["scp"] += sent
                    published["snapshot"] += 1
                    published["rcp"] += n_rcp
                elif cycle >= k1 and "cpu" not in result:
                    result["window"][1] = t
                    result["cpu"] = 100 * (cpu_s() - marks[0]) / (time.perf_counter() - marks[1])
                    result["lateness"], clock.stats = clock.stats, LatenessStats()
        finally:
            if restore is not None:
                os.sched_setscheduler(0, *restore)
        result["received"] = _finish(sub, "stop {!r} {!r}".format(*result["window"]))
    finally:
        _end(sub)
        for publisher in [*scp, *rcp, snapshot]:
            publisher.undeclare()
    return result


def flat_out(session: Any, port: int, seconds: float) -> dict[str, tuple[int, int, float]]:
    """{name: (message bytes, puts/s, received messages/s)} for each message size."""
    sizes = {
        "rcp": len(encode_rcp(0, 0.0, 1.0, "g", np.zeros(BLOCK, dtype=np.float32))),
        "snapshot": len(encode_snapshot(0.0, np.zeros(200), np.zeros(200, dtype=np.uint16))),
        "scp": len(encode_scp(0.0, 0.0, 0, 0)),
    }
    puts: dict[str, float] = {}
    sub = None
    try:
        sub, _ = _spawn("--flat-subscriber", port, 3 * seconds + 120)
        time.sleep(1.0)
        for name, size in sizes.items():
            publisher = session.declare_publisher(f"{FLAT_ROOT}/{name}")
            payload = bytes(size)
            count = 0
            started = time.perf_counter()
            while time.perf_counter() - started < seconds:
                for _ in range(100):
                    publisher.put(payload)
                count += 100
            puts[name] = count / (time.perf_counter() - started)
            time.sleep(0.5)  # drain
            publisher.undeclare()
        received = _finish(sub, "stop")
    finally:
        _end(sub)
    rates = {}
    for name, size in sizes.items():
        n, _, first, last = received[name]
        rates[name] = (size, puts[name], n / (last - first) if last > first else 0.0)
    return rates


# -- the tables --


class Router:
    """``hilgw router`` in its own process (plain, or with ``security``: the hall's)."""

    def __init__(self, port: int, security: Path | None) -> None:
        self.security = security
        # a name the router's certificate carries (verify_name_on_connect)
        self.endpoint = f"tcp/localhost:{port}"
        args = ["router", "--listen", f"tcp/127.0.0.1:{port}"]
        if security is not None:
            args += ["--security", str(security)]
        self.process = subprocess.Popen(
            [sys.executable, "-m", "hilgw.cli", *args], stdout=subprocess.PIPE, text=True
        )
        assert self.process.stdout is not None
        give_up = time.monotonic() + 30
        while "listening" not in self.process.stdout.readline():
            if time.monotonic() > give_up or self.process.poll() is not None:
                raise RuntimeError("the router did not start")

    def cpu_s(self) -> float:
        """User + system CPU of the router process so far (from /proc)."""
        fields = Path(f"/proc/{self.process.pid}/stat").read_text().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")

    def close(self) -> None:
        _end(self.process)


def secured_comparison(args: argparse.Namespace) -> dict[str, Any]:
    """The same stream through a router twice, plain TCP then mutual TLS with access
    control (the hall's observer subscribing), interleaved with nothing else."""
    from hilgw.profile.loader import DEFAULT_PROFILE, resolve, resolve_profile
    from hilgw.security.pki import init_hall

    bench = resolve_profile(resolve(None, "device_profiles", DEFAULT_PROFILE)).data["bench"]["id"]
    priority = args.rt_priority or None
    out: dict[str, Any] = {}
    with tempfile.TemporaryDirectory() as folder:
        hall = Path(folder) / "hall"
        init_hall(hall, [bench])
        for name, security in (("plain TCP", None), ("mutual TLS + access control", hall)):
            router = Router(args.port + 2, security)
            try:
                out[name] = gateway_stream(
                    args.seconds, args.idle_seconds, args.port, priority, router
                )
            finally:
                router.close()
    return out


def report_secured(args: argparse.Namespace, runs: dict[str, Any]) -> None:
    names = list(runs)
    print(
        f"Through a router (hilgw router), {args.seconds:.0f} s each, the gateway and an "
        "observer process both its clients over loopback"
    )
    print()
    print(f"| stream | {' | '.join(names)} |")
    print("|---|" + "---|" * len(names))
    cells = [_secured_cells(runs[n]) for n in names]
    for row, (label, _) in enumerate(cells[0]):
        print(f"| {label} | {' | '.join(c[row][1] for c in cells)} |")


def _secured_cells(run: dict[str, Any]) -> list[tuple[str, str]]:
    rx, timing = run["received"], run["lateness"].summary()
    return [
        ("RCP samples/s per channel", _cell(run, "rcp_rate")),
        ("RCP blocks lost -> samples lost", _cell(run, "rcp_lost")),
        ("SCP samples / snapshots published -> received (lost)", _cell(run, "scp_lost")),
        ("latency RCP block end -> receive, p50 / p99 / max ms", _lat(rx["rcp"])),
        ("latency SCP sample -> receive, p50 / p99 / max ms", _lat(rx["scp"])),
        ("latency snapshot -> receive, p50 / p99 / max ms", _lat(rx["snapshot"])),
        (
            "gateway process CPU, % of one core",
            f"{run['cpu']:.1f} (cycle thread {run['cpu_cycle_thread']:.1f})",
        ),
        ("router process CPU, % of one core", f"{run['cpu_router']:.1f}"),
        ("subscriber process CPU, % of one core", f"{rx['cpu_percent']:.1f}"),
        ("gateway cycle lateness p99 ms", f"{timing['lateness_p99_ms']:.3f}"),
        ("deadline misses", f"{timing['overruns']:.0f} of {timing['cycles']:.0f}"),
    ]


def _lat(stream: dict[str, Any]) -> str:
    lat = stream["latency_ms"]
    return f"{lat['p50']:.3f} / {lat['p99']:.3f} / {lat['max']:.3f} (min {lat['min']:.3f})"


def _cell(run: dict[str, Any], row: str) -> str:
    rx = run["received"]
    rcp, scp, snap = rx["rcp"], rx["scp"], rx["snapshot"]
    if row == "rcp_rate":
        return (
            f"{rcp['samples_per_s_mean']:.0f} (min {rcp['samples_per_s_min']:.0f}) "
            f"on {rcp['channels']} ch"
        )
    if row == "rcp_lost":
        return f"{rcp['blocks_lost']} -> {rcp['blocks_lost'] * BLOCK}"
    if row == "rcp_time":
        return f"{rcp['samples_skipped_in_time']} ({rcp['skipped_per_block']:.2f} per block)"
    if row == "scp_rate":
        return f"{scp['samples_per_s']:.0f} on {scp['channels']} ch"
    if row == "snap_rate":
        return f"{snap['per_s']:.0f}"
    if row == "scp_lost":
        sent = run["published"]
        return (
            f"{sent['scp']} -> {scp['received']} ({sent['scp'] - scp['received']}) / "
            f"{sent['snapshot']} -> {snap['received']} ({sent['snapshot'] - snap['received']})"
        )
    if row == "scp_gaps":
        return f"{scp['grid_gaps']} / {snap['grid_gaps']}"
    raise KeyError(row)


def report(args: argparse.Namespace, results: dict[str, Any]) -> None:
    ours, bare = results["gateway"], results["paced"]
    policy = f"SCHED_FIFO {args.rt_priority}" if args.rt_priority else "normal scheduling"
    print(
        f"Gateway profile: {ours['rcp_channels']} RCP ch x {RCP_RATE_HZ:.0f} S/s in blocks of "
        f"{ours['block_samples']}, {ours['scp_channels']} SCP ch x {SCP_RATE_HZ:.0f} Hz, "
        f"snapshot every 1 ms; {policy}; perf_counter - CLOCK_MONOTONIC: "
        f"{1e6 * ours['clock_offsets_s'][0]:.2f} us (gateway), "
        f"{1e6 * ours['clock_offsets_s'][1]:.2f} us (subscriber)"
    )
    print()
    window, bare_window = ours["received"]["window_s"], bare["received"]["window_s"]
    print(
        f"| stream to a subscriber process | bare zenoh-python, paced ({bare_window:.0f} s) | "
        f"gateway ({window:.0f} s) | goal |"
    )
    print("|---|---|---|---|")
    rows = [
        ("RCP samples/s per channel", "rcp_rate", f"{RCP_RATE_HZ:.0f}"),
        ("RCP blocks lost -> samples lost", "rcp_lost", "0"),
        ("RCP samples skipped by block time stamps", "rcp_time", "0"),
        ("SCP samples/s received", "scp_rate", f"{200 * SCP_RATE_HZ:.0f}"),
        ("snapshots/s received", "snap_rate", "1000"),
        ("SCP samples / snapshots published -> received (lost)", "scp_lost", "(0)"),
        ("SCP samples / snapshots skipped on the time grid", "scp_gaps", "misses"),
    ]
    for label, row, goal in rows:
        print(f"| {label} | {_cell(bare, row)} | {_cell(ours, row)} | {goal} |")
    for label, kind in (
        ("RCP block end -> receive", "rcp"),
        ("SCP sample -> receive", "scp"),
        ("snapshot -> receive", "snapshot"),
    ):
        print(
            f"| latency {label}, p50 / p99 / max ms | {_lat(bare['received'][kind])} | "
            f"{_lat(ours['received'][kind])} | |"
        )
    print(
        f"| RCP blocks skipped at the publisher (not out before the next) | 0 | "
        f"{ours['skipped_at_gateway']} | 0 |"
    )
    print(
        f"| publisher process CPU, % of one core (with Zenoh's threads) | {bare['cpu']:.1f} | "
        f"{ours['cpu']:.1f} (cycle thread {ours['cpu_cycle_thread']:.1f}; "
        f"{ours['cpu_unsubscribed']:.1f} with nobody subscribed) | |"
    )
    print(
        f"| subscriber process CPU, % of one core | {bare['received']['cpu_percent']:.1f} | "
        f"{ours['received']['cpu_percent']:.1f} | |"
    )
    errors = bare["received"]["decode_errors"] + ours["received"]["decode_errors"]
    if errors:
        print(f"| payloads that did not decode | | {errors} | 0 |")
    print()
    columns = [
        results["bare_loop"].summary(),
        bare["lateness"].summary(),
        ours["lateness_unsubscribed"].summary(),
        ours["lateness"].summary(),
    ]
    print(
        f"| 1 kHz loop ({policy}) | bare loop, idle ({results['bare_loop_cpu']:.0f} % CPU) | "
        "bare zenoh, paced | gateway, nobody subscribed | gateway, streaming | "
        "streaming / bare loop |"
    )
    print("|---|---|---|---|---|---|")
    for key in ("lateness_p50_ms", "lateness_p99_ms", "lateness_max_ms"):
        cells = " | ".join(f"{c[key]:.3f}" for c in columns)
        b, g = columns[0][key], columns[-1][key]
        print(f"| {key} | {cells} | {g / b if b > 0 else float('nan'):.2f}x |")
    cells = " | ".join(f"{c['overruns']:.0f} of {c['cycles']:.0f}" for c in columns)
    print(f"| deadline misses | {cells} | |")
    print()
    rx = ours["received"]
    needs = {
        "rcp": (RCP_CHANNELS * RCP_RATE_HZ / BLOCK, rx["rcp"]["blocks_per_s"]),
        "snapshot": (1000.0, rx["snapshot"]["per_s"]),
        "scp": (200 * SCP_RATE_HZ, rx["scp"]["samples_per_s"]),
    }
    print(
        f"| message ({args.flat_seconds:.0f} s flat out each) | bytes | bare puts/s | "
        "bare received msg/s | bare MB/s | gateway needs msg/s (MB/s) | gateway delivered msg/s "
        "| headroom |"
    )
    print("|---|---|---|---|---|---|---|---|")
    total_need = total_got = 0.0
    for name, (size, puts, got) in results["flat"].items():
        need, delivered = needs[name]
        total_need += need * size
        total_got += delivered * size
        print(
            f"| {name} | {size} | {puts:.0f} | {got:.0f} | {got * size / 1e6:.1f} | "
            f"{need:.0f} ({need * size / 1e6:.2f}) | {delivered:.0f} | {got / need:.1f}x |"
        )
    print(
        f"| all three streams | | | | | {sum(n for n, _ in needs.values()):.0f} "
        f"({total_need / 1e6:.2f}) | {sum(d for _, d in needs.values()):.0f} "
        f"({total_got / 1e6:.2f} MB/s) | |"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0, help="the gateway's streaming")
    parser.add_argument("--bare-seconds", type=float, default=10.0, help="bare zenoh, paced")
    parser.add_argument("--flat-seconds", type=float, default=3.0, help="per message size")
    parser.add_argument("--loop-seconds", type=float, default=10.0, help="the bare loop")
    parser.add_argument(
        "--idle-seconds", type=float, default=5.0, help="the gateway before anyone subscribes"
    )
    parser.add_argument("--port", type=int, default=27447, help="the gateway's; bare: +1")
    parser.add_argument(
        "--rt-priority",
        type=int,
        default=0,
        help="SCHED_FIFO priority of the cycle thread and the bare loops (0: normal)",
    )
    parser.add_argument(
        "--security",
        action="store_true",
        help="instead: the stream through a router over plain TCP and over mutual TLS with "
        "access control (a hall made by hilgw.security), side by side",
    )
    args = parser.parse_args()
    if args.security:
        report_secured(args, secured_comparison(args))
        return
    priority = args.rt_priority or None
    results: dict[str, Any] = {}
    results["bare_loop"], results["bare_loop_cpu"] = bare_loop(args.loop_seconds, priority)
    results["gateway"] = gateway_stream(args.seconds, args.idle_seconds, args.port, priority)
    session = open_session(loopback(args.port + 1, listen=True))
    try:
        results["paced"] = bare_paced(session, args.port + 1, args.bare_seconds, priority)
        results["flat"] = flat_out(session, args.port + 1, args.flat_seconds)
    finally:
        session.close()
    report(args, results)


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "--subscriber":
        root = sys.argv[4] if len(sys.argv) > 4 else "hilgw/gpu12-hb"
        subscriber_main(int(sys.argv[2]), float(sys.argv[3]), root, *sys.argv[5:7])
    elif len(sys.argv) > 1 and sys.argv[1] == "--flat-subscriber":
        flat_subscriber_main(int(sys.argv[2]), float(sys.argv[3]))
    else:
        main()
