"""Records: a CSV of time series with one named column per quantity (units in the name).

The columns an input record may carry (aliases in brackets, our own ``run.csv`` names):

* ``time_s`` — sample times, strictly increasing;
* ``a_diz_deg`` — commanded gas-regulator angle A_DIZ (the model's input; a record
  without it drives the model with the measured position ``a_di_deg``);
* ``load_power_kw`` [``n_g_kw``] — load power N_G absorbed by the loading device;
* measured outputs, compared with the model where present: ``a_di_deg``, ``g_f_kg_s``,
  ``n_t_rpm``, ``n_fr_rpm``, ``n_e_kw``.

Records as benches write them (:func:`read_records`): a :class:`ColumnMap` (``--columns``
or a mapping file) names the record's own column for each canonical one, with its unit
(converted through the explicit table :data:`UNITS`); empty or NaN cells and time steps
over :data:`GAP_FACTOR` times the median are gaps, where a record is split into
segments (each simulated from its own start, never joined to the next).

Errors name the file and the column, so a user can fix the record.
"""

from __future__ import annotations

import csv
import math
from array import array
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from pydantic import Field

from hilgw.errors import ConfigError
from hilgw.files import csv_rows
from hilgw.schema import StrictModel

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

TIME = "time_s"
ANGLE = "a_diz_deg"
LOAD = "load_power_kw"
#: accepted other names of a column -> the canonical name
ALIASES = {"n_g_kw": LOAD}
#: measured outputs the model can be compared with
OUTPUTS = ("a_di_deg", "g_f_kg_s", "n_t_rpm", "n_fr_rpm", "n_e_kw")
POSITION = "a_di_deg"
#: every canonical column a record may carry
CANONICAL = (TIME, ANGLE, LOAD, *OUTPUTS)
#: a time step over this many median steps is a gap (rows missing)
GAP_FACTOR = 3.0
#: a segment shorter than this (samples) between gaps is left out: nothing to fit
MIN_SEGMENT_SAMPLES = 10

_SPEED = {"rpm": 1.0, "1/min": 1.0, "rps": 60.0, "1/s": 60.0, "hz": 60.0}
_FUEL = {"kg/s": 1.0, "g/s": 1e-3, "kg/h": 1.0 / 3600.0}
_POWER = {"kw": 1.0, "mw": 1000.0, "w": 1e-3}
_ANGLE = {"deg": 1.0, "rad": 180.0 / math.pi}
_TIME = {"s": 1.0, "ms": 1e-3}
#: accepted units (lower case) of each canonical column -> factor to the canonical unit
UNITS: dict[str, dict[str, float]] = {
    TIME: _TIME,
    ANGLE: _ANGLE,
    POSITION: _ANGLE,
    LOAD: _POWER,
    "n_e_kw": _POWER,
    "g_f_kg_s": _FUEL,
    "n_t_rpm": _SPEED,
    "n_fr_rpm": _SPEED,
}


class ColumnSpec(StrictModel):
    """The record's column for one canonical quantity, and the unit it is written in."""

    column: str = Field(min_length=1)
    unit: str | None = None


class ColumnMapFile(StrictModel):
    """A mapping file: canonical name -> the record's column (a name or a ColumnSpec)."""

    time_s: ColumnSpec | str | None = None
    a_diz_deg: ColumnSpec | str | None = None
    load_power_kw: ColumnSpec | str | None = None
    a_di_deg: ColumnSpec | str | None = None
    g_f_kg_s: ColumnSpec | str | None = None
    n_t_rpm: ColumnSpec | str | None = None
    n_fr_rpm: ColumnSpec | str | None = None
    n_e_kw: ColumnSpec | str | None = None


@dataclass(frozen=True)
class ColumnMap:
    """Canonical name -> (the record's column, factor to the canonical unit)."""

    columns: dict[str, tuple[str, float]] = field(default_factory=dict)
    #: where the mapping came from (the mapping file or the option), for errors
    source: str = ""

    def merged(self, other: ColumnMap) -> ColumnMap:
        """This map with ``other``'s entries on top (the option over the file)."""
        sources = " and ".join(s for s in (self.source, other.source) if s)
        return ColumnMap({**self.columns, **other.columns}, sources)


def _factor(canonical: str, unit: str | None, source: str) -> float:
    if unit is None:
        return 1.0
    table = UNITS[canonical]
    factor = table.get(unit.strip().lower())
    if factor is None:
        raise ConfigError(
            f"unknown unit '{unit}' (accepted: {', '.join(table)})",
            source=source,
            field=f"{canonical}.unit",
        )
    return factor


def parse_columns_option(text: str, source: str = "--columns") -> ColumnMap:
    """``a_diz_deg=ALPHA_CMD,n_t_rpm=NT[1/min],...``: canonical=column, unit in brackets."""
    columns: dict[str, tuple[str, float]] = {}
    for item in (part.strip() for part in text.split(",")):
        if not item:
            continue
        canonical, sep, column = (part.strip() for part in item.partition("="))
        if not sep or not column:
            raise ConfigError(f"'{item}' is not NAME=COLUMN", source=source, field=canonical)
        if canonical not in UNITS:
            raise ConfigError(
                f"unknown quantity '{canonical}' (known: {', '.join(UNITS)})",
                source=source,
                field=canonical,
            )
        unit = None
        if column.endswith("]") and "[" in column:
            column, _, unit = column[:-1].rpartition("[")
            column = column.strip()
        columns[canonical] = (column, _factor(canonical, unit, source))
    return ColumnMap(columns, source)


def read_column_map(path: Path) -> ColumnMap:
    """A mapping file (YAML), validated by :class:`ColumnMapFile`."""
    from hilgw.profile.loader import read_yaml, validate

    source = str(path)
    spec = validate(ColumnMapFile, read_yaml(path, "column map"), source)
    columns: dict[str, tuple[str, float]] = {}
    for canonical, value in spec.model_dump(exclude_none=True).items():
        column, unit = (value, None) if isinstance(value, str) else (value["column"], value["unit"])
        columns[canonical] = (column, _factor(canonical, unit, source))
    return ColumnMap(columns, source)


@dataclass
class Record:
    """Equally or unequally spaced samples; ``columns`` maps canonical names to arrays."""

    time_s: FloatArray
    columns: dict[str, FloatArray] = field(default_factory=dict)
    source: str = "<memory>"

    def has(self, name: str) -> bool:
        """True when the record carries the column ``name``."""
        return name in self.columns

    def column(self, name: str) -> FloatArray:
        """The column ``name``; a clear error naming the file when it is missing."""
        if name not in self.columns:
            aliases = [a for a, c in ALIASES.items() if c == name]
            also = f" (or {', '.join(aliases)})" if aliases else ""
            raise ConfigError(f"the record has no column '{name}'{also}", source=self.source)
        return self.columns[name]

    @property
    def step_s(self) -> float:
        """The median sample interval."""
        return float(np.median(np.diff(self.time_s)))


def _header_indices(
    header: list[str], mapping: ColumnMap, source: str
) -> dict[str, tuple[int, float]]:
    """Canonical name -> (column index, unit factor): the map first, then our own names."""
    wanted: dict[str, tuple[int, float]] = {}
    for index, name in enumerate(header):
        canonical = ALIASES.get(name, name)
        if canonical in CANONICAL and (canonical not in wanted or name == canonical):
            wanted[canonical] = (index, 1.0)  # the canonical name wins over an alias
    for canonical, (column, factor) in mapping.columns.items():
        if column not in header:
            raise ConfigError(
                f"no column '{column}' (mapped by {mapping.source or 'the column map'}; "
                f"the record has: {', '.join(header)})",
                source=source,
                field=canonical,
            )
        wanted[canonical] = (header.index(column), factor)
    return wanted


def read_record(
    path: Path,
    required: tuple[str, ...] = (TIME, ANGLE),
    mapping: ColumnMap | None = None,
    *,
    allow_gaps: bool = False,
) -> Record:
    """Read a record CSV; every ``required`` column must be there and every value finite.

    ``mapping`` names the record's own columns and units (converted to ours). With
    ``allow_gaps`` an empty or NaN cell is read as NaN (a gap, see :func:`split_gaps`)
    instead of refused. Read with :func:`hilgw.files.csv_rows` (size-capped, UTF-8,
    streamed) into one ``array('d')`` per column, so a long record costs 8 bytes a value.
    """
    source = str(path)
    rows = csv_rows(path, "CSV record")
    first = next(rows, None)
    if first is None:
        raise ConfigError("needs a header row and at least two samples", source=source)
    header = [name.strip() for name in first[1]]
    wanted = _header_indices(header, mapping or ColumnMap(), source)
    for name in required:
        if name not in wanted:
            aliases = [a for a, c in ALIASES.items() if c == name]
            also = f" (or {', '.join(aliases)})" if aliases else ""
            raise ConfigError(f"missing column '{name}'{also}", source=source, field=name)
    data: dict[str, array[float]] = {name: array("d") for name in wanted}
    for line, row in rows:
        for name, (index, _) in wanted.items():
            text = row[index].strip() if index < len(row) else ""
            if allow_gaps and text.lower() in ("", "nan"):
                data[name].append(math.nan)
                continue
            try:
                value = float(text)
            except ValueError:
                raise ConfigError(
                    f"line {line}: '{text}' is not a number", source=source, field=name
                ) from None
            if not math.isfinite(value):
                raise ConfigError(f"line {line}: '{text}' is not finite", source=source, field=name)
            data[name].append(value)
    arrays = {
        name: np.frombuffer(values, dtype=np.float64) * wanted[name][1]
        for name, values in data.items()
    }
    time_s = arrays.pop(TIME)
    timed = time_s[np.isfinite(time_s)]
    if timed.size < 2:
        raise ConfigError("needs a header row and at least two samples", source=source)
    if np.any(np.diff(timed) <= 0.0):
        raise ConfigError("times must be strictly increasing", source=source, field=TIME)
    return Record(time_s=time_s, columns=arrays, source=source)


#: the span at a segment's start its initial state is estimated over
START_SPAN_S = 0.5
#: the states whose initial values a record may carry
STATES = ("a_di_deg", "g_f_kg_s", "n_t_rpm", "n_fr_rpm")


def initial_state(record: Record, span_s: float = START_SPAN_S) -> dict[str, float]:
    """The measured states at the record's first instant, from its first ``span_s``.

    A straight line fitted over the span, taken at the first instant: the mean of a few
    samples beats the noise, the line removes the bias a mean would have when the record
    starts in a transient (a segment after a gap).
    """
    t = record.time_s - record.time_s[0]
    count = max(int(np.searchsorted(t, span_s, side="right")), 1)
    out: dict[str, float] = {}
    for name in STATES:
        if not record.has(name):
            continue
        values = record.columns[name][:count]
        if count < 3:
            out[name] = float(values[0])
            continue
        _, intercept = np.polyfit(t[:count], values, 1)
        out[name] = float(intercept)
    return out


@dataclass
class Segments:
    """The gap-free stretches of one or more records, each fitted from its own start."""

    records: list[Record]
    #: gaps found (each splits a record once), and the notes that say where
    gaps: int = 0
    notes: list[str] = field(default_factory=list)


def split_gaps(record: Record) -> Segments:
    """``record`` cut at its gaps: rows with a NaN anywhere, steps > GAP_FACTOR x median.

    A gap is not an error: a bench record loses rows. Stretches shorter than
    :data:`MIN_SEGMENT_SAMPLES` are left out (and said so).
    """
    good = np.isfinite(record.time_s)
    for values in record.columns.values():
        good &= np.isfinite(values)
    rows = np.flatnonzero(good)
    if rows.size < 2:
        raise ConfigError("no two complete rows", source=record.source)
    times = record.time_s[rows]
    steps = np.diff(times)
    median = float(np.median(steps))
    breaks = (np.diff(rows) > 1) | (steps > GAP_FACTOR * median)
    cuts = np.flatnonzero(breaks) + 1
    pieces = np.split(np.arange(rows.size), cuts)
    out = Segments(records=[], gaps=int(cuts.size))
    for k, cut in enumerate(cuts):
        out.notes.append(
            f"{record.source}: gap {k + 1} between t = {times[cut - 1]:.6g} s and "
            f"{times[cut]:.6g} s: record split there"
        )
    for piece in pieces:
        if piece.size < MIN_SEGMENT_SAMPLES:
            out.notes.append(
                f"{record.source}: {piece.size} samples from t = {times[piece[0]]:.6g} s "
                "between gaps left out (too short to fit)"
            )
            continue
        index = rows[piece]
        columns = {name: values[index].copy() for name, values in record.columns.items()}
        out.records.append(Record(record.time_s[index].copy(), columns, record.source))
    if not out.records:
        raise ConfigError("no stretch between gaps is long enough to fit", source=record.source)
    return out


def read_records(
    paths: list[Path], required: tuple[str, ...], mapping: ColumnMap | None = None
) -> Segments:
    """Every record, read with ``mapping`` and split at its gaps, as one list of segments."""
    total = Segments(records=[])
    for path in paths:
        part = split_gaps(read_record(path, required, mapping, allow_gaps=True))
        total.records += part.records
        total.gaps += part.gaps
        total.notes += part.notes
    return total


def write_record(path: Path, time_s: FloatArray, columns: dict[str, FloatArray]) -> None:
    """Write ``time_s`` and the columns, 7 significant digits as ``run.csv`` does."""
    names = list(columns)
    with path.open("w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        writer.writerow([TIME, *names])
        for k, t in enumerate(time_s):
            writer.writerow([f"{t:.7g}", *(f"{columns[n][k]:.7g}" for n in names)])
