"""Plant benchmark: our fixed-step plant against scipy's solve_ivp on the same equations.

Prints a table with
* the median cost of one 10 ms solver step (engine + brake + internal controllers),
* the real-time factor of the whole Table-2 program (with recording, as ``simulate`` runs),
* the same for ``solve_ivp`` (RK45) integrating the identical ``Plant.evaluate`` rates
  between 10 ms controller updates (zero-order hold), over the first SEGMENT seconds of the
  program (solve_ivp on the whole program would take minutes), and
* how far our explicit Euler solution departs from solve_ivp's over that segment.

The program starts the engine from standstill through the bench's start sequence (crank,
purge, light-off, idle), so the segment covers the start-up's large-signal physics too.

``--baseline-src DIR`` also times the whole program on another source tree (``DIR`` is
its ``src``, e.g. the paper's small-signal model before the large-signal physics), in a
subprocess, interleaved with ours, and prints both walls and their ratio: the richer
model's cost against the old one in the same run, on the same loaded machine.

Timings on a shared machine are noisy (other processes take the cores in bursts), so
every comparison is made of ``--rounds`` interleaved rounds (ours, then the other, in
each round) and reports medians: a burst then slows one round of both rather than all
of one side.

Run: ``python benchmarks/plant.py [--segment-s 300] [--rounds 3] [--baseline-src DIR]``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time

from scipy.integrate import solve_ivp

from hilgw.plant.plant import GG
from hilgw.profile.loader import load_profile
from hilgw.runtime.bench import Bench
from hilgw.scenarios.loader import load_scenario
from hilgw.scenarios.runner import run_offline
from hilgw.scenarios.schema import Scenario
from hilgw.scenarios.setpoints import Conversion, apply_setpoints


def step_cost_us(repeats: int = 30, steps: int = 2000) -> float:
    """Median microseconds per Bench.step() at the nominal steady state."""
    bench = Bench(load_profile())
    bench.set_steady(speed_rpm=6500, power_kw=12000)
    samples = []
    for _ in range(repeats):
        started = time.perf_counter()
        for _ in range(steps):
            bench.step()
        samples.append((time.perf_counter() - started) / steps * 1e6)
    return statistics.median(samples)


WALL_SNIPPET = (
    "import time\n"
    "from hilgw.profile.loader import load_profile\n"
    "from hilgw.scenarios.loader import load_scenario\n"
    "from hilgw.scenarios.runner import run_offline\n"
    "cpu = time.process_time()\n"
    "r = run_offline(load_profile(), load_scenario('table2-acceptance'))\n"
    "cpu = time.process_time() - cpu\n"
    "print(r.record.wall_s if r.passed else -1.0, cpu)\n"
)


def one_wall_s(src: str | None) -> tuple[float, float]:
    """One whole-program run's (wall, CPU) seconds, in a fresh process on ``src`` (None:
    ours). The CPU seconds are its cost; the wall also counts the time other processes
    on the machine held the cores."""
    env = dict(os.environ)
    if src is not None:
        env["PYTHONPATH"] = src
    out = subprocess.run(
        [sys.executable, "-c", WALL_SNIPPET],
        env=env,
        capture_output=True,
        text=True,
        check=True,
        cwd="/" if src is not None else None,
    )
    wall, cpu = (float(v) for v in out.stdout.strip().splitlines()[-1].split())
    if wall < 0.0:
        raise RuntimeError(f"the program failed its checks on {src or 'this tree'}")
    return wall, cpu


def compare_walls(
    baseline_src: str, rounds: int = 3
) -> tuple[list[tuple[float, float]], list[tuple[float, float]]]:
    """(ours, baseline): the (wall, CPU) seconds of ``rounds`` interleaved runs each."""
    ours: list[tuple[float, float]] = []
    base: list[tuple[float, float]] = []
    for _ in range(rounds):
        ours.append(one_wall_s(None))
        base.append(one_wall_s(baseline_src))
    return ours, base


def program_wall_s(timeline: Scenario) -> tuple[float, float]:
    """(wall seconds, real-time factor) of the whole program as ``hilgw simulate`` runs it
    (the plant alone: the program reads only plant quantities), best of three."""
    best = None
    for _ in range(3):
        record = run_offline(load_profile(), timeline).record
        if best is None or record.wall_s < best.wall_s:
            best = record
    assert best is not None
    return best.wall_s, best.realtime_factor


def segment_traces(
    timeline: Scenario, segment_s: float, use_solve_ivp: bool
) -> tuple[list[float], list[float], float]:
    """n_FR and torque every 0.1 s over the segment, and the wall time taken."""
    bench = Bench(load_profile())
    plant = bench.plant
    conversion = Conversion(timeline.reference, bench.ambient)
    speeds: list[float] = []
    torques: list[float] = []
    elapsed = 0.0
    started = time.perf_counter()
    for step in timeline.steps:
        apply_setpoints(bench, step.governor, step.dynamometer, conversion)
        if step.sequence == "start":
            bench.sequence.start(bench.time_s)
        elif step.sequence == "stop":
            bench.sequence.stop(bench.time_s)
        for _ in range(round(step.planned_s / bench.dt_s)):
            if bench.steps % 10 == 0:
                speeds.append(plant.n_fr_rpm)
                torques.append(plant.load_torque_nm)
            if use_solve_ivp:
                bench.control()
                t0 = bench.time_s
                sol = solve_ivp(
                    plant.rates_for_solver,
                    (t0, t0 + bench.dt_s),
                    plant.state,
                    method="RK45",
                    rtol=1e-6,
                    atol=1e-9,
                )
                x = [float(v) for v in sol.y[:, -1]]
                plant.clamp(x)
                plant.gas_generator.update_flame(x, GG)  # the same hybrid step as ours
                plant.state = x
                plant.evaluate(x, [0.0] * len(x))  # refresh the measurements
                bench.steps += 1
                bench.time_s = bench.steps * bench.dt_s
            else:
                bench.step()
            if bench.time_s >= segment_s:
                elapsed = time.perf_counter() - started
                return speeds, torques, elapsed
    return speeds, torques, time.perf_counter() - started


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--segment-s", type=float, default=300.0)
    parser.add_argument("--baseline-src", help="another tree's src to time the program on")
    parser.add_argument(
        "--rounds", type=int, default=3, help="interleaved rounds of each comparison (medians)"
    )
    args = parser.parse_args()
    timeline = load_scenario("table2-acceptance")
    cost = step_cost_us()
    wall, rtf = program_wall_s(timeline)
    ours_seg: list[float] = []
    ref_seg: list[float] = []
    for _ in range(max(1, args.rounds)):  # interleaved: a load burst hits both sides
        ours_n, ours_m, seconds = segment_traces(timeline, args.segment_s, use_solve_ivp=False)
        ours_seg.append(seconds)
        ref_n, ref_m, seconds = segment_traces(timeline, args.segment_s, use_solve_ivp=True)
        ref_seg.append(seconds)
    ours_seg_s = statistics.median(ours_seg)
    ref_seg_s = statistics.median(ref_seg)
    steps = round(args.segment_s / 0.01)
    dn = max(abs(a - b) for a, b in zip(ours_n, ref_n, strict=True))
    dm = max(abs(a - b) for a, b in zip(ours_m, ref_m, strict=True)) / 1000.0
    program_s = timeline.duration_s
    ivp_rtf = args.segment_s / ref_seg_s
    rows = [
        (
            "µs per 10 ms step (plant + controllers)",
            f"{cost:.1f}",
            f"{ref_seg_s / steps * 1e6:.0f}",
            f"{ref_seg_s / steps * 1e6 / cost:.0f}x",
        ),
        (
            f"Table-2 program ({program_s:.0f} s bench time), wall s",
            f"{wall:.2f}",
            f"{program_s / ivp_rtf:.0f} (from segment)",
            "",
        ),
        ("real-time factor", f"{rtf:.0f}x", f"{ivp_rtf:.0f}x", f"{rtf / ivp_rtf:.0f}x"),
        (
            f"first {args.segment_s:.0f} s: wall s (median of {len(ref_seg)})",
            f"{ours_seg_s:.2f}",
            f"{ref_seg_s:.2f}",
            "",
        ),
        (f"first {args.segment_s:.0f} s: max |dn_FR| vs solve_ivp, rpm", f"{dn:.2f}", "0", ""),
        (f"first {args.segment_s:.0f} s: max |dM| vs solve_ivp, kN*m", f"{dm:.3f}", "0", ""),
    ]
    print(f"| {'measure':58s} | {'hilgw (Euler)':>14s} | {'solve_ivp RK45':>20s} | {'ratio':>6s} |")
    print(f"|{'-' * 60}|{'-' * 16}|{'-' * 22}|{'-' * 8}|")
    for name, ours, ref, ratio in rows:
        print(f"| {name:58s} | {ours:>14s} | {ref:>20s} | {ratio:>6s} |")
    goal = "met" if wall < 3.0 and rtf >= 1000.0 else "NOT met"
    print(f"goal (whole program < 3 s wall, >= 1,000x real time): {goal}")
    speedup = rtf / ivp_rtf
    verdict = "met" if speedup >= 15.0 else "NOT met"
    print(f"vs solve_ivp: {speedup:.0f}x faster ({verdict}: >= 15x)")
    if args.baseline_src:
        ours, base = compare_walls(args.baseline_src, max(1, args.rounds))
        print(f"Table-2 program, median of {len(ours)} interleaved rounds ({args.baseline_src}):")
        for k, what in ((1, "CPU s (its cost)"), (0, "wall s")):
            ours_s = statistics.median(run[k] for run in ours)
            base_s = statistics.median(run[k] for run in base)
            ratio = ours_s / base_s
            print(
                f"  {what}: this tree {ours_s:.2f}, baseline {base_s:.2f}: {ratio:.2f}x "
                f"({'met' if ratio <= 1.3 else 'NOT met'}: <= 1.3x); rounds: this tree "
                f"{' '.join(f'{run[k]:.2f}' for run in ours)}, "
                f"baseline {' '.join(f'{run[k]:.2f}' for run in base)}"
            )


if __name__ == "__main__":
    main()
