"""What a restructuring costs the cycle: one gateway cycle's work, this tree beside another.

Issue 17 moved the seams (the endpoint registry, the process image, typed command records,
one bus-fault pipeline in the endpoint base class, self-describing fault kinds and
devices) and promised the 1 kHz cycle pays nothing for it. This benchmark builds the same
gateway from two source trees, each in a process of its own (``PYTHONPATH=<tree>/src``),
and times the cycle itself: ``Gateway.cycle()`` in fast time (no waiting), CAN on a
virtual bus publishing every frame on its period, Zenoh publishing every SCP sample (the
two endpoints whose publish path changed), the internal controllers holding a running
point. Rounds alternate between the trees, so the machine's drift hits both.

Run: ``python benchmarks/refactor_cost.py --baseline-src DIR [--cycles 20000] [--rounds 5]``
where ``DIR`` holds the other tree's ``src`` (e.g. ``git archive 8bc5592 src
device_profiles scenarios | tar -x -C /tmp/before``).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent.parent

CHILD = r"""
import json, os, socket, sys, time
try:
    from hilgw.launch import build_gateway
    extra = {"opcua_port": -1}
except ImportError:  # a tree from before the composition root moved
    from hilgw.runtime.launch import build_gateway
    extra = {}
with socket.socket() as probe:
    probe.bind(("127.0.0.1", 0))
    port = probe.getsockname()[1]
gateway = build_gateway(
    None, controller="internal", time_mode="fast", can_interface="virtual",
    can_channel=f"refactor-cost-{os.getpid()}", socketcand_port=0, modbus_port=-1,
    zenoh_listen=f"tcp/127.0.0.1:{port}", start_speed_rpm=6500, start_power_kw=12000, **extra,
)
cycles = int(sys.argv[1])
for endpoint in gateway.endpoints:
    endpoint.start()
try:
    for _ in range(2000):  # warm up: caches, first samples, the Zenoh session
        gateway.cycle(gateway.clock.wait(gateway.stop_event))
    start, start_cpu = time.perf_counter(), time.process_time()
    for _ in range(cycles):
        gateway.cycle(gateway.clock.wait(gateway.stop_event))
    wall, cpu = time.perf_counter() - start, time.process_time() - start_cpu
finally:
    for endpoint in gateway.endpoints:
        endpoint.stop()
sent = {e.kind: e.counters["sent"] for e in gateway.endpoints}
print(json.dumps({"wall_us": wall / cycles * 1e6, "cpu_us": cpu / cycles * 1e6, "sent": sent}))
"""


def one_round(src: Path, cycles: int) -> dict[str, float]:
    env = {**os.environ, "PYTHONPATH": str(src)}
    done = subprocess.run(
        [sys.executable, "-c", CHILD, str(cycles)],
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
        cwd=src.parent,
    )
    if done.returncode != 0:
        raise SystemExit(f"{src}: {done.stderr[-2000:]}")
    result: dict[str, float] = json.loads(done.stdout.strip().splitlines()[-1])
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--baseline-src", type=Path, required=True, metavar="DIR")
    parser.add_argument("--cycles", type=int, default=20_000)
    parser.add_argument("--rounds", type=int, default=5)
    args = parser.parse_args()
    trees = {"before": args.baseline_src.resolve() / "src", "now": HERE / "src"}
    runs: dict[str, list[dict[str, float]]] = {name: [] for name in trees}
    for k in range(args.rounds):
        order = list(trees) if k % 2 == 0 else list(reversed(trees))
        for name in order:
            runs[name].append(one_round(trees[name], args.cycles))
    print(f"{args.cycles} cycles per round, {args.rounds} rounds, medians (fast time)")
    print(f"{'tree':8s} {'wall µs/cycle':>14s} {'CPU µs/cycle':>13s}  frames sent per round")
    medians: dict[str, tuple[float, float]] = {}
    for name, results in runs.items():
        wall = statistics.median(r["wall_us"] for r in results)
        cpu = statistics.median(r["cpu_us"] for r in results)
        medians[name] = (wall, cpu)
        print(f"{name:8s} {wall:14.1f} {cpu:13.1f}  {results[-1]['sent']}")
    ratio = medians["now"][1] / medians["before"][1]
    spread = [r["cpu_us"] for r in runs["before"]]
    noise = (max(spread) - min(spread)) / statistics.median(spread)
    print(f"now / before, CPU: {ratio:.3f} (the baseline's own spread over rounds: {noise:.1%})")


if __name__ == "__main__":
    main()
