"""Operator-station benchmark: ``hilgw ui`` and headless Chromium on the gateway's streams,
beside the same gateway without them, measured in the same run.

Two benches, one after the other: (a) the default profile and (b) the same profile with
``acquisition.rcp_sample_rate_hz: 102400`` (24 RCP channels at 102.4 kS/s, written to a
temporary YAML file as benchmarks/zenoh_stream.py does). Each: ``hilgw run`` holding 6,500 rpm /
12,000 kW (internal controllers, Zenoh on 127.0.0.1 only, no Modbus, no socketcand),
``hilgw ui`` connected to it (a Zenoh client, scouting off) and Debian's Chromium driven
headless by Playwright, two browser contexts (two "browsers", each 1400 x 2600 px, so
everything is on screen) on the overview screen: the mnemonic above 12 live trends, one
channel each, of the fastest SCP channels (the default profile has only three at 100 Hz:
the trends are filled from the three at 100 Hz, the four at 1 kHz and the fastest at
50 Hz; the station draws every trend from its own 50 Hz history of the 1 kHz snapshot, so
a channel's own rate changes neither the station's work nor the latency measured).

Measured for each bench:
1. sample-to-screen latency p50/p99 of page A (``window.hilgwStats.latencies_ms``: at each
   chart redraw, now - the newest sample's bench time mapped to wall time by the status
   record, same host clock), emptied after the warm-up and drained every few seconds;
   the floor is the station's history: a row every 20 ms, pushed when it comes;
2. rAF frames/s and chart redraws/s of page A over the window; the push brings ~50
   messages/s, so redraws/s cannot exceed ~50 whatever the browser does;
3. the ``hilgw ui`` process's CPU (``/proc/<pid>/stat`` utime+stime, % of one core) with
   both pages attached over the window, beside the same process before any browser
   attached (what decoding the 1 kHz snapshots costs alone); the gateway's CPU too;
4. page B's JS heap (CDP ``Performance.getMetrics`` ``JSHeapUsedSize`` after
   ``HeapProfiler.collectGarbage``) every ``--heap-every`` s for ``--minutes``: first,
   last, max and the least-squares slope after the first minute in MB per 10 min. The
   forced GCs run on page B only, so they do not pause page A's measurements;
5. the gateway's cycle lateness p99 with the station attached vs without, interleaved
   as benchmarks/loop.py does: ``--rounds`` rounds, each three runs of ``hilgw run
   --status-json F --duration --round-seconds`` (their order rotating per round): without
   the station; with ``hilgw ui`` attached and no browser (5a: what the gateway pays for
   the station, one more Zenoh client on status, events and the 50 Hz overview, as when
   the operators' browsers run on their own PCs); and with ``hilgw ui`` and one browser
   page on the overview on this machine's other core (5b). The station and the browser
   start before the gateway and the page goes to the overview once the bench is seen, so
   neither's start-up falls into the run. Each run's JSON carries its lateness
   histogram; an arm's runs are pooled (benchmarks/loop.py merges its rounds the same way)
   and the goal is the pooled p99's ratio. The median of the runs' own p99s is printed
   beside it: on this machine a run's p99 is either ~0.2 µs or 12-110 µs, in every arm
   (the late cycles come in some runs only), so a median of a few runs turns on one run.
   ``--lateness-only`` measures (5) alone.

Placement (``--cpu``, default the last CPU, as benchmarks/loop.py): the gateway's cycle thread
runs alone on that CPU (``hilgw run --cycle-cpu``), and the station and Chromium run on
the others at nice 10 (``taskset``/``nice``; Chromium through a small wrapper script), as
on one bench PC that hosts the station beside the gateway; ``--cpu -1`` places nothing.
This machine has 2 cores: the browser and the station compete for them with the gateway
(whose cycle spins up to 0.5 ms of every 1 ms), so (5) is a worst case; on a real
deployment the station and the browsers run on another machine and the gateway only
pays for one more Zenoh subscriber.

Run: ``python benchmarks/ui.py [--minutes 10] [--heap-every 30] [--rounds 6] [--round-seconds 60]
[--modes default,rcp] [--rt-priority 50] [--quick] [--lateness-only]``. Default runtime
~65 min: per bench 20 s start, 20 s station idle, 60 s warm-up, ``--minutes`` (10) of
window, then rounds x 3 x (``--round-seconds`` + ~10 s) = 21 min. ``--quick``: a ~4 min
smoke run of everything.
Every process binds to 127.0.0.1, runs in its own process group and is stopped
(SIGTERM, then SIGKILL) on exit and on Ctrl-C.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path
from typing import Any

from hilgw.runtime.timing import MIN_S, RATIO, LatenessStats

BENCH = "gpu12-hb"
TRENDS = 12
CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--disable-features=MediaRouter,OptimizationHints",
]
HOLD = ["--start-speed-rpm", "6500", "--start-power-kw", "12000"]
TICK_S = os.sysconf("SC_CLK_TCK")
# tall enough that the mnemonic and all 12 trends are on screen at once: at 1400 x 900 the
# trends lay below the fold, where Chromium draws their canvases but never rasters them,
# so the frame rate measured there left out most of the work (wait_for_charts checks it)
VIEWPORT = {"width": 1400, "height": 2600}
DRAIN_S = 5.0  # page A's latencies are fetched and emptied this often (its array is bounded)


# -- processes --


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


class Proc:
    """A hilgw subcommand in its own process group, output to a log file."""

    def __init__(self, args: list[str], log: Path, prefix: list[str] | None = None) -> None:
        self.log_path = log
        self._log = log.open("w")
        self.popen = subprocess.Popen(
            [*(prefix or []), sys.executable, "-m", "hilgw.cli", *args],
            stdout=self._log,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            start_new_session=True,
            env={**os.environ, "PYTHONUNBUFFERED": "1"},
        )
        self.pid = self.popen.pid

    def output(self) -> str:
        self._log.flush()
        return self.log_path.read_text()

    def wait_for_output(self, text: str, timeout_s: float) -> bool:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if text in self.output():
                return True
            if self.popen.poll() is not None:
                return text in self.output()
            time.sleep(0.05)
        return False

    def cpu_s(self) -> float:
        """utime + stime of the process (all its threads) so far, s."""
        try:
            fields = Path(f"/proc/{self.pid}/stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            return math.nan
        return (int(fields[11]) + int(fields[12])) / TICK_S

    def stop(self) -> None:
        if self.popen.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(self.pid, signal.SIGTERM)
            try:
                self.popen.wait(15)
            except subprocess.TimeoutExpired:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(self.pid, signal.SIGKILL)
                self.popen.wait(5)
        self._log.close()


class Procs:
    """Every process this run started; all stopped at the end, newest first."""

    def __init__(self, folder: Path) -> None:
        self.folder = folder
        self.started: list[Proc] = []
        self.count = 0

    def start(self, name: str, args: list[str], prefix: list[str] | None = None) -> Proc:
        self.count += 1
        proc = Proc(args, self.folder / f"{self.count:03d}-{name}.log", prefix)
        self.started.append(proc)
        return proc

    def stop(self, proc: Proc) -> None:
        proc.stop()
        if proc in self.started:
            self.started.remove(proc)

    def stop_all(self) -> None:
        for proc in reversed(self.started):
            proc.stop()
        self.started.clear()


#: where the gateway's cycle thread runs alone (``--cycle-cpu``; None: no placement) and
#: the CPUs left to everything else: the station and the browsers run there, at nice 10,
#: as on a bench PC that hosts both (set by main from the options)
PLACEMENT: dict[str, Any] = {"cycle_cpu": None, "others": None, "rt_priority": 0}


def station_prefix() -> list[str]:
    """taskset/nice for a process that must stay off the cycle's CPU."""
    others = PLACEMENT["others"]
    prefix = ["nice", "-n", "10"]
    return ["taskset", "-c", others, *prefix] if others else prefix


def chromium_executable(folder: Path) -> str:
    """Chromium, started through a wrapper that keeps it off the cycle's CPU."""
    wrapper = folder / "chromium"
    wrapper.write_text(f'#!/bin/sh\nexec {" ".join(station_prefix())} {CHROMIUM} "$@"\n')
    wrapper.chmod(0o755)
    return str(wrapper)


def gateway_args(zenoh_port: int, profile: str | None, *extra: str) -> list[str]:
    args = ["run", *([profile] if profile else []), "--quiet", "--modbus-port", "-1"]
    args += ["--opcua-port", "-1"]
    if PLACEMENT["cycle_cpu"] is not None:
        args += ["--cycle-cpu", str(PLACEMENT["cycle_cpu"])]
    if PLACEMENT["rt_priority"]:
        args += ["--rt-priority", str(PLACEMENT["rt_priority"])]
    return [
        *args,
        "--socketcand-port",
        "0",
        "--zenoh-listen",
        f"tcp/127.0.0.1:{zenoh_port}",
        *HOLD,
        *extra,
    ]


def start_ui(procs: Procs, zenoh_port: int) -> tuple[Proc, str]:
    port = free_port()
    ui = procs.start(
        "ui",
        ["ui", "--listen", f"127.0.0.1:{port}", "--connect", f"tcp/127.0.0.1:{zenoh_port}"],
        station_prefix(),
    )
    if not ui.wait_for_output("serving http", 30.0):
        raise RuntimeError(f"hilgw ui did not start:\n{ui.output()}")
    return ui, f"http://127.0.0.1:{port}"


def get_json(url: str) -> Any:
    with urllib.request.urlopen(url, timeout=3.0) as response:
        return json.loads(response.read())


def wait_for_bench(base_url: str, gateway: Proc, timeout_s: float) -> dict[str, Any]:
    """The bench record once the station has its channels, profile and status."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if gateway.popen.poll() is not None:
            raise RuntimeError(f"hilgw run stopped:\n{gateway.output()[-2000:]}")
        try:
            record = get_json(f"{base_url}/api/benches/{BENCH}")
            if record.get("status") and record.get("channels"):
                with urllib.request.urlopen(
                    f"{base_url}/api/benches/{BENCH}/mnemonic.svg", timeout=10.0
                ):
                    return dict(record)
        except OSError:
            pass
        time.sleep(0.2)
    raise RuntimeError("the station did not see the bench")


def trend_channels(record: dict[str, Any]) -> list[str]:
    """The TRENDS fastest SCP channels in the snapshot: 100 Hz first, then faster, then slower."""
    scp = [c for c in record["channels"] if c["group"] == "scp" and c["index"] is not None]

    def rank(c: dict[str, Any]) -> tuple[int, float, int]:
        rate = c["rate_hz"] or 0.0
        return (0 if rate == 100 else 1 if rate > 100 else 2, -rate, c["index"])

    return [c["name"] for c in sorted(scp, key=rank)[:TRENDS]]


def overview_url(base_url: str, channels: list[str]) -> str:
    return f"{base_url}/#/bench/{BENCH}/trends?c={';'.join(channels)}&span=60&m=1"


def rcp_profile(folder: Path) -> str:
    import yaml

    from hilgw.profile.loader import DEFAULT_PROFILE, resolve, resolve_profile

    data = resolve_profile(resolve(None, "device_profiles", DEFAULT_PROFILE)).data
    data["acquisition"]["rcp_sample_rate_hz"] = 102400
    path = folder / "ui-bench-rcp.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    return str(path)


# -- the browser --


def new_page(browser: Any, url: str) -> Any:
    """A page in a context of its own (a browser of its own, to the station)."""
    context = browser.new_context(viewport=VIEWPORT)
    page = context.new_page()
    page.set_default_timeout(30_000)
    page.goto(url)
    return page


def wait_until(page: Any, predicate: str, timeout_s: float = 30.0) -> None:
    """Poll ``predicate`` (JS function source) from here: the page's CSP (``script-src
    'self'``) forbids the string eval of Playwright's own ``wait_for_function``."""
    deadline = time.monotonic() + timeout_s
    while not page.evaluate(predicate):
        if time.monotonic() > deadline:
            raise RuntimeError(f"the page never showed {predicate}")
        time.sleep(0.2)


def wait_for_charts(page: Any) -> None:
    page.wait_for_selector("#mnemonic svg")
    wait_until(page, f"() => document.querySelectorAll('canvas.trend').length === {TRENDS}")
    wait_until(page, "() => window.hilgwStats.latencies_ms.length > 0")
    below = page.evaluate(
        "() => [...document.querySelectorAll('canvas.trend, #mnemonic svg')]"
        ".filter((e) => e.getBoundingClientRect().bottom > window.innerHeight).length"
    )
    if below:
        raise RuntimeError(f"{below} trends or the mnemonic lie below the viewport {VIEWPORT}")


def reset_stats(page: Any) -> tuple[int, int, float]:
    """Empty the latencies; (frames, draws) and the time of the reset."""
    frames, draws = page.evaluate(
        "() => { const s = window.hilgwStats; s.latencies_ms = []; return [s.frames, s.draws]; }"
    )
    return int(frames), int(draws), time.monotonic()


def drain(page: Any) -> list[float]:
    return list(
        page.evaluate(
            "() => { const s = window.hilgwStats; const l = s.latencies_ms; "
            "s.latencies_ms = []; return l; }"
        )
    )


def heap_mb(cdp: Any) -> float:
    cdp.send("HeapProfiler.collectGarbage")
    metrics = cdp.send("Performance.getMetrics")["metrics"]
    return next(m["value"] for m in metrics if m["name"] == "JSHeapUsedSize") / 1e6


def percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(q / 100 * len(ordered)))] if ordered else math.nan


def slope_mb_per_10min(samples: list[tuple[float, float]], skip_s: float) -> float:
    """Least-squares slope of (s, MB) after ``skip_s``, MB per 10 min."""
    points = [(t, v) for t, v in samples if t >= skip_s]
    if len(points) < 2:
        return math.nan
    mt = statistics.fmean(t for t, _ in points)
    mv = statistics.fmean(v for _, v in points)
    den = sum((t - mt) ** 2 for t, _ in points)
    return 600 * sum((t - mt) * (v - mv) for t, v in points) / den if den else math.nan


# -- one bench: the station with two browsers (measures 1-4) --


def station_window(
    playwright: Any, procs: Procs, profile: str | None, args: argparse.Namespace
) -> dict[str, Any]:
    zenoh = free_port()
    gateway = procs.start("gateway", gateway_args(zenoh, profile))
    ui, base = start_ui(procs, zenoh)
    record = wait_for_bench(base, gateway, 60.0)
    channels = trend_channels(record)
    result: dict[str, Any] = {
        "channels": [(c["name"], c["rate_hz"]) for c in record["channels"] if c["name"] in channels]
    }
    time.sleep(2.0)
    cpu0, g0, w0 = ui.cpu_s(), gateway.cpu_s(), time.monotonic()
    time.sleep(args.idle_seconds)  # the station alone: Zenoh decoding, no browser
    w1 = time.monotonic()
    result["ui_cpu_idle"] = 100 * (ui.cpu_s() - cpu0) / (w1 - w0)
    result["gw_cpu_idle"] = 100 * (gateway.cpu_s() - g0) / (w1 - w0)
    browser = playwright.chromium.launch(
        executable_path=chromium_executable(procs.folder), headless=True, args=CHROMIUM_ARGS
    )
    try:
        url = overview_url(base, channels)
        page_a, page_b = new_page(browser, url), new_page(browser, url)
        for page in (page_a, page_b):
            wait_for_charts(page)
        cdp = page_b.context.new_cdp_session(page_b)
        cdp.send("Performance.enable")
        time.sleep(args.warmup_seconds)
        frames0, draws0, t0 = reset_stats(page_a)
        cpu0, g0 = ui.cpu_s(), gateway.cpu_s()
        latencies: list[float] = []
        heap: list[tuple[float, float]] = [(0.0, heap_mb(cdp))]
        window_s = 60 * args.minutes
        next_heap, next_drain = t0 + args.heap_every, t0 + DRAIN_S
        while (now := time.monotonic()) < t0 + window_s:
            if gateway.popen.poll() is not None or ui.popen.poll() is not None:
                raise RuntimeError("the gateway or the station stopped during the window")
            if now >= next_drain:
                latencies += drain(page_a)
                next_drain += DRAIN_S
            if now >= next_heap:
                heap.append((now - t0, heap_mb(cdp)))
                next_heap += args.heap_every
            time.sleep(max(0.0, min(next_heap, next_drain, t0 + window_s) - time.monotonic()))
        t1 = time.monotonic()
        cpu1, g1 = ui.cpu_s(), gateway.cpu_s()
        frames1, draws1 = page_a.evaluate(
            "() => [window.hilgwStats.frames, window.hilgwStats.draws]"
        )
        latencies += drain(page_a)
        heap.append((t1 - t0, heap_mb(cdp)))
    finally:
        browser.close()
        procs.stop(ui)
        procs.stop(gateway)
    span = t1 - t0
    result.update(
        window_s=span,
        latencies=latencies,
        fps=(frames1 - frames0) / span,
        dps=(draws1 - draws0) / span,
        ui_cpu=100 * (cpu1 - cpu0) / span,
        gw_cpu=100 * (g1 - g0) / span,
        heap=heap,
    )
    return result


# -- one bench: interleaved rounds with and without the station (measure 5) --


#: the runs of each round of (5): without the station, with it and no browser, with both
ARMS = ("without", "station", "browser")


def one_run(
    playwright: Any, procs: Procs, profile: str | None, seconds: float, arm: str
) -> tuple[LatenessStats, float]:
    """(the run's lateness, from its --status-json; gateway CPU % over the run) for one
    of :data:`ARMS`."""
    zenoh = free_port()
    status = procs.folder / f"status-{zenoh}.json"
    ui = browser = None
    base = ""
    try:
        if arm != "without":
            ui, base = start_ui(procs, zenoh)  # a client: it retries until the gateway is up
        if arm == "browser":
            browser = playwright.chromium.launch(
                executable_path=chromium_executable(procs.folder), headless=True, args=CHROMIUM_ARGS
            )
            page = new_page(browser, f"{base}/#/hall")
        args = gateway_args(zenoh, profile, "--duration", str(seconds))
        gateway = procs.start("round", [*args, "--status-json", str(status)])
        started = time.monotonic()
        if arm != "without":
            record = wait_for_bench(base, gateway, 30.0)
        if arm == "browser":
            page.goto(overview_url(base, trend_channels(record)))
            wait_for_charts(page)
        cpu = (0.0, started)
        while gateway.popen.poll() is None:  # its CPU up to its last second
            now_cpu = gateway.cpu_s()
            if not math.isnan(now_cpu):
                cpu = (now_cpu, time.monotonic())
            time.sleep(0.5)
        if gateway.popen.returncode != 0 or not status.exists():
            raise RuntimeError(f"hilgw run failed:\n{gateway.output()[-2000:]}")
        procs.stop(gateway)
        record = json.loads(status.read_text())
        lateness = LatenessStats.from_histogram(record["lateness_histogram"])
        return lateness, 100 * cpu[0] / max(1e-9, cpu[1] - started)
    finally:
        if browser is not None:
            browser.close()
        if ui is not None:
            procs.stop(ui)


def rounds(
    playwright: Any, procs: Procs, profile: str | None, args: argparse.Namespace
) -> dict[str, list[tuple[LatenessStats, float]]]:
    """{arm: [(lateness, gateway CPU %)...]} for each of :data:`ARMS`, one per round each
    (the arms' order rotates, so none always follows another)."""
    runs: dict[str, list[tuple[LatenessStats, float]]] = {arm: [] for arm in ARMS}
    for index in range(args.rounds):
        shift = index % len(ARMS)
        for arm in ARMS[shift:] + ARMS[:shift]:
            runs[arm].append(one_run(playwright, procs, profile, args.round_seconds, arm))
    return runs


# -- the table --


def late_share(stats: LatenessStats, threshold_s: float) -> float:
    """The share of cycles that started more than ``threshold_s`` late (to a bin's 2 %)."""
    if stats.count == 0:
        return math.nan
    first = max(0, math.ceil(math.log(threshold_s / MIN_S) / math.log(RATIO)) + 1)
    return sum(stats.bins[first:]) / stats.count


def report(name: str, station: dict[str, Any] | None, runs: dict[str, Any], minutes: float) -> None:
    """The table of measures 1-4 (the window; None with --lateness-only) and 5 (the runs)."""
    ok = {True: "ok", False: "MISSED"}
    pooled = {arm: LatenessStats() for arm in ARMS}
    for arm in ARMS:
        for lateness, _ in runs[arm]:
            pooled[arm].merge(lateness)
    p99_us = {arm: 1e6 * pooled[arm].percentile(99.0) for arm in ARMS}
    run_p99_us = {arm: [1e6 * run.percentile(99.0) for run, _ in runs[arm]] for arm in ARMS}
    median_us = {arm: statistics.median(run_p99_us[arm]) for arm in ARMS}
    cpu = {arm: statistics.median(c for _, c in runs[arm]) for arm in ARMS}
    print(f"### {name}")
    print()
    print("| measure | with the station | without / limit | goal |")
    print("|---|---|---|---|")
    if station is not None:
        lat = station["latencies"]
        p50, p99 = percentile(lat, 50), percentile(lat, 99)
        heap = station["heap"]
        values = [v for _, v in heap]
        slope = slope_mb_per_10min(heap, 60.0 if station["window_s"] > 120 else 0.0)
        rates = sorted({r for _, r in station["channels"]}, reverse=True)
        count = {r: sum(1 for _, x in station["channels"] if x == r) for r in rates}
        trends = ", ".join(f"{count[r]} x {r:g} Hz" for r in rates)
        print(
            f"| window: {TRENDS} trends ({trends}) + mnemonic | {station['window_s']:.0f} s | | |"
        )
        print(
            f"| 1. sample-to-screen latency p50 / p99, ms (page A, {len(lat)} chart redraws) | "
            f"{p50:.1f} / {p99:.1f} | floor: a history row every 20 ms, pushed on arrival | "
            f"p99 <= 100 ({ok[p99 <= 100]}) |"
        )
        print(
            f"| 2. rAF frames/s / chart redraws/s (page A) | {station['fps']:.1f} / "
            f"{station['dps']:.1f} | redraws <= ~50/s: the push's rate (a row / 20 ms) | "
            f">= 30 fps ({ok[station['fps'] >= 30]}) |"
        )
        print(
            f"| 3. hilgw ui CPU, % of one core, two browsers on the overview | "
            f"{station['ui_cpu']:.1f} | {station['ui_cpu_idle']:.1f} with no browser | "
            f"<= 15 ({ok[station['ui_cpu'] <= 15]}) |"
        )
        print(
            f"| gateway CPU, % of one core (window / rounds' median) | {station['gw_cpu']:.1f} / "
            f"{cpu['browser']:.1f} | {station['gw_cpu_idle']:.1f} before any browser / "
            f"{cpu['without']:.1f} | |"
        )
        print(
            f"| 4. JS heap of page B after GC, first / last / max MB ({len(heap)} samples over "
            f"{minutes:g} min) | {values[0]:.2f} / {values[-1]:.2f} / {max(values):.2f}, slope "
            f"{slope:+.2f} MB/10 min | | <= +1 MB/10 min ({ok[not slope > 1.0]}) |"
        )
    base, base_median = p99_us["without"], median_us["without"]
    for arm, what in (
        ("station", "5a. hilgw ui attached, no browser on this machine"),
        ("browser", "5b. hilgw ui and a browser page, both on this machine"),
    ):
        ratio = p99_us[arm] / base if base > 0 else math.nan
        print(
            f"| {what}: gateway lateness p99 of {len(runs[arm])} runs pooled, µs (median of "
            f"the runs' p99s) | {p99_us[arm]:.2f} ({median_us[arm]:.2f}) | {base:.2f} "
            f"({base_median:.2f}) | ratio {ratio:.2f}x <= 1.25x ({ok[ratio <= 1.25]}) |"
        )
    print()
    print(
        "lateness p99 per round ("
        + " / ".join(ARMS)
        + "), µs: "
        + ", ".join(
            " / ".join(f"{run_p99_us[arm][k]:.2f}" for arm in ARMS)
            for k in range(len(runs["without"]))
        )
    )
    print(
        "cycles late by > 2 µs, pooled ("
        + " / ".join(ARMS)
        + "): "
        + " / ".join(f"{late_share(pooled[arm], 2e-6):.2%}" for arm in ARMS)
    )
    if station is not None:
        print(
            "heap samples (s: MB): " + ", ".join(f"{t:.0f}: {v:.2f}" for t, v in station["heap"]),
            flush=True,
        )
    print()


def _interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=10.0, help="measuring window (1-4)")
    parser.add_argument("--heap-every", type=float, default=30.0, help="s between heap samples")
    parser.add_argument("--rounds", type=int, default=6, help="rounds of (5), each both runs")
    parser.add_argument("--round-seconds", type=float, default=60.0, help="each run of (5)")
    parser.add_argument("--warmup-seconds", type=float, default=60.0)
    parser.add_argument("--idle-seconds", type=float, default=20.0, help="station, no browser")
    parser.add_argument("--modes", default="default,rcp", help="default, rcp or both")
    parser.add_argument("--quick", action="store_true", help="a ~3 min smoke run")
    parser.add_argument(
        "--lateness-only", action="store_true", help="measure (5) alone, without the window"
    )
    parser.add_argument(
        "--cpu",
        type=int,
        default=(os.cpu_count() or 1) - 1,
        help="the gateway's cycle thread alone on this CPU, the station and the browsers on "
        "the others at nice 10 (default: the last CPU; -1: no placement, no nice)",
    )
    parser.add_argument(
        "--rt-priority",
        type=int,
        default=0,
        help="SCHED_FIFO priority of the gateway's cycle thread, as on a bench PC and as "
        "benchmarks/loop.py offers (0: normal scheduling, the default)",
    )
    parser.add_argument("--show-logs", action="store_true", help="print the processes' logs' ends")
    args = parser.parse_args()
    PLACEMENT["rt_priority"] = args.rt_priority
    if args.quick:
        args.minutes, args.heap_every, args.rounds, args.round_seconds = 0.5, 10.0, 1, 15.0
        args.warmup_seconds, args.idle_seconds = 5.0, 5.0
    modes = [m.strip() for m in args.modes.split(",") if m.strip()]
    if args.cpu >= 0:
        others = sorted(os.sched_getaffinity(0) - {args.cpu})
        PLACEMENT["cycle_cpu"] = args.cpu
        PLACEMENT["others"] = ",".join(map(str, others)) or None
    signal.signal(signal.SIGTERM, _interrupt)
    from playwright.sync_api import sync_playwright

    with tempfile.TemporaryDirectory(prefix="hilgw-ui-bench-") as tmp:
        folder = Path(tmp)
        procs = Procs(folder)
        started = time.monotonic()
        try:
            with sync_playwright() as playwright:
                for mode in modes:
                    t0 = time.monotonic()
                    profile = rcp_profile(folder) if mode == "rcp" else None
                    name = "(b) 24 RCP ch x 102.4 kS/s" if mode == "rcp" else "(a) default bench"
                    station = None
                    if not args.lateness_only:
                        station = station_window(playwright, procs, profile, args)
                    runs = rounds(playwright, procs, profile, args)
                    report(name, station, runs, args.minutes)
                    print(f"({name}: {time.monotonic() - t0:.0f} s)\n", flush=True)
        except KeyboardInterrupt:
            print("interrupted: stopping every process", file=sys.stderr)
        finally:
            procs.stop_all()
            if args.show_logs:
                for log in sorted(folder.glob("*.log")):
                    print(f"--- {log.name}\n{log.read_text()[-1500:]}", file=sys.stderr)
        print(f"total: {time.monotonic() - started:.0f} s")


if __name__ == "__main__":
    main()
