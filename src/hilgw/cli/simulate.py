"""``hilgw simulate``: run a scenario offline, as fast as possible, and write results.

Writes ``DIR/run.csv`` (a row per save step), ``DIR/summary.json`` (per step: settled
means and band verdicts), ``DIR/junit.xml`` (one test case per assertion),
``DIR/report.md`` and ``DIR/report.json`` (verdicts, timeline, fault windows) and
``DIR/run.png``. Exit code 0 when every assertion passed, 1 when one failed, 2 on
invalid input.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from hilgw.catalog.register import add_catalog_argument
from hilgw.cli.common import (
    add_ambient_argument,
    add_profile_argument,
    add_record_arguments,
    positive,
)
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
        help=f"scenario YAML path or bundled name (default: {DEFAULT_SCENARIO})",
    )
    parser.add_argument(
        "--param",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="override a scenario parameter (repeatable)",
    )
    parser.add_argument(
        "--junit", type=Path, default=None, help="JUnit XML path (default: DIR/junit.xml)"
    )
    parser.add_argument("--out", type=Path, default=Path("hilgw-out"), metavar="DIR")
    add_ambient_argument(parser)
    parser.add_argument("--solver-step", type=positive(), default=None, metavar="S")
    parser.add_argument("--save-step", type=positive(), default=None, metavar="S")
    parser.add_argument("--no-plot", action="store_true", help="skip run.png")
    parser.add_argument(
        "--lower-level",
        action="store_true",
        help="emulate the measuring chain and the protection system even when the scenario "
        "reads only plant quantities (slower; automatic when it injects faults or reads channels)",
    )
    add_record_arguments(parser)
    add_catalog_argument(parser)
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from hilgw.scenarios.loader import load_scenario
    from hilgw.scenarios.runner import run_offline
    from hilgw.validation import check_profile

    check_result_paths(args.out, args.junit, args.record)
    # the pass ``profile check`` runs, with the steps this run will use
    profile = check_profile(
        args.profile, "simulate", solver_step_s=args.solver_step, save_step_s=args.save_step
    )
    scenario = load_scenario(
        args.scenario, ambient_c=args.ambient_c, parameters=parse_parameters(args.param)
    )
    registration = _register(args, profile, scenario)
    progress = None if args.quiet else ProgressBar(f"simulate {scenario.name}")
    try:
        result = run_offline(
            profile,
            scenario,
            solver_step_s=args.solver_step,
            save_step_s=args.save_step,
            progress=progress,
            lower_level=True if args.lower_level or args.record else None,
            record_dir=args.record,
            record_rotate_s=args.record_rotate_s,
            record_rotate_mb=args.record_rotate_mb,
        )
        summary = write_results(result, args.out, junit=args.junit, plot=not args.no_plot)
    except BaseException as exc:
        registration.failed(exc, 0.0)
        raise
    _registered(registration, result)
    _print_table(summary)
    print_failures(result)
    print(
        f"wrote {args.out}/run.csv, summary.json, junit.xml, report.md, report.json"
        f"{'' if args.no_plot else ', run.png'}"
    )
    return 0 if result.passed else 1


def _register(args: argparse.Namespace, profile: Any, scenario: Any) -> Any:
    """Register the run in the catalog (state running) before it starts."""
    from hilgw.catalog.register import Registration, catalog_url, run_start, start_ambient_c

    registration = Registration(catalog_url(args.catalog), "simulate")
    registration.start(
        run_start(
            command="simulate",
            profile=profile,
            bench_id=None,
            scenario=args.scenario,  # as given: what one types to run or filter it
            parameters=parse_parameters(args.param),
            ambient_c=start_ambient_c(args.ambient_c, scenario, profile),
            controller="internal",
            transports=(),
            folders=(args.out, args.record, None if args.junit is None else args.junit.parent),
        )
    )
    return registration


def _registered(registration: Any, result: Any) -> None:
    """Complete the catalog's entry: verdicts, per-mode summary, files."""
    from hilgw.catalog.register import scenario_end

    record = result.record
    timing = {
        "wall_s": record.wall_s,
        "realtime_factor": record.realtime_factor,
        "solver_steps": record.solver_steps,
    }
    registration.finish(
        scenario_end(result, "completed" if result.passed else "failed", record.end_s, timing)
    )


def check_result_paths(out: Path | None, junit: Path | None, record: Path | None) -> None:
    """Refuse result paths that cannot be written before the run starts, not after it."""
    from hilgw.errors import ConfigError
    from hilgw.files import check_output_dir, check_output_file

    if out is not None:
        check_output_dir(out, "--out")
    if record is not None:
        check_output_dir(record, "--record")
    if junit is None:
        return
    if junit.is_dir():
        raise ConfigError(f"{junit} is a directory, expected a file name", source="--junit")
    if out is None or junit.parent.resolve() != out.resolve():  # else created with --out
        check_output_file(junit, "--junit")


def parse_parameters(items: list[str]) -> dict[str, Any]:
    """``NAME=VALUE`` pairs; values that read as numbers become numbers."""
    from hilgw.errors import ScenarioError

    out: dict[str, Any] = {}
    for item in items:
        name, sep, text = item.partition("=")
        if not sep or not name:
            raise ScenarioError(f"'{item}' is not NAME=VALUE", source="--param")
        try:
            out[name] = float(text)
        except ValueError:
            out[name] = text
    return out


def write_results(result: Any, out: Path, *, junit: Path | None, plot: bool) -> dict[str, Any]:
    """Every result file of a scenario run into ``out``; returns the summary."""
    from hilgw.results.junit import write_junit
    from hilgw.results.report import write_json_report, write_markdown_report
    from hilgw.results.run_csv import write_run_csv
    from hilgw.results.summary import summarise, write_summary

    out.mkdir(parents=True, exist_ok=True)
    record = result.record
    write_run_csv(record, out / "run.csv")
    summary = summarise(record)
    summary["passed"] = result.passed
    write_summary(summary, out / "summary.json")
    write_junit(result, junit or out / "junit.xml")
    write_json_report(result, out / "report.json")
    if plot:
        from hilgw.results.plot import write_plot

        write_plot(record, out / "run.png", result.fault_windows)
    write_markdown_report(result, out / "report.md", "run.png" if plot else None)
    return summary


def print_failures(result: Any) -> None:
    """One line per failed assertion (the summary table shows only band checks)."""
    for failure in result.failures:
        print(f"FAILED {failure.name}: {failure.message}")
    if result.aborted:
        print(f"NOT FINISHED: {result.aborted}")


def _print_table(summary: dict[str, Any]) -> None:
    print(
        f"{summary['timeline']} at {summary['ambient_c']:g} °C: {summary['simulated_s']:.0f} s "
        f"simulated in {summary['wall_s']:.2f} s ({summary['realtime_factor']:.0f}x real time)"
    )
    if not any(mode["checked"] for mode in summary["modes"]):
        return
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
