"""The test protocol as a document: header, tables and signature block, as plain text.

Both renderers (:mod:`hilgw.results.protocol_pdf`, :mod:`hilgw.results.protocol_html`)
lay out this one model, so the PDF and the HTML say the same thing; the plots are drawn
from the run's columns by :mod:`hilgw.results.protocol_figures`.

The run folder does not record which profile ran, nor the engine's serial (the profile
schema has no field for one): the profile is the one ``hilgw protocol`` is given, and its
hash identifies exactly which settings that is; the serial is what ``--serial`` says.
"""

from __future__ import annotations

import datetime as dt
import math
import statistics
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from hilgw.profile.fingerprint import profile_hash
from hilgw.results.protocol_data import RunFolder
from hilgw.results.summary import QUANTITIES

if TYPE_CHECKING:
    from hilgw.profile.schema import Profile

#: the paper's Table 3 columns: run.csv channel -> heading
TABLE3 = (("n_t_rpm", "C_T(n_T) %"), ("n_fr_rpm", "C_T(n_FR) %"), ("g_f_kg_s", "C_T(G_F) %"))
QUANTITY_TEXT = {
    "speed_rpm": ("n_FR", "rpm"),
    "torque_knm": ("torque", "kN·m"),
    "power_kw": ("power", "kW"),
}
SIGNATURE_ROLES = ("Tested by", "Checked by", "Approved by")
#: at most this many timeline rows (a soak run logs thousands; report.json keeps them all)
MAX_EVENTS = 400


@dataclass(frozen=True)
class Table:
    """A titled table of text cells; ``note`` is printed under it."""

    title: str
    columns: tuple[str, ...]
    rows: tuple[tuple[str, ...], ...]
    note: str = ""


@dataclass(frozen=True)
class Window:
    """A step of the program as the plots need it (bench-time seconds)."""

    name: str
    start_s: float
    end_s: float
    checked_from_s: float
    speed_band_rpm: tuple[float, float] | None
    torque_band_knm: tuple[float, float] | None


@dataclass(frozen=True)
class Protocol:
    """Everything a protocol shows, ready to lay out."""

    title: str
    verdict: str
    header: tuple[tuple[str, str], ...]
    tables: tuple[Table, ...]
    signatures: tuple[str, ...]
    windows: tuple[Window, ...]
    run: RunFolder
    issued: dt.datetime = field(default_factory=lambda: dt.datetime.now(dt.UTC))

    def header_value(self, key: str) -> str:
        """The header's value for ``key`` ('' when it has none)."""
        return dict(self.header).get(key, "")


def build_protocol(
    run: RunFolder,
    profile: Profile,
    *,
    profile_source: str,
    operator: str,
    serial: str | None,
    version: str,
    started: dt.datetime | None = None,
) -> Protocol:
    """The protocol of ``run`` on the bench ``profile`` describes; ``started``: when the
    run began, where a catalog knows it (else report.json's time is shown)."""
    sha256 = profile_hash(profile.model_dump(mode="json"))
    when = (
        f"{started:%Y-%m-%d %H:%M} UTC (started, from the run catalog)"
        if started is not None
        else f"{run.finished:%Y-%m-%d %H:%M} UTC (report.json written)"
    )
    report = run.report
    verdict = "PASSED" if report.get("passed") else "FAILED"
    if report.get("aborted"):
        verdict += f" (not finished: {report['aborted']})"
    engine = profile.engine
    engine_text = f"{engine.model} model ({'eq. 7' if engine.model == 'bench' else 'eq. 8'})"
    header = (
        ("Bench", f"{profile.bench.name} ({profile.bench.id})"),
        (
            "Engine",
            f"{(profile.bench.description or profile.bench.name).rstrip('.')}; {engine_text}",
        ),
        ("Engine serial", serial or "not in the profile (the schema has no serial field)"),
        ("Test program", f"{report['scenario']}: {report.get('description') or ''}".rstrip(": ")),
        ("Date of the run", when),
        ("Ambient", _num(report.get("ambient_c"), "°C", ".1f")),
        ("Bench time", _num(report.get("simulated_s"), "s", ".1f")),
        ("Operator", operator or "not given"),
        ("Software", f"hilgw {version}"),
        ("Profile", f"{profile_source}, sha256 {sha256[:16]}"),
        ("Run folder", str(run.folder)),
        ("Result", verdict),
    )
    tables = [program_table(run), checks_table(report)]
    tables += [t for t in (faults_table(report), trips_table(report)) if t is not None]
    tables.append(events_table(report))
    if run.compare is not None:
        tables += theil_tables(run.compare)
    return Protocol(
        title=f"Test protocol: {report['scenario']}",
        verdict=verdict,
        header=header,
        tables=tuple(tables),
        signatures=SIGNATURE_ROLES,
        windows=tuple(_window(mode) for mode in run.summary["modes"]),
        run=run,
    )


def program_table(run: RunFolder) -> Table:
    """Per mode and checked quantity: setpoint, settled mean ± its standard deviation
    (from run.csv over the settled part the summary judged), band and verdict."""
    rows: list[tuple[str, ...]] = []
    for mode in run.summary["modes"]:
        name = str(mode.get("name", "?"))
        start = float(mode.get("checked_from_s", mode.get("start_s", 0.0)))
        end = float(mode.get("end_s", start))
        setpoint = _window_mean(run, "n_fr_set_rpm", start, end)
        setpoint_text = "—" if setpoint is None else f"{_fmt(setpoint)} rpm"
        quantities = [
            (label, column) for label, column in QUANTITIES if "band" in mode.get(label, {})
        ]
        if not quantities and not mode.get("at_most"):
            rows.append((name, "—", setpoint_text, "—", "—", "not judged (transition)"))
            continue
        first_row = len(rows)  # the mode is named on its first row only
        for label, column in quantities:
            stats = mode[label]
            what, unit = QUANTITY_TEXT[label]
            spread = _window_std(run, column, start, end)
            mean = (
                f"{_fmt(stats['mean'])} ± {_spread(spread)}"
                if spread is not None
                else _fmt(stats["mean"])
            )
            low, high = stats["band"]
            rows.append(
                (
                    name if len(rows) == first_row else "",
                    what,
                    setpoint_text if label == "speed_rpm" else "—",
                    f"{mean} {unit}",
                    f"{_fmt(low)} – {_fmt(high)} {unit}",
                    "pass" if stats.get("inside") else "FAIL",
                )
            )
        for limit in mode.get("at_most", []):
            rows.append(
                (
                    name if len(rows) == first_row else "",
                    str(limit["column"]),
                    "—",
                    f"max {_fmt(limit['max'])}",
                    f"≤ {_fmt(limit['at_most'])}",
                    "pass" if limit.get("inside") else "FAIL",
                )
            )
    return Table(
        "Test program",
        ("Mode", "Quantity", "Setpoint", "Settled mean ± σ", "Band", "Verdict"),
        tuple(rows),
        "Settled mean over the part of each mode the summary judges (after its settling); "
        "σ: standard deviation of the samples there (run.csv).",
    )


def checks_table(report: dict[str, Any]) -> Table:
    """Every assertion of the scenario with its verdict and reason."""
    rows = tuple(
        (
            str(a.get("step") or "scenario"),
            str(a.get("name", "")),
            "pass" if a.get("passed") else "FAIL",
            str(a.get("message", "")),
        )
        for a in report["assertions"]
    )
    return Table("Checks of the test program", ("Step", "Check", "Verdict", "Detail"), rows)


def faults_table(report: dict[str, Any]) -> Table | None:
    """The injected faults and their windows, or None when there were none."""
    faults = report.get("faults") or []
    if not faults:
        return None
    rows = tuple(
        (
            str(f.get("id", "")),
            f"{f.get('kind', '')} ({f.get('layer', '')})",
            str(f.get("target", "")),
            _num(f.get("start_s"), "s", ".2f"),
            "end of run" if f.get("end_s") is None else _num(f["end_s"], "s", ".2f"),
        )
        for f in faults
    )
    return Table("Injected faults", ("Fault", "Kind", "Target", "From", "To"), rows)


def trips_table(report: dict[str, Any]) -> Table | None:
    """The protection's actions (trips, shutdowns), or None when it did not act."""
    rows = tuple(
        (_num(e.get("t_s"), "s", ".2f"), str(e.get("text", "")))
        for e in report["timeline"]
        if e.get("kind") == "protection"
    )
    return Table("Trips and protection actions", ("Time", "What"), rows) if rows else None


def events_table(report: dict[str, Any]) -> Table:
    """The run's timeline: steps, mode changes, sequences, faults, trips."""
    timeline = report["timeline"]
    rows = tuple(
        (_num(e.get("t_s"), "s", ".2f"), str(e.get("kind", "")), str(e.get("text", "")))
        for e in timeline[:MAX_EVENTS]
    )
    note = (
        f"{len(timeline) - MAX_EVENTS} later events are in report.json."
        if len(timeline) > MAX_EVENTS
        else ""
    )
    return Table("Events", ("Time", "Kind", "What"), rows, note)


def theil_tables(compare: dict[str, Any]) -> list[Table]:
    """Table 3 of the paper (C_T in % per channel) and the decomposition behind it."""
    channels = {str(c.get("channel")): c for c in compare["channels"]}
    extra = [(name, f"C_T({name}) %") for name in channels if name not in dict(TABLE3)]
    heads = [(name, head) for name, head in TABLE3 if name in channels] + extra
    tested = f"{_short(compare.get('simulated'))} against {_short(compare.get('measured'))}"
    table3 = Table(
        "Theil's uncertainty coefficient (paper Table 3)",
        ("Tested model", *(head for _, head in heads)),
        ((tested, *(_fmt(channels[name].get("theil_u_pct"), ".3f") for name, _ in heads)),),
        f"Over {_num((compare.get('overlap_s') or [0, 0])[1], 's', '.1f')} of overlap, "
        f"{compare.get('samples', '?')} measured samples (eq. 9).",
    )
    rows = tuple(
        (
            name,
            _fmt(c.get("theil_u_pct"), ".3f"),
            _fmt(c.get("bias_proportion"), ".3f"),
            _fmt(c.get("variance_proportion"), ".3f"),
            _fmt(c.get("covariance_proportion"), ".3f"),
            f"{_fmt(c.get('deviation_rmse'))} {c.get('unit', '')}".strip(),
            _fmt(c.get("deviation_theil_u_pct"), ".2f"),
            str(c.get("n_samples", "")),
        )
        for name, c in channels.items()
    )
    detail = Table(
        "Theil's decomposition",
        ("Channel", "C_T %", "U^M", "U^S", "U^C", "RMSE dev", "C_T dev %", "n"),
        rows,
        "U^M/U^S/U^C: bias/variance/covariance shares of the MSE; dev: on the deviations "
        "from the operating point.",
    )
    return [table3, detail]


def _window(mode: dict[str, Any]) -> Window:
    def band(label: str) -> tuple[float, float] | None:
        values = mode.get(label, {}).get("band")
        return (float(values[0]), float(values[1])) if values else None

    start = float(mode.get("start_s", 0.0))
    return Window(
        name=str(mode.get("name", "?")),
        start_s=start,
        end_s=float(mode.get("end_s", start)),
        checked_from_s=float(mode.get("checked_from_s", start)),
        speed_band_rpm=band("speed_rpm"),
        torque_band_knm=band("torque_knm"),
    )


def _window_values(run: RunFolder, column: str, start_s: float, end_s: float) -> list[float]:
    values = run.columns.get(column)
    if values is None:
        return []
    time_s = run.columns["time_s"]
    inside = (time_s >= start_s) & (time_s < end_s)
    return [float(v) for v in values[inside] if math.isfinite(v)]


def _window_mean(run: RunFolder, column: str, start_s: float, end_s: float) -> float | None:
    values = _window_values(run, column, start_s, end_s)
    return statistics.fmean(values) if values else None


def _window_std(run: RunFolder, column: str, start_s: float, end_s: float) -> float | None:
    values = _window_values(run, column, start_s, end_s)
    return statistics.stdev(values) if len(values) > 1 else None


def _decimals(value: float) -> int:
    """Digits after the point a form shows: about 4 significant, none above 1000."""
    magnitude = abs(value)
    if magnitude >= 1000:
        return 0
    if magnitude >= 100:
        return 1
    if magnitude >= 1:
        return 2
    return 3


def _fmt(value: Any, spec: str = "") -> str:
    """A number in as many digits as a form needs, thousands apart."""
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "—"
    if not isinstance(value, int | float):
        return str(value)
    if spec:
        return format(value, spec)
    return f"{value:,.{_decimals(value)}f}"


def _spread(sigma: float) -> str:
    """A standard deviation in two significant digits, at most three decimals (a settled
    static mode's σ of 1e-10 is 0.000, not noise in exponent notation)."""
    if sigma <= 0.0 or not math.isfinite(sigma):
        return "0"
    decimals = min(3, max(0, 1 - math.floor(math.log10(sigma))))
    return f"{sigma:,.{decimals}f}"


def _short(path: Any) -> str:
    """A compared file as its folder and name: the form's column has no room for more."""
    parts = Path(str(path or "?")).parts
    return "/".join(parts[-2:])


def _num(value: Any, unit: str, spec: str) -> str:
    return "—" if value is None else f"{_fmt(value, spec)} {unit}"
