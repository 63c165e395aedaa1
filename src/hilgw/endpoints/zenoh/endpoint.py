"""The gateway's Zenoh endpoint: channels for subscribers elsewhere, commands, queryables.

Every cycle ``publish`` puts the SCP channels sampled in that cycle on their own keys,
the all-SCP snapshot, the blocks of RCP channels that completed (a few channels per
cycle, so a block never lands in one cycle), the status record at its period and any new
events. ``poll`` takes commands (validated like on every endpoint) and answers the
queryables (operator requests, channel metadata, the profile, health, the audit log's
newest entries, latest values).
Subscribers and
queryables use FIFO handlers read from the cycle thread: no Python callbacks run on
Zenoh's threads, so they never take the GIL from the 1 kHz loop. Payloads: :mod:`codec`.

The cycle's budget here: each poll takes at most MAX_COMMANDS_PER_POLL command samples
and MAX_QUERIES_PER_POLL queries (the rest wait in the bounded FIFOs; a poll that left
some behind is counted as ``commands_deferred``/``queries_deferred``); a command payload
longer than MAX_COMMAND_BYTES is refused unread (``rejected_payload_too_large``), so no
client can make the cycle parse a megabyte of JSON. ``meta/health`` costs the cycle one
bounded copy (:class:`hilgw.runtime.health.HealthSnapshot`); it is formatted and answered
on the endpoint's worker thread (:mod:`hilgw.endpoints.offload`), and an answer younger
than HEALTH_MAX_AGE_S is reused, so a flood of health queries formats at most 1/age
records per second. ``latest/**`` likewise copies the newest readings and leaves the
selector matching and encoding to the worker. A query the full worker cannot take is
answered with an error (``queries_busy``).

Operator requests (``op``, answered first within the query budget) are checked here, on
the cycle thread, by the rule of every command (:func:`check_command`); a checked one goes
to the gateway's :class:`OperatorDesk` as an :class:`OperatorRequest`, which acts on it at
once and says what happens. Either way the query gets one JSON reply
(:class:`OperatorReply`) and ``op_accepted`` or ``op_rejected`` (and
``op_rejected_<reason>``) counts it. The payload is capped at MAX_COMMAND_BYTES like a
command. A ``scenario_start`` (:data:`PREPARED_ACTIONS`) reads and validates a scenario
file (~13 ms for ``table2-acceptance``: 13 cycles if the cycle did it): its checked
request goes to the worker thread, where :meth:`OperatorDesk.prepare` loads it; the
result waits for a later poll (MAX_PREPARED_PER_POLL per poll), where the desk acts on
it at the cycle boundary and the query is answered. One is prepared at a time (another
meanwhile is refused as ``busy``); the load holds the GIL in turns with the cycle
thread, so the cycle may be late by up to the interpreter's switch interval (5 ms) while
it runs. ``heartbeat`` (the external controller's alive counter) and ``trip_reset`` (a
pulse: the action ``trip_reset``) are no command values an operator may hold.

Bus faults (``drop``, ``delay``) are the base class's
:mod:`~hilgw.endpoints.fault_pipeline`: every publication is a
:class:`~hilgw.endpoints.fault_pipeline.BusMessage` named by its channel (SCP samples, RCP
blocks); the snapshot and the status carry names no target can match, so only a fault
without targets acts on them, and the events (which report the faults themselves) are
never faulted. A delayed publication is put by the first ``publish`` at or after its bench
time (``fault_dropped``, ``fault_delayed``, ``fault_delay_overflow`` count them); when no
delay fault is left, what still waits goes out at the next publish, in due order and
before anything new, so a key's samples never overtake each other.
"""

from __future__ import annotations

import json
import logging
import math
import time
from collections import deque
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
from numpy.typing import NDArray

from hilgw.channels.acquisition import Acquisition
from hilgw.channels.command_check import check_command
from hilgw.channels.registry import ChannelSpec
from hilgw.endpoints.base import (
    PREPARED_ACTIONS,
    CommandUpdate,
    Endpoint,
    OperatorDesk,
    OperatorReply,
    OperatorRequest,
)
from hilgw.endpoints.fault_pipeline import BusMessage, FaultPipeline
from hilgw.endpoints.faults import BusFault, BusFaultKind
from hilgw.endpoints.offload import Offload
from hilgw.endpoints.zenoh.codec import (
    OperatorPayloadError,
    decode_command_object,
    decode_command_value,
    decode_operator_request,
    encode_rcp,
    encode_scp,
    encode_snapshot,
)
from hilgw.endpoints.zenoh.keys import KeyEntry
from hilgw.endpoints.zenoh.params import ZenohParams
from hilgw.errors import CommandRejectedError, ConfigError, EndpointError

if TYPE_CHECKING:
    from hilgw.endpoints.audit_entry import AuditEntry

log = logging.getLogger(__name__)
QUEUE = 4096
RCP_QUEUE_BLOCKS = 4
#: command samples one poll takes (a controller sends one or two per cycle)
MAX_COMMANDS_PER_POLL = 32
#: the largest command payload parsed: every command of a bench in one JSON object fits
MAX_COMMAND_BYTES = 4096
#: queries one poll takes (each costs the cycle a bounded copy at most)
MAX_QUERIES_PER_POLL = 4
#: prepared operator requests one poll acts on (a scenario start: ~1 ms at the boundary)
MAX_PREPARED_PER_POLL = 1
#: a formatted health record younger than this answers the next health query too: a
#: monitor polling every second gets a record at most this old, and however many poll,
#: the cycle pays for at most 1/HEALTH_MAX_AGE_S records a second (at 10 queries/s and
#: a 50 ms age, every query touched a cycle: 1 % of cycles, the lateness p99 itself)
HEALTH_MAX_AGE_S = 0.5
#: publications a delay fault may hold at once; beyond, they are dropped and counted
MAX_DELAYED_PUTS = 100_000
#: the fault targets of the snapshot and the status: no channel's name, so only faults
#: without targets act on them
SNAPSHOT_TARGET, STATUS_TARGET = "<snapshot>", "<status>"
#: the queryables, in the order a poll answers them (operator requests first)
QUERYABLES = ("op", "meta/channels", "meta/profile", "meta/health", "meta/audit", "latest/**")
#: the audit log's newest entries a ``meta/audit`` query is answered with (oldest first)
AUDIT_IN_ANSWER = 100
#: command channels an operator request may not set, and why
NOT_FOR_OPERATORS = {
    "heartbeat": "heartbeat is the external controller's alive counter, not an operator command",
    "trip_reset": 'trip_reset is a pulse: send the action "trip_reset", not a held value',
}


class JsonSnapshot(Protocol):
    """What ``meta/health`` answers with: captured on the cycle thread, formatted later."""

    def to_json(self) -> str: ...


class ZenohEndpoint(Endpoint):
    """One bench on Zenoh, under ``<prefix>/<bench>``."""

    kind = "zenoh"
    fault_kinds: frozenset[BusFaultKind] = frozenset({"drop", "delay"})
    pipeline_fault_kinds = fault_kinds
    release_delayed_on_clear = True
    max_delayed_messages = MAX_DELAYED_PUTS

    def __init__(
        self,
        params: ZenohParams,
        root: str,
        keys: list[KeyEntry],
        acquisition: Acquisition,
        *,
        status_record: Callable[[], dict[str, Any]],
        health: Callable[[], JsonSnapshot],
        profile_json: str,
        operator: OperatorDesk | None = None,
    ) -> None:
        """``operator`` acts on operator requests (None: every request is refused)."""
        super().__init__()
        self.params = params
        self.root = root
        self.acquisition = acquisition
        self.status_record = status_record
        self.health = health
        self.profile_json = profile_json
        self.operator = operator
        scp = acquisition.scp
        self.scp_keys: list[str | None] = [None] * len(scp.specs)
        position = {spec.name: k for k, spec in enumerate(scp.specs)}
        self.rcp_keys: list[str | None] = [None] * len(acquisition.rcp.specs)
        rcp_position = {spec.name: k for k, spec in enumerate(acquisition.rcp.specs)}
        self.commands: dict[str, ChannelSpec] = {}
        for entry in keys:
            spec = entry.channel
            if spec is None:
                continue
            if spec.group in ("scp", "discrete"):
                self.scp_keys[position[spec.name]] = entry.key
            elif spec.group == "rcp":
                self.rcp_keys[rcp_position[spec.name]] = entry.key
            elif spec.group == "command":
                self.commands[entry.key.rsplit("/", 1)[-1]] = spec
        #: the commands an operator request may name, by channel name
        self.operator_commands = {spec.name: spec for spec in self.commands.values()}
        self.metadata = json.dumps(self._metadata(keys)).encode()
        self.session: Any = None
        self._publishers: list[Any] = []
        self._rcp_publishers: list[Any] = []
        #: one record per SCP publication, its payload refilled at every put
        self._scp_records: list[BusMessage[bytes] | None] = []
        self._snapshot_record: BusMessage[bytes] = BusMessage(SNAPSHOT_TARGET, b"")
        #: the same snapshot every overview_period_s (the same fault target: one stream)
        self._overview_record: BusMessage[bytes] = BusMessage(SNAPSHOT_TARGET, b"")
        self._status_record: BusMessage[bytes | str] = BusMessage(STATUS_TARGET, "")
        self._status: Any = None
        self._events: Any = None
        self._commands_sub: Any = None
        self._queryables: list[tuple[str, Any]] = []
        #: the gateway's newest audit entries (handed over on the cycle thread)
        self._audit: deque[AuditEntry] = deque(maxlen=AUDIT_IN_ANSWER)
        self._rcp_pending: deque[tuple[int, NDArray[np.float32], int, float]] = deque()
        self._rcp_seen = 0
        # enough puts per cycle to keep up while the RCP system catches up after a stall
        # (two cycle shares of samples per cycle: a block every block/(2*chunk) cycles)
        catch_up = -(
            -2
            * len(acquisition.rcp.specs)
            * acquisition.chunk_samples
            // max(1, acquisition.block_samples)
        )
        self._rcp_puts_per_cycle = max(params.rcp_puts_per_cycle, catch_up)
        self._next_snapshot_s = 0.0
        self._next_overview_s = 0.0
        self._next_status_s = 0.0
        self._pending_events: list[dict[str, Any]] = []
        #: formats and answers health and latest-value queries off the cycle thread
        self._worker = Offload("zenoh_query_worker", self.counters)
        #: (monotonic time formatted, JSON) of the newest health record; None: none yet
        self._health_cache: tuple[float, str] | None = None
        self._health_pending = False
        #: operator requests the worker prepared, for the cycle thread to act on and
        #: answer: (key, query, operator, the prepared request or why it was refused)
        self._prepared: deque[tuple[str, Any, str, OperatorRequest | CommandRejectedError]]
        self._prepared = deque()
        #: an operator request is being prepared on the worker (one at a time)
        self._preparing = False

    def _metadata(self, keys: list[KeyEntry]) -> list[dict[str, Any]]:
        scp_index = {spec.name: k for k, spec in enumerate(self.acquisition.scp.specs)}
        rows = []
        for entry in keys:
            spec = entry.channel
            if spec is None:
                continue
            rows.append(
                {
                    "name": spec.name,
                    "key": entry.key,
                    "group": spec.group,
                    "kind": entry.kind,
                    "unit": spec.unit,
                    "low": spec.low,
                    "high": spec.high,
                    "rate_hz": spec.rate_hz,
                    "description": spec.description,
                    "snapshot_index": scp_index.get(spec.name),
                }
            )
        return rows

    # -- lifecycle --

    def _start(self) -> None:
        import zenoh

        from hilgw.endpoints.zenoh.session import open_session

        try:
            self.session = open_session(self.params)
        except zenoh.ZError as exc:
            raise EndpointError(
                f"Zenoh session ({self.params.mode}, listen {self.params.listen}): {exc}"
            ) from exc
        session = self.session
        log.info(
            "Zenoh %s on %s under %s/ (scouting %s)",
            self.params.mode,
            ", ".join(self.params.listen or self.params.connect),
            self.root,
            "on" if self.params.multicast_scouting or self.params.gossip_scouting else "off",
        )
        self._publishers = [
            session.declare_publisher(key) if key else None for key in self.scp_keys
        ]
        self._rcp_publishers = [
            session.declare_publisher(key) if key else None for key in self.rcp_keys
        ]
        self._scp_records = [
            None if pub is None else BusMessage(spec.name, b"", pub)
            for spec, pub in zip(self.acquisition.scp.specs, self._publishers, strict=True)
        ]
        self._snapshot_record.handle = session.declare_publisher(f"{self.root}/scp/snapshot")
        self._overview_record.handle = session.declare_publisher(f"{self.root}/scp/overview")
        self._status = session.declare_publisher(f"{self.root}/status")
        self._status_record.handle = self._status
        self._events = session.declare_publisher(f"{self.root}/events")
        self._commands_sub = session.declare_subscriber(
            f"{self.root}/cmd/**", zenoh.handlers.FifoChannel(QUEUE)
        )
        for name in QUERYABLES:
            queryable = session.declare_queryable(
                f"{self.root}/{name}", zenoh.handlers.FifoChannel(256)
            )
            self._queryables.append((name, queryable))
        self._worker.start()

    def _stop(self) -> None:
        self._worker.stop()
        while self._prepared:  # prepared but not acted on: the gateway is stopping
            key, query, _, _ = self._prepared.popleft()
            self.counters["op_rejected_unavailable"] += 1
            self._reply_operator(key, query, OperatorReply(False, "the gateway is stopping"))
        if self.session is not None:
            self.session.close()
        self.session = None
        self._publishers, self._rcp_publishers, self._queryables = [], [], []
        self._scp_records = []
        self._snapshot_record.handle = self._overview_record.handle = None
        self._status_record.handle = None

    # -- bus faults --

    def publication_names(self) -> set[str]:
        """The channels with a publication here: what a fault's targets may name."""
        acquisition = self.acquisition
        names = {
            spec.name
            for spec, key in zip(acquisition.scp.specs, self.scp_keys, strict=True)
            if key is not None
        }
        rcp = zip(acquisition.rcp.specs, self.rcp_keys, strict=True)
        return names | {spec.name for spec, key in rcp if key is not None}

    def check_fault(self, fault: BusFault) -> None:
        """ConfigError for a kind, probability, delay, direction or target this endpoint
        cannot apply (called by ``inject_fault`` and by a scenario's check)."""
        super().check_fault(fault)
        problem = None
        if not 0.0 <= fault.probability <= 1.0:
            problem = f"probability {fault.probability} is not 0..1"
        elif fault.direction != "tx":
            problem = "only published messages (direction tx) can be dropped or delayed"
        elif fault.kind == "delay" and not (math.isfinite(fault.delay_s) and fault.delay_s >= 0):
            problem = f"delay_s {fault.delay_s} is not a finite number of seconds >= 0"
        elif unknown := sorted(fault.targets - self.publication_names()):
            problem = f"no Zenoh publication of: {', '.join(unknown)}"
        if problem is not None:
            raise ConfigError(f"zenoh {fault.kind} fault: {problem}")

    @property
    def _plan(self) -> FaultPipeline | None:
        """The fault pipeline while it acts (a fault is active or a publication waits),
        None while publish is the plain path."""
        return self._pipeline if self._faulted else None

    def event(self, kind: str, text: str, t_s: float) -> None:
        """Published on ``.../events`` in the next cycle."""
        self._pending_events.append({"time_s": t_s, "kind": kind, "text": text})

    def audit(self, entry: AuditEntry) -> None:
        """Kept (the newest AUDIT_IN_ANSWER) for the ``meta/audit`` queryable."""
        self._audit.append(entry)

    # -- commands and queries --

    def _poll_internal(self, timeout_s: float) -> list[CommandUpdate | CommandRejectedError]:
        items: list[CommandUpdate | CommandRejectedError] = []
        sub = self._commands_sub
        if sub is None:
            return items
        for _ in range(MAX_COMMANDS_PER_POLL):
            sample = sub.handler.try_recv()
            if sample is None:
                break
            try:
                items.append(CommandUpdate("zenoh", self._command(sample)))
            except CommandRejectedError as rejected:
                items.append(rejected)
        else:
            self.counters["commands_deferred"] += 1
        self._act_on_prepared()
        budget = MAX_QUERIES_PER_POLL
        for name, queryable in self._queryables:
            while budget > 0:
                query = queryable.handler.try_recv()
                if query is None:
                    break
                budget -= 1
                self._answer(name, query)
            if budget == 0:
                self.counters["queries_deferred"] += 1
                break
        return items

    def _command(self, sample: Any) -> dict[str, float]:
        key = str(sample.key_expr)
        size = len(sample.payload)
        if size > MAX_COMMAND_BYTES:
            raise CommandRejectedError(
                "payload_too_large",
                f"'{key}': {size} bytes, more than {MAX_COMMAND_BYTES} (not parsed)",
            )
        payload = sample.payload.to_bytes()
        suffix = key[len(self.root) + 1 :]
        if suffix == "cmd":
            raw = decode_command_object(payload)
        elif suffix.startswith("cmd/") and "/" not in suffix[4:]:
            raw = {suffix[4:]: decode_command_value(payload)}
        else:
            raise CommandRejectedError("unknown_command", f"'{key}' is not a command key")
        values: dict[str, float] = {}
        for name, value in raw.items():
            spec = self.commands.get(name)
            if spec is None:
                raise CommandRejectedError("unknown_command", f"'{name}' is not a Zenoh command")
            values[spec.name] = check_command(spec, value, slack=1e-9 * max(abs(spec.high), 1.0))
        return values

    def _answer(self, name: str, query: Any) -> None:
        """Answer one query: the metadata at once (pre-encoded), health and latest values
        through the worker (see the module docstring)."""
        key = f"{self.root}/{name}"
        if name == "op":
            self._answer_operator(key, query)
        elif name == "meta/channels":
            query.reply(key, self.metadata)
            query.drop()
        elif name == "meta/profile":
            query.reply(key, self.profile_json)
            query.drop()
        elif name == "meta/health":
            self._answer_health(key, query)
        elif name == "meta/audit":  # a copy of references here, JSON on the worker
            entries = list(self._audit)
            self._offload(query, lambda: self._reply_audit(key, query, entries))
        else:  # latest/**: the newest sample of every SCP channel the selector matches
            scp = self.acquisition.scp
            readings = (
                list(scp.sample_time_s),
                list(scp.values),
                list(scp.counts),
                list(scp.status),
            )
            self._offload(query, lambda: self._reply_latest(query, readings))

    def _answer_operator(self, key: str, query: Any) -> None:
        """Check an operator request, hand it to the gateway, reply (never raises); one of
        PREPARED_ACTIONS goes to the worker first and is answered at a later poll."""
        operator = ""
        try:
            request = self._operator_request(query.payload)
            operator = request.operator
            if self.operator is None:
                raise CommandRejectedError("unavailable", "this gateway takes no operator requests")
            if request.action in PREPARED_ACTIONS:
                self._prepare_operator(key, query, request)
                return
            reply = self._act(request)
        except CommandRejectedError as refused:
            reply = self._refusal(refused, operator)
        self._reply_operator(key, query, reply)

    def _prepare_operator(self, key: str, query: Any, request: OperatorRequest) -> None:
        """Submit ``request`` to the worker (CommandRejectedError ``busy``: it is full or
        preparing another)."""
        if self._preparing:
            raise CommandRejectedError(
                "busy", f"another {request.action} is being prepared; ask again"
            )
        self._preparing = True
        if not self._worker.submit(lambda: self._prepare(key, query, request)):
            self._preparing = False
            self.counters["queries_busy"] += 1
            raise CommandRejectedError("busy", "the gateway's query worker is full; ask again")

    def _act_on_prepared(self) -> None:
        """Act on what the worker prepared and answer it (on the cycle thread)."""
        for _ in range(MAX_PREPARED_PER_POLL):
            if not self._prepared:
                return
            key, query, operator, prepared = self._prepared.popleft()
            try:
                if isinstance(prepared, CommandRejectedError):
                    raise prepared
                reply = self._act(prepared)
            except CommandRejectedError as refused:
                reply = self._refusal(refused, operator)
            self._reply_operator(key, query, reply)

    def _act(self, request: OperatorRequest) -> OperatorReply:
        """The desk's reply to a checked request (CommandRejectedError ``error``: it
        failed); a refusal is counted by the desk's reason."""
        assert self.operator is not None
        try:
            reply = self.operator.request(request)
        except Exception as exc:  # a bug acting on it must not stop the cycle
            log.exception("operator request %s failed", request)
            raise CommandRejectedError("error", f"the gateway failed to act on it: {exc}") from exc
        if not reply.accepted:
            self.counters[f"op_rejected_{reply.reason}"] += 1
        return reply

    def _refusal(self, refused: CommandRejectedError, operator: str) -> OperatorReply:
        """A request refused here: counted, logged against who asked."""
        if isinstance(refused, OperatorPayloadError):
            operator = refused.operator
        self.counters[f"op_rejected_{refused.reason}"] += 1
        if self.operator is not None:
            self.operator.refused(operator, refused.detail)
        return OperatorReply(False, refused.detail, refused.reason)

    def _reply_operator(self, key: str, query: Any, reply: OperatorReply) -> None:
        self.counters["op_accepted" if reply.accepted else "op_rejected"] += 1
        try:
            query.reply(key, reply.to_json())
        finally:
            query.drop()

    def _operator_request(self, payload: Any) -> OperatorRequest:
        """The checked request in ``payload`` (a ZBytes or None), or CommandRejectedError."""
        size = 0 if payload is None else len(payload)
        if size > MAX_COMMAND_BYTES:
            raise CommandRejectedError(
                "payload_too_large",
                f"request of {size} bytes, more than {MAX_COMMAND_BYTES} (not parsed)",
            )
        raw = b"" if payload is None else payload.to_bytes()
        operator, action, values, scenario = decode_operator_request(raw)
        checked: dict[str, float] = {}
        for name, value in values.items():
            spec = self.operator_commands.get(name)
            try:
                if spec is None:
                    raise CommandRejectedError(
                        "unknown_command", f"'{name[:64]}' is not a command of this bench"
                    )
                if name in NOT_FOR_OPERATORS:
                    raise CommandRejectedError("not_for_operators", NOT_FOR_OPERATORS[name])
                checked[name] = check_command(spec, value, slack=1e-9 * max(abs(spec.high), 1.0))
            except CommandRejectedError as exc:
                raise OperatorPayloadError(exc.reason, exc.detail, operator) from None
        return OperatorRequest(operator, action, checked, scenario)

    def _answer_health(self, key: str, query: Any) -> None:
        cache = self._health_cache
        if cache is not None and time.monotonic() - cache[0] < HEALTH_MAX_AGE_S:
            query.reply(key, cache[1])
            query.drop()
            return
        if self._health_pending:  # queued after the pending record: answered with it
            self._offload(query, lambda: self._reply_cached(key, query))
            return
        snapshot = self.health()
        self._health_pending = True
        if not self._offload(query, lambda: self._reply_health(key, query, snapshot)):
            self._health_pending = False

    def _offload(self, query: Any, task: Callable[[], None]) -> bool:
        if self._worker.submit(task):
            return True
        self.counters["queries_busy"] += 1
        query.reply_err("busy: the gateway's query worker is full; ask again")
        query.drop()
        return False

    # -- on the worker thread --

    def _prepare(self, key: str, query: Any, request: OperatorRequest) -> None:
        """The desk's slow part of ``request``; the cycle thread acts on it and replies."""
        prepared: OperatorRequest | CommandRejectedError
        try:
            assert self.operator is not None
            prepared = self.operator.prepare(request)
        except CommandRejectedError as refused:
            prepared = refused
        except Exception as exc:  # a bug preparing it: refused, the worker goes on
            log.exception("preparing operator request %s failed", request)
            prepared = CommandRejectedError("error", f"the gateway failed to prepare it: {exc}")
        finally:
            self._preparing = False
        self._prepared.append((key, query, request.operator, prepared))

    def _reply_health(self, key: str, query: Any, snapshot: JsonSnapshot) -> None:
        try:
            text = snapshot.to_json()
            self._health_cache = (time.monotonic(), text)
        finally:
            self._health_pending = False
        self._reply_cached(key, query)

    def _reply_cached(self, key: str, query: Any) -> None:
        cache = self._health_cache
        if cache is None:
            query.reply_err("health record not available")
        else:
            query.reply(key, cache[1])
        query.drop()

    def _reply_audit(self, key: str, query: Any, entries: list[AuditEntry]) -> None:
        try:
            query.reply(key, json.dumps([entry.as_dict() for entry in entries]))
        finally:
            query.drop()

    def _reply_latest(
        self, query: Any, readings: tuple[list[float], list[float], list[int], list[int]]
    ) -> None:
        import zenoh

        times, values, counts, status = readings
        wanted = zenoh.KeyExpr(str(query.key_expr))
        scp = self.acquisition.scp
        for k, channel_key in enumerate(self.scp_keys):
            if channel_key is None:
                continue
            if channel_key.startswith(f"{self.root}/"):
                latest = f"{self.root}/latest/{channel_key[len(self.root) + 1 :]}"
            else:  # a channel with its own key elsewhere: under latest/scp by its name
                latest = f"{self.root}/latest/scp/{scp.specs[k].name}"
            if wanted.intersects(zenoh.KeyExpr(latest)):
                query.reply(latest, encode_scp(times[k], values[k], counts[k], status[k]))
        query.drop()

    # -- publications --

    def _publish_internal(self, t_s: float) -> int:
        if self.session is None:
            return 0
        emit = self._emit
        sent = 0
        scp = self.acquisition.scp
        records = self._scp_records
        for k in scp.last_sampled:
            record = records[k]
            if record is not None:
                record.payload = encode_scp(t_s, scp.values[k], scp.counts[k], scp.status[k])
                sent += emit(record)
        snapshot_due = t_s + 1e-9 >= self._next_snapshot_s
        overview_due = t_s + 1e-9 >= self._next_overview_s
        if snapshot_due or overview_due:
            snapshot = self._snapshot(t_s)
            if snapshot_due:
                period_s = self.params.snapshot_period_s
                self._next_snapshot_s = max(self._next_snapshot_s + period_s, t_s)
                self._snapshot_record.payload = snapshot
                sent += emit(self._snapshot_record)
            if overview_due:
                period_s = self.params.overview_period_s
                self._next_overview_s = max(self._next_overview_s + period_s, t_s)
                self._overview_record.payload = snapshot
                sent += emit(self._overview_record)
        sent += self._publish_rcp(emit)
        status = self._status_due(t_s)
        if status is not None:
            self._status_record.payload = status
            sent += emit(self._status_record)
        return sent + self._publish_events()

    def _send(self, message: BusMessage[Any]) -> int:
        """Put one publication on its publisher."""
        message.handle.put(message.payload)
        return 1

    def _snapshot(self, t_s: float) -> bytes:
        """The all-SCP snapshot at ``t_s`` (scp/snapshot and scp/overview carry it)."""
        scp = self.acquisition.scp
        values = np.asarray(scp.values, dtype=np.float64)
        status = np.asarray(scp.status, dtype=np.uint16)
        return encode_snapshot(t_s, values, status)

    def _status_due(self, t_s: float) -> str | None:
        """The status record when one is due at ``t_s``."""
        if t_s + 1e-9 < self._next_status_s:
            return None
        self._next_status_s = max(self._next_status_s + self.params.status_period_s, t_s)
        return json.dumps(self.status_record())

    def _publish_events(self) -> int:
        """The new events (never faulted: they report the faults)."""
        for event in self._pending_events:
            self._events.put(json.dumps(event))
        sent = len(self._pending_events)
        self._pending_events.clear()
        return sent

    def _publish_rcp(self, emit: Callable[[BusMessage[Any]], int]) -> int:
        """Queue each completed block's channels; put a few per cycle (oldest first).

        A block completes at most once per cycle (even while the RCP system catches up
        after a stall), so the queue drains; should it hold more than RCP_QUEUE_BLOCKS
        blocks, the oldest are dropped and counted (``rcp_blocks_skipped``)."""
        acquisition = self.acquisition
        block = acquisition.latest_block
        if block is not None and acquisition.blocks_completed != self._rcp_seen:
            self._rcp_seen = acquisition.blocks_completed
            sequence, start = acquisition.blocks_completed - 1, acquisition.latest_block_start_s
            self._rcp_pending.extend(
                (k, block, sequence, start)
                for k, publisher in enumerate(self._rcp_publishers)
                if publisher is not None
            )
            excess = len(self._rcp_pending) - RCP_QUEUE_BLOCKS * len(self._rcp_publishers)
            if excess > 0:
                self.counters["rcp_blocks_skipped"] += excess
                for _ in range(excess):
                    self._rcp_pending.popleft()
        sent = 0
        period = 1.0 / acquisition.params.rcp_sample_rate_hz
        specs = acquisition.rcp.specs
        puts = self._rcp_puts_per_cycle
        if len(self._rcp_pending) > len(self._rcp_publishers):  # a backlog: drain it faster
            puts *= 2
        pending, publishers = self._rcp_pending, self._rcp_publishers
        for _ in range(min(puts, len(pending))):
            k, samples, sequence, start = pending.popleft()
            payload = encode_rcp(sequence, start, period, specs[k].unit, samples[k])
            sent += emit(BusMessage(specs[k].name, payload, publishers[k]))
        return sent
