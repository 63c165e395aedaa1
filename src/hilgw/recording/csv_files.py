"""The CSV files of one part of a recording, for spreadsheets and pandas.

- ``scp.csv``: ``time_s`` then every SCP/discrete channel (header: channel names), a row
  every ``csv_period_s`` of bench time (0.1 s by default, the save step of ``run.csv``;
  0: every SCP row), each channel's latest value at that cycle (sample and hold). The
  row at the first cycle at or after each k * period is taken. The TDMS file holds every
  cycle's row and the status codes (group ``SCP_status``); a full-rate CSV of 200
  channels at 1 kHz would cost ~150 ms of CPU per second of run;
- ``commands.csv``: ``time_s`` then every command, a row whenever one changed (and the
  values in force at the start of every part);
- ``events.csv``: ``time_s, kind, text``, a row per event (quoted by the csv module, so
  commas or newlines in a text cannot break the file).

One file per recording, not per part: ``audit.csv`` (:class:`AuditCsv`), the command
audit log's entries (:data:`hilgw.endpoints.audit_entry.CSV_HEADER`), appended and fsynced with
every batch that has any: it is small (rate-limited at its source) and one file is what
an auditor reads.
Floats are written with ``repr`` (exact; ``nan``/``inf`` as such). Rows are formatted a
few at a time, yielding the GIL between, so the 1 kHz cycle thread is never held long,
into memory; ``flush`` appends a batch's text with one write per file, so a kill leaves
whole rows.
"""

from __future__ import annotations

import csv
import io
import math
import os
from pathlib import Path
from typing import TextIO

import numpy as np

from hilgw.endpoints.audit_entry import CSV_HEADER, AuditEntry
from hilgw.recording.batch import Batch, yield_gil
from hilgw.recording.layout import RecordingLayout
from hilgw.recording.text_file import BufferedTextFile

ROWS_PER_CHUNK = 5


class CsvPart:
    """scp.csv, commands.csv and events.csv of one part."""

    def __init__(
        self, paths: dict[str, Path], layout: RecordingLayout, scp_period_s: float = 0.0
    ) -> None:
        self.scp_period_s = scp_period_s
        self._last_slot = -math.inf  # the grid slot of the latest scp.csv row
        self._files: dict[str, TextIO] = {
            name: path.open("w", encoding="utf-8", newline="") for name, path in paths.items()
        }
        self._text = {name: io.StringIO() for name in paths}
        self._scp = csv.writer(self._text["scp"])
        self._commands = csv.writer(self._text["commands"])
        self._events = csv.writer(self._text["events"])
        self._scp.writerow(["time_s", *layout.scp_names])
        self._commands.writerow(["time_s", *layout.command_names])
        self._events.writerow(["time_s", "kind", "text"])

    def write(self, batch: Batch) -> None:
        if batch.rows:
            t, values, _ = batch.scp_rows
            if self.scp_period_s > 0.0:
                slots = np.floor(t / self.scp_period_s + 1e-9)
                previous = np.concatenate(([self._last_slot], slots[:-1]))
                keep = np.flatnonzero(slots != previous)
                self._last_slot = float(slots[-1])
                t, values = t[keep], values[keep]
            for start in range(0, len(t), ROWS_PER_CHUNK):
                stop = start + ROWS_PER_CHUNK
                times = t[start:stop].tolist()
                rows = values[start:stop].tolist()
                self._scp.writerows([time_s, *row] for time_s, row in zip(times, rows, strict=True))
                yield_gil()
        self._commands.writerows([t_s, *values] for t_s, values in batch.commands)
        self._events.writerows([repr(t_s), kind, text] for t_s, kind, text in batch.events)

    @property
    def bytes_written(self) -> int:
        return sum(f.tell() for f in self._files.values())

    def flush(self) -> None:
        """Append what was formatted since the last flush, one write per file."""
        for name, f in self._files.items():
            text = self._text[name]
            if text.tell():
                f.write(text.getvalue())
                text.seek(0)
                text.truncate()
            f.flush()

    def sync(self) -> None:
        for f in self._files.values():
            os.fsync(f.fileno())

    def close(self) -> None:
        self.flush()
        self.sync()
        for f in self._files.values():
            f.close()


class AuditCsv(BufferedTextFile):
    """``audit.csv`` of a recording: the header at the start, rows as entries arrive."""

    def __init__(self, path: Path) -> None:
        super().__init__(path)
        self.path = path
        self._writer = csv.writer(self._text)
        self._writer.writerow(CSV_HEADER)
        self.rows = 0
        self.flush()

    def write(self, entries: list[AuditEntry]) -> None:
        """Format ``entries`` (a few at a time, yielding the GIL between) and append them
        with one write."""
        writer = self._writer
        chunk = 4 * ROWS_PER_CHUNK
        for start in range(0, len(entries), chunk):
            writer.writerows(entry.row() for entry in entries[start : start + chunk])
            yield_gil()
        self.rows += len(entries)
        self.flush()
