"""The register image the gateway shares with its Modbus server process.

The server runs in its own process (a request costs a pymodbus-class server hundreds of
microseconds of CPU; in the gateway's process that would stall the 1 kHz loop on the
GIL), so measurements cross over in shared memory: the input-register words and the
discrete-input bits, refreshed by the gateway every cycle under a sequence lock (the
writer makes the counter odd, writes, makes it even; a reader copies and retries when
the counter was odd or moved), so one read request never mixes two cycles and never
shows half a float. A stale fault holds slots: a write then leaves them with the values
they had before it (restored inside the write, so no reader ever sees them move).

The other direction shares the block too, so that the gateway's cycle does bounded work
whatever the clients send: the server's statistics and its refusals counted by reason
(written only by the server; the gateway reads them as counters, never one message per
request), and the ring of accepted writes (:mod:`writes`).

Layout: uint64 sequence | int64 statistics[STATS] | int64 rejections[REJECTIONS] |
uint16 words[n_words] | uint8 bits[n_bits] | pad to 8 | write queue | refusal queue.
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass
from multiprocessing import resource_tracker, shared_memory
from typing import TypeVar

import numpy as np
from numpy.typing import NDArray

from hilgw.endpoints.modbus.register_map import RegisterMap
from hilgw.endpoints.modbus.writes import (
    REFUSAL_QUEUE_SLOTS,
    WRITE_QUEUE_SLOTS,
    RefusalQueue,
    WriteQueue,
    queue_size,
    refusal_queue_size,
)

STATS = (
    "requests",
    "exceptions",
    "dropped_frames",
    "connections",
    "refused_connections",
    # injected bus faults: answered with the fault's exception code, answered late, dropped
    "fault_exceptions",
    "fault_delayed",
    "fault_unanswered",
    # every refusal (the sum of the rejections by reason, moved after them): the gateway
    # reads the reasons only when this moved
    "rejected",
    # connection management: open now (a level), closed for a newcomer, closed idle
    "open_connections",
    "connections_evicted",
    "connections_idle_closed",
    # output limits and fair service: a client's answers piled up unread (its requests
    # are not read until they drain), a turn ended at the frame bound with frames
    # waiting, an answer dropped (the serial line's output is full)
    "output_paused",
    "turns_bounded",
    "output_dropped",
    # the write queue: accepted writes queued for the cycle, writes refused 06 (full)
    "writes_queued",
    "writes_busy",
)
STAT_INDEX = {name: k for k, name in enumerate(STATS)}
#: the reasons a refusal is counted under (``rejected_<reason>`` in the endpoint's
#: counters); anything else is ``other``
REJECTIONS = (
    # exception answers (pdu.EXCEPTION_REASONS)
    "illegal_function",
    "illegal_address",
    "illegal_value",
    "device_failure",
    "device_busy",
    "unknown_unit",
    # frames dropped (framing.FramingError reasons, the server's own)
    "empty_pdu",
    "bad_mbap_length",
    "bad_protocol_id",
    "incomplete_frame",
    "bad_crc",
    "short_frame",
    "long_frame",
    # connections refused
    "refused_address",
    "refused_limit",
    "other",
)
REJECTION_INDEX = {name: k for k, name in enumerate(REJECTIONS)}
READ_RETRIES = 10_000
T = TypeVar("T", bound=np.generic)


@dataclass(frozen=True, slots=True)
class HeldSlots:
    """Word and bit slots a write leaves as they were (stale measurements)."""

    words: NDArray[np.intp]
    bits: NDArray[np.intp]
    channels: int  # how many channels these slots hold


@dataclass(frozen=True, slots=True)
class ImageLayout:
    """Sizes of the two measurement tables (compact slots, not protocol addresses) and the
    command names a write record can carry."""

    n_words: int
    n_bits: int
    commands: tuple[str, ...] = ()
    write_slots: int = WRITE_QUEUE_SLOTS

    @classmethod
    def of(cls, register_map: RegisterMap) -> ImageLayout:
        words = sum(e.words for e in register_map.table("input_register"))
        writable = [e.channel.name for e in register_map.entries if e.writable]
        return cls(words, len(register_map.table("discrete_input")), tuple(dict.fromkeys(writable)))

    @property
    def words_offset(self) -> int:
        return 8 + 8 * len(STATS) + 8 * len(REJECTIONS)

    @property
    def queue_offset(self) -> int:
        end = self.words_offset + 2 * self.n_words + max(1, self.n_bits)
        return (end + 7) // 8 * 8

    @property
    def refusals_offset(self) -> int:
        return self.queue_offset + queue_size(len(self.commands), self.write_slots)

    @property
    def size(self) -> int:
        return self.refusals_offset + refusal_queue_size(REFUSAL_QUEUE_SLOTS)


class RegisterImage:
    """Views on the shared block; ``create`` on the gateway side, ``attach`` in the server."""

    def __init__(self, memory: shared_memory.SharedMemory, layout: ImageLayout, owner: bool):
        self.memory = memory
        self.layout = layout
        self.owner = owner
        buf = memory.buf
        assert buf is not None, "the shared block is closed"
        self.sequence: NDArray[np.uint64] = np.ndarray((1,), np.uint64, buf, 0)
        self.stats: NDArray[np.int64] = np.ndarray((len(STATS),), np.int64, buf, 8)
        self.rejections: NDArray[np.int64] = np.ndarray(
            (len(REJECTIONS),), np.int64, buf, 8 + 8 * len(STATS)
        )
        start = layout.words_offset
        self.words: NDArray[np.uint16] = np.ndarray((layout.n_words,), np.uint16, buf, start)
        self.bits: NDArray[np.uint8] = np.ndarray(
            (layout.n_bits,), np.uint8, buf, start + 2 * layout.n_words
        )
        #: accepted writes, server -> cycle
        self.writes = WriteQueue(buf, layout.queue_offset, layout.commands, layout.write_slots)
        #: refusals with their peer and detail, server -> cycle (the audit log's)
        self.refused = RefusalQueue(buf, layout.refusals_offset, REFUSAL_QUEUE_SLOTS)
        #: slots the writes leave unchanged (the writer's side; None: refresh everything)
        self.held: HeldSlots | None = None
        self._kept: tuple[HeldSlots, NDArray[np.uint16], NDArray[np.uint8]] | None = None

    @classmethod
    def create(cls, layout: ImageLayout) -> RegisterImage:
        memory = shared_memory.SharedMemory(create=True, size=layout.size)
        image = cls(memory, layout, owner=True)
        image.sequence[0] = 0
        image.stats[:] = 0
        image.rejections[:] = 0
        image.writes.reset()
        image.refused.reset()
        return image

    @classmethod
    def attach(cls, name: str, layout: ImageLayout) -> RegisterImage:
        memory = shared_memory.SharedMemory(name=name)
        # the creator unlinks it; this process's resource tracker must not (Python < 3.13
        # registers every attach and would unlink the block when this process exits)
        resource_tracker.unregister(memory._name, "shared_memory")  # type: ignore[attr-defined]
        return cls(memory, layout, owner=False)

    @property
    def name(self) -> str:
        return self.memory.name

    def begin_write(self) -> None:
        self.sequence[0] += 1  # odd: a write is in progress
        held = self.held
        if held is not None:  # copies (fancy indexing) of what the held slots hold now
            self._kept = (held, self.words[held.words], self.bits[held.bits])

    def end_write(self) -> None:
        kept = self._kept
        if kept is not None:
            held, words, bits = kept
            self.words[held.words] = words
            self.bits[held.bits] = bits
            self._kept = None
        self.sequence[0] += 1

    def read_words(self, slots: NDArray[np.intp]) -> NDArray[np.uint16]:
        """A consistent copy of the words at ``slots`` (one cycle's values)."""
        return self._consistent(self.words, slots)

    def read_bits(self, slots: NDArray[np.intp]) -> NDArray[np.uint8]:
        return self._consistent(self.bits, slots)

    def _consistent(self, table: NDArray[T], slots: NDArray[np.intp]) -> NDArray[T]:
        sequence = self.sequence
        for _ in range(READ_RETRIES):
            before = int(sequence[0])
            if before & 1:
                continue
            copy = table[slots]
            if int(sequence[0]) == before:
                return copy
        return table[slots]  # the writer is gone mid-write: the newest words there are

    def close(self) -> None:
        # drop the numpy views first: SharedMemory.close refuses while buffers are exported
        self.writes.release()
        self.refused.release()
        del self.sequence, self.stats, self.rejections, self.words, self.bits
        with contextlib.suppress(BufferError):  # a view held elsewhere: unmapped at exit
            self.memory.close()
        if self.owner:
            self.memory.unlink()
