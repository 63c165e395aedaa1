"""The recorder: an endpoint (kind ``recorder``) that writes every run from start to stop.

Driven by the runtime like the fieldbus adapters, it reads the same data they do: each
``publish`` copies the SCP readings when any channel was sampled this cycle, keeps each
completed RCP block, notes the commands in force when they changed; ``event`` keeps the
gateway's events, and a tap on the CAN endpoint copies every frame sent or received.
About once a second (wall clock; sooner when ``batch_rows`` rows are buffered, as in fast
runs) the batch goes to the writer thread (:mod:`hilgw.recording.writer`), which appends
a segment to every file and fsyncs them: after a SIGKILL every file is readable and at
most the last second is missing. Time rotation is cut here, at the first cycle at or after
each boundary, so consecutive parts hold the run without a gap or an overlap.

RCP that fell behind is reported, not hidden: ``stats`` carries the acquisition's lag
(``rcp_lag_ms``, ``rcp_lag_max_ms``), its skip-aheads (``rcp_overflows``,
``rcp_samples_skipped``), the gaps written as NaN into the TDMS waveforms (``rcp_gaps``,
``rcp_gap_samples``) and what a writer that was behind in real time shed
(``rcp_blocks_shed``, ``scp_rows_shed``; offline the cycle waits for it instead). A gap
longer than ``NAN_FILL_MAX_S`` (a host that stalled for seconds: a paused VM) is not
filled: the part ends before it and the next part's waveforms start after it, so a
stall of an hour does not write an hour of NaN.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from importlib.metadata import PackageNotFoundError, version
from typing import TYPE_CHECKING, Any

from hilgw.channels.acquisition import Acquisition
from hilgw.endpoints.base import CommandUpdate, Endpoint
from hilgw.errors import CommandRejectedError
from hilgw.recording.batch import Batch, Frame, RcpBlock
from hilgw.recording.layout import Properties, RecordingLayout
from hilgw.recording.params import RecordParams
from hilgw.recording.writer import RecordingWriter

#: the longest RCP gap written as NaN samples; a longer one ends the part (bench seconds)
NAN_FILL_MAX_S = 5.0
#: audit entries one batch (about a second) holds for audit.csv; beyond, counted
#: ``audit_shed`` (the log is rate-limited at its source, so this is a backstop)
MAX_AUDIT_PER_BATCH = 2000

if TYPE_CHECKING:
    import can

    from hilgw.endpoints.audit_entry import AuditEntry
    from hilgw.endpoints.can.endpoint import CanEndpoint
    from hilgw.runtime.gateway import Gateway


class RecorderEndpoint(Endpoint):
    """Records SCP, RCP, commands, events and CAN frames of one gateway."""

    kind = "recorder"

    def __init__(
        self,
        params: RecordParams,
        acquisition: Acquisition,
        commands: dict[str, float],
        *,
        bench_time_s: Callable[[], float],
        root: Properties | None = None,
        can_endpoint: CanEndpoint | None = None,
        realtime: bool = False,
    ) -> None:
        super().__init__()
        self.params = params
        #: the cycle keeps deadlines: a writer that is behind sheds, never blocks it
        self.realtime = realtime
        self.acquisition = acquisition
        self.commands = commands  # the gateway's CommandState.values, updated in place
        self.bench_time_s = bench_time_s
        self.layout = RecordingLayout.of(acquisition, list(commands))
        self.can_endpoint = can_endpoint
        self._tx_ids: frozenset[int] = frozenset()
        if can_endpoint is not None:
            frames = can_endpoint.layout.frames
            self._tx_ids = frozenset(f.frame_id for f in frames if f.direction == "tx")
        self.root: Properties = {"software": f"hilgw {_version()}", **(root or {})}
        self.writer: RecordingWriter | None = None
        self._batch = Batch.empty(params.batch_rows, len(self.layout.scp))
        self._blocks_seen = 0
        self._skipped_seen = 0  # the acquisition's rcp_samples_skipped at the last cycle
        self._last_commands: tuple[float, ...] | None = None
        #: the previous cycle's bench time: commands applied in a cycle act from it on
        self._previous_t_s = math.nan
        self._next_flush_s = math.inf  # wall clock (time.monotonic)
        self._part_end_s = params.rotate_s if params.rotate_s is not None else math.inf

    # -- lifecycle --

    def _start(self) -> None:
        # the heavy imports here, on the starting thread, not on the writer thread while
        # the cycle runs (an import holds the GIL for a long time)
        if self.params.tdms:
            import nptdms  # type: ignore[import-untyped]  # noqa: F401
        if self.params.mdf4:
            import asammdf.blocks.conversion_utils
            import asammdf.blocks.v4_blocks  # noqa: F401
        if self.params.can_log and self.can_endpoint is not None:
            import can  # noqa: F401

        start_epoch_s = time.time() - self.bench_time_s()
        self.root["start_epoch_s"] = start_epoch_s
        can_channel = None
        if self.can_endpoint is not None:
            can_channel = str(self.can_endpoint.channel)
            self.can_endpoint.taps.append(self._tap)
        self.writer = RecordingWriter(
            self.params,
            self.layout,
            self.root,
            can_channel=can_channel,
            start_epoch_s=start_epoch_s,
            realtime=self.realtime,
        )
        self.writer.start()
        self._blocks_seen = self.acquisition.blocks_completed
        self._skipped_seen = self.acquisition.rcp_samples_skipped
        self._next_flush_s = time.monotonic() + self.params.flush_period_s

    def _stop(self) -> None:
        if self.can_endpoint is not None and self._tap in self.can_endpoint.taps:
            self.can_endpoint.taps.remove(self._tap)
        writer = self.writer
        if writer is None:
            return
        self._hand_over()
        writer.close()
        self.counters["write_errors"] = writer.errors
        self.counters["bytes_written"] = writer.bytes_written
        self.counters["files"] = len(writer.paths)

    def stats(self) -> dict[str, int]:
        """The recorder's counters with the acquisition's RCP health and the writer's:
        whether the recording kept up, and what is missing if it did not."""
        out = dict(self.counters)
        out.update(self.acquisition.stats())
        writer = self.writer
        if writer is not None:
            out["write_errors"] = writer.errors
            out["write_ms_max"] = round(writer.write_s_max * 1e3)
            out["queue_waiting"] = writer.waiting
            out["queue_waiting_max"] = writer.waiting_max
            out["submit_waits"] = writer.submit_waits
            out["rcp_gaps"] = writer.rcp_gaps
            out["rcp_gap_samples"] = writer.rcp_gap_samples
            out["rcp_blocks_shed"] = writer.rcp_blocks_shed
            out["scp_rows_shed"] = writer.scp_rows_shed
            out["can_frames_shed"] = writer.frames_shed
            out["audit_rows"] = writer.audit_rows
        return out

    # -- what the runtime drives --

    def _poll_internal(self, timeout_s: float) -> list[CommandUpdate | CommandRejectedError]:
        return []  # a recorder takes no commands

    def _publish_internal(self, t_s: float) -> int:
        if self.writer is None:
            return 0
        batch = self._batch
        if t_s + 1e-9 >= self._part_end_s:
            self._rotate(t_s)
            batch = self._batch
        if batch.rows == 0 and math.isnan(batch.start_s):
            batch.start_s = t_s
        acquisition = self.acquisition
        skipped = acquisition.rcp_samples_skipped
        if skipped != self._skipped_seen:  # RCP skipped ahead in this cycle
            long_gap = skipped - self._skipped_seen > NAN_FILL_MAX_S * self.layout.rcp_rate_hz
            self._skipped_seen = skipped
            if long_gap:
                self.counters["rcp_long_gaps"] += 1
                self._hand_over(part_end=True)  # this cycle starts the next part,
                self._last_commands = None  # with the commands in force
                batch = self._batch
                batch.start_s = t_s
        scp = acquisition.scp
        if scp.last_sampled:
            batch.add_scp(t_s, scp.values, scp.status)
        completed = acquisition.blocks_completed
        if completed != self._blocks_seen and acquisition.latest_block is not None:
            missed = completed - self._blocks_seen - 1
            if missed > 0:
                self.counters["rcp_blocks_missed"] += missed
            self._blocks_seen = completed
            block = RcpBlock(
                completed - 1,
                acquisition.latest_block_start_s,
                acquisition.latest_block,
                acquisition.latest_block_first_sample,
            )
            batch.rcp.append(block)
        commands = tuple(self.commands.values())
        if commands != self._last_commands:
            # A change arrived at this cycle's start and acted on the plant's step from the
            # previous cycle's time to t_s: it is in force from there (as a SCP row at t is
            # the state at t). The commands in force at a part's start are stamped with it.
            changed = self._last_commands is not None and not math.isnan(self._previous_t_s)
            self._last_commands = commands
            batch.commands.append((self._previous_t_s if changed else t_s, commands))
        self._previous_t_s = t_s
        if batch.full or time.monotonic() >= self._next_flush_s:
            self._hand_over()
        return 0

    def event(self, kind: str, text: str, t_s: float) -> None:
        """Kept for the ``events`` group and events.csv."""
        self._batch.events.append((t_s, str(kind), str(text)))

    def audit(self, entry: AuditEntry) -> None:
        """Kept for audit.csv (at most MAX_AUDIT_PER_BATCH a batch; the rest counted)."""
        entries = self._batch.audit
        if len(entries) < MAX_AUDIT_PER_BATCH:
            entries.append(entry)
        else:
            self.counters["audit_shed"] += 1

    def _flush_internal(self) -> int:
        """Lockstep idles between grants: still write about once a second."""
        if self.writer is not None and time.monotonic() >= self._next_flush_s:
            self._hand_over()
        return 0

    def _tap(self, message: can.Message) -> None:
        """Every CAN frame sent or received, copied (the bus reuses its Message objects)."""
        self._batch.frames.append(
            Frame(
                self.bench_time_s(),
                message.arbitration_id,
                bytes(message.data),
                message.is_extended_id,
                message.is_error_frame,
                message.is_remote_frame,
                message.arbitration_id in self._tx_ids and not message.is_error_frame,
            )
        )

    # -- hand-over --

    def _hand_over(self, part_end: bool = False) -> None:
        """Give the current batch to the writer and start a new one."""
        if self.writer is None:
            return
        batch = self._batch
        self._batch = Batch.empty(self.params.batch_rows, len(self.layout.scp))
        batch.part_end = part_end
        self._count(batch)
        self.writer.submit(batch)
        self._next_flush_s = time.monotonic() + self.params.flush_period_s

    def _rotate(self, t_s: float) -> None:
        """Close the part at the boundary just reached; what this cycle records is the
        next part's first row."""
        boundary = self._part_end_s
        batch = self._batch
        self._batch = batch.split_at(boundary, self.params.batch_rows)
        batch.part_end = True
        self._count(batch)
        if self.writer is not None:
            self.writer.submit(batch)
        self._next_flush_s = time.monotonic() + self.params.flush_period_s
        step = self.params.rotate_s or math.inf
        while self._part_end_s <= t_s + 1e-9:
            self._part_end_s += step
        self._last_commands = None  # every part starts with the commands in force

    def _count(self, batch: Batch) -> None:
        counters = self.counters
        counters["scp_rows"] += batch.rows
        counters["rcp_blocks"] += len(batch.rcp)
        counters["can_frames"] += len(batch.frames)
        counters["events"] += len(batch.events)
        counters["audit_entries"] += len(batch.audit)
        counters["batches"] += 1


def recorder_for(gateway: Gateway, params: RecordParams) -> RecorderEndpoint:
    """The recorder of ``gateway``, tapping its CAN endpoint if it has one (add it after
    the other endpoints, so it sees the frames they sent in the same cycle)."""
    from hilgw.endpoints.can.endpoint import CanEndpoint

    can_endpoint = next((e for e in gateway.endpoints if isinstance(e, CanEndpoint)), None)
    profile = gateway.profile
    root: dict[str, Any] = {
        "name": profile.bench.name,
        "bench_id": profile.bench.id,
        "time_mode": gateway.clock.mode,
        "controller": gateway.controller,
        "cycle_s": profile.runtime.cycle_s,
    }
    return RecorderEndpoint(
        params,
        gateway.acquisition,
        gateway.commands.values,
        bench_time_s=lambda: gateway.clock.bench_time_s,
        root=root,
        can_endpoint=can_endpoint,
        realtime=gateway.clock.mode == "realtime",
    )


def set_record_format(gateway: Gateway, record_format: str) -> None:
    """Make the gateway's recorder (not started yet) write TDMS, MDF4 or both."""
    for endpoint in gateway.endpoints:
        if isinstance(endpoint, RecorderEndpoint):
            if endpoint.writer is not None:
                raise RuntimeError("the recorder has started: its format is fixed")
            endpoint.params = endpoint.params.with_format(record_format)


def _version() -> str:
    try:
        return version("hilgw")
    except PackageNotFoundError:
        return "unknown"
