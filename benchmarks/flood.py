"""The 1 kHz loop under hostile clients, beside the same load of well-formed traffic.

Issue 13's goals, measured in one run with the gateway in this process (real time, the
default bench in its static nominal mode, every endpoint on loopback) and each client a
process of its own (``benchmarks/flood_client.py``):

- a flood of bad Modbus requests, bad CAN frames (impossible IDs, garbage) or 1 MB Zenoh
  payloads changes the loop's deadline misses and lateness p99 by <= 1.25x against the same
  rate of valid Modbus reads, valid CAN command frames, or Zenoh latest-value queries;
- ``meta/health`` at 10 queries/s changes the lateness p99 by <= 1.25x against no queries,
  and each reply takes <= 5 ms.

The phases alternate (valid, bad, valid, bad ...) for ``--rounds`` rounds, so the
machine's noise bursts fall on both sides alike; each phase's statistics are swapped in
at a cycle boundary. Prints one table.

    python benchmarks/flood.py [--seconds 10] [--rounds 3] [--rate 2000]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import threading
from pathlib import Path
from typing import Any

from hilgw.launch import build_gateway
from hilgw.runtime.gateway import Gateway
from hilgw.runtime.timing import DurationStats, LatenessStats

# this script's folder holds benchmarks/zenoh_stream.py, which would shadow the zenoh package

CLIENT = Path(__file__).with_name("flood_client.py")
PAIRS = [  # (what it is compared against, the hostile load, endpoint)
    ("modbus-valid", "modbus-bad", "modbus"),
    ("can-valid", "can-bad", "socketcand"),
    ("zenoh-valid", "zenoh-big", "zenoh"),
    ("quiet", "health", "zenoh"),
]


def free_port() -> int:
    import socket

    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port: int = probe.getsockname()[1]
    return port


class Phases:
    """Runs the phases from a thread while the gateway's loop runs in the main thread."""

    def __init__(self, gateway: Gateway, ports: dict[str, int], args: argparse.Namespace):
        self.gateway = gateway
        self.ports = ports
        self.args = args
        self.results: dict[str, list[tuple[LatenessStats, DurationStats, dict[str, Any]]]] = {}
        self.error: BaseException | None = None

    def swap(self) -> tuple[LatenessStats, DurationStats]:
        """The statistics since the last swap; fresh ones from the next cycle on."""
        taken: list[tuple[LatenessStats, DurationStats]] = []

        def at_boundary() -> None:
            g = self.gateway
            taken.append((g.clock.stats, g.work))
            g.clock.stats, g.work = LatenessStats(), DurationStats()

        if not self.gateway.run_on_cycle(at_boundary, 10.0):
            raise RuntimeError("the gateway did not take the swap")
        return taken[0]

    def phase(self, kind: str, port: int) -> None:
        args = self.args
        rate = 10.0 if kind == "health" else (20.0 if kind == "zenoh-big" else args.rate)
        if kind == "zenoh-valid":
            rate = 20.0  # the same rate as the big payloads
        self.swap()
        report: dict[str, Any] = {}
        if kind == "quiet":
            threading.Event().wait(args.seconds)
        else:
            done = subprocess.run(
                [
                    sys.executable,
                    str(CLIENT),
                    kind,
                    str(port),
                    str(args.seconds),
                    str(rate),
                    self.gateway_root(),
                ],
                capture_output=True,
                text=True,
                timeout=args.seconds + 60,
                check=True,
            )
            report = json.loads(done.stdout.strip().splitlines()[-1])
        lateness, work = self.swap()
        self.results.setdefault(kind, []).append((lateness, work, report))

    def gateway_root(self) -> str:
        from hilgw.endpoints.zenoh.endpoint import ZenohEndpoint

        zenoh = next(e for e in self.gateway.endpoints if isinstance(e, ZenohEndpoint))
        return zenoh.root

    def run(self) -> None:
        try:
            threading.Event().wait(3.0)  # settled, every client port open
            for _ in range(self.args.rounds):
                for valid, bad, endpoint in PAIRS:
                    self.phase(valid, self.ports[endpoint])
                    self.phase(bad, self.ports[endpoint])
        except BaseException as exc:  # shown after the loop stops
            self.error = exc
        finally:
            self.gateway.stop_event.set()


def pooled(runs: list[tuple[LatenessStats, DurationStats, dict[str, Any]]]) -> dict[str, Any]:
    lateness, work = LatenessStats(), DurationStats()
    reports: list[dict[str, Any]] = []
    for part_lateness, part_work, report in runs:
        lateness.merge(part_lateness)
        work.merge(part_work)
        reports.append(report)
    return {"lateness": lateness, "work": work, "reports": reports}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=10.0, help="per phase")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--rate", type=float, default=2000.0, help="Modbus and CAN messages/s")
    args = parser.parse_args()
    ports = {"modbus": free_port(), "socketcand": free_port(), "zenoh": free_port()}
    gateway = build_gateway(
        None,
        controller="internal",
        time_mode="realtime",
        can_interface="virtual",
        can_channel=f"flood-{os.getpid()}",
        socketcand_port=ports["socketcand"],
        modbus_port=ports["modbus"],
        zenoh_listen=f"tcp/127.0.0.1:{ports['zenoh']}",
        start_speed_rpm=6500,
        start_power_kw=12000,
        opcua_port=-1,
    )
    phases = Phases(gateway, ports, args)
    driver = threading.Thread(target=phases.run, daemon=True)
    driver.start()
    gateway.run()
    driver.join(30)
    if phases.error is not None:
        raise phases.error
    print(
        f"{args.rounds} rounds of {args.seconds:g} s per phase, Modbus/CAN at {args.rate:g}/s, "
        "Zenoh 1 MB payloads and their valid queries at 20/s, health at 10/s"
    )
    print(
        "| load | misses | lateness p99, µs | work p99, µs | work max, ms | against | "
        "misses ratio | p99 ratio (goal <= 1.25x) |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for valid, bad, _ in PAIRS:
        ref, hostile = pooled(phases.results[valid]), pooled(phases.results[bad])
        for name, side in ((valid, ref), (bad, hostile)):
            lat, work = side["lateness"], side["work"]
            against = "" if side is ref else valid
            ratios = ""
            if side is hostile:
                ref_misses = max(1, ref["lateness"].overruns)
                ref_p99 = ref["lateness"].percentile(99.0)
                ratios = (
                    f" {lat.overruns / ref_misses:.2f}x | {lat.percentile(99.0) / ref_p99:.2f}x"
                )
            else:
                ratios = " | "
            print(
                f"| {name} | {lat.overruns} of {lat.count} | {1e6 * lat.percentile(99.0):.1f} | "
                f"{1e6 * work.percentile(99.0):.0f} | {1000 * work.max_s:.2f} | {against} |"
                f"{ratios} |"
            )
    nan = float("nan")
    health = [
        f"p50 {r.get('reply_p50_ms', nan):.1f} / p99 {r.get('reply_p99_ms', nan):.1f} / "
        f"max {r.get('reply_max_ms', nan):.1f} ms ({r.get('ok', 0)} answered)"
        for _, _, r in phases.results["health"]
    ]
    print("meta/health replies per round: " + ", ".join(health) + " (goal <= 5 ms)")
    counters = {e.kind: e.stats() for e in gateway.endpoints}
    interesting = (
        "rejected",
        "payload_too_large",
        "invalid_id",
        "garbage",
        "overflow",
        "busy",
        "deferred",
        "evicted",
    )
    for kind, values in counters.items():
        shown = {k: v for k, v in sorted(values.items()) if any(w in k for w in interesting)}
        if shown:
            print(f"{kind}: " + ", ".join(f"{k}={v}" for k, v in shown.items()))


if __name__ == "__main__":
    main()
