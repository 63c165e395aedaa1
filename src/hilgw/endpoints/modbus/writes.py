"""The bounded path of accepted Modbus writes from the server process to the cycle.

Why: the cycle thread must do the same bounded work each cycle whatever Modbus clients
send. A pipe message per accepted write made the cycle's poll cost grow with the write
rate (and a full pipe would block the server). So an accepted write becomes one record
in a fixed ring in the shared register block: the server process puts it, the gateway's
cycle takes at most :data:`MAX_WRITES_PER_POLL` records per cycle, oldest first, and
applies them at that cycle's boundary (a multi-register write is one record, so it is
applied whole). Records beyond that wait for the next cycles (counted
``writes_deferred``). A write that finds the ring full is not executed: the server
answers exception 06 (server device busy, "retry later") and changes nothing, so what
a client was told always matches what the bench got.

One producer (the server's event loop), one consumer (the cycle thread): the producer
writes the record, then moves ``head``; the consumer reads the records below ``head``,
then moves ``tail``. Each index is one aligned 8-byte word written by one side only (the
same store-ordering assumption as the image's sequence lock; x86-64 and arm64 keep an
aligned 8-byte store whole).

Each record also carries who wrote it (the client's ``host:port``, or the serial line),
up to :data:`PEER_BYTES` bytes, for the audit log (:mod:`hilgw.runtime.audit`).

Layout: uint64 head | pad | uint64 tail | pad | uint16 counts[slots] |
uint16 names[slots][width] | float64 values[slots][width] | uint8 peer_lengths[slots] |
uint8 peers[slots][PEER_BYTES]; width = number of commands.

The refusals travel the same way for the audit log (:class:`RefusalQueue`): a fixed ring
of (reason, peer, detail) records the server puts for every refusal it counts; a full
ring drops the record and counts it (``lost``), the cycle takes at most a few per poll.
The counters by reason stay the shared counters (the ring is only for the audit).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

#: records the ring holds: about 64 ms of a write flood at the cycle's drain rate
WRITE_QUEUE_SLOTS = 256
#: write records the cycle thread takes per cycle (per ``poll``), whatever the clients
#: send. Four covers a controller writing every cycle plus a few other clients; beyond it
#: records wait in the ring (``writes_deferred``) and then the server answers 06.
MAX_WRITES_PER_POLL = 4
_LINE = 64  # head and tail on cache lines of their own
#: the longest peer text a record keeps ("[v6 address]:port" fits)
PEER_BYTES = 48
#: refusal records the ring holds, and the longest detail text one keeps
REFUSAL_QUEUE_SLOTS = 64
DETAIL_BYTES = 160


def _aligned(size: int, to: int = 8) -> int:
    return (size + to - 1) // to * to


def queue_size(n_commands: int, slots: int) -> int:
    """Bytes the ring takes for ``n_commands`` command channels and ``slots`` records."""
    width = max(1, n_commands)
    peers = _aligned(slots) + _aligned(slots * PEER_BYTES)
    return 2 * _LINE + _aligned(2 * slots) + _aligned(2 * slots * width) + 8 * slots * width + peers


def _text(table: NDArray[np.uint8], lengths: NDArray[np.uint8], slot: int) -> str:
    n = int(lengths[slot])
    return table[slot, :n].tobytes().decode("utf-8", "replace") if n else ""


def _store(
    table: NDArray[np.uint8], lengths: NDArray[np.uint8], slot: int, text: bytes, limit: int
) -> None:
    n = min(len(text), limit)
    if n:
        table[slot, :n] = np.frombuffer(text, np.uint8, n)
    lengths[slot] = n


class WriteQueue:
    """The ring on a shared buffer at ``offset`` (8-aligned), over the command names."""

    def __init__(self, buf: memoryview, offset: int, commands: tuple[str, ...], slots: int) -> None:
        self.commands = commands
        self.number = {name: k for k, name in enumerate(commands)}
        self.slots = slots
        width = max(1, len(commands))
        self._head: NDArray[np.uint64] = np.ndarray((1,), np.uint64, buf, offset)
        self._tail: NDArray[np.uint64] = np.ndarray((1,), np.uint64, buf, offset + _LINE)
        at = offset + 2 * _LINE
        self._counts: NDArray[np.uint16] = np.ndarray((slots,), np.uint16, buf, at)
        at += _aligned(2 * slots)
        self._names: NDArray[np.uint16] = np.ndarray((slots, width), np.uint16, buf, at)
        at += _aligned(2 * slots * width)
        self._values: NDArray[np.float64] = np.ndarray((slots, width), np.float64, buf, at)
        at += 8 * slots * width
        self._peer_lengths: NDArray[np.uint8] = np.ndarray((slots,), np.uint8, buf, at)
        at += _aligned(slots)
        self._peers: NDArray[np.uint8] = np.ndarray((slots, PEER_BYTES), np.uint8, buf, at)

    def reset(self) -> None:
        self._head[0] = 0
        self._tail[0] = 0

    def waiting(self) -> int:
        """Records put and not yet taken."""
        return int(self._head[0]) - int(self._tail[0])

    def full(self) -> bool:
        return self.waiting() >= self.slots

    def put(self, values: dict[str, float], peer: bytes = b"") -> bool:
        """Queue one accepted write from ``peer`` (the producer; UTF-8, cut to
        PEER_BYTES); False: the ring is full, nothing queued."""
        head = int(self._head[0])
        if head - int(self._tail[0]) >= self.slots:
            return False
        slot = head % self.slots
        n = len(values)
        self._names[slot, :n] = [self.number[name] for name in values]
        self._values[slot, :n] = list(values.values())
        self._counts[slot] = n
        _store(self._peers, self._peer_lengths, slot, peer, PEER_BYTES)
        self._head[0] = head + 1  # only now: the record is whole
        return True

    def take(self, limit: int) -> list[dict[str, float]]:
        """Up to ``limit`` records, oldest first (the consumer)."""
        return [values for values, _ in self.take_with_peers(limit)]

    def take_with_peers(self, limit: int) -> list[tuple[dict[str, float], str]]:
        """Up to ``limit`` records with who wrote each ("" unknown), oldest first."""
        tail = int(self._tail[0])
        n = min(int(self._head[0]) - tail, limit)
        if n <= 0:
            return []
        commands, slots = self.commands, self.slots
        records: list[tuple[dict[str, float], str]] = []
        for k in range(tail, tail + n):
            slot = k % slots
            count = int(self._counts[slot])
            names = self._names[slot, :count].tolist()
            values = self._values[slot, :count].tolist()
            peer = _text(self._peers, self._peer_lengths, slot)
            records.append(({commands[i]: v for i, v in zip(names, values, strict=True)}, peer))
        self._tail[0] = tail + n  # only now may the producer reuse the slots
        return records

    def release(self) -> None:
        """Drop the views (before the shared block is closed)."""
        del self._head, self._tail, self._counts, self._names, self._values
        del self._peer_lengths, self._peers


def refusal_queue_size(slots: int) -> int:
    """Bytes the refusal ring takes for ``slots`` records."""
    texts = _aligned(slots) + _aligned(slots * PEER_BYTES) + _aligned(slots)
    return 3 * _LINE + _aligned(2 * slots) + texts + _aligned(slots * DETAIL_BYTES)


class RefusalQueue:
    """The ring of refusals (reason index, peer, detail), server -> cycle, for the audit
    log; the same one-producer, one-consumer protocol as :class:`WriteQueue`, plus a
    ``lost`` count the producer alone writes (records that found the ring full)."""

    def __init__(self, buf: memoryview, offset: int, slots: int) -> None:
        self.slots = slots
        self._head: NDArray[np.uint64] = np.ndarray((1,), np.uint64, buf, offset)
        self._tail: NDArray[np.uint64] = np.ndarray((1,), np.uint64, buf, offset + _LINE)
        self._lost: NDArray[np.uint64] = np.ndarray((1,), np.uint64, buf, offset + 2 * _LINE)
        at = offset + 3 * _LINE
        self._reasons: NDArray[np.uint16] = np.ndarray((slots,), np.uint16, buf, at)
        at += _aligned(2 * slots)
        self._peer_lengths: NDArray[np.uint8] = np.ndarray((slots,), np.uint8, buf, at)
        at += _aligned(slots)
        self._peers: NDArray[np.uint8] = np.ndarray((slots, PEER_BYTES), np.uint8, buf, at)
        at += _aligned(slots * PEER_BYTES)
        self._detail_lengths: NDArray[np.uint8] = np.ndarray((slots,), np.uint8, buf, at)
        at += _aligned(slots)
        self._details: NDArray[np.uint8] = np.ndarray((slots, DETAIL_BYTES), np.uint8, buf, at)

    def reset(self) -> None:
        self._head[0] = 0
        self._tail[0] = 0
        self._lost[0] = 0

    @property
    def lost(self) -> int:
        """Refusals that found the ring full (never queued), since the start."""
        return int(self._lost[0])

    def put(self, reason: int, peer: bytes, detail: str) -> bool:
        """Queue one refusal (the producer); False: full, counted as lost."""
        head = int(self._head[0])
        if head - int(self._tail[0]) >= self.slots:
            self._lost[0] += 1
            return False
        slot = head % self.slots
        self._reasons[slot] = reason
        _store(self._peers, self._peer_lengths, slot, peer, PEER_BYTES)
        text = detail.encode("utf-8", "replace")[:DETAIL_BYTES]
        _store(self._details, self._detail_lengths, slot, text, DETAIL_BYTES)
        self._head[0] = head + 1
        return True

    def take(self, limit: int) -> list[tuple[int, str, str]]:
        """Up to ``limit`` refusals (reason index, peer, detail), oldest first."""
        tail = int(self._tail[0])
        n = min(int(self._head[0]) - tail, limit)
        if n <= 0:
            return []
        slots = self.slots
        out: list[tuple[int, str, str]] = []
        for k in range(tail, tail + n):
            slot = k % slots
            out.append(
                (
                    int(self._reasons[slot]),
                    _text(self._peers, self._peer_lengths, slot),
                    _text(self._details, self._detail_lengths, slot),
                )
            )
        self._tail[0] = tail + n
        return out

    def release(self) -> None:
        del self._head, self._tail, self._lost, self._reasons
        del self._peer_lengths, self._peers, self._detail_lengths, self._details
