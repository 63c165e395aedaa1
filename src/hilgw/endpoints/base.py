"""The base class every endpoint kind shares.

The public methods do the common work (counting, never letting a bad frame escape) and
call a private hook that the endpoint kind implements, the pattern of python-can's
``BusABC.recv`` -> ``_recv_internal``. Protocol errors become counters here, at the
endpoint's edge, and nowhere else.

Bus faults are applied here too, around every kind that sends discrete messages (the
:mod:`hilgw.endpoints.fault_pipeline`): such a kind lists the fault kinds the pipeline may
apply for it (``pipeline_fault_kinds``), hands each outgoing message of its
``_publish_internal`` to ``self._emit`` as a :class:`BusMessage`, and implements ``_send``
(put one message on the wire). Without an active fault and nothing held back ``_emit`` *is*
``_send``: the healthy path pays no check per message. Received messages go through
``_receive`` (the received faults, then the kind's ``_decode``). Faults of a whole node
(CAN's ``error_frames``, ``bus_off``) stay in the kind: ``_node_faults`` runs at every
publish while faults are active, ``_rx_suppressed`` silences reception. Kinds whose
traffic is no stream of messages (Modbus: request/response in its server process; the
recorder) apply their own faults and leave ``pipeline_fault_kinds`` empty.
"""

from __future__ import annotations

import json
from abc import ABC, abstractmethod
from collections import Counter
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar, Literal, Protocol

from hilgw.endpoints.fault_pipeline import MAX_DELAYED_MESSAGES, BusMessage, FaultPipeline
from hilgw.endpoints.faults import BusFault, BusFaultKind
from hilgw.errors import CommandRejectedError, ConfigError

if TYPE_CHECKING:
    from hilgw.endpoints.audit_entry import AuditEntry

#: refusals one endpoint keeps for the audit log between two hand-overs (the gateway
#: takes them after every poll); beyond, they are only counted (``take_refusals``)
MAX_REFUSALS_KEPT = 64


@dataclass(frozen=True, slots=True)
class CommandUpdate:
    """Command values that passed every check, to be applied at the next cycle boundary.

    ``peer`` and ``identity`` are for the audit log: where the command came from (a TCP
    peer's address, the bus it was heard on) and who sent it where the transport proves
    it (a client certificate's name); "" where the endpoint cannot know."""

    source: str
    values: dict[str, float]
    peer: str = ""
    identity: str = ""


OperatorAction = Literal["command", "trip_reset", "scenario_stop", "scenario_start"]
OPERATOR_ACTIONS: tuple[OperatorAction, ...] = (
    "command",
    "trip_reset",
    "scenario_stop",
    "scenario_start",
)
#: actions whose slow part (``scenario_start``: reading and validating the scenario's
#: file) the desk does off the cycle thread first (:meth:`OperatorDesk.prepare`)
PREPARED_ACTIONS: frozenset[OperatorAction] = frozenset({"scenario_start"})


@dataclass(frozen=True, slots=True)
class OperatorRequest:
    """An operator's request that passed every check of the endpoint it came by.

    ``values`` (action ``command`` only; empty otherwise) are command channel names and
    values checked by the rule of every fieldbus command
    (:func:`hilgw.channels.command_check.check_command`). ``scenario`` (action
    ``scenario_start`` only; "" otherwise) is the name of a bundled scenario, checked to
    be a bare name (no path); ``prepared`` is what :meth:`OperatorDesk.prepare` made of
    the request off the cycle thread (the loaded scenario), None before."""

    operator: str
    action: OperatorAction
    values: Mapping[str, float]
    scenario: str = ""
    prepared: object = None


@dataclass(frozen=True, slots=True)
class OperatorReply:
    """The answer to an operator request: accepted with what will happen, or refused
    with why (``text`` is then the reason, and ``reason`` the counter's name: the endpoint
    counts a refusal as ``op_rejected_<reason>``)."""

    accepted: bool
    text: str
    reason: str = "refused"

    def to_json(self) -> str:
        key = "text" if self.accepted else "reason"
        return json.dumps({"accepted": self.accepted, key: self.text})


class OperatorDesk(Protocol):
    """Where an endpoint hands operator requests: the gateway (on the cycle thread)."""

    def request(self, request: OperatorRequest) -> OperatorReply:
        """Act on a checked request (or refuse it) and say what happens."""
        ...

    def prepare(self, request: OperatorRequest) -> OperatorRequest:
        """The slow part of a request of :data:`PREPARED_ACTIONS`, on the endpoint's
        worker thread (never the cycle's): the request with what it prepared, for
        :meth:`request` at a later cycle boundary. A
        :class:`~hilgw.errors.CommandRejectedError` refuses it (its reason is counted);
        nothing here may change the bench or log events (that is the cycle thread's)."""
        ...

    def refused(self, operator: str, reason: str) -> None:
        """Note a request the endpoint refused (``operator`` "" when it named none)."""
        ...


class Endpoint(ABC):
    """One fieldbus endpoint of a gateway."""

    kind = "endpoint"
    #: the bus-fault kinds this endpoint kind can apply
    fault_kinds: frozenset[BusFaultKind] = frozenset()
    #: those of them the fault pipeline applies to this kind's messages (the rest, the
    #: kind's own: ``_node_faults``, or elsewhere: Modbus's server process)
    pipeline_fault_kinds: ClassVar[frozenset[BusFaultKind]] = frozenset()
    #: when the last delay fault ends, what it holds leaves at the next publish (True) or
    #: at its own time, still in flight (False)
    release_delayed_on_clear: ClassVar[bool] = False
    #: messages a delay fault may hold at once; beyond, dropped and counted
    max_delayed_messages: ClassVar[int] = MAX_DELAYED_MESSAGES

    def __init__(self) -> None:
        self.counters: Counter[str] = Counter()
        self.running = False
        #: active bus faults by id
        self.faults: dict[str, BusFault] = {}
        self._pipeline = FaultPipeline(
            self.counters,
            self.pipeline_fault_kinds,
            max_delayed=self.max_delayed_messages,
            release_on_clear=self.release_delayed_on_clear,
        )
        #: the kind's send hook, bound once (the pipeline calls it per message)
        self._sender: Callable[[BusMessage[Any]], int] = self._send
        #: where ``_publish_internal`` hands each message: ``_send``, or the faults
        self._emit: Callable[[BusMessage[Any]], int] = self._sender
        #: publish takes the faulted path (a fault is active or a message is held)
        self._faulted = False
        #: the counter of this publish's messages a node fault suppresses (None: none)
        self._suppressed: str | None = None
        #: bench time of the last publish (received faults hold messages from it)
        self._bench_time_s = 0.0
        #: refusals since the gateway last took them, for the audit log (bounded), and
        #: how many did not fit
        self._refusals: list[CommandRejectedError] = []
        self._refusals_lost = 0

    def inject_fault(self, fault_id: str, fault: BusFault) -> None:
        """Start a bus fault (one the endpoint kind supports) on this endpoint."""
        self.check_fault(fault)
        self.faults[fault_id] = fault
        self.counters["faults_injected"] += 1
        self._pipeline.update(self.faults.values())
        self._route()
        self._faults_changed()

    def check_fault(self, fault: BusFault) -> None:
        """Raise ConfigError for a fault this endpoint cannot apply as written, without
        starting it (a scenario checks its faults before the run). Kinds with targets
        or parameters to check override this and call it first."""
        if fault.kind not in self.fault_kinds:
            known = ", ".join(sorted(self.fault_kinds)) or "none"
            raise ConfigError(
                f"the {self.kind} endpoint cannot apply a '{fault.kind}' fault (it can: {known})"
            )

    def clear_fault(self, fault_id: str) -> None:
        """End a bus fault; clearing one that is not active does nothing."""
        if self.faults.pop(fault_id, None) is not None:
            self._pipeline.update(self.faults.values())
            self._route()
            self._faults_changed()

    def _faults_changed(self) -> None:  # noqa: B027 - optional hook
        """Endpoints whose faults act elsewhere (the Modbus server process) override this."""

    @property
    def _delayed(self) -> list[Any]:
        """The messages a delay fault holds: (due bench time, order, received, message)."""
        return self._pipeline.queue

    def _route(self) -> None:
        """Point ``_emit`` at ``_send`` when no fault acts and nothing is held (the plain
        path), at the pipeline otherwise."""
        faulted = bool(self.faults and self.pipeline_fault_kinds) or bool(self._pipeline.queue)
        if faulted != self._faulted:
            self._faulted = faulted
            self._emit = self._through_faults if faulted else self._sender

    def start(self) -> None:
        """Open the bus or socket."""
        self._start()
        self.running = True

    def stop(self) -> None:
        """Close it; safe to call twice. Messages still held by a delay are lost (their
        bus or session is gone), counted as ``fault_delayed_lost``."""
        if self.running:
            self.running = False
            self._stop()
            self._pipeline.discard()
            self._route()

    def poll(self, timeout_s: float = 0.0) -> list[CommandUpdate]:
        """Every command received since the last poll (received messages whose delay is
        over among them); rejected ones are counted and kept for the audit log
        (:meth:`take_refusals`)."""
        updates: list[CommandUpdate] = []
        items = self._poll_internal(timeout_s)
        if self._pipeline.rx_due:  # a new list: the kind's may be its own
            items = [*items, *self._release_received()]
        for item in items:
            if isinstance(item, CommandRejectedError):
                self.counters[f"rejected_{item.reason}"] += 1
                self.counters["rejected"] += 1
                self.last_rejection = str(item)
                self._note_refusal(item)
            else:
                self.counters["accepted"] += 1
                updates.append(item)
        return updates

    def _note_refusal(self, error: CommandRejectedError) -> None:
        """Keep a refusal for the audit log (already counted: kinds whose refusals are
        counted elsewhere, Modbus's server process, call this directly)."""
        if len(self._refusals) < MAX_REFUSALS_KEPT:
            self._refusals.append(error)
        else:
            self._refusals_lost += 1

    def take_refusals(self) -> tuple[list[CommandRejectedError], int]:
        """The refusals since the last call (at most :data:`MAX_REFUSALS_KEPT`) and how
        many more there were; the gateway takes them after every poll."""
        refusals, lost = self._refusals, self._refusals_lost
        if refusals or lost:
            self._refusals, self._refusals_lost = [], 0
        return refusals, lost

    def audit(self, entry: AuditEntry) -> None:  # noqa: B027 - optional hook
        """An entry of the gateway's audit log, once as it is logged; the recorder
        overrides this (audit.csv)."""

    def publish(self, t_s: float) -> int:
        """Send whatever is due at bench time ``t_s``; returns how many messages went out.

        While faults are active: the kind's node faults, then the held messages now due
        (oldest first), then this cycle's messages through the faults, then those held
        for no time at all."""
        self._bench_time_s = t_s
        if not self._faulted:
            sent = self._publish_internal(t_s)
        else:
            pipeline = self._pipeline
            self._suppressed = suppressed = self._node_faults(t_s)
            sent = pipeline.release(t_s, self._sender, suppressed)
            sent += self._publish_internal(t_s)
            if pipeline.due(t_s):
                sent += pipeline.release(t_s, self._sender, suppressed)
            self._route()
        self.counters["sent"] += sent
        return sent

    def _through_faults(self, message: BusMessage[Any]) -> int:
        """``_emit`` while faults are active: a node fault's silence, else the pipeline."""
        if self._suppressed is not None and message.target is not None:
            self.counters[self._suppressed] += 1
            return 0
        return self._pipeline.transmit(message, self._bench_time_s, self._sender)

    def _receive(self, message: BusMessage[Any]) -> list[CommandUpdate | CommandRejectedError]:
        """A message the kind received, through the received faults, decoded by the kind
        (``_decode``); a kind with received faults calls this for every message."""
        pipeline = self._pipeline
        if message.target is None or not pipeline.receiving:
            return self._decode(message)
        suppressed = self._rx_suppressed()
        if suppressed is not None:
            self.counters[suppressed] += 1
            return []
        out: list[CommandUpdate | CommandRejectedError] = []
        for copy in pipeline.receive(message, self._bench_time_s):
            out.extend(self._decode(copy))
        return out

    def _release_received(self) -> list[CommandUpdate | CommandRejectedError]:
        """Decode the received messages whose delay is over (unless reception is off)."""
        due = self._pipeline.take_received()
        suppressed = self._rx_suppressed()
        if suppressed is not None:
            self.counters[suppressed] += len(due)
            return []
        out: list[CommandUpdate | CommandRejectedError] = []
        for message in due:
            self.counters["fault_rx_delayed_released"] += 1
            out.extend(self._decode(message))
        return out

    def _send(self, message: BusMessage[Any]) -> int:
        """Put one message on the wire; 1 if it went out. Kinds that emit messages
        implement it."""
        raise NotImplementedError(f"the {self.kind} endpoint sends no bus messages")

    def _decode(self, message: BusMessage[Any]) -> list[CommandUpdate | CommandRejectedError]:
        """Check one received message. Kinds that call ``_receive`` implement it."""
        raise NotImplementedError(f"the {self.kind} endpoint decodes no bus messages")

    def _node_faults(self, t_s: float) -> str | None:
        """The kind's own faults at a publish while faults are active (CAN: error frames,
        the bus-off burst); returns the counter under which this publish's messages are
        suppressed (CAN bus-off), None when they flow."""
        return None

    def _rx_suppressed(self) -> str | None:
        """The counter under which received messages are ignored now (CAN bus-off),
        None when they are decoded."""
        return None

    def event(self, kind: str, text: str, t_s: float) -> None:  # noqa: B027 - optional hook
        """An event of the gateway (watchdog, faults, mode changes); endpoints that
        publish events override this."""

    def stats(self) -> dict[str, int]:
        """The counters to report (endpoints with a server process add its own)."""
        return dict(self.counters)

    def flush(self) -> int:
        """Push out anything already queued without advancing time (lockstep waits)."""
        return self._flush_internal()

    def _flush_internal(self) -> int:
        """Endpoints that queue output (the socketcand server) override this."""
        return 0

    def grant_done(self, cycles: int, cycle: int) -> None:  # noqa: B027 - optional hook
        """Lockstep: the ``cycles`` a grant asked for have all run and been published; the
        bench is at ``cycle``. Endpoints that acknowledge grants (CAN: ``SYNC_DONE``)
        override this."""

    last_rejection = ""

    @abstractmethod
    def _start(self) -> None: ...

    @abstractmethod
    def _stop(self) -> None: ...

    @abstractmethod
    def _poll_internal(self, timeout_s: float) -> list[CommandUpdate | CommandRejectedError]: ...

    @abstractmethod
    def _publish_internal(self, t_s: float) -> int: ...
