"""One TDMS file of a recording (npTDMS), written a segment per batch.

Groups: ``SCP`` (``time_s`` and every SCP/discrete channel's latest value, a row per
cycle in which any SCP channel was sampled), ``SCP_status`` (the same rows, the
channels' status codes), ``RCP`` (one waveform per RCP channel: ``wf_increment``,
``wf_start_offset`` = the bench time of its first sample in this file, ``wf_samples``),
``RCP_blocks`` (``sequence`` and ``start_s`` of every block, to see a gap after an
overflow), ``commands`` (``time_s`` and every command, a row when one changed) and
``events`` (``time_s``, ``kind``, ``text``). Channels carry ``unit``, ``range_low``,
``range_high``, ``sensor`` and ``description``.

Each segment is built in memory and appended with one ``write`` call, so a kill leaves
whole segments only (npTDMS also reads a file whose last segment is cut short).
"""

from __future__ import annotations

import io
import os
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from hilgw.recording.batch import Batch, yield_gil
from hilgw.recording.layout import Properties, RecordingLayout, channel_properties

GROUPS = ("SCP", "SCP_status", "RCP", "RCP_blocks", "commands", "events")
#: channels per segment: each encodes in well under a millisecond, and the writer yields
#: the GIL between segments, so the 1 kHz cycle thread never waits long for it
SCP_CHANNELS_PER_SEGMENT = 48
RCP_CHANNELS_PER_SEGMENT = 6


class TdmsPart:
    """An open TDMS file: a header segment with every object's properties, then a
    segment per group per batch."""

    def __init__(self, path: Path, layout: RecordingLayout, root: Properties) -> None:
        from nptdms import TdmsWriter  # type: ignore[import-untyped]

        self.path = path
        self.layout = layout
        self._buffer = io.BytesIO()
        self._writer: Any = TdmsWriter(self._buffer)
        self._fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | os.O_APPEND, 0o644)
        self.bytes_written = 0
        self._rcp_started = False
        self._header(root)

    def _header(self, root: Properties) -> None:
        from nptdms import ChannelObject, GroupObject, RootObject

        layout = self.layout
        f64 = np.empty(0, dtype=np.float64)
        objects: list[Any] = [RootObject(properties=dict(root))]
        objects += [GroupObject(group) for group in GROUPS]
        time_props = {"unit": "s", "unit_string": "s", "description": "bench time"}
        objects.append(ChannelObject("SCP", "time_s", f64, properties=time_props))
        objects.append(ChannelObject("SCP_status", "time_s", f64, properties=time_props))
        for spec in layout.scp:
            props = channel_properties(spec)
            objects.append(ChannelObject("SCP", spec.name, f64, properties=props))
            objects.append(
                ChannelObject(
                    "SCP_status",
                    spec.name,
                    np.empty(0, dtype=np.uint16),
                    properties={"description": f"status of {spec.name}"},
                )
            )
        increment = 1.0 / layout.rcp_rate_hz
        for spec in layout.rcp:
            props = channel_properties(spec)
            props.update(wf_increment=increment, wf_samples=layout.rcp_block_samples)
            objects.append(
                ChannelObject("RCP", spec.name, np.empty(0, dtype=np.float32), properties=props)
            )
        objects.append(ChannelObject("RCP_blocks", "sequence", np.empty(0, dtype=np.int64)))
        objects.append(ChannelObject("RCP_blocks", "start_s", f64, properties=time_props))
        objects.append(ChannelObject("commands", "time_s", f64, properties=time_props))
        for spec in layout.commands:
            props = channel_properties(spec)
            objects.append(ChannelObject("commands", spec.name, f64, properties=props))
        objects.append(ChannelObject("events", "time_s", f64, properties=time_props))
        empty_text = np.array([], dtype="U1")
        objects.append(ChannelObject("events", "kind", empty_text))
        objects.append(ChannelObject("events", "text", empty_text))
        self._segment(objects)

    def _segment(self, objects: Iterable[Any]) -> None:
        """Encode one segment in memory, append it with a single write."""
        self._writer.write_segment(list(objects))
        data = self._buffer.getvalue()
        self._buffer.seek(0)
        self._buffer.truncate()
        view = memoryview(data)
        while view:
            written = os.write(self._fd, view)
            view = view[written:]
        self.bytes_written += len(data)

    def write(self, batch: Batch) -> None:
        """A segment per group with data in ``batch`` (yielding the GIL in between)."""
        from nptdms import ChannelObject

        layout = self.layout
        if batch.rows:
            t, values, status = batch.scp_rows
            for group, table in (("SCP", values), ("SCP_status", status)):
                columns = np.ascontiguousarray(table.T)
                self._segment([ChannelObject(group, "time_s", t.copy())])
                step = SCP_CHANNELS_PER_SEGMENT
                for first in range(0, len(layout.scp), step):
                    specs = layout.scp[first : first + step]
                    self._segment(
                        ChannelObject(group, spec.name, columns[first + k])
                        for k, spec in enumerate(specs)
                    )
                    yield_gil()
        if batch.rcp and layout.rcp:
            self._write_rcp(batch)
        if batch.commands:
            times = np.array([row[0] for row in batch.commands], dtype=np.float64)
            table = np.array([row[1] for row in batch.commands], dtype=np.float64).reshape(
                len(batch.commands), len(layout.commands)
            )
            objects = [ChannelObject("commands", "time_s", times)]
            objects += [
                ChannelObject("commands", spec.name, np.ascontiguousarray(table[:, k]))
                for k, spec in enumerate(layout.commands)
            ]
            self._segment(objects)
        if batch.events:
            self._segment(
                [
                    ChannelObject("events", "time_s", np.array([e[0] for e in batch.events])),
                    ChannelObject("events", "kind", _text([e[1] for e in batch.events])),
                    ChannelObject("events", "text", _text([e[2] for e in batch.events])),
                ]
            )

    def _write_rcp(self, batch: Batch) -> None:
        from nptdms import ChannelObject

        props = None
        if not self._rcp_started:  # the waveform's start: its first sample in this file
            props = {"wf_start_offset": float(batch.rcp[0].start_s)}
        self._rcp_started = True
        step = RCP_CHANNELS_PER_SEGMENT
        specs = self.layout.rcp
        for first in range(0, len(specs), step):
            rows = slice(first, first + step)
            samples = np.concatenate([block.samples[rows] for block in batch.rcp], axis=1)
            self._segment(
                ChannelObject("RCP", spec.name, samples[k], properties=props)
                for k, spec in enumerate(specs[rows])
            )
            yield_gil()
        sequence = np.array([block.sequence for block in batch.rcp], dtype=np.int64)
        starts = np.array([block.start_s for block in batch.rcp], dtype=np.float64)
        self._segment(
            [
                ChannelObject("RCP_blocks", "sequence", sequence),
                ChannelObject("RCP_blocks", "start_s", starts),
            ]
        )

    def sync(self) -> None:
        os.fsync(self._fd)

    def close(self) -> None:
        os.fsync(self._fd)
        os.close(self._fd)


def _text(items: list[str]) -> NDArray[np.str_]:
    """Strings for a TDMS string channel (never an empty string array of width 0)."""
    return np.array([str(item) for item in items], dtype=np.str_)
