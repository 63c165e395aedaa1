# asyncua 2.1 annotates its types with aliases (ua.String, ua.Int16, ua.UInt32,
# ua.DateTime) that plain str, int and datetime do not satisfy under strict mypy, and its
# packages re-export names implicitly: those two checks are off in this module only.
# mypy: disable-error-code="arg-type, attr-defined"
"""The OPC UA server process: asyncua serving the address space from the shared block.

Runs only in its own process (:mod:`hilgw.endpoints.opcua.serve`): asyncua costs
hundreds of microseconds per request and must never hold the gateway's GIL. Every
``refresh_period_s`` it takes the samples the cycle appended to the block's sample ring
and writes each one that changed its variable's value or status (so a subscription sees
every change of a channel up to :data:`EVERY_SAMPLE_HZ`, however late the scheduler ran
this process, up to the ring's 2.5 s; faster channels their newest per refresh), the
RCP arrays when a block completed (at most every :data:`RCP_REFRESH_S`), and the status
variables when the record changed.

Timestamps: a reading's SourceTimestamp is the gateway's epoch (wall time at bench time
0, taken at the first cycle after the endpoint started) plus the sample's bench time, so
in real time it is the wall time the sample was taken and in lockstep or fast runs it
still orders the samples as the bench did; ServerTimestamp is the wall time the server published it.

Writes and TripReset: a session's writes to command variables are checked here, as on
every fieldbus (:func:`hilgw.channels.command_check.check_command`): out of range answers
BadOutOfRange and nothing is queued; accepted ones go into the block's ring for the
cycle (BadResourceUnavailable when it is full: nothing applied). Only trusted sessions
write or call: anonymous ones from loopback, authenticated users, or any when
``writable_from_remote``; others get BadUserAccessDenied. asyncua's sessions are
replaced by a subclass through ``InternalServer.create_session`` (asyncua 2.1) because
only a session knows both its peer address and its user.
"""

from __future__ import annotations

import asyncio
import contextlib
import hmac
import ipaddress
import json
import logging
import math
import socket
import time
from collections.abc import Callable
from dataclasses import dataclass
from datetime import datetime, timezone
from multiprocessing.connection import Connection
from typing import Any

import numpy as np
from asyncua import Node, Server, ua
from asyncua.crypto.permission_rules import User, UserRole
from asyncua.server.internal_server import InternalServer
from asyncua.server.internal_session import InternalSession

from hilgw import __version__
from hilgw.channels.command_check import check_command
from hilgw.channels.registry import ChannelSpec
from hilgw.endpoints.opcua import quality
from hilgw.endpoints.opcua.shared import BlockLayout, SharedBlock
from hilgw.endpoints.opcua.space import (
    FOLDERS,
    NAMESPACE_INDEX,
    TRIP_RESET,
    AddressSpace,
    DataType,
    Variable,
)
from hilgw.errors import CommandRejectedError

log = logging.getLogger(__name__)
UNITS_NAMESPACE = "http://www.opcfoundation.org/UA/units/un/cefact"
VARIANTS: dict[DataType, ua.VariantType] = {
    "Double": ua.VariantType.Double,
    "Float": ua.VariantType.Float,
    "Boolean": ua.VariantType.Boolean,
    "Int32": ua.VariantType.Int32,
    "Int64": ua.VariantType.Int64,
    "String": ua.VariantType.String,
}
#: the RCP arrays are rewritten at most this often (a block completes every 10 ms: 24
#: arrays of 256 floats each time would cost the server more than all the SCP channels)
RCP_REFRESH_S = 0.1
#: channels up to this rate have every sample written (a subscriber sees each change);
#: faster ones their newest per refresh (a 1 kHz channel at 100 Hz)
EVERY_SAMPLE_HZ = 100.0
#: a refresh lets the event loop serve requests after this many writes (a server that fell
#: behind catches up without making its clients time out)
YIELD_EVERY = 32
PORT_ATTEMPTS = 5  # port 0: a free port probed, then bound (another may take it between)


@dataclass(frozen=True, slots=True)
class ServerConfig:
    """What the server process needs: the address space (with the command specs the
    writes are checked against), the shared block and the bench's name."""

    space: AddressSpace
    block_name: str
    layout: BlockLayout
    bench_name: str
    refresh_period_s: float = 0.01


def _typed(data_type: DataType, value: Any) -> Any:
    """A Python value of the variant type (NaN stays NaN for Double and Float)."""
    if data_type in ("Double", "Float"):
        return float(value)
    if data_type == "Boolean":
        return bool(value == value and value >= 0.5)
    if data_type in ("Int32", "Int64"):
        return int(value) if value == value else 0
    return str(value)


def _peer_host(name: object) -> str:
    if isinstance(name, tuple) and name:
        return str(name[0])
    return str(name)


def is_loopback(host: str) -> bool:
    try:
        return ipaddress.ip_address(host.split("%")[0]).is_loopback
    except ValueError:
        return False


def may_write(user_name: str | None, peer_host: str, writable_from_remote: bool) -> bool:
    """Whether a session may write commands and call TripReset: an authenticated user
    (named), an anonymous client over loopback, or anyone with ``writable_from_remote``."""
    return user_name is not None or writable_from_remote or is_loopback(peer_host)


class Users:
    """asyncua's user manager: anonymous is a plain user, a listed user name with its
    password an authenticated one (named), anything else refused. Nobody is Admin, so
    asyncua's own write path never bypasses the access levels."""

    def __init__(self, passwords: dict[str, str]) -> None:
        self.passwords = passwords

    def get_user(
        self,
        iserver: InternalServer,
        username: str | None = None,
        password: str | None = None,
        certificate: Any = None,
    ) -> User | None:
        if not username:
            return User(role=UserRole.User)
        expected = self.passwords.get(username)
        if expected is None or not hmac.compare_digest(expected, password or ""):
            return None
        return User(role=UserRole.User, name=username)


class Gate:
    """The checks of writes and calls, shared by every session of one server."""

    def __init__(self, config: ServerConfig, block: SharedBlock, server: Server) -> None:
        self.config = config
        self.block = block
        self.server = server
        self.writable_from_remote = config.space.params.writable_from_remote
        specs = {spec.name: spec for spec in config.space.command_specs}
        self.commands: dict[ua.NodeId, tuple[Variable, ChannelSpec]] = {
            ua.NodeId(v.identifier, NAMESPACE_INDEX): (v, specs[v.browse_name])
            for v in config.space.of("command")
        }
        self.trip_reset = ua.NodeId(f"method.{TRIP_RESET}", NAMESPACE_INDEX)

    def trusted(self, session: InternalSession) -> bool:
        user = session.user
        name = user.name if user is not None else None
        return may_write(name, _peer_host(session.name), self.writable_from_remote)

    def check(
        self, session: InternalSession, node_id: ua.NodeId, value: ua.DataValue
    ) -> tuple[int, str, float]:
        """(status code, command name, checked value) of one write to a command."""
        _, spec = self.commands[node_id]
        block = self.block
        if not self.trusted(session):
            block.count("rejected_access_denied")
            return quality.BAD_USER_ACCESS_DENIED, spec.name, 0.0
        raw = value.Value.Value if value.Value is not None else None
        if not isinstance(raw, bool | int | float):
            block.count("rejected_type")
            return quality.BAD_TYPE_MISMATCH, spec.name, 0.0
        try:
            return quality.GOOD, spec.name, check_command(spec, float(raw))
        except CommandRejectedError:
            block.count("rejected_out_of_range")
            return quality.BAD_OUT_OF_RANGE, spec.name, 0.0

    async def write(
        self, session: InternalSession, items: list[ua.WriteValue]
    ) -> list[ua.StatusCode]:
        """The writes of one request to commands: the accepted ones become one record
        (applied at one cycle boundary, as a multi-register Modbus write), then the nodes
        show the checked values."""
        checked = [self.check(session, item.NodeId, item.Value) for item in items]
        record = {name: value for code, name, value in checked if code == quality.GOOD}
        if record:
            if not self.block.writes.put(record):
                self.block.count("writes_busy")
                checked = [
                    (quality.BAD_RESOURCE_UNAVAILABLE if c == quality.GOOD else c, n, v)
                    for c, n, v in checked
                ]
                record = {}
            else:
                self.block.count("writes_queued")
        now = datetime.now(timezone.utc)
        for item, (code, _, value) in zip(items, checked, strict=True):
            if code == quality.GOOD:
                variable, _ = self.commands[item.NodeId]
                shown = ua.DataValue(
                    ua.Variant(_typed(variable.data_type, value), VARIANTS[variable.data_type]),
                    SourceTimestamp=now,
                    ServerTimestamp=now,
                )
                await self.server.write_attribute_value(item.NodeId, shown)
        return [ua.StatusCode(code) for code, _, _ in checked]


def session_factory(gate: Gate, iserver: InternalServer) -> Callable[..., InternalSession]:
    """``InternalServer.create_session`` making :class:`GatewaySession` objects."""

    class GatewaySession(InternalSession):
        """A session whose writes to commands and TripReset calls pass the gate."""

        async def write(self, params: ua.WriteParameters) -> list[ua.StatusCode]:
            ours = [
                item.NodeId in gate.commands and item.AttributeId == ua.AttributeIds.Value
                for item in params.NodesToWrite
            ]
            mine = [item for item, o in zip(params.NodesToWrite, ours, strict=True) if o]
            rest = [item for item, o in zip(params.NodesToWrite, ours, strict=True) if not o]
            answers = iter(await gate.write(self, mine) if mine else [])
            others = iter(  # everything else: asyncua's own checks (read-only: denied)
                await super().write(ua.WriteParameters(NodesToWrite=rest)) if rest else []
            )
            return [next(answers) if o else next(others) for o in ours]

        async def call(self, params: list[ua.CallMethodRequest]) -> list[ua.CallMethodResult]:
            if any(p.MethodId == gate.trip_reset for p in params) and not gate.trusted(self):
                gate.block.count("rejected_access_denied")
                denied = ua.StatusCode(quality.BAD_USER_ACCESS_DENIED)
                return [ua.CallMethodResult(StatusCode=denied) for _ in params]
            return await super().call(params)

    def create(name: str, user: User | None = None, external: bool = False) -> InternalSession:
        user = user or User(role=UserRole.Anonymous)
        if external:
            gate.block.count("sessions")
        return GatewaySession(
            iserver,
            iserver.aspace,
            iserver.subscription_service,
            name,
            user=user,
            external=external,
        )

    return create


class Served:
    """The nodes of the address space and what they showed last (to write changes only)."""

    def __init__(self, config: ServerConfig, server: Server) -> None:
        self.config = config
        self.server = server
        space = config.space
        self.scp = space.of("scp") + space.of("discrete")
        self.scp.sort(key=lambda v: v.index)
        self.rcp = space.of("rcp")
        self.status = space.of("status")
        n = config.layout.n_channels
        #: the value and status each channel's variable shows (a sample repeating both
        #: is not written: its source time stays the first one's, Part 4 §7.7.3, and no
        #: notification would follow it anyway)
        self.shown: list[tuple[float, int]] = [(math.nan, -1)] * n
        #: channels sampled faster than EVERY_SAMPLE_HZ: their newest sample per refresh
        self.fast = np.array([v.rate_hz > EVERY_SAMPLE_HZ for v in self.scp], dtype=bool)
        self.tail: int | None = None
        self.rcp_seen = 0
        self.next_rcp_s = 0.0
        self.status_text = b""

    async def build(self, idx: int) -> None:
        space = self.config.space
        objects = self.server.nodes.objects
        bench = await objects.add_object(
            ua.NodeId("bench", idx), ua.QualifiedName(space.bench_id, idx)
        )
        folders: dict[str, Node] = {}
        for folder in FOLDERS:
            node = await bench.add_folder(
                ua.NodeId(folder.identifier, idx), ua.QualifiedName(folder.browse_name, idx)
            )
            await node.write_attribute(
                ua.AttributeIds.Description,
                ua.DataValue(ua.Variant(ua.LocalizedText(folder.description))),
            )
            folders[folder.identifier] = node
        for variable in space.variables:
            await self._variable(folders[variable.folder], variable, idx)
        await folders["command"].add_method(
            ua.NodeId(f"method.{TRIP_RESET}", idx),
            ua.QualifiedName(TRIP_RESET, idx),
            self._trip_reset,
            [],
            [],
        )

    def _trip_reset(self, parent: ua.NodeId) -> list[ua.Variant]:
        """The gateway turns the count into trip_reset = 1 for one cycle, then 0."""
        self.block.count("trip_resets")
        return []

    block: SharedBlock

    async def _variable(self, parent: Node, variable: Variable, idx: int) -> None:
        vtype = VARIANTS[variable.data_type]
        if variable.array_length or variable.role == "rcp":
            initial: Any = [0.0] * variable.array_length
        elif variable.data_type in ("Double", "Float"):
            initial = float("nan")
        else:
            initial = _typed(variable.data_type, 0)
        node = await parent.add_variable(
            ua.NodeId(variable.identifier, idx),
            ua.QualifiedName(variable.browse_name, idx),
            ua.Variant(initial, vtype),
        )
        if variable.description:
            await node.write_attribute(
                ua.AttributeIds.Description,
                ua.DataValue(ua.Variant(ua.LocalizedText(variable.description))),
            )
        if variable.role == "rcp":
            await node.write_attribute(
                ua.AttributeIds.ValueRank, ua.DataValue(ua.Variant(1, ua.VariantType.Int32))
            )
            await node.write_attribute(
                ua.AttributeIds.ArrayDimensions,
                ua.DataValue(ua.Variant([variable.array_length], ua.VariantType.UInt32)),
            )
        if variable.writable:
            await node.set_writable(True)
        if variable.low is not None and variable.high is not None:
            await node.add_property(
                ua.NodeId(f"{variable.identifier}.EURange", idx),
                ua.QualifiedName("EURange", 0),
                ua.Range(Low=variable.low, High=variable.high),
                datatype=ua.ObjectIds.Range,
            )
        if variable.unit or variable.low is not None:
            await node.add_property(
                ua.NodeId(f"{variable.identifier}.EngineeringUnits", idx),
                ua.QualifiedName("EngineeringUnits", 0),
                ua.EUInformation(
                    NamespaceUri=UNITS_NAMESPACE,
                    UnitId=variable.unit_id,
                    DisplayName=ua.LocalizedText(variable.unit),
                    Description=ua.LocalizedText(variable.unit),
                ),
                datatype=ua.ObjectIds.EUInformation,
            )

    async def refresh(self, block: SharedBlock) -> int:
        """Copy the block and write what changed; returns how many values were written."""
        # the RCP block is copied only when due (rcp_seen = the newest: "unchanged")
        rcp_due = time.monotonic() >= self.next_rcp_s
        snap = block.read(self.rcp_seen if rcp_due else int(block.rcp_blocks[0]))
        if snap is None:
            block.count("refresh_torn")
            return 0
        server = self.server
        now = datetime.now(timezone.utc)
        epoch_s = float(block.epoch[0])
        if epoch_s != epoch_s:  # before the first cycle: bench time from now
            epoch_s = now.timestamp()
        written = 0
        if self.tail is None:  # the first refresh: every channel's newest reading (or none)
            self.tail = int(block.sample_head[0])
            times = snap.sample_time_s
            for k in range(len(self.scp)):
                written += await self._sample(
                    k, float(snap.values[k]), int(snap.status[k]), float(times[k]), epoch_s, now
                )
        else:  # then every sample, in order (the fast channels' newest of the batch only)
            samples = block.take_samples(self.tail)
            self.tail = samples.tail
            index = samples.index
            keep = ~self.fast[index]
            if not keep.all():
                _, last = np.unique(index[::-1], return_index=True)
                keep[len(index) - 1 - last] = True
            for n, j in enumerate(np.flatnonzero(keep).tolist()):
                if n and n % YIELD_EVERY == 0:
                    await asyncio.sleep(0)  # let clients' requests in between
                written += await self._sample(
                    int(index[j]),
                    float(samples.value[j]),
                    int(samples.status[j]),
                    float(samples.time_s[j]),
                    epoch_s,
                    now,
                )
        if snap.rcp is not None:
            self.rcp_seen = snap.rcp_blocks
            self.next_rcp_s = time.monotonic() + RCP_REFRESH_S
            source = datetime.fromtimestamp(epoch_s + snap.rcp_block_start_s, timezone.utc)
            for variable in self.rcp:
                value = ua.DataValue(
                    ua.Variant(snap.rcp[variable.index].tolist(), ua.VariantType.Float),
                    SourceTimestamp=source,
                    ServerTimestamp=now,
                )
                await server.write_attribute_value(
                    ua.NodeId(variable.identifier, NAMESPACE_INDEX), value
                )
                written += 1
        if snap.status_json and snap.status_json != self.status_text:
            self.status_text = snap.status_json
            written += await self._write_status(json.loads(snap.status_json), now)
        return written

    async def _sample(
        self, k: int, value: float, bits: int, t_s: float, epoch_s: float, now: datetime
    ) -> int:
        """Write one sample of channel ``k`` unless it repeats what the variable shows."""
        shown_value, shown_bits = self.shown[k]
        if bits == shown_bits and (
            value == shown_value or (value != value and shown_value != shown_value)
        ):
            return 0
        self.shown[k] = (value, bits)
        variable = self.scp[k]
        source = datetime.fromtimestamp(epoch_s + t_s, timezone.utc) if t_s == t_s else now
        data = ua.DataValue(
            ua.Variant(_typed(variable.data_type, value), VARIANTS[variable.data_type]),
            StatusCode=ua.StatusCode(quality.status_code(bits, t_s == t_s)),
            SourceTimestamp=source,
            ServerTimestamp=now,
        )
        await self.server.write_attribute_value(
            ua.NodeId(variable.identifier, NAMESPACE_INDEX), data
        )
        return 1

    async def _write_status(self, record: dict[str, Any], now: datetime) -> int:
        written = 0
        for variable in self.status:
            if variable.browse_name not in record:
                continue
            raw = record[variable.browse_name]
            value = ua.DataValue(
                ua.Variant(_typed(variable.data_type, raw), VARIANTS[variable.data_type]),
                SourceTimestamp=now,
                ServerTimestamp=now,
            )
            await self.server.write_attribute_value(
                ua.NodeId(variable.identifier, NAMESPACE_INDEX), value
            )
            written += 1
        return written


def _free_port(host: str) -> int:
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    with socket.socket(family, socket.SOCK_STREAM) as probe:
        probe.bind((host, 0))
        port: int = probe.getsockname()[1]
    return port


async def _security(server: Server, config: ServerConfig) -> None:
    security = config.space.params.security
    policies: list[ua.SecurityPolicyType] = []
    if "none" in security.policies:
        policies.append(ua.SecurityPolicyType.NoSecurity)
    if "Basic256Sha256_SignAndEncrypt" in security.policies:
        policies.append(ua.SecurityPolicyType.Basic256Sha256_SignAndEncrypt)
        if security.certificate is not None and security.private_key is not None:
            await server.load_certificate(str(security.certificate))
            await server.load_private_key(str(security.private_key))
    server.set_security_policy(policies)
    server.set_security_IDs(["Anonymous", "Username"] if security.users else ["Anonymous"])


async def _start(server: Server, config: ServerConfig) -> int:
    """Listen (port 0: a free one); OSError when the port is taken."""
    params = config.space.params
    wanted = params.port
    for attempt in range(PORT_ATTEMPTS):
        port = wanted or _free_port(params.host)
        server.set_endpoint(f"opc.tcp://{params.host}:{port}")
        try:
            await server.start()
            return port
        except OSError:
            if wanted or attempt == PORT_ATTEMPTS - 1:
                raise
    raise OSError("no free port")  # not reached: the loop returns or raises


async def _main(config: ServerConfig, conn: Connection) -> None:
    block = SharedBlock.attach(config.block_name, config.layout)
    try:
        params = config.space.params
        users = {u.username: u.password for u in params.security.users}
        server = Server(user_manager=Users(users))
        await server.init()
        server.set_server_name(f"hilgw {config.bench_name or config.space.bench_id}")
        await server.set_application_uri(f"urn:hilgw:server:{config.space.bench_id}")
        await server.set_build_info(
            "https://github.com/hilgw/hilgw",
            "hilgw",
            "hilgw gateway",
            __version__,
            __version__,
            datetime.now(timezone.utc),
        )
        await _security(server, config)
        idx = await server.register_namespace(config.space.namespace_uri)
        if idx != NAMESPACE_INDEX:
            conn.send(("error", f"namespace index {idx}, not {NAMESPACE_INDEX}"))
            return
        served = Served(config, server)
        served.block = block
        await served.build(idx)
        gate = Gate(config, block, server)
        iserver = server.iserver
        setattr(iserver, "create_session", session_factory(gate, iserver))  # noqa: B010
        try:
            port = await _start(server, config)
        except OSError as exc:
            conn.send(("error", f"cannot listen on {params.host}:{params.port}: {exc}"))
            return
        try:
            await served.refresh(block)
            conn.send(("ready", port))
            await _serve(served, block, conn, config.refresh_period_s)
        finally:
            await server.stop()
    finally:
        block.close()


async def _serve(served: Served, block: SharedBlock, conn: Connection, period_s: float) -> None:
    loop = asyncio.get_running_loop()
    next_s = loop.time()
    while True:
        try:
            if conn.poll(0.0):
                message = conn.recv()
                if message[0] == "stop":
                    return
        except (EOFError, OSError):
            return  # the gateway is gone
        started_s = time.perf_counter()
        written = await served.refresh(block)
        block.count("refresh_us", int((time.perf_counter() - started_s) * 1e6))
        block.count("refreshes")
        block.count("values_written", written)
        next_s = max(next_s + period_s, loop.time())
        await asyncio.sleep(max(0.0, next_s - loop.time()))


def serve(config: ServerConfig, conn: Connection) -> None:
    """Run the server until the gateway says stop (or goes away)."""
    logging.basicConfig(level=logging.WARNING)
    logging.getLogger("asyncua").setLevel(logging.ERROR)
    try:
        asyncio.run(_main(config, conn))
    except Exception as exc:  # reported to the gateway, which raises EndpointError
        with contextlib.suppress(OSError):
            conn.send(("error", f"{type(exc).__name__}: {exc}"))
        raise
