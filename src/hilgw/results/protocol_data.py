"""What a test protocol is made of: a finished run's folder, read strictly.

The operator station's protocol page (:mod:`hilgw.ui.protocols`) reads the same folder
by the same file names, but leniently: a run still being written shows what is there.
A protocol someone signs must not: a missing ``report.json`` or a ``summary.json`` that
is not JSON is a :class:`~hilgw.errors.ConfigError` naming the file, so ``hilgw
protocol`` exits 2 instead of issuing a form with holes. ``compare.json`` is optional
(the Theil table appears only where ``hilgw compare --json`` wrote one); ``run.csv`` is
required, since the plots are drawn from it.
"""

from __future__ import annotations

import datetime as dt
import json
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from hilgw.errors import ConfigError
from hilgw.ui.protocols import COMPARE, MAX_JSON_BYTES, REPORT, SUMMARY

if TYPE_CHECKING:
    import numpy as np
    from numpy.typing import NDArray

RUN_CSV = "run.csv"
#: the run.csv columns the plots and the spread of each settled mean need
PLOT_COLUMNS = ("time_s", "n_fr_rpm", "n_fr_set_rpm", "torque_knm", "n_t_rpm", "n_g_kw")


@dataclass(frozen=True)
class RunFolder:
    """A finished run as its folder holds it."""

    folder: Path
    report: dict[str, Any]
    summary: dict[str, Any]
    #: the run.csv columns of :data:`PLOT_COLUMNS` that the file has, by name
    columns: dict[str, NDArray[np.float64]]
    #: ``hilgw compare --json`` output, or None where no comparison was written
    compare: dict[str, Any] | None
    #: when report.json was written (the run's end), UTC
    finished: dt.datetime


def resolve_run(text: str) -> Path:
    """The run folder ``text`` names (what ``--out DIR`` of ``simulate``/``run`` wrote).

    One place for the lookup, so that a run catalog's id can be accepted here later
    without touching the renderers.
    """
    folder = Path(text)
    if not folder.is_dir():
        what = "is not a directory" if folder.exists() else "no such run folder"
        raise ConfigError(f"{what} (expected the --out DIR of a run)", source=text)
    if not (folder / REPORT).is_file():
        raise ConfigError(
            f"no {REPORT}: not the --out DIR of a finished hilgw simulate/run",
            source=str(folder / REPORT),
        )
    return folder


def read_run(folder: Path) -> RunFolder:
    """Every file of the run folder a protocol needs; a missing or corrupt one raises
    :class:`ConfigError` naming it."""
    report = _read_json(folder / REPORT, required=True)
    summary = _read_json(folder / SUMMARY, required=True)
    for path, data, keys in (
        (folder / REPORT, report, ("scenario", "passed", "assertions", "timeline")),
        (folder / SUMMARY, summary, ("modes",)),
    ):
        if not isinstance(data, dict):
            raise ConfigError("expected a JSON object at the top", source=str(path))
        missing = [key for key in keys if key not in data]
        if missing:
            raise ConfigError(
                f"missing {', '.join(missing)}: not written by hilgw", source=str(path)
            )
    for path, data, key in (
        (folder / REPORT, report, "assertions"),
        (folder / REPORT, report, "timeline"),
        (folder / SUMMARY, summary, "modes"),
    ):
        items = data[key]
        if not isinstance(items, list) or not all(isinstance(item, dict) for item in items):
            raise ConfigError("expected a list of objects", source=str(path), field=key)
    compare = _read_json(folder / COMPARE, required=False)
    if compare is not None and not isinstance(compare.get("channels"), list):
        raise ConfigError(
            "no 'channels' list: not hilgw compare --json", source=str(folder / COMPARE)
        )
    return RunFolder(
        folder=folder,
        report=report,
        summary=summary,
        columns=_plot_columns(folder / RUN_CSV),
        compare=compare,
        finished=dt.datetime.fromtimestamp((folder / REPORT).stat().st_mtime, tz=dt.UTC),
    )


def _read_json(path: Path, *, required: bool) -> Any:
    from hilgw.files import read_text_file

    if not path.exists() and not required:
        return None
    text = read_text_file(path, "run result", MAX_JSON_BYTES)
    try:
        return json.loads(text)
    except ValueError as exc:
        raise ConfigError(f"not JSON: {exc}", source=str(path)) from None


def _plot_columns(path: Path) -> dict[str, NDArray[np.float64]]:
    # the strict reader ``hilgw compare`` uses: a bad value names its line and column
    from hilgw.cli.compare import read_series_csv

    if not path.is_file():
        raise ConfigError("missing: the protocol's plots are drawn from it", source=str(path))
    series = read_series_csv(path)
    if "time_s" not in series.columns:
        raise ConfigError("no numeric time_s column", source=str(path))
    return {name: series.columns[name] for name in PLOT_COLUMNS if name in series.columns}
