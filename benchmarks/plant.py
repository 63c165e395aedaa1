"""Plant benchmark: our fixed-step plant against scipy's solve_ivp on the same equations.

Prints one row per bundled bench (each at its own solver step: the electric schemes'
exciters and converters need shorter ones than the brake) with
* the median cost of one solver step (engine + loading device + internal controllers),
* the wall time and real-time factor of the whole Table-2 program (as ``simulate`` runs it),
  interpreted and in the optional compiled build (``HILGW_MYPYC=1 pip install .``, built
  into a temporary virtual environment first: about a minute; best of
  ``--compiled-repeats`` runs; the goal: >= 1,000x real time for every bench),
* the real-time factor of ``solve_ivp`` (RK45) integrating the identical ``Plant.evaluate``
  rates between controller updates (zero-order hold each solver step), over the first
  SEGMENT seconds of the program (solve_ivp on the whole program would take minutes), and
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

Run: ``python benchmarks/plant.py [--profile NAME ...] [--segment-s 120] [--rounds 1]
[--baseline-src DIR] [--compiled-repeats 3 | --no-compiled]``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from scipy.integrate import solve_ivp

from hilgw.plant.plant import GG
from hilgw.profile.loader import bundled_dir, load_profile
from hilgw.profile.schema import Profile
from hilgw.runtime.bench import Bench
from hilgw.scenarios.loader import load_scenario
from hilgw.scenarios.runner import run_offline
from hilgw.scenarios.schema import Scenario
from hilgw.scenarios.setpoints import Conversion, apply_setpoints
from hilgw.testing.compiled_build import build_compiled_env

ROOT = Path(__file__).resolve().parents[1]


def step_cost_us(profile: Profile, repeats: int = 30, steps: int = 2000) -> float:
    """Median microseconds per Bench.step() (one solver step) at the nominal steady state."""
    bench = Bench(profile)
    bench.set_steady(speed_rpm=6500, power_kw=12000)
    samples = []
    for _ in range(repeats):
        started = time.perf_counter()
        for _ in range(steps):
            bench.step()
        samples.append((time.perf_counter() - started) / steps * 1e6)
    return statistics.median(samples)


WALL_SNIPPET = (
    "import sys, time\n"
    "from hilgw.profile.loader import load_profile\n"
    "from hilgw.scenarios.loader import load_scenario\n"
    "from hilgw.scenarios.runner import run_offline\n"
    "profile = load_profile(sys.argv[1] if len(sys.argv) > 1 else None)\n"
    "cpu = time.process_time()\n"
    "r = run_offline(profile, load_scenario('table2-acceptance'))\n"
    "cpu = time.process_time() - cpu\n"
    "print(r.record.wall_s if r.passed else -1.0, cpu)\n"
)


def one_wall_s(
    src: str | None, python: str = sys.executable, profile: str | None = None
) -> tuple[float, float]:
    """One whole-program run's (wall, CPU) seconds, in a fresh process on ``src`` (None:
    ours) or in the hilgw installed for ``python`` (a compiled build's environment), on
    ``profile`` (None: the default bench). The CPU seconds are its cost; the wall also
    counts the time other processes on the machine held the cores."""
    env = dict(os.environ)
    if src is not None:
        env["PYTHONPATH"] = src
    outside = src is not None or python != sys.executable
    out = subprocess.run(
        [python, "-c", WALL_SNIPPET, *([profile] if profile else [])],
        env=env,
        capture_output=True,
        text=True,
        check=True,
        cwd="/" if outside else None,  # not the repository: its src/ is not on the path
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


def program_wall_s(profile: Profile, timeline: Scenario, repeats: int) -> tuple[float, float]:
    """(wall seconds, real-time factor) of the whole program as ``hilgw simulate`` runs it
    (the plant alone: the program reads only plant quantities), best of ``repeats``."""
    best = None
    for _ in range(repeats):
        result = run_offline(profile, timeline)
        if not result.passed:
            raise RuntimeError(f"{profile.bench.id}: the program failed its checks")
        if best is None or result.record.wall_s < best.wall_s:
            best = result.record
    if best is None:
        raise ValueError("repeats must be at least 1")
    return best.wall_s, best.realtime_factor


def segment_traces(
    profile: Profile, timeline: Scenario, segment_s: float, use_solve_ivp: bool
) -> tuple[list[float], list[float], float]:
    """n_FR and torque every 0.1 s over the segment, and the wall time taken."""
    bench = Bench(profile)
    every = max(1, round(0.1 / bench.dt_s))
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
            if bench.steps % every == 0:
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


@dataclass
class ProfileRow:
    """One bench's measurements."""

    name: str
    solver_step_s: float
    step_us: float
    program_wall_s: float
    program_rtf: float
    ivp_rtf: float
    dn_rpm: float
    dm_knm: float
    ours_segment_s: float
    ivp_segment_s: float
    #: the compiled build's best (wall, CPU) seconds of the program; None: not measured
    compiled_s: tuple[float, float] | None


def measure(
    name: str,
    timeline: Scenario,
    segment_s: float,
    rounds: int,
    compiled_python: str | None,
    compiled_repeats: int,
) -> ProfileRow:
    """Every measurement of one bundled bench (its own solver step)."""
    profile = load_profile(name)
    cost = step_cost_us(profile)
    wall, rtf = program_wall_s(profile, timeline, repeats=2)
    compiled_s = None
    if compiled_python is not None:
        runs = [one_wall_s(None, compiled_python, name) for _ in range(compiled_repeats)]
        compiled_s = min(runs)
    ours_seg: list[float] = []
    ref_seg: list[float] = []
    for _ in range(max(1, rounds)):  # interleaved: a load burst hits both sides
        ours_n, ours_m, seconds = segment_traces(profile, timeline, segment_s, False)
        ours_seg.append(seconds)
        ref_n, ref_m, seconds = segment_traces(profile, timeline, segment_s, True)
        ref_seg.append(seconds)
    ref_seg_s = statistics.median(ref_seg)
    return ProfileRow(
        name=name,
        solver_step_s=profile.simulation.solver_step_s,
        step_us=cost,
        program_wall_s=wall,
        program_rtf=rtf,
        ivp_rtf=segment_s / ref_seg_s,
        dn_rpm=max(abs(a - b) for a, b in zip(ours_n, ref_n, strict=True)),
        dm_knm=max(abs(a - b) for a, b in zip(ours_m, ref_m, strict=True)) / 1000.0,
        ours_segment_s=statistics.median(ours_seg),
        ivp_segment_s=ref_seg_s,
        compiled_s=compiled_s,
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--segment-s", type=float, default=120.0)
    parser.add_argument(
        "--profile",
        action="append",
        help="a bundled bench (repeatable; default: every bundled bench)",
    )
    parser.add_argument("--baseline-src", help="another tree's src to time the program on")
    parser.add_argument(
        "--rounds", type=int, default=1, help="interleaved rounds of each comparison (medians)"
    )
    parser.add_argument(
        "--compiled-repeats", type=int, default=3, help="compiled runs per bench (the best)"
    )
    parser.add_argument(
        "--no-compiled", action="store_true", help="skip the compiled build (no compiler here)"
    )
    args = parser.parse_args()
    compiled_python = None
    scratch = tempfile.TemporaryDirectory(prefix="hilgw-compiled-")
    if not args.no_compiled:
        started = time.perf_counter()
        compiled_python = str(build_compiled_env(ROOT, Path(scratch.name) / "env"))
        print(f"compiled build (HILGW_MYPYC=1) built in {time.perf_counter() - started:.0f} s")
    timeline = load_scenario("table2-acceptance")
    names = args.profile or sorted(p.stem for p in bundled_dir("device_profiles").glob("*.yaml"))
    program_s = timeline.duration_s
    print(
        f"Table-2 program: {program_s:.0f} s of bench time; solve_ivp (RK45, rtol 1e-6) on "
        f"the same Plant.evaluate over the first {args.segment_s:.0f} s (zero-order hold of "
        "the controllers each solver step)"
    )
    header = (
        "bench",
        "step ms",
        "µs/step",
        "program wall s",
        "ours x RT",
        "compiled wall s",
        "compiled x RT",
        "solve_ivp x RT",
        "ours/ivp",
        "max|dn| rpm",
        "max|dM| kN*m",
        "≥1000x",
    )
    print("| " + " | ".join(header) + " |")
    print("|" + "|".join("-" * (len(h) + 2) for h in header) + "|")
    for name in names:
        row = measure(
            name, timeline, args.segment_s, args.rounds, compiled_python, args.compiled_repeats
        )
        compiled_rtf = program_s / row.compiled_s[0] if row.compiled_s else None
        best_rtf = max(row.program_rtf, compiled_rtf or 0.0)
        cells = (
            row.name,
            f"{row.solver_step_s * 1000:.1f}",
            f"{row.step_us:.1f}",
            f"{row.program_wall_s:.2f}",
            f"{row.program_rtf:.0f}",
            f"{row.compiled_s[0]:.2f}" if row.compiled_s else "-",
            f"{compiled_rtf:.0f}" if compiled_rtf else "-",
            f"{row.ivp_rtf:.0f}",
            f"{row.program_rtf / row.ivp_rtf:.0f}x",
            f"{row.dn_rpm:.2f}",
            f"{row.dm_knm:.3f}",
            "met" if best_rtf >= 1000.0 else "NOT met",
        )
        print("| " + " | ".join(cells) + " |", flush=True)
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
