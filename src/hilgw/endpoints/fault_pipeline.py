"""The one bus-fault pipeline: drop, stop, corrupt, duplicate and delay on any endpoint.

An endpoint kind that sends discrete messages (CAN frames, Zenoh publications) produces
each as a :class:`BusMessage` (the name faults target, the encoded payload, the kind's own
handle to send it with) and has a ``_send`` hook that puts one on the wire; the base class
(:class:`hilgw.endpoints.base.Endpoint`) runs the messages through a
:class:`FaultPipeline` while faults are active, like OpenTelemetry's span processors
around an exporter, so the kinds have one publish path and one way to fault it. Received
messages (``direction: rx``) go through the same pipeline before the kind decodes them.

Per message, the active faults that affect its target act in :data:`FAULT_ORDER` (a
message lost is not also altered or delayed): ``stop`` removes it (no draw); each other
fault draws from its own seeded generator (:meth:`BusFault.hits`), a hit ``drop`` removes
it, a hit ``corrupt`` flips one payload bit (the bit drawn from the same generator), a hit
``duplicate`` adds a copy, and of the hit delays the longest holds every copy back. Held
messages wait in one bounded heap for both directions (due bench time, then the order
they were held in); beyond :data:`MAX_DELAYED_MESSAGES` a message is dropped and counted
(``fault_delay_overflow``). Everything is counted under ``fault_*`` (received:
``fault_rx_*``).

What is no part of this pipeline: faults of a whole node (CAN ``error_frames`` and
``bus_off``, kept in the CAN endpoint through the base's ``_node_faults`` hook) and the
Modbus faults, which act in the Modbus server process on its request/response traffic.
"""

from __future__ import annotations

import heapq
import itertools
import math
import random
from collections import Counter
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any, Generic, TypeVar

from hilgw.endpoints.faults import BusFault, BusFaultKind

#: the fault kinds the pipeline applies message by message, either direction
FRAME_FAULT_KINDS: frozenset[BusFaultKind] = frozenset(
    {"drop", "delay", "duplicate", "corrupt", "stop"}
)
#: the order faults act on one message: a message lost is not also altered or delayed
FAULT_ORDER: tuple[BusFaultKind, ...] = ("stop", "drop", "corrupt", "duplicate", "delay")
#: messages a delay may hold at once (both directions); beyond, dropped and counted
MAX_DELAYED_MESSAGES = 100_000
#: a held message is due at a publish this much before its bench time (float grids)
DUE_TOLERANCE_S = 1e-9

PayloadT = TypeVar("PayloadT", bytes, str, bytes | str)


@dataclass(slots=True)
class BusMessage(Generic[PayloadT]):
    """One outgoing or received message as the fault pipeline sees it.

    ``target`` is the name faults match (CAN: the DBC message name; Zenoh: the channel
    name); None exempts the message from every bus fault (a lockstep SYNC, the events
    that report the faults). ``payload`` is what goes on the wire, already encoded;
    ``handle`` is the kind's own (CAN: the ``can.Message`` to fill; Zenoh: the
    publisher). A kind may keep one record per message slot and refill its payload every
    cycle: the pipeline copies a record it holds and makes a new one when it alters it.
    """

    target: str | None
    payload: PayloadT
    handle: Any = None


#: a kind's send hook: puts one message on the wire, returns how many went out (0 or 1)
Send = Callable[[BusMessage[Any]], int]


def flip_bit(payload: bytes, rng: random.Random) -> bytes:
    """``payload`` with one bit, drawn from ``rng``, inverted (an empty payload as is)."""
    if not payload:
        return payload
    bit = rng.randrange(len(payload) * 8)
    data = bytearray(payload)
    data[bit // 8] ^= 1 << (bit % 8)
    return bytes(data)


def frame_fault_problem(fault: BusFault) -> str | None:
    """What makes ``fault`` inapplicable by the pipeline whatever the kind (None: fine)."""
    if fault.direction not in ("tx", "rx"):
        return f"fault direction '{fault.direction}': it is tx or rx"
    if fault.kind == "delay" and not (math.isfinite(fault.delay_s) and fault.delay_s >= 0.0):
        return f"delay_s {fault.delay_s!r}: a delay is a finite time >= 0 s"
    return None


_Held = tuple[float, int, bool, BusMessage[Any]]  # (due bench time, order, received, message)


class FaultPipeline:
    """The active message faults of one endpoint and the messages they hold back.

    The endpoint calls :meth:`update` whenever its set of faults changes, passes each
    outgoing message to :meth:`transmit` and each received one to :meth:`receive` while
    :attr:`active`, and calls :meth:`release` at every publish. Nothing here grows with
    uptime: the heap is bounded, and the per-target lookups are bounded by the kind's
    message names.
    """

    def __init__(
        self,
        counters: Counter[str],
        kinds: frozenset[BusFaultKind],
        *,
        max_delayed: int = MAX_DELAYED_MESSAGES,
        release_on_clear: bool = False,
    ) -> None:
        """``kinds``: the fault kinds this endpoint lets the pipeline apply;
        ``release_on_clear``: when the last delay fault ends, what it still holds leaves
        at the next publish (in due order, before anything new) instead of at its time."""
        self.counters = counters
        self.kinds = kinds
        self.max_delayed = max_delayed
        self.release_on_clear = release_on_clear
        #: held messages, a heap of (due bench time, order, received, message)
        self.queue: list[_Held] = []
        #: received messages whose delay is over, for the kind to decode at the next poll
        self.rx_due: list[BusMessage[Any]] = []
        self._order = itertools.count()
        self._tx: tuple[BusFault, ...] = ()
        self._rx: tuple[BusFault, ...] = ()
        self._tx_by_target: dict[str, tuple[BusFault, ...]] = {}
        self._rx_by_target: dict[str, tuple[BusFault, ...]] = {}

    @property
    def receiving(self) -> bool:
        """True while a fault acts on received messages."""
        return bool(self._rx)

    @property
    def active(self) -> bool:
        """True while a fault acts on sent messages or a message is held."""
        return bool(self._tx or self.queue)

    def update(self, faults: Iterable[BusFault]) -> None:
        """Take the endpoint's active faults (those of :attr:`kinds`, in FAULT_ORDER)."""
        mine = sorted(
            (fault for fault in faults if fault.kind in self.kinds),
            key=lambda fault: FAULT_ORDER.index(fault.kind),
        )
        self._tx = tuple(fault for fault in mine if fault.direction == "tx")
        self._rx = tuple(fault for fault in mine if fault.direction == "rx")
        self._tx_by_target.clear()
        self._rx_by_target.clear()
        if self.release_on_clear and self.queue and not any(f.kind == "delay" for f in mine):
            waiting = sorted(self.queue, key=lambda held: held[:2])
            self.queue[:] = [(-math.inf, k, rx, m) for k, (_, _, rx, m) in enumerate(waiting)]

    def transmit(self, message: BusMessage[Any], now_s: float, send: Send) -> int:
        """Send ``message`` through the faults on its target; how many copies went out."""
        target = message.target
        if target is None:
            return send(message)
        faults = self._tx_by_target.get(target)
        if faults is None:
            faults = self._tx_by_target[target] = _affecting(self._tx, target)
        if not faults:
            return send(message)
        copies, message, delay_s = self._apply(message, faults, "fault_")
        if delay_s is not None:
            self._hold(message, now_s + delay_s, copies, False, "fault_")
            return 0
        sent = 0
        for _ in range(copies):
            sent += send(message)
        return sent

    def receive(self, message: BusMessage[Any], now_s: float) -> list[BusMessage[Any]]:
        """``message`` as the received faults leave it: the copies to decode now (none
        when it was lost or held back; held ones come out of :meth:`take_received`)."""
        target = message.target
        if target is None:
            return [message]
        faults = self._rx_by_target.get(target)
        if faults is None:
            faults = self._rx_by_target[target] = _affecting(self._rx, target)
        if not faults:
            return [message]
        copies, message, delay_s = self._apply(message, faults, "fault_rx_")
        if delay_s is not None:
            self._hold(message, now_s + delay_s, copies, True, "fault_rx_")
            return []
        return [message] * copies

    def due(self, t_s: float) -> bool:
        """True when a held message is due at bench time ``t_s``."""
        queue = self.queue
        return bool(queue) and queue[0][0] <= t_s + DUE_TOLERANCE_S

    def release(self, t_s: float, send: Send, suppressed: str | None = None) -> int:
        """Send the held messages due at ``t_s``, in due order (received ones: to
        :attr:`rx_due`); with ``suppressed`` (a counter: the node is silent) the sent ones
        are counted there instead. How many went out."""
        queue = self.queue
        counters = self.counters
        sent = 0
        while queue and queue[0][0] <= t_s + DUE_TOLERANCE_S:
            _, _, received, message = heapq.heappop(queue)
            if received:
                if len(self.rx_due) >= self.max_delayed:
                    counters["fault_rx_delay_overflow"] += 1
                else:
                    self.rx_due.append(message)
            elif suppressed is not None:
                counters[suppressed] += 1
            else:
                counters["fault_delayed_released"] += 1
                sent += send(message)
        return sent

    def take_received(self) -> list[BusMessage[Any]]:
        """The received messages whose delay is over (and forget them)."""
        due, self.rx_due = self.rx_due, []
        return due

    def discard(self) -> None:
        """Forget every held message (the endpoint stopped: its handles are gone),
        counted as ``fault_delayed_lost``."""
        lost = len(self.queue) + len(self.rx_due)
        if lost:
            self.counters["fault_delayed_lost"] += lost
        self.queue.clear()
        self.rx_due.clear()

    def _apply(
        self, message: BusMessage[Any], faults: tuple[BusFault, ...], prefix: str
    ) -> tuple[int, BusMessage[Any], float | None]:
        """(copies, message, delay or None) of one message under ``faults`` (in
        FAULT_ORDER); counts what it does as ``prefix`` + stopped, dropped, ... 0 copies:
        the message is lost."""
        counters = self.counters
        copies, delay_s = 1, None
        for fault in faults:
            kind = fault.kind
            if kind == "stop":
                counters[prefix + "stopped"] += 1
                return 0, message, None
            if not fault.hits():
                continue
            if kind == "drop":
                counters[prefix + "dropped"] += 1
                return 0, message, None
            if kind == "corrupt":
                payload = message.payload
                raw = payload.encode() if isinstance(payload, str) else payload
                message = BusMessage(message.target, flip_bit(raw, fault.rng), message.handle)
                counters[prefix + "corrupted"] += 1
            elif kind == "duplicate":
                copies += 1
                counters[prefix + "duplicated"] += 1
            elif kind == "delay":
                delay_s = max(delay_s or 0.0, fault.delay_s)
        return copies, message, delay_s

    def _hold(
        self, message: BusMessage[Any], due_s: float, copies: int, received: bool, prefix: str
    ) -> None:
        """Put ``copies`` of a copy of ``message`` in the heap until ``due_s``."""
        held = BusMessage(message.target, message.payload, message.handle)
        queue = self.queue
        for _ in range(copies):
            if len(queue) >= self.max_delayed:
                self.counters[prefix + "delay_overflow"] += 1
                continue
            heapq.heappush(queue, (due_s, next(self._order), received, held))
            self.counters[prefix + "delayed"] += 1


def _affecting(faults: tuple[BusFault, ...], target: str) -> tuple[BusFault, ...]:
    return tuple(fault for fault in faults if fault.affects(target))
