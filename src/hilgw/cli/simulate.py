"""``hilgw simulate``: run a test program offline, as fast as possible, and write results.

Writes ``DIR/run.csv`` (a row per save step), ``DIR/summary.json`` (per test mode: settled
means and band verdicts) and ``DIR/run.png``. Exit code 0 when every check passed, 1 when
one failed, 2 on invalid input.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from hilgw.cli.common import add_ambient_argument, add_profile_argument
from hilgw.cli.progress import ProgressBar

DEFAULT_SCENARIO = "table2-acceptance"


def add_parser(subparsers: Any) -> None:
    parser: argparse.ArgumentParser = subparsers.add_parser(
        "simulate", help="run a test program offline and write run.csv, summary.json, run.png"
    )
    add_profile_argument(parser)
    parser.add_argument(
        "--scenario",
        default=DEFAULT_SCENARIO,
        help=f"timeline YAML path or bundled name (default: {DEFAULT_SCENARIO})",
    )
    parser.add_argument("--out", type=Path, default=Path("hilgw-out"), metavar="DIR")
    add_ambient_argument(parser)
    parser.add_argument("--solver-step", type=float, default=None, metavar="S")
    parser.add_argument("--save-step", type=float, default=None, metavar="S")
    parser.add_argument("--no-plot", action="store_true", help="skip run.png")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from hilgw.profile.loader import load_profile
    from hilgw.results.run_csv import write_run_csv
    from hilgw.results.summary import summarise, write_summary
    from hilgw.runtime.bench import Bench
    from hilgw.runtime.offline import run_timeline
    from hilgw.scenarios.timeline import load_timeline

    profile = load_profile(args.profile)
    timeline = load_timeline(args.scenario, ambient_c=args.ambient_c)
    bench = Bench(profile, solver_step_s=args.solver_step)
    progress = None if args.quiet else ProgressBar(f"simulate {timeline.name}")
    record = run_timeline(bench, timeline, save_step_s=args.save_step, progress=progress)
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    write_run_csv(record, out / "run.csv")
    summary = summarise(record)
    write_summary(summary, out / "summary.json")
    if not args.no_plot:
        from hilgw.results.plot import write_plot

        write_plot(record, out / "run.png")
    _print_table(summary)
    print(f"wrote {out}/run.csv, summary.json{'' if args.no_plot else ', run.png'}")
    return 0 if summary["passed"] else 1


def _print_table(summary: dict[str, Any]) -> None:
    print(
        f"{summary['timeline']} at {summary['ambient_c']:g} °C: {summary['simulated_s']:.0f} s "
        f"simulated in {summary['wall_s']:.2f} s ({summary['realtime_factor']:.0f}x real time)"
    )
    print(f"{'mode':24s} {'n_FR rpm':>9s} {'torque kN*m':>12s} {'power kW':>9s}  verdict")
    for mode in summary["modes"]:
        if not mode["checked"]:
            continue
        values = [
            mode.get(key, {}).get("mean", float("nan"))
            for key in ("speed_rpm", "torque_knm", "power_kw")
        ]
        verdict = "pass" if mode["passed"] else "FAIL " + json.dumps(_failures(mode))
        print(f"{mode['name']:24s} {values[0]:9.1f} {values[1]:12.2f} {values[2]:9.1f}  {verdict}")
    print("all checks passed" if summary["passed"] else "SOME CHECKS FAILED")


def _failures(mode: dict[str, Any]) -> list[str]:
    failed = [
        key
        for key in ("speed_rpm", "torque_knm", "power_kw")
        if mode.get(key, {}).get("inside") is False
    ]
    failed += [limit["column"] for limit in mode.get("at_most", []) if not limit["inside"]]
    return failed
