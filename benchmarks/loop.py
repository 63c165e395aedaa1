"""Real-time loop benchmark: the gateway at 1 kHz with the reference controller in another
process (through the socketcand server), beside a bare loop measured in the same run.

Prints, for the bare loop (sleep-then-spin to absolute 1 ms deadlines, no work; measured
in turns with the gateway, ``--rounds`` times, as long as it) and for the gateway: deadline
misses, cycle lateness p50/p99/max, drift of bench time against wall time, and the
gateway's closed-loop latency (command frame received -> first measurement frame sent
after it was applied) p50/p99;
then the most CAN frames/s the gateway's encode+send path sustains beside bare python-can
on the same virtual bus. Goals are ratios to the bare loop (this is a shared VM). The VM
has noise bursts of a second or two in which most cycles of any loop start µs late; the
table counts them for both loops and gives, beside the pooled p99, the median over the
rounds of each round's p99, which one burst in one round does not decide.

Run: ``python benchmarks/loop.py [--seconds 300] [--rounds 30] [--rt-priority 50] [--cpu N]``:
SCHED_FIFO for both loops; ``--cpu`` puts both loops on that CPU alone and everything else of the
process, the controller process among them, on the others (``runtime.cycle_cpu``);
``--cpu -1`` leaves placement to the scheduler.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time

import can

from hilgw.endpoints.base import CommandUpdate, Endpoint
from hilgw.launch import build_gateway
from hilgw.runtime.clock import RealtimeClock
from hilgw.runtime.scheduling import bare_loop
from hilgw.runtime.timing import LatenessStats


class Stamped:
    """Wraps an endpoint to stamp when a command arrives and when the next frame leaves."""

    def __init__(self, endpoint: Endpoint) -> None:
        self.endpoint = endpoint
        self.waiting_since: float | None = None
        self.latencies: list[float] = []
        poll, publish = endpoint.poll, endpoint.publish

        def stamped_poll(timeout_s: float = 0.0) -> list[CommandUpdate]:
            updates = poll(timeout_s)
            if updates and self.waiting_since is None:
                self.waiting_since = time.perf_counter()
            return updates

        def stamped_publish(t_s: float) -> int:
            sent = publish(t_s)
            if sent and self.waiting_since is not None:
                self.latencies.append(time.perf_counter() - self.waiting_since)
                self.waiting_since = None
            return sent

        endpoint.poll = stamped_poll  # type: ignore[method-assign]
        endpoint.publish = stamped_publish  # type: ignore[method-assign]


def percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(q / 100 * len(ordered)))] if ordered else float("nan")


def gateway_loop(
    seconds: float, port: int, priority: int | None, cpu: int | None
) -> tuple[LatenessStats, float, list[float], int]:
    """(lateness, max |drift| s, closed-loop latencies s, rejected) with the controller."""
    gateway = build_gateway(
        None,
        controller="external",
        time_mode="realtime",
        can_interface="virtual",
        can_channel=f"bench-{os.getpid()}",
        socketcand_port=port,
        modbus_port=-1,
        zenoh_listen="off",
        start_speed_rpm=6500,
        start_power_kw=12000,
        realtime_priority=priority,
        cycle_cpu=cpu,
        opcua_port=-1,
    )
    gateway.clock.stats = LatenessStats(trace_capacity=round(seconds * 1000) + 1)
    stamped = Stamped(gateway.endpoints[1])  # the socketcand server carries the commands
    drift = [0.0]

    def watch(_: object) -> None:
        drift[0] = max(drift[0], abs(gateway.drift_s()))

    gateway.on_status = watch  # type: ignore[assignment]
    controller = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "hilgw.cli",
            "controller",
            "--interface",
            "socketcand",
            "--port",
            str(port),
            "--schedule",
            "0:nominal",
            "--duration",
            str(seconds + 30),
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        gateway.run(seconds)
    finally:
        controller.terminate()
        controller.wait(10)
    watch(None)
    clock = gateway.clock
    if isinstance(clock, RealtimeClock):
        drift[0] = clock.max_drift_s  # at cycle starts: what the bench clock runs on
    rejected = sum(e.counters["rejected"] for e in gateway.endpoints)
    return gateway.clock.stats, drift[0], stamped.latencies, rejected


def frame_rate(seconds: float) -> tuple[float, float]:
    """(gateway frames/s, bare python-can frames/s) on one virtual bus, sender + receiver."""
    gateway = build_gateway(
        None,
        time_mode="fast",
        can_interface="virtual",
        can_channel=f"rate-{os.getpid()}",
        socketcand_port=0,
        modbus_port=-1,
        zenoh_listen="off",
        opcua_port=-1,
    )
    endpoint = gateway.endpoints[0]
    with can.Bus(interface="virtual", channel=f"rate-{os.getpid()}") as receiver:
        endpoint.start()
        sent, t = 0, 0.0
        started = time.perf_counter()
        while time.perf_counter() - started < seconds:
            t += 1.0  # every frame due
            sent += endpoint.publish(t)
            while receiver.recv(timeout=0.0) is not None:
                pass
        ours = sent / (time.perf_counter() - started)
        endpoint.stop()
    with (
        can.Bus(interface="virtual", channel=f"bare-{os.getpid()}") as tx,
        can.Bus(interface="virtual", channel=f"bare-{os.getpid()}") as rx,
    ):
        message = can.Message(arbitration_id=0x200, data=bytes(8), is_extended_id=False)
        sent = 0
        started = time.perf_counter()
        while time.perf_counter() - started < seconds:
            for _ in range(43):
                tx.send(message)
            sent += 43
            while rx.recv(timeout=0.0) is not None:
                pass
        bare = sent / (time.perf_counter() - started)
    return ours, bare


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--seconds",
        type=float,
        default=300.0,
        help="gateway time in all (and as much bare loop); 300 s sees ~10 noise bursts each",
    )
    parser.add_argument("--port", type=int, default=29601)
    parser.add_argument(
        "--rt-priority",
        type=int,
        default=0,
        help="SCHED_FIFO priority of both loops (0: normal scheduling, the default)",
    )
    parser.add_argument(
        "--cpu",
        type=int,
        default=(os.cpu_count() or 1) - 1,
        help="CPU of both loops, alone (default: the last; -1: no placement)",
    )
    parser.add_argument(
        "--rounds",
        type=int,
        default=30,
        help="alternate the bare loop and the gateway (each for --seconds/rounds) this many "
        "times (the VM's noise comes in bursts: both loops must sample the same phases); "
        "1: one long gateway run, for drift over long times",
    )
    args = parser.parse_args()
    priority = args.rt_priority or None
    cpu = args.cpu if args.cpu >= 0 else None
    rounds = max(1, args.rounds)
    slot_s = args.seconds / rounds
    bare, ours = LatenessStats(), LatenessStats()
    drift, latencies, rejected = 0.0, [], 0
    per_round: list[tuple[float, float]] = []
    bursts = {"bare": 0, "gateway": 0}
    for index in range(rounds):
        bare_part, _ = bare_loop(slot_s, priority, cpu=cpu, trace=True)
        bare.merge(bare_part)
        bursts["bare"] += noise_bursts(bare_part)
        part, part_drift, part_latencies, part_rejected = gateway_loop(
            slot_s, args.port + index, priority, cpu
        )
        ours.merge(part)
        bursts["gateway"] += noise_bursts(part)
        drift, rejected = max(drift, part_drift), rejected + part_rejected
        latencies += part_latencies
        per_round.append((bare_part.percentile(99.0), part.percentile(99.0)))
    rate, bare_rate = frame_rate(3.0)
    b, g = bare.summary(), ours.summary()
    policy = f"SCHED_FIFO {priority}" if priority else "normal scheduling"
    policy += f", cycle on CPU {cpu} alone" if cpu is not None else ", no CPU placement"
    print(f"| measure ({policy}) | bare loop | gateway | ratio |")
    print("|---|---|---|---|")
    for key in ("lateness_p50_ms", "lateness_p99_ms", "lateness_max_ms"):
        ratio = g[key] / b[key] if b[key] > 0 else float("nan")
        goal = " (goal <= 1.25x)" if key != "lateness_max_ms" else ""
        name = key.replace("_ms", ", µs")
        print(f"| {name} | {1000 * b[key]:.1f} | {1000 * g[key]:.1f} | {ratio:.2f}x{goal} |")
    print(
        f"| deadline misses | {b['overruns']:.0f} of {b['cycles']:.0f} | "
        f"{g['overruns']:.0f} of {g['cycles']:.0f} | |"
    )
    print(
        f"| max drift bench vs wall at cycle start, ms | | {1000 * drift:.3f} (goal < 1 cycle) | |"
    )
    lat50, lat99 = percentile(latencies, 50), percentile(latencies, 99)
    goal = 2.0 + b["lateness_p99_ms"]
    print(
        f"| loop latency p50 / p99, ms | | {1000 * lat50:.3f} / {1000 * lat99:.3f} "
        f"(goal p99 <= {goal:.3f}) | |"
    )
    print(
        f"| CAN frames/s (encode+send+recv) | {bare_rate:.0f} (bare python-can) | "
        f"{rate:.0f} | {rate / bare_rate:.2f}x |"
    )
    print(f"| rejected commands | | {rejected} | |")
    bare_median = statistics.median(b_p99 for b_p99, _ in per_round)
    ours_median = statistics.median(g_p99 for _, g_p99 in per_round)
    print(
        f"| median over rounds of the round's p99, µs | {1e6 * bare_median:.1f} | "
        f"{1e6 * ours_median:.1f} | {ours_median / bare_median:.2f}x (goal <= 1.25x) |"
    )
    print(
        f"| noise bursts: 1 s windows with > {BURST_SHARE:.0%} of cycles > "
        f"{1e6 * BURST_LATE_S:.0f} µs late | {bursts['bare']} of {b['cycles'] / 1000:.0f} s | "
        f"{bursts['gateway']} of {g['cycles'] / 1000:.0f} s | |"
    )
    print(
        "p99 lateness per round (bare before it / gateway), µs: "
        + ", ".join(f"{1e6 * b_p99:.1f} / {1e6 * g_p99:.1f}" for b_p99, g_p99 in per_round)
    )


BURST_LATE_S = 2e-6
BURST_SHARE = 0.1


def noise_bursts(stats: LatenessStats, window: int = 1000) -> int:
    """1 s windows (of 1 ms cycles, in order) where the machine, not the loop, was slow:
    more than BURST_SHARE of the cycles start more than BURST_LATE_S late. They come in
    seconds-long phases, to the bare loop as much as to the gateway; a phase that falls
    into one loop's share of a run decides the pooled p99 ratio on its own."""
    samples = stats.trace
    return sum(
        sum(1 for x in samples[i : i + window] if x > BURST_LATE_S) > BURST_SHARE * window
        for i in range(0, len(samples) - window + 1, window)
    )


if __name__ == "__main__":
    main()
