"""The block the gateway shares with its OPC UA server process.

Why a block and not messages: asyncua costs hundreds of microseconds per request, so the
server runs in its own process (as Modbus does), and the gateway's cycle must pay a
bounded copy per publish whatever clients do. The gateway writes the process image
(values, ADC counts, status bits, sample times), every sample of the cycle into a sample
ring (so a server the scheduler left aside for a while still loses none), the latest RCP
block and the newest
status record (JSON, at its period) under a sequence lock (odd: a write in progress; a
reader copies and retries when the counter was odd or moved), so a client never sees
two cycles mixed. The other way, the server's counters (written only by the server) and
the ring of accepted writes (:class:`~hilgw.endpoints.modbus.writes.WriteQueue`, the
same single-producer single-consumer ring as Modbus's) come back; the cycle takes at most
:data:`MAX_WRITES_PER_POLL` records per poll.

Layout: uint64 sequence | int64 stats[STATS] | float64 epoch | float64 values[n] | int64 counts[n] |
float64 sample_time_s[n] | uint8 status[n] (pad 8) | uint64 rcp_blocks |
float64 rcp_block_start_s | float32 rcp[n_rcp][block] (pad 8) | uint32 status_bytes |
pad | uint8 status_json[STATUS_BYTES] | sample ring (uint64 head | pad | int32 index[S] |
uint8 status[S] | float64 value[S] | float64 time[S]) | write queue.
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass
from multiprocessing import resource_tracker, shared_memory

import numpy as np
from numpy.typing import NDArray

from hilgw.endpoints.modbus.writes import WriteQueue, queue_size
from hilgw.errors import EndpointError

#: the server's counters (the endpoint reports them as ``server_<name>``)
STATS = (
    "writes_queued",  # accepted writes put in the ring
    "writes_busy",  # accepted writes refused: the ring was full (BadResourceUnavailable)
    "rejected_out_of_range",  # BadOutOfRange
    "rejected_access_denied",  # BadUserAccessDenied
    "rejected_type",  # BadTypeMismatch
    "trip_resets",  # TripReset calls accepted
    "sessions",  # sessions activated
    "refreshes",  # copies of the block taken into the address space
    "values_written",  # variable values changed by those copies
    "refresh_us",  # time those copies took, microseconds in all
    "status_truncated",  # status records too long for the block (the old one kept)
    "refresh_torn",  # refreshes skipped: the gateway was writing through every retry
    "samples_lost",  # samples overwritten in the sample ring before the server took them
)
STAT_INDEX = {name: k for k, name in enumerate(STATS)}
#: bytes for the status record's JSON (a record is about 700 bytes)
STATUS_BYTES = 8192
#: samples the sample ring holds: about 2.5 s of the default profile's ~6,600 samples/s,
#: so a server process the scheduler leaves aside that long still loses none
SAMPLE_SLOTS = 16384
#: write records the ring holds, and the most the cycle takes per poll
WRITE_SLOTS = 256
MAX_WRITES_PER_POLL = 4
READ_RETRIES = 1_000


def _aligned(size: int, to: int = 8) -> int:
    return (size + to - 1) // to * to


@dataclass(frozen=True, slots=True)
class BlockLayout:
    """The sizes the block is cut into; picklable, so the server process gets the same."""

    n_channels: int
    n_rcp: int
    block_samples: int
    commands: tuple[str, ...]
    write_slots: int = WRITE_SLOTS

    @property
    def _offsets(self) -> dict[str, int]:
        n = self.n_channels
        at = 8 + 8 * len(STATS)
        offsets = {"epoch": at}
        at += 8
        offsets["values"] = at
        at += 8 * n
        offsets["counts"] = at
        at += 8 * n
        offsets["sample_time"] = at
        at += 8 * n
        offsets["status"] = at
        at = _aligned(at + n)
        offsets["rcp_blocks"] = at
        offsets["rcp_start"] = at + 8
        at += 16
        offsets["rcp"] = at
        at = _aligned(at + 4 * self.n_rcp * self.block_samples)
        offsets["status_bytes"] = at
        at += 8
        offsets["status_json"] = at
        at = _aligned(at + STATUS_BYTES)
        offsets["sample_head"] = at
        at += 64  # a cache line of its own
        offsets["sample_index"] = at
        at += 4 * SAMPLE_SLOTS
        offsets["sample_status"] = at
        at = _aligned(at + SAMPLE_SLOTS)
        offsets["sample_value"] = at
        at += 8 * SAMPLE_SLOTS
        offsets["sample_time"] = at
        at += 8 * SAMPLE_SLOTS
        offsets["queue"] = at
        offsets["end"] = at + queue_size(len(self.commands), self.write_slots)
        return offsets

    @property
    def size(self) -> int:
        return self._offsets["end"]


@dataclass(frozen=True, slots=True)
class Snapshot:
    """One consistent copy of what the gateway wrote (the server's side)."""

    values: NDArray[np.float64]
    counts: NDArray[np.int64]
    sample_time_s: NDArray[np.float64]
    status: NDArray[np.uint8]
    rcp_blocks: int
    rcp_block_start_s: float
    rcp: NDArray[np.float32] | None  # None: the block did not change since ``rcp_seen``
    status_json: bytes


@dataclass(frozen=True, slots=True)
class Samples:
    """Samples taken from the ring, oldest first, and the tail to take from next."""

    tail: int
    index: NDArray[np.int32]
    value: NDArray[np.float64]
    status: NDArray[np.uint8]
    time_s: NDArray[np.float64]


class SharedBlock:
    """Views on the shared block: ``create`` on the gateway's side, ``attach`` in the server."""

    def __init__(
        self, memory: shared_memory.SharedMemory, layout: BlockLayout, owner: bool
    ) -> None:
        self.memory = memory
        self.layout = layout
        self.owner = owner
        buf = memory.buf
        if buf is None:
            raise EndpointError("the OPC UA shared block is closed")
        o = layout._offsets
        n = layout.n_channels
        self.sequence: NDArray[np.uint64] = np.ndarray((1,), np.uint64, buf, 0)
        self.stats: NDArray[np.int64] = np.ndarray((len(STATS),), np.int64, buf, 8)
        #: wall time at bench time 0 (NaN until the first cycle published)
        self.epoch: NDArray[np.float64] = np.ndarray((1,), np.float64, buf, o["epoch"])
        self.values: NDArray[np.float64] = np.ndarray((n,), np.float64, buf, o["values"])
        self.counts: NDArray[np.int64] = np.ndarray((n,), np.int64, buf, o["counts"])
        self.sample_time_s: NDArray[np.float64] = np.ndarray(
            (n,), np.float64, buf, o["sample_time"]
        )
        self.status: NDArray[np.uint8] = np.ndarray((n,), np.uint8, buf, o["status"])
        self.rcp_blocks: NDArray[np.uint64] = np.ndarray((1,), np.uint64, buf, o["rcp_blocks"])
        self.rcp_start: NDArray[np.float64] = np.ndarray((1,), np.float64, buf, o["rcp_start"])
        self.rcp: NDArray[np.float32] = np.ndarray(
            (layout.n_rcp, layout.block_samples), np.float32, buf, o["rcp"]
        )
        self.status_bytes: NDArray[np.uint32] = np.ndarray((1,), np.uint32, buf, o["status_bytes"])
        self.status_json: NDArray[np.uint8] = np.ndarray(
            (STATUS_BYTES,), np.uint8, buf, o["status_json"]
        )
        #: every sample the cycle took, in order (one writer: ``head`` moves after the
        #: entries; the reader keeps its own tail and drops what was overwritten)
        self.sample_head: NDArray[np.uint64] = np.ndarray((1,), np.uint64, buf, o["sample_head"])
        self.sample_index: NDArray[np.int32] = np.ndarray(
            (SAMPLE_SLOTS,), np.int32, buf, o["sample_index"]
        )
        self.sample_status: NDArray[np.uint8] = np.ndarray(
            (SAMPLE_SLOTS,), np.uint8, buf, o["sample_status"]
        )
        self.sample_value: NDArray[np.float64] = np.ndarray(
            (SAMPLE_SLOTS,), np.float64, buf, o["sample_value"]
        )
        self.sample_time: NDArray[np.float64] = np.ndarray(
            (SAMPLE_SLOTS,), np.float64, buf, o["sample_time"]
        )
        self.writes = WriteQueue(buf, o["queue"], layout.commands, layout.write_slots)

    @classmethod
    def create(cls, layout: BlockLayout) -> SharedBlock:
        memory = shared_memory.SharedMemory(create=True, size=layout.size)
        block = cls(memory, layout, owner=True)
        block.sequence[0] = 0
        block.stats[:] = 0
        block.epoch[0] = np.nan
        block.rcp_blocks[0] = 0
        block.status_bytes[0] = 0
        block.sample_head[0] = 0
        block.writes.reset()
        return block

    @classmethod
    def attach(cls, name: str, layout: BlockLayout) -> SharedBlock:
        memory = shared_memory.SharedMemory(name=name)
        # the creator unlinks it; this process's tracker must not (Python < 3.13)
        resource_tracker.unregister(memory._name, "shared_memory")  # type: ignore[attr-defined]
        return cls(memory, layout, owner=False)

    @property
    def name(self) -> str:
        return self.memory.name

    # -- the gateway's side (the cycle thread) --

    def write_image(
        self,
        values: list[float],
        counts: list[int],
        status: list[int],
        sample_time_s: list[float],
    ) -> None:
        """Copy the process image in (four bounded list-to-array copies)."""
        self.sequence[0] += 1
        self.values[:] = values
        self.counts[:] = counts
        self.status[:] = status
        self.sample_time_s[:] = sample_time_s
        self.sequence[0] += 1

    def write_samples(
        self, sampled: list[int], values: list[float], status: list[int], t_s: float
    ) -> None:
        """Append this cycle's samples (``sampled``: their channel indices) to the ring."""
        n = len(sampled)
        if not n:
            return
        head = int(self.sample_head[0])
        slots = np.arange(head, head + n) % SAMPLE_SLOTS
        self.sample_index[slots] = sampled
        self.sample_value[slots] = [values[k] for k in sampled]
        self.sample_status[slots] = [status[k] for k in sampled]
        self.sample_time[slots] = t_s
        self.sample_head[0] = head + n  # only now: the entries are whole

    def take_samples(self, tail: int) -> Samples:
        """The samples from ``tail`` on, the ones overwritten before or while they were
        copied dropped and counted (``samples_lost``)."""
        head = int(self.sample_head[0])
        first = max(tail, head - SAMPLE_SLOTS)
        slots = np.arange(first, head) % SAMPLE_SLOTS
        index, value = self.sample_index[slots], self.sample_value[slots]
        status, times = self.sample_status[slots], self.sample_time[slots]
        # entries the writer may have reused while they were copied: dropped
        safe = max(first, int(self.sample_head[0]) - SAMPLE_SLOTS)
        if safe > tail:
            self.count("samples_lost", safe - tail)
        keep = safe - first
        return Samples(head, index[keep:], value[keep:], status[keep:], times[keep:])

    def write_rcp(self, block: NDArray[np.float32], blocks: int, start_s: float) -> None:
        self.sequence[0] += 1
        self.rcp[:] = block
        self.rcp_start[0] = start_s
        self.rcp_blocks[0] = blocks
        self.sequence[0] += 1

    def write_status(self, text: bytes) -> bool:
        """False: too long for the block (the previous record stays)."""
        if len(text) > STATUS_BYTES:
            return False
        self.sequence[0] += 1
        self.status_json[: len(text)] = np.frombuffer(text, np.uint8)
        self.status_bytes[0] = len(text)
        self.sequence[0] += 1
        return True

    # -- the server's side --

    def read(self, rcp_seen: int) -> Snapshot | None:
        """A consistent copy (the RCP block only when it is not block ``rcp_seen``), or
        None when the writer held the lock through every retry (the gateway's cycle
        thread can lose the GIL mid-write for a switch interval): the caller tries again
        at its next refresh rather than take a torn copy."""
        sequence = self.sequence
        for _ in range(READ_RETRIES):
            before = int(sequence[0])
            if before & 1:
                continue
            snapshot = self._copy(rcp_seen)
            if int(sequence[0]) == before:
                return snapshot
        return None

    def _copy(self, rcp_seen: int) -> Snapshot:
        blocks = int(self.rcp_blocks[0])
        size = int(self.status_bytes[0])
        return Snapshot(
            self.values.copy(),
            self.counts.copy(),
            self.sample_time_s.copy(),
            self.status.copy(),
            blocks,
            float(self.rcp_start[0]),
            self.rcp.copy() if blocks != rcp_seen else None,
            self.status_json[:size].tobytes(),
        )

    def count(self, stat: str, by: int = 1) -> None:
        self.stats[STAT_INDEX[stat]] += by

    def close(self) -> None:
        self.writes.release()
        del self.sequence, self.stats, self.epoch, self.values, self.counts, self.sample_time_s
        del self.status, self.rcp_blocks, self.rcp_start, self.rcp
        del self.status_bytes, self.status_json, self.sample_head, self.sample_index
        del self.sample_status, self.sample_value, self.sample_time
        with contextlib.suppress(BufferError):
            self.memory.close()
        if self.owner:
            with contextlib.suppress(FileNotFoundError):
                self.memory.unlink()
