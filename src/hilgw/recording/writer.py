"""The recording's writer thread: batches in, file segments out, a part at a time.

The cycle thread hands over a batch about once a second (:meth:`RecordingWriter.submit`);
this thread appends it to every file of the current part, flushes and fsyncs them (fsync
releases the GIL), and rotates: after a batch that ends a part (time rotation, decided on
the cycle thread at a bench-time boundary) or when the part's files together reached the
size limit. Every part starts with the commands in force, so each one stands alone.
Write errors (a full disk) are logged and counted, never raised into the cycle.
"""

from __future__ import annotations

import json
import logging
import math
import queue
import threading
import time
from pathlib import Path

from hilgw.recording.batch import Batch
from hilgw.recording.candump import CandumpPart
from hilgw.recording.csv_files import CsvPart
from hilgw.recording.layout import Properties, RecordingLayout
from hilgw.recording.params import RecordParams
from hilgw.recording.tdms import TdmsPart

log = logging.getLogger(__name__)
#: batches waiting for the writer before ``submit`` blocks (about this many seconds)
QUEUE_BATCHES = 8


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
        self.can: CandumpPart | None = None
        self.paths: list[Path] = []
        name = params.part_name
        if params.tdms:
            path = name("run", ".tdms", number)
            self.tdms = TdmsPart(path, layout, {**root, "part": number})
            self.paths.append(path)
        if params.csv:
            paths = {kind: name(kind, ".csv", number) for kind in ("scp", "commands", "events")}
            self.csv = CsvPart(paths, layout, params.csv_period_s)
            self.paths += paths.values()
        if params.can_log and can_channel is not None:
            path = name("can", ".log", number)
            self.can = CandumpPart(path, can_channel, start_epoch_s)
            self.paths.append(path)

    def write(self, batch: Batch) -> None:
        if self.tdms is not None:
            self.tdms.write(batch)
        if self.csv is not None:
            self.csv.write(batch)
        if self.can is not None and batch.frames:
            self.can.write(batch.frames)

    def sync(self, fsync: bool) -> None:
        for f in (self.csv, self.can):
            if f is not None:
                f.flush()
        if fsync:
            for s in (self.tdms, self.csv, self.can):
                if s is not None:
                    s.sync()

    @property
    def bytes_written(self) -> int:
        return sum(f.bytes_written for f in (self.tdms, self.csv, self.can) if f is not None)

    def close(self) -> None:
        for f in (self.tdms, self.csv, self.can):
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
    ) -> None:
        self.params = params
        self.layout = layout
        self.root = root
        self.can_channel = can_channel
        self.start_epoch_s = start_epoch_s
        self._queue: queue.Queue[Batch | None] = queue.Queue(QUEUE_BATCHES)
        self._thread: threading.Thread | None = None
        self._part: _Part | None = None
        self._parts = 0
        self._last_commands: tuple[float, ...] | None = None
        #: every file written, in order
        self.paths: list[Path] = []
        self.errors = 0
        self.last_error = ""
        self.batches = 0
        self.submit_waits = 0
        #: wall seconds the writer spent per batch (the per-second cost), latest and max
        self.write_s_last = 0.0
        self.write_s_max = 0.0
        self.bytes_written = 0

    def start(self) -> None:
        self.params.directory.mkdir(parents=True, exist_ok=True)
        self._write_manifest()
        self._thread = threading.Thread(target=self._loop, name="hilgw-recorder", daemon=True)
        self._thread.start()

    def submit(self, batch: Batch) -> None:
        """Hand a batch over (blocks only when the writer is QUEUE_BATCHES behind)."""
        try:
            self._queue.put_nowait(batch)
        except queue.Full:
            self.submit_waits += 1
            self._queue.put(batch)

    def close(self) -> None:
        """Write what is queued, close every file, end the thread."""
        if self._thread is None:
            return
        self._queue.put(None)
        self._thread.join()
        self._thread = None
        self._write_manifest()

    def _loop(self) -> None:
        while True:
            batch = self._queue.get()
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
        self._close_part()

    def _write(self, batch: Batch) -> None:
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
        if self._part is not None:
            self._part.write(batch)
            self._part.sync(self.params.fsync)
        if last is not None:
            self._last_commands = last
        limit = self.params.rotate_bytes
        part = self._part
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

    def _write_manifest(self) -> None:
        """``recording.json``: the root properties and the files written so far."""
        record = {
            **self.root,
            "files": [path.name for path in self.paths],
            "errors": self.errors,
        }
        path = self.params.directory / "recording.json"
        try:
            path.write_text(json.dumps(record, indent=2) + "\n", encoding="utf-8")
        except OSError as exc:
            self.errors += 1
            self.last_error = str(exc)
