"""``run.csv``: one row per save step, a header of column names with units."""

from __future__ import annotations

import csv
from pathlib import Path

from hilgw.scenarios.record import RunRecord


def write_run_csv(record: RunRecord, path: Path) -> None:
    """Write every saved row; integers stay integers, floats keep 7 significant digits."""
    with path.open("w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        writer.writerow(record.columns)
        for row in record.rows:
            writer.writerow([f"{value:.7g}" for value in row])
