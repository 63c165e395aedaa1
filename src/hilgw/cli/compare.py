"""``hilgw compare``: the adequacy check of a model run against a measured run (paper §5).

Reads two CSVs in the ``run.csv`` layout (a header row of column names, one row per
sample, a time column), interpolates the simulated series onto the measured time stamps
over the span both cover, and prints per channel Theil's uncertainty coefficient C_T of
eq. 9 in percent (the paper's Table 3), its bias/variance/covariance proportions, and
Theil's C_T and the RMSE on the deviations from the operating point (see
:mod:`hilgw.analysis.adequacy` for why both are reported). Exit 0; invalid input exits 2.
"""

from __future__ import annotations

import argparse
import json
import math
from array import array
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from hilgw.catalog.register import add_catalog_argument
from hilgw.cli.common import number

if TYPE_CHECKING:
    import numpy as np
    from numpy.typing import NDArray

    from hilgw.analysis.adequacy import ChannelAdequacy

#: the paper's Table 3 channels, compared by default when both files have them
TABLE3_CHANNELS = ("n_t_rpm", "n_fr_rpm", "g_f_kg_s")
#: column-name suffix -> unit, longest first (the run.csv naming convention)
UNIT_SUFFIXES = (
    ("_kg_s", "kg/s"),
    ("_rpm", "rpm"),
    ("_knm", "kN·m"),
    ("_kpa", "kPa"),
    ("_deg", "deg"),
    ("_kw", "kW"),
    ("_kn", "kN"),
    ("_m3", "m³"),
    ("_c", "°C"),
    ("_s", "s"),
)


def add_parser(subparsers: Any) -> None:
    parser: argparse.ArgumentParser = subparsers.add_parser(
        "compare",
        help="adequacy check: Theil's coefficient (paper eq. 9) of a model run against a "
        "measured run",
    )
    parser.add_argument("measured", type=Path, metavar="MEASURED.csv")
    parser.add_argument("simulated", type=Path, metavar="SIMULATED.csv")
    parser.add_argument(
        "--channels",
        default=None,
        metavar="A,B,...",
        help="columns to compare (default: those of n_t_rpm, n_fr_rpm, g_f_kg_s both files "
        "have, else every numeric column they share)",
    )
    parser.add_argument("--time-column", default="time_s", metavar="NAME")
    parser.add_argument(
        "--operating-point-s",
        type=number(0.0),
        default=0.0,
        metavar="S",
        help="operating point = mean of the measured channel over the first S seconds of "
        "the overlap (default 0: its first sample)",
    )
    parser.add_argument("--plot", type=Path, default=None, metavar="FILE.png")
    parser.add_argument("--json", type=Path, default=None, metavar="FILE")
    add_catalog_argument(parser)
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from hilgw.errors import ConfigError
    from hilgw.files import check_output_file

    for option, path in (("--json", args.json), ("--plot", args.plot)):
        if path is not None:
            check_output_file(path, option)
    channels = None
    if args.channels is not None:
        channels = [name.strip() for name in args.channels.split(",") if name.strip()]
        if not channels:
            raise ConfigError("names no column", source="--channels")
    comparison = compare_files(
        args.measured,
        args.simulated,
        channels=channels,
        time_column=args.time_column,
        operating_point_s=args.operating_point_s,
    )
    print_table(comparison)
    _register(comparison, args.catalog)
    if args.json is not None:
        args.json.write_text(json.dumps(comparison_json(comparison), indent=2) + "\n")
        print(f"wrote {args.json}")
    if args.plot is not None:
        from hilgw.results.compare_plot import write_compare_plot

        write_compare_plot(
            args.plot,
            comparison.time_s,
            {r.channel: comparison.series[r.channel] for r in comparison.results},
            results=comparison.results,
            units={r.channel: unit_of(r.channel) for r in comparison.results},
        )
        print(f"wrote {args.plot}")
    return 0


def _register(comparison: Comparison, catalog: str | None) -> None:
    """Attach the Theil results to the catalogued runs whose folder holds either CSV."""
    from hilgw.catalog.register import register_comparison

    data = comparison_json(comparison)
    for run_id in register_comparison(catalog, comparison.measured, comparison.simulated, data):
        print(f"registered the comparison with run {run_id[:12]}")


@dataclass(frozen=True)
class CsvSeries:
    """The columns of one CSV: numeric ones as arrays, and the names of the others."""

    path: Path
    columns: dict[str, NDArray[np.float64]]
    non_numeric: tuple[str, ...]
    rows: int = 0


@dataclass(frozen=True)
class Comparison:
    """A measured/simulated comparison: the aligned samples and each channel's figures."""

    measured: Path
    simulated: Path
    time_column: str
    overlap_s: tuple[float, float]
    time_s: NDArray[np.float64]  # measured time stamps inside the overlap
    series: dict[str, tuple[NDArray[np.float64], NDArray[np.float64]]]  # measured, simulated
    results: list[ChannelAdequacy]


def read_series_csv(path: Path) -> CsvSeries:
    """A ``run.csv``-style file; empty cells and ``nan`` read as NaN; a column with any
    other non-number is non-numeric; infinities are refused. Raises :class:`ConfigError`
    naming the file (and the line and column of a bad value).

    Read with :func:`hilgw.files.csv_rows` (size-capped, UTF-8, streamed) into one
    ``array('d')`` per column, so a large record costs 8 bytes a value.
    """
    import numpy as np

    from hilgw.errors import ConfigError
    from hilgw.files import csv_rows

    source = str(path)
    rows = csv_rows(path, "CSV record")
    first = next(rows, None)
    if first is None:
        raise ConfigError("empty file, expected a header row of column names", source=source)
    header = [name.strip() for name in first[1]]
    duplicates = sorted({name for name in header if header.count(name) > 1})
    if duplicates:
        raise ConfigError("duplicate column", source=source, field=",".join(duplicates))
    values: list[array[float] | None] = [array("d") for _ in header]
    n_rows = 0
    for line, row in rows:
        if len(row) != len(header):
            raise ConfigError(
                f"line {line} has {len(row)} fields, the header {len(header)}", source=source
            )
        n_rows += 1
        for index, text in enumerate(row):
            column = values[index]
            if column is None:
                continue
            text = text.strip()
            try:
                value = float(text) if text else math.nan
            except ValueError:
                values[index] = None  # a non-numeric column (a step name, a mode)
                continue
            if math.isinf(value):
                raise ConfigError(
                    f"line {line}: '{text}' is not finite", source=source, field=header[index]
                )
            column.append(value)
    columns: dict[str, NDArray[np.float64]] = {}
    non_numeric: list[str] = []
    for name, column in zip(header, values, strict=True):
        if column is None:
            non_numeric.append(name)
        else:
            columns[name] = np.frombuffer(column, dtype=np.float64).copy()
    return CsvSeries(path=path, columns=columns, non_numeric=tuple(non_numeric), rows=n_rows)


def compare_files(
    measured: Path,
    simulated: Path,
    *,
    channels: list[str] | None = None,
    time_column: str = "time_s",
    operating_point_s: float = 0.0,
) -> Comparison:
    """Read both files, align the simulated onto the measured times and assess each channel."""
    return compare_series(
        read_series_csv(measured),
        read_series_csv(simulated),
        channels=channels,
        time_column=time_column,
        operating_point_s=operating_point_s,
    )


def compare_series(
    measured: CsvSeries,
    simulated: CsvSeries,
    *,
    channels: list[str] | None = None,
    time_column: str = "time_s",
    operating_point_s: float = 0.0,
) -> Comparison:
    """The comparison of two read files (see :func:`compare_files`)."""
    import numpy as np

    from hilgw.analysis.adequacy import (
        AdequacyInputError,
        assess_channel,
        overlap_s,
        resample_onto,
    )
    from hilgw.errors import ConfigError

    t_meas = _times(measured, time_column)
    t_sim = _times(simulated, time_column)
    span = overlap_s(t_meas, t_sim)
    if span is None:
        raise ConfigError(
            f"no time overlap: {measured.path} covers {_span_text(t_meas)}, "
            f"{simulated.path} covers {_span_text(t_sim)}",
            source=f"{measured.path}, {simulated.path}",
            field=time_column,
        )
    names = channels if channels is not None else default_channels(measured, simulated, time_column)
    if not names:
        raise ConfigError(
            "the files share no numeric column besides the time",
            source=f"{measured.path}, {simulated.path}",
        )
    inside = (t_meas >= span[0]) & (t_meas <= span[1])
    time_s = t_meas[inside]
    series: dict[str, tuple[NDArray[np.float64], NDArray[np.float64]]] = {}
    results = []
    for name in names:
        m = _column(measured, name)[inside]
        try:
            s = resample_onto(time_s, t_sim, _column(simulated, name))
        except AdequacyInputError as exc:
            raise ConfigError(str(exc), source=str(simulated.path), field=time_column) from exc
        pairs = int(np.count_nonzero(~np.isnan(m) & ~np.isnan(s)))
        if pairs < 2:
            raise ConfigError(
                f"{pairs} sample pair(s) without NaN in the overlap: too few to compare",
                source=f"{measured.path}, {simulated.path}",
                field=name,
            )
        point = None
        if operating_point_s > 0.0:
            head = m[(time_s <= time_s[0] + operating_point_s) & ~np.isnan(m) & ~np.isnan(s)]
            point = float(np.mean(head)) if head.size else None
        try:
            results.append(assess_channel(name, m, s, operating_point=point))
        except AdequacyInputError as exc:
            raise ConfigError(
                str(exc), source=f"{measured.path}, {simulated.path}", field=name
            ) from exc
        series[name] = (m, s)
    return Comparison(
        measured=measured.path,
        simulated=simulated.path,
        time_column=time_column,
        overlap_s=span,
        time_s=time_s,
        series=series,
        results=results,
    )


def default_channels(measured: CsvSeries, simulated: CsvSeries, time_column: str) -> list[str]:
    """The Table-3 channels both files have, else every numeric column they share.

    A Table-3 column that is not numeric in one file stays in (and fails with its name)
    rather than silently dropping out of the check.
    """
    present = [(*s.columns, *s.non_numeric) for s in (measured, simulated)]
    table3 = [name for name in TABLE3_CHANNELS if all(name in names for names in present)]
    shared = [n for n in measured.columns if n in simulated.columns and n != time_column]
    return table3 or shared


def unit_of(column: str) -> str:
    """The unit a ``run.csv`` column name ends in, or '' when it names none."""
    for suffix, unit in UNIT_SUFFIXES:
        if column.endswith(suffix):
            return unit
    return ""


def print_table(comparison: Comparison) -> None:
    """Table 3 of the paper, widened: C_T in %, Theil's proportions and the deviation figures."""
    start, stop = comparison.overlap_s
    print(
        f"{comparison.simulated} against {comparison.measured}: "
        f"{start:g}-{stop:g} s, {comparison.time_s.size} measured samples"
    )
    print(
        f"{'channel':18s} {'C_T %':>8s} {'U^M':>6s} {'U^S':>6s} {'U^C':>6s} "
        f"{'RMSE dev':>16s} {'C_T dev %':>9s} {'n':>7s}"
    )
    for r in comparison.results:
        rmse = f"{r.deviation_rmse:.4g} {unit_of(r.channel)}".strip()
        print(
            f"{r.channel:18s} {100.0 * r.theil_u:8.3f} {_fraction(r.bias_proportion)} "
            f"{_fraction(r.variance_proportion)} {_fraction(r.covariance_proportion)} "
            f"{rmse:>16s} {100.0 * r.deviation_theil_u:9.2f} {r.n_samples:7d}"
        )
    print(
        "C_T: Theil's coefficient (paper eq. 9) on the levels; U^M/U^S/U^C: bias/variance/"
        "covariance shares of the MSE; dev: on the deviations from the operating point"
    )


def comparison_json(comparison: Comparison) -> dict[str, Any]:
    """The comparison as JSON-ready data; undefined figures (NaN) become null."""
    from hilgw.results.json_values import without_nan

    return {
        "measured": str(comparison.measured),
        "simulated": str(comparison.simulated),
        "time_column": comparison.time_column,
        "overlap_s": list(comparison.overlap_s),
        "samples": int(comparison.time_s.size),
        "channels": [
            {
                **{k: without_nan(v) for k, v in asdict(r).items()},
                "unit": unit_of(r.channel),
                "theil_u_pct": without_nan(100.0 * r.theil_u),
                "deviation_theil_u_pct": without_nan(100.0 * r.deviation_theil_u),
            }
            for r in comparison.results
        ],
    }


def _column(series: CsvSeries, name: str) -> NDArray[np.float64]:
    from hilgw.errors import ConfigError

    if name in series.columns:
        return series.columns[name]
    if name in series.non_numeric:
        raise ConfigError("column is not numeric", source=str(series.path), field=name)
    known = ", ".join(list(series.columns)[:12])
    more = ", ..." if len(series.columns) > 12 else ""
    raise ConfigError(
        f"no such column (the file has: {known}{more})", source=str(series.path), field=name
    )


def _times(series: CsvSeries, name: str) -> NDArray[np.float64]:
    """The time column: at least two samples, every one stamped, strictly rising (the
    resampling and the overlap mean nothing otherwise)."""
    import numpy as np

    from hilgw.errors import ConfigError

    time_s = _column(series, name)
    source = str(series.path)
    if time_s.size < 2:
        raise ConfigError(
            f"{time_s.size} sample(s): a comparison needs at least two", source=source, field=name
        )
    missing = np.flatnonzero(np.isnan(time_s))
    if missing.size:
        raise ConfigError(
            f"sample {missing[0] + 1} (after the header) has no time stamp",
            source=source,
            field=name,
        )
    falling = np.flatnonzero(np.diff(time_s) <= 0.0)
    if falling.size:
        k = int(falling[0])
        raise ConfigError(
            f"time stamps must rise: sample {k + 2} ({time_s[k + 1]:g} s) follows {time_s[k]:g} s",
            source=source,
            field=name,
        )
    return time_s


def _span_text(time_s: NDArray[np.float64]) -> str:
    import numpy as np

    if np.isnan(time_s).all():
        return "no time stamps"
    return f"{float(np.nanmin(time_s)):g}-{float(np.nanmax(time_s)):g} s"


def _fraction(value: float) -> str:
    return f"{'-':>6s}" if math.isnan(value) else f"{value:6.3f}"
