"""Acquisition benchmark: the whole lower level of the default bench per 1 ms cycle.

For RCP sample rates of 25.6 and 102.4 kS/s per channel it runs ``Acquisition.update``
every 1 ms of bench time (191 SCP channels at their own rates, 24 RCP channels in 10 ms
blocks) and prints the CPU time per cycle and the share of one core it takes, beside a
naive numpy generator of the same 24 signals (one ``np.sin`` per harmonic and channel
plus noise), measured in the same run. Goal: under 15 % of one core at 24 x 102.4 kS/s.

Run: ``python benchmarks/channels.py [--seconds 10]``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from hilgw.channels.acquisition import Acquisition
from hilgw.profile.artifacts import build_registry, plant_quantities
from hilgw.profile.loader import load_profile
from hilgw.profile.schema import Profile
from hilgw.runtime.bench import Bench


def _profile(rate_hz: float) -> Profile:
    data = load_profile().model_dump()
    data["acquisition"]["rcp_sample_rate_hz"] = rate_hz
    return Profile.model_validate(data)


def hilgw_cost(rate_hz: float, seconds: float) -> tuple[float, float, float]:
    """(CPU µs per 1 ms cycle, SCP samples per s, RCP samples per s)."""
    profile = _profile(rate_hz)
    bench = Bench(profile)
    bench.set_steady(speed_rpm=6500, power_kw=12000)
    snapshot = bench.plant.snapshot()
    acquisition = Acquisition(
        profile.acquisition, build_registry(profile), plant_quantities(profile)
    )
    cycles = round(seconds * 1000)
    started = time.process_time()
    for k in range(cycles):
        acquisition.update(k * 1e-3, 1e-3, snapshot)
    cpu = time.process_time() - started
    return (
        cpu / cycles * 1e6,
        acquisition.scp.samples_taken / seconds,
        acquisition.rcp.samples_generated / seconds,
    )


def naive_cost(rate_hz: float, seconds: float) -> float:
    """CPU µs per 1 ms of the same 24 signals made the obvious way, block by block."""
    rng = np.random.default_rng(1)
    n = round(rate_hz * 0.01)
    freqs = [177.5, 355.0, 108.3]
    blocks = round(seconds * 100)
    started = time.process_time()
    for b in range(blocks):
        t = (b * n + np.arange(n)) / rate_hz
        out = np.empty((24, n), dtype=np.float32)
        for c in range(24):
            signal = np.zeros(n)
            for k, f in enumerate(freqs):
                signal += (0.5 / (k + 1)) * np.sin(2 * np.pi * f * t + c)
            out[c] = signal + 0.05 * rng.standard_normal(n)
        np.round(out / 1e-5, out=out)
    cpu = time.process_time() - started
    return cpu / (seconds * 1000) * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0, help="bench seconds per rate")
    args = parser.parse_args()
    columns = (
        "RCP rate",
        "hilgw µs/cycle",
        "% of a core",
        "SCP samples/s",
        "RCP samples/s",
        "naive numpy µs/ms",
    )
    print("| " + " | ".join(columns) + " |")
    print("|" + "|".join("-" * (len(c) + 2) for c in columns) + "|")
    worst = 0.0
    for rate in (25600.0, 102400.0):
        cost, scp_rate, rcp_rate = hilgw_cost(rate, args.seconds)
        naive = naive_cost(rate, args.seconds)
        share = cost / 1000.0
        worst = max(worst, share)
        print(
            f"| {rate / 1000:9.1f} kS/s | {cost:14.1f} | {share:11.1%} | {scp_rate:13.0f} | "
            f"{rcp_rate:13.0f} | {naive:17.1f} |"
        )
    print(
        f"goal (acquisition under 15 % of one core at 24 x 102.4 kS/s): "
        f"{'met' if worst < 0.15 else 'NOT met'}"
    )


if __name__ == "__main__":
    main()
