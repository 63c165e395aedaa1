"""The base class every endpoint kind shares.

The public methods do the common work (counting, never letting a bad frame escape) and
call a private hook that the endpoint kind implements, the pattern of python-can's
``BusABC.recv`` -> ``_recv_internal``. Protocol errors become counters here, at the
endpoint's edge, and nowhere else.
"""

from __future__ import annotations

import json
from abc import ABC, abstractmethod
from collections import Counter
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Literal, Protocol

from hilgw.endpoints.faults import BusFault, BusFaultKind
from hilgw.errors import CommandRejectedError, ConfigError


@dataclass(frozen=True, slots=True)
class CommandUpdate:
    """Command values that passed every check, to be applied at the next cycle boundary."""

    source: str
    values: dict[str, float]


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

    def __init__(self) -> None:
        self.counters: Counter[str] = Counter()
        self.running = False
        #: active bus faults by id, applied by the endpoint kind's send/receive path
        self.faults: dict[str, BusFault] = {}

    def inject_fault(self, fault_id: str, fault: BusFault) -> None:
        """Start a bus fault (one the endpoint kind supports) on this endpoint."""
        self.check_fault(fault)
        self.faults[fault_id] = fault
        self.counters["faults_injected"] += 1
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
            self._faults_changed()

    def _faults_changed(self) -> None:  # noqa: B027 - optional hook
        """Endpoints whose faults act elsewhere (the Modbus server process) override this."""

    def start(self) -> None:
        """Open the bus or socket."""
        self._start()
        self.running = True

    def stop(self) -> None:
        """Close it; safe to call twice."""
        if self.running:
            self.running = False
            self._stop()

    def poll(self, timeout_s: float = 0.0) -> list[CommandUpdate]:
        """Every command received since the last poll; rejected ones are only counted."""
        updates: list[CommandUpdate] = []
        for item in self._poll_internal(timeout_s):
            if isinstance(item, CommandRejectedError):
                self.counters[f"rejected_{item.reason}"] += 1
                self.counters["rejected"] += 1
                self.last_rejection = str(item)
            else:
                self.counters["accepted"] += 1
                updates.append(item)
        return updates

    def publish(self, t_s: float) -> int:
        """Send whatever is due at bench time ``t_s``; returns how many messages went out."""
        sent = self._publish_internal(t_s)
        self.counters["sent"] += sent
        return sent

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

    last_rejection = ""

    @abstractmethod
    def _start(self) -> None: ...

    @abstractmethod
    def _stop(self) -> None: ...

    @abstractmethod
    def _poll_internal(self, timeout_s: float) -> list[CommandUpdate | CommandRejectedError]: ...

    @abstractmethod
    def _publish_internal(self, t_s: float) -> int: ...
