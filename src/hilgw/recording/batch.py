"""The in-memory buffer the cycle thread fills: a batch of about one second of data.

The cycle thread only copies readings into preallocated arrays and appends references
(an RCP block is kept as is: the acquisition never reuses a finished block), so a cycle
pays a few microseconds; the writer thread turns a finished batch into file segments.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from hilgw.endpoints.audit_entry import AuditEntry

#: how long the writer thread sleeps between pieces of work: a sleep (not ``sleep(0)``,
#: after which the writer may take the GIL straight back) lets the cycle thread run
YIELD_S = 0.0002


def yield_gil() -> None:
    """Let the cycle thread have the GIL between two pieces of the writer's work."""
    time.sleep(YIELD_S)


@dataclass(frozen=True, slots=True)
class Frame:
    """One CAN frame as it was seen at bench time ``t_s`` (a copy: the bus reuses its
    Message objects). ``tx``: sent by the gateway."""

    t_s: float
    arbitration_id: int
    data: bytes
    is_extended_id: bool
    is_error_frame: bool
    is_remote_frame: bool
    tx: bool


@dataclass(frozen=True, slots=True)
class RcpBlock:
    """One completed RCP block: its sequence number, first sample's bench time and
    samples (channels x samples); ``first_sample`` is that sample's index (per channel,
    since t = 0), so a jump from the previous block's end is a gap of exactly that many
    samples (a skip-ahead, a block shed or missed)."""

    sequence: int
    start_s: float
    samples: NDArray[np.float32]
    first_sample: int


@dataclass(slots=True)
class Batch:
    """Everything recorded between two hand-overs to the writer."""

    scp_time_s: NDArray[np.float64]
    scp_values: NDArray[np.float64]
    scp_status: NDArray[np.uint16]
    rows: int = 0
    rcp: list[RcpBlock] = field(default_factory=list)
    commands: list[tuple[float, tuple[float, ...]]] = field(default_factory=list)
    events: list[tuple[float, str, str]] = field(default_factory=list)
    frames: list[Frame] = field(default_factory=list)
    #: the command audit log's new entries (audit.csv: one file, never split or shed)
    audit: list[AuditEntry] = field(default_factory=list)
    #: bench time of the first cycle in the batch (nan until one was recorded)
    start_s: float = math.nan
    #: the part ends with this batch (time rotation): the next batch starts a new file
    part_end: bool = False

    @classmethod
    def empty(cls, capacity_rows: int, scp_channels: int) -> Batch:
        return cls(
            scp_time_s=np.empty(capacity_rows, dtype=np.float64),
            scp_values=np.empty((capacity_rows, scp_channels), dtype=np.float64),
            scp_status=np.empty((capacity_rows, scp_channels), dtype=np.uint16),
        )

    @property
    def full(self) -> bool:
        return self.rows >= len(self.scp_time_s)

    @property
    def is_empty(self) -> bool:
        """Nothing for the part's files (audit entries go to audit.csv, not to a part)."""
        return not (self.rows or self.rcp or self.commands or self.events or self.frames)

    def add_scp(self, t_s: float, values: Sequence[float], status: Sequence[int]) -> None:
        """One SCP row: every channel's latest reading at bench time ``t_s``."""
        k = self.rows
        self.scp_time_s[k] = t_s
        self.scp_values[k] = values
        self.scp_status[k] = status
        self.rows = k + 1

    def shed_rcp(self) -> int:
        """Drop the RCP blocks (the writer is behind); returns how many. The samples
        become a marked gap in the TDMS file, like a DAQ buffer overrun."""
        shed = len(self.rcp)
        self.rcp = []
        return shed

    def shed_bulk(self) -> tuple[int, int]:
        """Drop the SCP rows and CAN frames too, freeing their arrays (the writer is far
        behind); the commands, events and a part end stay, so every part still starts
        with the commands in force. Returns the rows and frames dropped."""
        rows, frames = self.rows, len(self.frames)
        channels = self.scp_values.shape[1]
        self.scp_time_s = np.empty(0, dtype=np.float64)
        self.scp_values = np.empty((0, channels), dtype=np.float64)
        self.scp_status = np.empty((0, channels), dtype=np.uint16)
        self.rows = 0
        self.frames = []
        return rows, frames

    def split_at(self, t_s: float, capacity_rows: int) -> Batch:
        """Close this batch at bench time ``t_s``: frames and events at or after it move
        to the returned new batch (they were taken earlier in the same cycle)."""
        new = Batch.empty(capacity_rows, self.scp_values.shape[1])
        new.frames = [f for f in self.frames if f.t_s >= t_s]
        self.frames = [f for f in self.frames if f.t_s < t_s]
        new.events = [e for e in self.events if e[0] >= t_s]
        self.events = [e for e in self.events if e[0] < t_s]
        if new.frames or new.events:
            new.start_s = t_s
        return new

    @property
    def scp_rows(self) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.uint16]]:
        """The filled part of the SCP arrays: time, values, status."""
        n = self.rows
        return self.scp_time_s[:n], self.scp_values[:n], self.scp_status[:n]
