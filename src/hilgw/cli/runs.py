"""``hilgw runs``: the run catalog (issue 20): list, show, compare and export runs.

Every ``hilgw run`` and ``hilgw simulate`` registers itself in the catalog (``--catalog``,
else ``$HILGW_CATALOG``, else ``$XDG_DATA_HOME/hilgw/runs.sqlite``); these subcommands
read it. RUN is a run's id or a unique start of it (as ``list`` shows it). A run still
marked running whose process is gone is shown as "ended without stop", with the files
found in its folders now.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import shutil
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from hilgw.catalog.register import add_catalog_argument

if TYPE_CHECKING:
    from hilgw.catalog.records import RunRecord, RunSummary
    from hilgw.catalog.store import Catalog

#: how many characters of an id ``list`` shows (any unique start is accepted)
SHORT_ID = 12


def add_parser(subparsers: Any) -> None:
    parser: argparse.ArgumentParser = subparsers.add_parser(
        "runs", help="the run catalog: list, show, compare and export registered runs"
    )
    commands = parser.add_subparsers(dest="runs_command", required=True, metavar="SUBCOMMAND")
    listing = commands.add_parser("list", help="the registered runs, newest first, filtered")
    add_catalog_argument(listing)
    listing.add_argument("--bench", default=None, metavar="ID", help="this bench id only")
    listing.add_argument("--scenario", default=None, metavar="NAME")
    listing.add_argument("--verdict", choices=("passed", "failed"), default=None)
    listing.add_argument("--ambient-min", type=_number, default=None, metavar="T_C")
    listing.add_argument("--ambient-max", type=_number, default=None, metavar="T_C")
    listing.add_argument(
        "--since", type=_date, default=None, metavar="DATE", help="started on or after (ISO)"
    )
    listing.add_argument(
        "--until", type=_date, default=None, metavar="DATE", help="started before (ISO)"
    )
    listing.add_argument("--limit", type=int, default=None, metavar="N")
    listing.add_argument("--json", action="store_true", help="a JSON list of runs with ids")
    listing.set_defaults(run=run_list)
    show = commands.add_parser("show", help="one run: verdicts, modes, timing, files")
    add_catalog_argument(show)
    show.add_argument("id", metavar="RUN")
    show.add_argument("--json", action="store_true", help="the whole record as JSON")
    show.set_defaults(run=run_show)
    compare = commands.add_parser("compare", help="two runs side by side")
    add_catalog_argument(compare)
    compare.add_argument("first", metavar="RUN")
    compare.add_argument("second", metavar="RUN")
    compare.add_argument("--json", action="store_true")
    compare.set_defaults(run=run_compare)
    export = commands.add_parser("export", help="a run's record as JSON (and its files)")
    add_catalog_argument(export)
    export.add_argument("id", metavar="RUN")
    export.add_argument("-o", "--output", type=Path, default=None, metavar="FILE")
    export.add_argument("--files", type=Path, default=None, metavar="DIR")
    export.set_defaults(run=run_export)


def _number(text: str) -> float:
    from hilgw.cli.common import number

    return number(-273.15, 1000.0)(text)


def _date(text: str) -> float:
    """An ISO date or date-time (local time when it names no zone) as UNIX seconds."""
    try:
        moment = dt.datetime.fromisoformat(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an ISO date (2026-12-17)") from None
    return moment.timestamp()


def _open(args: argparse.Namespace) -> Catalog:
    from hilgw.catalog.register import catalog_url, shown_url
    from hilgw.catalog.store import Catalog
    from hilgw.errors import ConfigError

    url = catalog_url(args.catalog)
    if url is None:
        raise ConfigError("the catalog is off (none): nothing to read", source="--catalog")
    try:
        return Catalog(url)
    except ConfigError:
        raise
    except Exception as exc:  # the driver's own errors: one line naming the catalog
        raise ConfigError(str(exc).splitlines()[0], source=shown_url(url)) from None


def run_list(args: argparse.Namespace) -> int:
    from hilgw.catalog.records import RunQuery

    query = RunQuery(
        bench=args.bench,
        scenario=args.scenario,
        passed=None if args.verdict is None else args.verdict == "passed",
        ambient_min_c=args.ambient_min,
        ambient_max_c=args.ambient_max,
        since_wall_s=args.since,
        until_wall_s=args.until,
        limit=args.limit,
    )
    with _open(args) as catalog:
        runs = catalog.runs(query)
    if args.json:
        print(json.dumps([run.as_json() for run in runs], indent=2))
        return 0
    print(
        f"{'id':{SHORT_ID}s}  {'started':19s}  {'bench':12s} {'scenario':22s} "
        f"{'ambient':>8s}  {'verdict':8s} status"
    )
    for run in runs:
        print(_row(run))
    print(f"{len(runs)} run{'s' if len(runs) != 1 else ''}")
    return 0


def _row(run: RunSummary) -> str:
    ambient = "" if run.ambient_c is None else f"{run.ambient_c:g} °C"
    return (
        f"{run.id[:SHORT_ID]}  {_when(run.started_wall_s)}  {run.bench_id:12s} "
        f"{(run.scenario or '-'):22s} {ambient:>8s}  {_verdict(run):8s} {run.status}"
    )


def _when(wall_s: float | None) -> str:
    if wall_s is None:
        return "-"
    return dt.datetime.fromtimestamp(wall_s).strftime("%Y-%m-%d %H:%M:%S")


def _verdict(run: RunSummary) -> str:
    if run.passed is None:
        return "-"
    failed = f" ({run.failed_assertions}/{run.assertions})" if run.failed_assertions else ""
    return ("passed" if run.passed else "FAILED") + failed


def run_show(args: argparse.Namespace) -> int:
    with _open(args) as catalog:
        record = catalog.get(args.id)
    if args.json:
        print(json.dumps(record.as_json(), indent=2))
        return 0
    for line in _show_lines(record):
        print(line)
    return 0


def _show_lines(record: RunRecord) -> list[str]:
    run = record.summary
    lines = [
        f"run {run.id} ({run.command}): {run.status}"
        + (f", {record.end_detail}" if record.end_detail else ""),
        f"bench {run.bench_id} ({run.bench_name}), profile {record.profile_hash[:16]}",
        f"scenario {run.scenario or '-'} {json.dumps(record.parameters)}, ambient "
        + ("-" if run.ambient_c is None else f"{run.ambient_c:g} °C"),
        f"controller {run.controller}"
        + (f" over {', '.join(record.transports)}" if record.transports else ""),
        f"host {record.host}, pid {record.pid}",
        f"started {_when(run.started_wall_s)}, ended {_when(run.ended_wall_s)}; bench time "
        f"{record.bench_start_s:.1f} to "
        + ("-" if record.bench_end_s is None else f"{record.bench_end_s:.1f} s"),
        f"verdict {_verdict(run)}",
    ]
    for verdict in record.verdicts:
        mark = "pass" if verdict.passed else "FAIL"
        lines.append(f"  {mark} {verdict.step}: {verdict.name}: {verdict.message}")
    checked = [mode for mode in record.modes if mode.checked]
    if checked:
        lines.append("modes:")
        lines += [f"  {'pass' if m.passed else 'FAIL'} {m.name}" for m in checked]
    if record.timing:
        lines.append("timing: " + ", ".join(f"{k}={v}" for k, v in record.timing.items()))
    for comparison in record.comparisons:
        lines.append(f"compare ({comparison.role}) {comparison.measured} / {comparison.simulated}")
        for c in comparison.channels:
            lines.append(f"  {c.channel}: C_T {_pct(c.theil_u_pct)}")
    lines.append(f"files ({len(record.files)}):")
    lines += [f"  {f.path} ({f.bytes} bytes)" for f in record.files]
    return lines


def _pct(value: float | None) -> str:
    return "n/a" if value is None else f"{value:.3f} %"


def run_compare(args: argparse.Namespace) -> int:
    with _open(args) as catalog:
        first, second = catalog.get(args.first), catalog.get(args.second)
    if args.json:
        print(json.dumps([first.as_json(), second.as_json()], indent=2))
        return 0
    width = 30
    a, b = first.summary, second.summary

    def row(label: str, left: str, right: str) -> None:
        mark = " " if left == right else "*"
        print(f"{mark} {label:24s} {left:{width}s} {right:{width}s}")

    row("run", a.id[:SHORT_ID], b.id[:SHORT_ID])
    row("bench", a.bench_id, b.bench_id)
    row("profile", first.profile_hash[:16], second.profile_hash[:16])
    row("scenario", a.scenario or "-", b.scenario or "-")
    row("ambient °C", _g(a.ambient_c), _g(b.ambient_c))
    row("status", a.status, b.status)
    row("verdict", _verdict(a), _verdict(b))
    verdicts_a = {(v.step, v.name): v.passed for v in first.verdicts}
    verdicts_b = {(v.step, v.name): v.passed for v in second.verdicts}
    for key in dict.fromkeys([*verdicts_a, *verdicts_b]):
        row(f"{key[0]}: {key[1]}"[:24], _pf(verdicts_a.get(key)), _pf(verdicts_b.get(key)))
    modes_a = {m.name: m for m in first.modes if m.checked}
    modes_b = {m.name: m for m in second.modes if m.checked}
    for name in dict.fromkeys([*modes_a, *modes_b]):
        row(
            f"mode {name}"[:24],
            _mode(modes_a.get(name)),
            _mode(modes_b.get(name)),
        )
    theil_a = {c.channel: c for comp in first.comparisons for c in comp.channels}
    theil_b = {c.channel: c for comp in second.comparisons for c in comp.channels}
    for channel in dict.fromkeys([*theil_a, *theil_b]):
        left, right = theil_a.get(channel), theil_b.get(channel)
        row(
            f"C_T {channel}",
            "-" if left is None else _pct(left.theil_u_pct),
            "-" if right is None else _pct(right.theil_u_pct),
        )
    return 0


def _g(value: float | None) -> str:
    return "-" if value is None else f"{value:g}"


def _pf(value: bool | None) -> str:
    return "-" if value is None else "pass" if value else "FAIL"


def _mode(mode: Any) -> str:
    """A mode's verdict with its settled speed and power means."""
    if mode is None:
        return "-"
    means = [
        mode.detail.get(key, {}).get("mean") for key in ("speed_rpm", "torque_knm", "power_kw")
    ]
    shown = " ".join("-" if v is None else f"{v:.1f}" for v in means)
    return f"{'pass' if mode.passed else 'FAIL'} {shown}"


def run_export(args: argparse.Namespace) -> int:
    from hilgw.errors import ConfigError
    from hilgw.files import check_output_dir, check_output_file

    if args.output is not None:
        check_output_file(args.output, "--output")
    if args.files is not None:
        check_output_dir(args.files, "--files")
    with _open(args) as catalog:
        record = catalog.get(args.id)
    text = json.dumps(record.as_json(), indent=2) + "\n"
    if args.output is None:
        sys.stdout.write(text)
    else:
        args.output.write_text(text, encoding="utf-8")
        print(f"wrote {args.output}", file=sys.stderr)
    if args.files is not None:
        args.files.mkdir(parents=True, exist_ok=True)
        copied = 0
        for entry in record.files:
            source = Path(entry.path)
            folder = next((Path(f) for f in record.folders if source.is_relative_to(f)), None)
            if folder is None or not source.is_file():
                continue
            target = args.files / folder.name / source.relative_to(folder)
            target.parent.mkdir(parents=True, exist_ok=True)
            try:
                shutil.copy2(source, target)
            except OSError as exc:
                raise ConfigError(f"cannot copy {source}: {exc}", source="--files") from None
            copied += 1
        print(f"copied {copied} files to {args.files}", file=sys.stderr)
    return 0
