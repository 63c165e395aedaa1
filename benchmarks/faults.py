"""Fault-injection benchmark: the 1 kHz loop with ten active faults of different kinds
beside the same run without faults, and the bare loop, interleaved in one run.

Every run is the gateway in real time at the nominal operating point with CAN (virtual
bus), Modbus and Zenoh up; nobody is attached, so what differs between the runs is only
the fault path. Ten faults, one of each of ten kinds over the three layers:
stuck_at, offset, drift, noise, spikes, dropout, saturation (sensor), CAN delay and
duplicate (bus), compressor fouling (plant). It prints, per run, the deadline misses,
the cycle lateness p50/p99/max, and the cost of one cycle's work (p50/p99/mean), and the
ratio of the faulted run to the healthy one.

Run: ``python benchmarks/faults.py [--seconds 20] [--rounds 2] [--rt-priority 50]``.
"""

from __future__ import annotations

import argparse
import os
import socket
import statistics
import time
from typing import Any

from hilgw.launch import build_gateway
from hilgw.runtime.gateway import Gateway
from hilgw.runtime.scheduling import bare_loop
from hilgw.scenarios.fault_specs import FaultSpec
from hilgw.scenarios.injector import FaultInjector
from hilgw.scenarios.values import BenchValues

TEN_FAULTS: list[dict[str, Any]] = [
    {"id": "stuck", "kind": "stuck_at", "channels": ["n_fr_pickup_2_rpm"], "value": 6500},
    {"id": "offset", "kind": "offset", "channels": ["t_exhaust_*"], "delta": 12.0},
    {"id": "drift", "kind": "drift", "channels": ["p_oil_bearing_*"], "rate_per_s": 0.05},
    {"id": "noise", "kind": "noise", "channels": ["torque_fast_knm"], "sigma": 0.2},
    {"id": "spikes", "kind": "spikes", "channels": ["n_t_fast_rpm"], "amplitude": 500,
     "probability": 0.01},
    {"id": "dropout", "kind": "dropout", "channels": ["p_compressor_out_*"]},
    {"id": "saturation", "kind": "saturation", "channels": ["t_ft_inlet_*"]},
    {"id": "can-delay", "kind": "delay", "endpoint": "can", "delay_s": 0.005},
    {"id": "can-dup", "kind": "duplicate", "endpoint": "can", "probability": 0.1},
    {"id": "fouling", "kind": "compressor_fouling", "severity": 0.03},
]  # fmt: skip


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port: int = probe.getsockname()[1]
    return port


class Timed:
    """Wraps a gateway's cycle to time its work."""

    def __init__(self, gateway: Gateway) -> None:
        self.samples_us: list[float] = []
        inner = gateway.cycle

        def cycle(periods: int = 1) -> None:
            started = time.perf_counter()
            inner(periods)
            self.samples_us.append((time.perf_counter() - started) * 1e6)

        gateway.cycle = cycle  # type: ignore[method-assign]


def gateway_run(seconds: float, faults: bool, priority: int | None) -> dict[str, float]:
    gateway = build_gateway(
        None,
        controller="internal",
        time_mode="realtime",
        can_interface="virtual",
        can_channel=f"bench-faults-{os.getpid()}",
        socketcand_port=0,
        modbus_port=0,
        zenoh_listen=f"tcp/127.0.0.1:{free_port()}",
        realtime_priority=priority,
        start_speed_rpm=6500,
        start_power_kw=12000,
        opcua_port=-1,
    )
    timed = Timed(gateway)
    if faults:
        injector = FaultInjector(gateway, BenchValues(gateway).resolve)

        class Arm:
            def update(self, t_s: float) -> None:
                if not injector.faults:
                    for spec in TEN_FAULTS:
                        fault = FaultSpec.model_validate(spec)
                        injector.check(fault, fault.id)
                        injector.arm(fault, t_s)
                injector.update(t_s, gateway.clock.period_s)

        gateway.program = Arm()
    gateway.run(seconds)
    active = len(gateway.active_faults)
    stats = gateway.clock.stats.summary()
    work = sorted(timed.samples_us[100:])  # past the start-up cycles
    return {
        "misses": stats["overruns"],
        "p50_ms": stats["lateness_p50_ms"],
        "p99_ms": stats["lateness_p99_ms"],
        "max_ms": stats["lateness_max_ms"],
        "work_p50_us": work[len(work) // 2],
        "work_p99_us": work[int(len(work) * 0.99)],
        "work_mean_us": statistics.fmean(work),
        "faults": float(active if faults else 0),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--rt-priority", type=int, default=None)
    args = parser.parse_args()
    runs: dict[str, list[dict[str, float]]] = {"bare loop": [], "no faults": [], "10 faults": []}
    for _ in range(args.rounds):
        stats, _cpu = bare_loop(args.seconds, args.rt_priority)
        bare = stats.summary()
        runs["bare loop"].append(
            {
                "misses": bare["overruns"],
                "p50_ms": bare["lateness_p50_ms"],
                "p99_ms": bare["lateness_p99_ms"],
                "max_ms": bare["lateness_max_ms"],
                "work_p50_us": 0.0,
                "work_p99_us": 0.0,
                "work_mean_us": 0.0,
                "faults": 0.0,
            }
        )
        runs["no faults"].append(gateway_run(args.seconds, False, args.rt_priority))
        runs["10 faults"].append(gateway_run(args.seconds, True, args.rt_priority))
    keys = ("faults", "misses", "p50_ms", "p99_ms", "max_ms", "work_p50_us", "work_p99_us")
    keys += ("work_mean_us",)
    print(f"{args.rounds} rounds x {args.seconds:g} s at 1 kHz, interleaved; median of rounds")
    print("| run | " + " | ".join(keys) + " |")
    print("|---|" + "---|" * len(keys))
    medians = {}
    for name, results in runs.items():
        medians[name] = {k: statistics.median(r[k] for r in results) for k in keys}
        row = medians[name]
        cells = [f"{row[k]:.3f}" if "ms" in k else f"{row[k]:.0f}" for k in keys]
        print(f"| {name} | " + " | ".join(cells) + " |")
    ratio = {
        k: medians["10 faults"][k] / medians["no faults"][k]
        for k in ("p50_ms", "p99_ms", "work_p50_us", "work_p99_us", "work_mean_us")
        if medians["no faults"][k] > 0
    }
    print("10 faults / no faults: " + ", ".join(f"{k} {v:.2f}x" for k, v in ratio.items()))
    for name, results in runs.items():
        print(f"{name}, every round: " + "; ".join(
            f"p99 {r['p99_ms']:.3f} ms, work mean {r['work_mean_us']:.0f} us" for r in results
        ))  # fmt: skip


if __name__ == "__main__":
    main()
