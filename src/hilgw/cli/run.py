"""``hilgw run``: the main job, the bench in real time behind its fieldbus endpoints.

With ``--controller internal`` the internal reference controllers run a scenario
(``--scenario``; by default the quick tour, Table-2 modes and their verdicts within the
README's first minute, where ``table2-acceptance``, the whole program from standstill,
would still be starting the engine). With ``--controller external`` the bench waits
for a controller's heartbeat and then follows its commands; a ``--scenario`` then injects
its faults, waits and checks its assertions against that controller (its setpoints are
the controller's own). The run ends with the scenario (a ``--duration`` that ends it
first is said, with how far the scenario got). A live status line goes to stderr; Ctrl-C
(SIGINT) or SIGTERM stops the run cleanly with everything closed. ``--out DIR`` writes
the scenario's results (JUnit XML, report, run.csv, plot). Exit code 0 after a clean
stop, 1 when an assertion failed.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
from dataclasses import asdict
from pathlib import Path
from typing import Any

from hilgw.argtypes import integer
from hilgw.catalog.register import add_catalog_argument
from hilgw.cli.common import (
    add_ambient_argument,
    add_profile_argument,
    add_record_arguments,
    bench_id,
    positive,
)
from hilgw.endpoints.registry import endpoint_kinds
from hilgw.limits import MAX_POWER_KW, MAX_RUN_S, MAX_SPEED_RPM

#: what ``hilgw run`` runs with the internal controllers and no ``--scenario``: a tour
#: that shows modes and verdicts within a first minute (Table 2's start-up alone is longer)
DEFAULT_SCENARIO = "quick-tour"


def add_parser(subparsers: Any) -> None:
    parser: argparse.ArgumentParser = subparsers.add_parser(
        "run", help="run the bench in real time behind its fieldbus endpoints"
    )
    add_profile_argument(parser)
    parser.add_argument(
        "--duration",
        type=positive(MAX_RUN_S),
        default=None,
        metavar="S",
        help="stop after S seconds of bench time (default: run until stopped)",
    )
    parser.add_argument("--controller", choices=("internal", "external"), default="internal")
    parser.add_argument(
        "--scenario",
        default=None,
        help=f"scenario to run (default with the internal controller: {DEFAULT_SCENARIO}, "
        "a 50 s tour of Table-2 modes; table2-acceptance: the whole program, ~47 min)",
    )
    parser.add_argument(
        "--param", action="append", default=[], metavar="NAME=VALUE", help="scenario parameter"
    )
    parser.add_argument(
        "--out", type=Path, default=None, metavar="DIR", help="write the scenario's results here"
    )
    parser.add_argument("--junit", type=Path, default=None, metavar="FILE")
    parser.add_argument("--time-mode", choices=("realtime", "fast", "lockstep"), default=None)
    for kind in endpoint_kinds():  # each fieldbus adds its own options
        if kind.add_options is not None:
            kind.add_options(parser)
    parser.add_argument(
        "--bench-id",
        type=bench_id,
        default=None,
        help="the bench's id in Zenoh keys (default: the profile's; two benches, two ids)",
    )
    parser.add_argument(
        "--rt-priority",
        type=integer(1, 99),
        default=None,
        metavar="N",
        help="run the 1 kHz cycle under SCHED_FIFO priority N (1..99; needs root, "
        "CAP_SYS_NICE or LimitRTPRIO; default: the profile's, normal scheduling)",
    )
    parser.add_argument(
        "--cycle-cpu",
        type=integer(0),
        default=None,
        metavar="N",
        help="run the cycle thread alone on CPU N and the gateway's other threads and "
        "server processes on the other CPUs (default: the profile's, no placement)",
    )
    parser.add_argument(
        "--start-speed-rpm",
        type=positive(MAX_SPEED_RPM),
        default=None,
        help="start in the static mode at this speed (with --start-power-kw); the internal "
        "controllers then hold that point instead of running --scenario (with --controller "
        "external: until the controller's first heartbeat)",
    )
    parser.add_argument("--start-power-kw", type=positive(MAX_POWER_KW), default=None)
    add_record_arguments(parser)
    parser.add_argument(
        "--record-format",
        choices=("tdms", "mdf4", "both"),
        default="tdms",
        help="the measurement file of --record: run.tdms (NI), run.mf4 (ASAM MDF4 with the "
        "CAN frames as bus logging, for asammdf, CANape, CANoe) or both",
    )
    add_ambient_argument(parser)
    add_catalog_argument(parser)
    parser.add_argument(
        "--ui",
        action="store_true",
        help="start the web operator station (hilgw ui) beside the gateway and print its URL",
    )
    parser.add_argument(
        "--ui-listen",
        default="127.0.0.1:8050",
        metavar="HOST:PORT",
        help="the operator station's address with --ui (default 127.0.0.1:8050)",
    )
    parser.add_argument("--quiet", action="store_true", help="no live status line")
    parser.add_argument(
        "--status-json",
        type=Path,
        default=None,
        metavar="FILE",
        help="write the final status, timing, counters and events as JSON",
    )
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from hilgw.cli.simulate import check_result_paths, parse_parameters
    from hilgw.files import check_output_file
    from hilgw.launch import LaunchOptions, endpoint_option_names, launch

    check_result_paths(args.out, args.junit, args.record)
    if args.status_json is not None:
        check_output_file(args.status_json, "--status-json")
    scenario = args.scenario
    if scenario is None and args.controller == "internal":
        scenario = DEFAULT_SCENARIO
    parameters = parse_parameters(args.param)
    _check_files(args, scenario, parameters)
    logging.basicConfig(level=logging.INFO, format="hilgw run: %(message)s")
    options = LaunchOptions(
        controller=args.controller,
        time_mode=args.time_mode,
        realtime_priority=args.rt_priority,
        cycle_cpu=args.cycle_cpu,
        bench_id=args.bench_id,
        scenario=scenario,
        scenario_parameters=parameters,
        ambient_c=args.ambient_c,
        start_speed_rpm=args.start_speed_rpm,
        start_power_kw=args.start_power_kw,
        record_dir=args.record,
        record_rotate_s=args.record_rotate_s,
        record_rotate_mb=args.record_rotate_mb,
        # the rows feed run.csv, the summary and the plot of --out only; a live run may
        # last all night, so it keeps the newest hour of them at most (and none otherwise)
        max_rows=LIVE_ROWS if args.out is not None else 0,
        endpoint_options={
            name: getattr(args, name)
            for name in endpoint_option_names()
            if getattr(args, name, None) is not None
        },
    )
    if args.record is not None and args.record_format != "tdms":
        _check_mdf4()
    gateway = launch(args.profile, options)
    if args.record is not None and args.record_format != "tdms":
        from hilgw.recording.endpoint import set_record_format

        set_record_format(gateway, args.record_format)
    interactive = sys.stderr.isatty()
    if not args.quiet:

        def show(status: Any) -> None:
            line = status.line()
            sys.stderr.write(f"\r{line}" if interactive else f"{line}\n")
            sys.stderr.flush()

        gateway.on_status = show
    station = _start_station(gateway, args.ui_listen) if args.ui else None
    registration = _register(gateway, args, scenario, parameters)
    try:
        final = gateway.run(args.duration, handle_signals=True)
    except BaseException as exc:
        registration.failed(exc, gateway.clock.bench_time_s)
        raise
    finally:
        if station is not None:
            station.terminate()
            station.wait(10)
    if interactive and not args.quiet:
        sys.stderr.write("\n")
    health = gateway.health()
    stats = health["timing"]
    print(final.line())
    print("timing: " + ", ".join(f"{k}={_number(v)}" for k, v in stats.items()))
    endpoint_stats = {e.kind: e.stats() for e in gateway.endpoints}
    for kind, counters in endpoint_stats.items():
        print(f"{kind}: " + ", ".join(f"{k}={v}" for k, v in sorted(counters.items())))
    events = gateway.event_log  # the newest ones: the log is a bounded, rate-limited ring
    for event in events:
        if event.kind != "mode":
            print(f"event: {event.t_s:.3f} s {event.kind}: {event.text}")
    if health["event_log"]["suppressed"] or health["event_log"]["evicted"]:
        counts = health["event_log"]
        print(
            f"events: {counts['total']} logged, {counts['suppressed']} suppressed by the rate "
            f"limit, {counts['evicted']} fell out of the log"
        )
    code = _scenario_results(gateway, args, registration, final, stats)
    if args.status_json is not None:
        record = {
            "status": asdict(final),
            "timing": stats,
            # the lateness histogram itself, so runs can be pooled (benchmarks/ui.py)
            "lateness_histogram": gateway.clock.stats.histogram(),
            "drift_s": gateway.drift_s(),
            "governor_mode": gateway.bench.governor.mode,
            "dyno_mode": gateway.bench.dyno.mode,
            "endpoints": endpoint_stats,
            "events": [asdict(event) for event in events],
            "event_log": health["event_log"],
            "acquisition": health["acquisition"],
            "active_faults": dict(gateway.active_faults),
            "audit": health["audit"],
        }
        args.status_json.write_text(json.dumps(record, indent=2) + "\n", encoding="utf-8")
    return code


def _start_station(gateway: Any, listen: str) -> Any:
    """``hilgw ui`` in its own process, a Zenoh peer of this gateway (never on its cycle)."""
    import subprocess

    from hilgw.errors import ConfigError

    zenoh = next((e for e in gateway.endpoints if e.kind == "zenoh"), None)
    if zenoh is None or not zenoh.params.listen:
        raise ConfigError("--ui needs the Zenoh endpoint listening (not --zenoh-listen off)")
    command = [sys.executable, "-m", "hilgw.cli", "ui", "--listen", listen, "--nice", "10"]
    for endpoint in zenoh.params.listen:
        command += ["--connect", endpoint]
    station = subprocess.Popen(command, start_new_session=True)
    print(f"operator station: http://{listen}/ (hilgw ui, pid {station.pid})", flush=True)
    return station


#: the newest rows a live run keeps for --out: one hour at the 0.1 s save step
LIVE_ROWS = 36_000


def _number(value: int | float | None) -> str:
    """Counts as integers, durations to the microsecond (None: no cycle ran)."""
    if value is None:
        return "n/a"
    return str(value) if isinstance(value, int) else f"{value:.3f}"


def _check_files(
    args: argparse.Namespace, scenario: str | None, parameters: dict[str, Any]
) -> None:
    """Load the profile and the scenario once before anything starts: a bad file is then
    one error line, not an error after the CAN bus and the servers came up (the gateway
    loads the scenario last, after its endpoints, to check its bus faults against them)."""
    from hilgw.scenarios.loader import load_scenario
    from hilgw.validation import check_profile

    check_profile(args.profile, "run")  # the pass ``profile check`` runs, for a live run
    if scenario is not None and args.start_speed_rpm is None:
        load_scenario(scenario, ambient_c=args.ambient_c, parameters=parameters)


def _register(
    gateway: Any, args: argparse.Namespace, scenario: str | None, parameters: dict[str, Any]
) -> Any:
    """Register the run in the catalog (state running, with its pid and host)."""
    from hilgw.catalog.register import Registration, catalog_url, run_start

    registration = Registration(catalog_url(args.catalog), "run")
    registration.start(
        run_start(
            command="run",
            profile=gateway.profile,
            bench_id=args.bench_id,
            scenario=None if args.start_speed_rpm is not None else scenario,
            parameters=parameters,
            ambient_c=gateway.bench.ambient.temperature_c,
            controller=args.controller,
            transports=tuple(e.kind for e in gateway.endpoints),
            folders=(args.out, args.record, None if args.junit is None else args.junit.parent),
        )
    )
    return registration


def _scenario_results(
    gateway: Any, args: argparse.Namespace, registration: Any, final: Any, timing: Any
) -> int:
    """Judge the scenario (if one ran), write its results and complete the catalog's
    entry; 1 when an assertion failed."""
    from hilgw.catalog.register import run_end
    from hilgw.scenarios.driver import ScenarioDriver

    driver = gateway.program
    if not isinstance(driver, ScenarioDriver):
        stopped = gateway.stop_event.is_set()  # a signal, not the end of --duration
        registration.finish(run_end(final, None, ended_early=stopped, timing=timing))
        return 0
    from hilgw.cli.simulate import print_failures, write_results
    from hilgw.scenarios.runner import result_of

    ended_early = not driver.done  # --duration, Ctrl-C or SIGTERM came first
    if ended_early:
        driver.stop(gateway.clock.bench_time_s)
    result = result_of(driver)
    passed = sum(a.passed for a in result.assertions)
    print(
        f"scenario {result.scenario.name}: {passed} of {len(result.assertions)} assertions passed"
    )
    print_failures(result)
    if ended_early:
        print(_how_far(driver, args.scenario or DEFAULT_SCENARIO))
    if args.out is not None or args.junit is not None:
        out = args.out or args.junit.parent
        write_results(result, out, junit=args.junit, plot=args.out is not None)
        print(f"wrote the scenario's results to {out}")
        if result.record.rows_dropped:
            print(
                f"run.csv holds the newest {len(result.record.rows)} rows: "
                f"{result.record.rows_dropped} older ones fell out (a live run keeps "
                f"{LIVE_ROWS} at most)"
            )
    registration.finish(run_end(final, result, ended_early=ended_early, timing=timing))
    return 1 if result.failures else 0


def _how_far(driver: Any, scenario: str) -> str:
    """What share of the scenario ran before the run ended, and what did not run: the
    NOT FINISHED line names the step it ended in, but a user whose first run ends with
    "0 of 0 assertions passed" needs to hear that the verdicts were still to come, how
    many, and how to get them."""
    from hilgw.scenarios.runner import planned_assertions

    steps = driver.scenario.steps
    planned_s = driver.scenario.duration_s
    ran_s = driver.record.end_s  # the row its stop saved (a live run may keep none)
    current = driver.index  # the step it ended in (0-based), -1 before the first
    not_reached = steps[current + 1 :]
    # the unopened ones of the step it ended in, and every one of the steps after it
    missed = len(driver.not_reached) + sum(planned_assertions(step) for step in not_reached)
    share = 100.0 * ran_s / planned_s if planned_s > 0 else 100.0
    cut = f", step {current + 1} '{steps[current].name}' cut short" if current >= 0 else ""
    left = f"{len(not_reached)} step{'s' if len(not_reached) != 1 else ''}"
    return (
        f"scenario progress: {ran_s:.1f} s of the {planned_s:g} s planned ({share:.0f} %); "
        f"{max(current, 0)} of {len(steps)} steps complete{cut}, {left} ({missed} "
        f"assertions) not reached; to run all of it: without --duration (the run ends with "
        f"the scenario), or offline in seconds: hilgw simulate --scenario {scenario} --out DIR"
    )


def _check_mdf4() -> None:
    """MDF4 needs asammdf, an optional extra: said before the bench starts, not after.

    (Optional because python-can imports asammdf whenever it is installed, which adds
    about a second to the start of every process that uses CAN.)
    """
    from hilgw.errors import ConfigError

    try:
        import asammdf  # noqa: F401
    except ImportError:
        raise ConfigError(
            "MDF4 recording needs asammdf: pip install 'hilgw[mdf4]'", field="--record-format"
        ) from None
