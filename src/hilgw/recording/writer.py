"""The recording's writer thread: batches in, file segments out, a part at a time.

The cycle thread hands over a batch about once a second (:meth:`RecordingWriter.submit`);
this thread appends it to every file of the current part, flushes and fsyncs them (fsync
releases the GIL), and rotates: after a batch that ends a part (time rotation or a long
RCP gap, decided on the cycle thread) or when the part's files together reached the size
limit. Every part starts with the commands in force, so each one stands alone.
Write errors (a full disk) are logged and counted, never raised into the cycle.

In real time ``submit`` never blocks the cycle. When the writer falls behind (a starved
machine, a slow disk), the queue sheds the oldest waiting data instead of holding seconds
of it unwritten: with more than ``RCP_WAITING_BATCHES`` batches waiting, the oldest
waiting one's RCP blocks (the bulk of the data) are dropped and become a marked NaN gap
in the TDMS file; with more than ``WAITING_BATCHES``, its SCP rows and CAN frames too.
Commands, events, audit entries and part ends are always written. Everything shed is
counted. Without real time (``fast``, ``lockstep``: no deadline to keep) ``submit``
waits instead while ``WAITING_BATCHES`` are waiting, so an offline recording is complete.

``recording.json`` is written when the recording starts (the first part's file names),
after every batch written (the files so far, how far they reach, the gaps) and at the
stop (``"complete": true``), each time to a temporary file renamed over the old one, so
a kill leaves the previous or the new manifest, never half of one.

``audit.csv`` (the command audit log, :mod:`hilgw.runtime.audit`) is one file for the
whole recording, opened with its header at the start and appended, flushed and fsynced
with every batch that brings entries (a kill loses at most the last second of them).
"""

from __future__ import annotations

import json
import logging
import math
import os
import threading
import time
from collections import deque
from pathlib import Path
from typing import Any

from hilgw.recording.batch import Batch
from hilgw.recording.candump import CandumpPart
from hilgw.recording.csv_files import AuditCsv, CsvPart
from hilgw.recording.layout import Properties, RecordingLayout
from hilgw.recording.mdf4 import Mdf4Part
from hilgw.recording.params import RecordParams
from hilgw.recording.tdms import TdmsPart

log = logging.getLogger(__name__)
#: batches (about a second each) that may wait with their RCP blocks behind the one
#: being written; beyond, the oldest waiting one's RCP is shed
RCP_WAITING_BATCHES = 1
#: batches that may wait at all; beyond, the oldest waiting one's SCP rows and CAN frames
#: are shed too (a writer that far behind is stuck: the run must not run out of memory)
WAITING_BATCHES = 8


CSV_KINDS = ("scp", "commands", "events")
AUDIT_FILE = "audit.csv"


def part_paths(params: RecordParams, number: int, can_log: bool) -> list[Path]:
    """The files part ``number`` writes, in the order recording.json lists them."""
    name = params.part_name
    paths: list[Path] = []
    if params.tdms:
        paths.append(name("run", ".tdms", number))
    if params.mdf4:
        paths.append(name("run", ".mf4", number))
    if params.csv:
        paths += [name(kind, ".csv", number) for kind in CSV_KINDS]
    if params.can_log and can_log:
        paths.append(name("can", ".log", number))
    return paths


class _Part:
    """The open files of one part."""

    def __init__(
        self,
        params: RecordParams,
        number: int,
        layout: RecordingLayout,
        root: Properties,
        can_channel: str | None,
        start_epoch_s: float,
    ) -> None:
        self.number = number
        self.tdms = self.csv = None
        self.mdf4: Mdf4Part | None = None
        self.can: CandumpPart | None = None
        self.paths = part_paths(params, number, can_channel is not None)
        name = params.part_name
        if params.tdms:
            self.tdms = TdmsPart(name("run", ".tdms", number), layout, {**root, "part": number})
        if params.mdf4:
            self.mdf4 = Mdf4Part(
                name("run", ".mf4", number),
                layout,
                {**root, "part": number},
                can_log=can_channel is not None,
                start_epoch_s=start_epoch_s,
            )
        if params.csv:
            paths = {kind: name(kind, ".csv", number) for kind in CSV_KINDS}
            self.csv = CsvPart(paths, layout, params.csv_period_s)
        if params.can_log and can_channel is not None:
            self.can = CandumpPart(name("can", ".log", number), can_channel, start_epoch_s)

    def write(self, batch: Batch) -> None:
        if self.tdms is not None:
            self.tdms.write(batch)
        if self.mdf4 is not None:
            self.mdf4.write(batch)
        if self.csv is not None:
            self.csv.write(batch)
        if self.can is not None and batch.frames:
            self.can.write(batch.frames)

    def sync(self, fsync: bool) -> None:
        for f in (self.csv, self.can):
            if f is not None:
                f.flush()
        if fsync:
            for s in (self.tdms, self.mdf4, self.csv, self.can):
                if s is not None:
                    s.sync()

    @property
    def bytes_written(self) -> int:
        return sum(
            f.bytes_written for f in (self.tdms, self.mdf4, self.csv, self.can) if f is not None
        )

    def close(self) -> None:
        for f in (self.tdms, self.mdf4, self.csv, self.can):
            if f is not None:
                f.close()


class RecordingWriter:
    """Writes the batches of one recording on its own thread."""

    def __init__(
        self,
        params: RecordParams,
        layout: RecordingLayout,
        root: Properties,
        *,
        can_channel: str | None = None,
        start_epoch_s: float = 0.0,
        realtime: bool = False,
    ) -> None:
        self.params = params
        #: shed when behind (the cycle keeps deadlines) rather than wait
        self.realtime = realtime
        self.layout = layout
        self.root = root
        self.can_channel = can_channel
        self.start_epoch_s = start_epoch_s
        self._waiting: deque[Batch] = deque()
        self._ready = threading.Condition()
        self._closing = False
        self._thread: threading.Thread | None = None
        self._part: _Part | None = None
        self._parts = 0
        self._last_commands: tuple[float, ...] | None = None
        #: every file written, in order
        self.paths: list[Path] = []
        self.errors = 0
        self.last_error = ""
        self.batches = 0
        #: most batches waiting at once, and what was shed to keep the queue short
        self.waiting_max = 0
        self.submit_waits = 0  # not in real time: hand-overs that waited for the writer
        self.rcp_blocks_shed = 0
        self.scp_rows_shed = 0
        self.frames_shed = 0
        #: RCP gaps written as NaN (skipped, shed or missed blocks) and their samples
        self.rcp_gaps = 0
        self.rcp_gap_samples = 0
        #: bench time of the latest SCP row written (nan: none yet)
        self.written_to_s = math.nan
        #: wall seconds the writer spent per batch (the per-second cost), latest and max
        self.write_s_last = 0.0
        self.write_s_max = 0.0
        self.bytes_written = 0
        self._audit: AuditCsv | None = None
        #: audit entries written to audit.csv
        self.audit_rows = 0

    def start(self) -> None:
        self.params.directory.mkdir(parents=True, exist_ok=True)
        try:
            self._audit = AuditCsv(self.params.directory / AUDIT_FILE)
        except OSError as exc:
            self.errors += 1
            self.last_error = str(exc)
            log.error("recording: %s", exc)
        self._write_manifest(complete=False)
        self._thread = threading.Thread(target=self._loop, name="hilgw-recorder", daemon=True)
        self._thread.start()

    def submit(self, batch: Batch) -> None:
        """Hand a batch over; in real time never blocks (sheds the oldest waiting data
        instead, see the module's docstring): a few list operations on the cycle thread."""
        with self._ready:
            waiting = self._waiting
            if not self.realtime and len(waiting) >= WAITING_BATCHES:
                self.submit_waits += 1
                while len(waiting) >= WAITING_BATCHES and self._thread is not None:
                    self._ready.wait()
            waiting.append(batch)
            self.waiting_max = max(self.waiting_max, len(waiting))
            self._ready.notify_all()
            if not self.realtime:
                return
            # each submit pushes one batch out of each window: shed just that one
            if len(waiting) > RCP_WAITING_BATCHES:
                self.rcp_blocks_shed += waiting[-1 - RCP_WAITING_BATCHES].shed_rcp()
            if len(waiting) > WAITING_BATCHES:
                rows, frames = waiting[-1 - WAITING_BATCHES].shed_bulk()
                self.scp_rows_shed += rows
                self.frames_shed += frames

    @property
    def waiting(self) -> int:
        """Batches handed over and not yet taken by the writer."""
        return len(self._waiting)

    def close(self) -> None:
        """Write what is queued, close every file, end the thread."""
        if self._thread is None:
            return
        with self._ready:
            self._closing = True
            self._ready.notify()
        self._thread.join()
        self._thread = None
        self._write_manifest(complete=True)

    def _next(self) -> Batch | None:
        """The oldest waiting batch; None when closing and nothing is left."""
        with self._ready:
            while not self._waiting and not self._closing:
                self._ready.wait()
            batch = self._waiting.popleft() if self._waiting else None
            self._ready.notify_all()  # a submit waiting for room (not in real time)
            return batch

    def _loop(self) -> None:
        while True:
            batch = self._next()
            if batch is None:
                break
            started = time.perf_counter()
            try:
                self._write(batch)
            except OSError as exc:  # a full disk, a vanished directory: keep the run going
                self.errors += 1
                self.last_error = str(exc)
                log.error("recording: %s", exc)
            elapsed = time.perf_counter() - started
            self.write_s_last, self.write_s_max = elapsed, max(self.write_s_max, elapsed)
            self.batches += 1
            if not batch.is_empty or batch.part_end:
                self._write_manifest(complete=False)
        self._close_part()
        audit, self._audit = self._audit, None
        if audit is not None:
            try:
                audit.close()
            except OSError as exc:
                self.errors += 1
                self.last_error = str(exc)
                log.error("recording: closing %s: %s", AUDIT_FILE, exc)

    def _write(self, batch: Batch) -> None:
        audit = self._audit
        if batch.audit and audit is not None:
            audit.write(batch.audit)
            if self.params.fsync:
                audit.sync()
            self.audit_rows = audit.rows
        if batch.is_empty and not batch.part_end:
            return
        last = batch.commands[-1][1] if batch.commands else None
        if self._part is None and not batch.is_empty:
            self._open_part()
            if self._last_commands is not None and not (
                batch.commands and batch.commands[0][0] <= batch.start_s
            ):
                start = batch.start_s if math.isfinite(batch.start_s) else 0.0
                batch.commands.insert(0, (start, self._last_commands))
        part = self._part
        if part is not None:
            tdms = part.tdms
            gaps, gap_samples = (tdms.gaps, tdms.gap_samples) if tdms is not None else (0, 0)
            part.write(batch)
            part.sync(self.params.fsync)
            if tdms is not None:
                self.rcp_gaps += tdms.gaps - gaps
                self.rcp_gap_samples += tdms.gap_samples - gap_samples
            if batch.rows:
                self.written_to_s = float(batch.scp_time_s[batch.rows - 1])
        if last is not None:
            self._last_commands = last
        limit = self.params.rotate_bytes
        if part is not None and (
            batch.part_end or (limit is not None and part.bytes_written >= limit)
        ):
            self._close_part()

    def _open_part(self) -> None:
        self._parts += 1
        self._part = _Part(
            self.params,
            self._parts,
            self.layout,
            self.root,
            self.can_channel,
            self.start_epoch_s,
        )
        self.paths += self._part.paths
        log.info("recording part %d to %s", self._parts, self.params.directory)

    def _close_part(self) -> None:
        part, self._part = self._part, None
        if part is None:
            return
        self.bytes_written += part.bytes_written
        try:
            part.close()
        except OSError as exc:
            self.errors += 1
            self.last_error = str(exc)
            log.error("recording: closing part %d: %s", part.number, exc)

    def manifest(self, complete: bool) -> dict[str, Any]:
        """What ``recording.json`` holds: the root properties, the files (before the
        first part opens: the files it will write), how far they reach, what is missing."""
        files = self.paths
        if not files and not complete:  # (a recording that wrote nothing lists nothing)
            files = part_paths(self.params, 1, self.can_channel is not None)
        written = self.written_to_s
        return {
            **self.root,
            "files": [path.name for path in files],
            "audit": AUDIT_FILE,
            "complete": complete,
            "written_to_s": written if math.isfinite(written) else None,
            "errors": self.errors,
            "rcp_gaps": self.rcp_gaps,
            "rcp_gap_samples": self.rcp_gap_samples,
            "rcp_blocks_shed": self.rcp_blocks_shed,
            "scp_rows_shed": self.scp_rows_shed,
        }

    def _write_manifest(self, complete: bool) -> None:
        """``recording.json``, atomically: a temporary file, fsynced, renamed over it."""
        path = self.params.directory / "recording.json"
        temporary = path.with_name(".recording.json.tmp")
        text = json.dumps(self.manifest(complete), indent=2) + "\n"
        try:
            with temporary.open("w", encoding="utf-8") as f:
                f.write(text)
                if self.params.fsync:
                    f.flush()
                    os.fsync(f.fileno())
            os.replace(temporary, path)
        except OSError as exc:
            self.errors += 1
            self.last_error = str(exc)
