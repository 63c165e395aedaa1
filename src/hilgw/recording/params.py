"""What a recording writes and when it flushes and rotates its files."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

from hilgw.errors import ConfigError

#: the longest a buffered second of data waits before it is written (wall clock)
DEFAULT_FLUSH_PERIOD_S = 1.0
#: SCP rows a batch holds at most (fast and offline runs fill it before a second is over)
DEFAULT_BATCH_ROWS = 2048
#: scp.csv's row period: the save step of run.csv (the TDMS file has every row)
DEFAULT_CSV_PERIOD_S = 0.1


#: ``--record-format``: which measurement files a part writes
RECORD_FORMATS = ("tdms", "mdf4", "both")


@dataclass(frozen=True, slots=True)
class RecordParams:
    """Where to record and how: ``rotate_s`` (bench seconds) and ``rotate_mb`` (all the
    files of one part together) start a new numbered part; None never rotates."""

    directory: Path
    rotate_s: float | None = None
    rotate_mb: float | None = None
    flush_period_s: float = DEFAULT_FLUSH_PERIOD_S
    #: a scp.csv row per this many bench seconds (0: every SCP row, as in the TDMS file)
    csv_period_s: float = DEFAULT_CSV_PERIOD_S
    batch_rows: int = DEFAULT_BATCH_ROWS
    tdms: bool = True
    #: an ASAM MDF4 file (run.mf4) per part beside or instead of the TDMS file
    mdf4: bool = False
    csv: bool = True
    can_log: bool = True
    fsync: bool = True

    def __post_init__(self) -> None:
        for name in ("rotate_s", "rotate_mb"):
            value = getattr(self, name)
            if value is not None and not (math.isfinite(value) and value > 0.0):
                raise ConfigError(f"{value} is not a positive number", field=f"record.{name}")
        if not (math.isfinite(self.flush_period_s) and 0.0 < self.flush_period_s <= 60.0):
            raise ConfigError(
                f"{self.flush_period_s} s is not in (0, 60]", field="record.flush_period_s"
            )
        if not (math.isfinite(self.csv_period_s) and self.csv_period_s >= 0.0):
            raise ConfigError(f"{self.csv_period_s} s is not >= 0", field="record.csv_period_s")
        if self.batch_rows < 1:
            raise ConfigError(f"{self.batch_rows} is not >= 1", field="record.batch_rows")

    def with_format(self, record_format: str) -> RecordParams:
        """These parameters writing TDMS, MDF4 or both (``--record-format``)."""
        if record_format not in RECORD_FORMATS:
            raise ConfigError(
                f"{record_format!r} is not one of {RECORD_FORMATS}", field="record.format"
            )
        return replace(
            self, tdms=record_format in ("tdms", "both"), mdf4=record_format in ("mdf4", "both")
        )

    @property
    def rotates(self) -> bool:
        """True when files are numbered parts (run-0001.tdms ...)."""
        return self.rotate_s is not None or self.rotate_mb is not None

    @property
    def rotate_bytes(self) -> int | None:
        return None if self.rotate_mb is None else max(1, int(self.rotate_mb * 1e6))

    def part_name(self, stem: str, suffix: str, part: int) -> Path:
        """``DIR/stem.suffix``, or ``DIR/stem-NNNN.suffix`` when the recording rotates and
        for every part after the first (a recording that does not rotate still starts a
        new part after a long RCP gap)."""
        numbered = self.rotates or part > 1
        name = f"{stem}-{part:04d}{suffix}" if numbered else f"{stem}{suffix}"
        return self.directory / name
