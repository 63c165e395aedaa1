"""The Modbus server process: TCP (and RTU on a serial line) on pymodbus's transport.

pymodbus 3.16 provides the asyncio transport (``pymodbus.transport.ModbusProtocol``:
the TCP listener, per-connection protocols, the pyserial line); framing and request
handling are hilgw's own pure codecs (:mod:`framing`, :mod:`pdu`, :mod:`space`), because
pymodbus's request handler answers unknown function codes and bad quantities with
function byte 0x80, waits forever on a frame with a bad protocol id, and drops the rest
of a segment after answering the first of pipelined requests.

Per connection: frames are taken as they complete (several per segment are answered in
order); an MBAP length that cannot be right closes the connection; a partial frame held
longer than ``incomplete_frame_timeout_s`` closes it too. Clients outside
``allowed_clients`` or beyond ``max_connections`` are closed at once. Everything the
gateway must know goes back over a pipe as reports: ``("command", values)`` for an
accepted write, ``("rejected", reason, detail)`` for every refusal.

Bus faults (:mod:`faults`): the gateway sends ``("faults", generation, {id: FaultSpec})``
whenever its set changes, answered ``("faults_applied", generation)`` once they act. An
answer a delay fault holds back waits in its connection's outbox, and the answers after
it queue behind it (a connection's answers keep their order), while other connections
are served as usual.
"""

from __future__ import annotations

import asyncio
import contextlib
import ipaddress
import logging
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from multiprocessing.connection import Connection
from typing import Any

from pymodbus.transport import CommParams, CommType, ModbusProtocol

from hilgw.endpoints.modbus.faults import FaultSpec, RequestFaults
from hilgw.endpoints.modbus.framing import (
    FramingError,
    decode_rtu,
    encode_mbap,
    encode_rtu,
    mbap_frame_length,
    rtu_request_length,
    split_mbap,
)
from hilgw.endpoints.modbus.image import STATS, ImageLayout, RegisterImage
from hilgw.endpoints.modbus.params import ModbusParams
from hilgw.endpoints.modbus.pdu import SERVER_DEVICE_FAILURE, ModbusExceptionError, exception_pdu
from hilgw.endpoints.modbus.register_map import RegisterMap
from hilgw.endpoints.modbus.space import RegisterSpace

log = logging.getLogger(__name__)
GATEWAY_TARGET_FAILED = 0x0B  # a unit id that is not this device (TCP)
TCP_ANY_UNIT = (0x00, 0xFF)  # "this device" on a direct TCP connection
Report = Callable[[tuple[Any, ...]], None]
DUE_TOLERANCE_S = 1e-6  # a timer may fire this much before its time


@dataclass(frozen=True, slots=True)
class ServerConfig:
    """Everything the server process needs; pickled into it at spawn."""

    register_map: RegisterMap
    image_name: str
    layout: ImageLayout
    identity: dict[int, str]

    @property
    def params(self) -> ModbusParams:
        return self.register_map.params


class RequestServer:
    """Transport-agnostic request handling: (unit, PDU) -> response PDU, with reports."""

    def __init__(
        self, space: RegisterSpace, params: ModbusParams, report: Report, faults: RequestFaults
    ) -> None:
        self.space = space
        self.params = params
        self.report = report
        self.faults = faults
        self.stats = space.image.stats

    def count(self, stat: str) -> None:
        self.stats[STATS.index(stat)] += 1

    def reject(self, reason: str, detail: str) -> None:
        self.report(("rejected", reason, detail))

    def answer(self, pdu: bytes) -> tuple[bytes | None, float]:
        """The response to one request PDU (None: no answer at all) and how many seconds
        it is to be held back (a delay fault; 0 otherwise)."""
        self.count("requests")
        if not pdu:
            self.count("dropped_frames")
            self.reject("empty_pdu", "a frame without a function code")
            return None, 0.0
        if not self.faults:
            return self.execute(pdu), 0.0
        verdict = self.faults.verdict(pdu)
        if verdict.drop:  # read and dropped: nothing executed, no answer
            self.count("fault_unanswered")
            return None, 0.0
        if verdict.delay_s > 0.0:
            self.count("fault_delayed")
        if verdict.exception_code is not None:  # nothing executed
            self.count("fault_exceptions")
            return exception_pdu(pdu[0], verdict.exception_code), verdict.delay_s
        return self.execute(pdu), verdict.delay_s

    def execute(self, pdu: bytes) -> bytes:
        """Execute one (non-empty) request PDU: the response, reporting commands and refusals."""
        try:
            outcome = self.space.handle(pdu)
        except ModbusExceptionError as exc:
            self.count("exceptions")
            self.reject(exc.reason, exc.detail)
            return exc.response()
        except Exception as exc:  # a bug must not take the server down: answer 04
            log.exception("request %s failed", pdu.hex())
            self.count("exceptions")
            self.reject("device_failure", f"{type(exc).__name__}: {exc}")
            return exception_pdu(pdu[0], SERVER_DEVICE_FAILURE)
        if outcome.commands:
            self.report(("command", outcome.commands))
        return outcome.response

    def dropped(self, error: FramingError) -> None:
        self.count("dropped_frames")
        self.reject(error.reason, str(error))


def _params(name: str, comm_type: CommType, **kwargs: Any) -> CommParams:
    return CommParams(
        comm_name=name,
        comm_type=comm_type,
        reconnect_delay=0.0,
        reconnect_delay_max=0.0,
        timeout_connect=0.0,
        **kwargs,
    )


class _Connection(ModbusProtocol):
    """One client connection (or the serial line): buffers bytes, answers frames."""

    def __init__(self, listener: _Listener) -> None:
        super().__init__(listener.comm_params, True)
        self.server = listener.server
        self.max_buffer_size = 1 << 20  # frames are taken from our own buffer
        self.buffer = bytearray()
        self.partial_since: float | None = None
        #: answers held back by a delay fault (and those after them): (loop time due, bytes)
        self.outbox: deque[tuple[float, bytes]] = deque()
        self.outbox_timer: asyncio.TimerHandle | None = None

    def callback_new_connection(self) -> ModbusProtocol:  # pragma: no cover - not a listener
        raise RuntimeError("a connection does not accept connections")

    def callback_connected(self) -> None:
        pass

    def callback_disconnected(self, exc: Exception | None) -> None:
        if self.outbox_timer is not None:
            self.outbox_timer.cancel()
            self.outbox_timer = None
        self.outbox.clear()

    def queue(self, out: bytearray, frame: bytes, delay_s: float) -> None:
        """Add one answer: to ``out`` (sent when this segment is done) or, when it is held
        back or answers held back still wait, to the outbox behind them."""
        if delay_s <= 0.0 and not self.outbox:
            out += frame
            return
        due = self.loop.time() + delay_s
        if self.outbox:
            due = max(due, self.outbox[-1][0])
        self.outbox.append((due, frame))
        if self.outbox_timer is None:
            self.outbox_timer = self.loop.call_at(due, self._send_due)

    def _send_due(self) -> None:
        """Send the outbox's answers that are due, in order; wait for the next one."""
        self.outbox_timer = None
        now = self.loop.time() + DUE_TOLERANCE_S
        due = bytearray()
        while self.outbox and self.outbox[0][0] <= now:
            due += self.outbox.popleft()[1]
        if due and self.transport is not None:
            self.send(bytes(due))
        if self.outbox and self.transport is not None:
            self.outbox_timer = self.loop.call_at(self.outbox[0][0], self._send_due)

    def callback_data(self, data: bytes, addr: tuple[Any, ...] | None = None) -> int:
        self.buffer += data
        held = len(self.buffer)
        out = self.take_frames()
        if not self.buffer:
            self.partial_since = None
        elif self.partial_since is None or len(self.buffer) < held:
            self.partial_since = self.loop.time()  # frames were taken: a new partial one
        if out and self.transport is not None:
            self.send(out)
        return len(data)  # everything is in our buffer now

    def take_frames(self) -> bytes:
        raise NotImplementedError


class _TcpConnection(_Connection):
    def callback_connected(self) -> None:
        peer = self.transport.get_extra_info("peername")
        host = peer[0] if peer else ""
        listener = self.listener
        open_count = len(listener.active_connections) if listener else 0
        params = self.server.params
        try:
            allowed = any(ipaddress.ip_address(host) in net for net in params.allowed_clients)
        except ValueError:
            allowed = False
        if not allowed:
            self._refuse("refused_address", f"{host} is not in allowed_clients")
        elif open_count > params.max_connections:
            self._refuse("refused_limit", f"{host}: {params.max_connections} connections open")
        else:
            self.server.count("connections")

    def _refuse(self, reason: str, detail: str) -> None:
        self.server.count("refused_connections")
        self.server.reject(reason, detail)
        self.close()

    def take_frames(self) -> bytes:
        out = bytearray()
        device_id = self.server.params.device_id
        while self.buffer:
            try:
                used, adu = split_mbap(bytes(self.buffer))
            except FramingError as error:
                self.server.dropped(error)
                if error.close:
                    self.buffer.clear()
                    if out and self.transport is not None:
                        self.send(bytes(out))  # the frames before the bad header are answered
                    out.clear()
                    self.close()
                    break
                del self.buffer[: mbap_frame_length(bytes(self.buffer))]
                continue
            if adu is None:
                break
            del self.buffer[:used]
            if adu.unit_id != device_id and adu.unit_id not in TCP_ANY_UNIT:
                self.server.count("requests")
                self.server.reject("unknown_unit", f"unit id {adu.unit_id} is not {device_id}")
                function = adu.pdu[0] if adu.pdu else 0
                refusal = exception_pdu(function, GATEWAY_TARGET_FAILED)
                self.queue(out, encode_mbap(adu.transaction_id, adu.unit_id, refusal), 0.0)
                continue
            response, delay_s = self.server.answer(adu.pdu)
            if response is not None:
                self.queue(out, encode_mbap(adu.transaction_id, adu.unit_id, response), delay_s)
        return bytes(out)


class _RtuConnection(_Connection):
    """The serial line: frames end when their length is reached, or after t3.5 silence."""

    def __init__(self, listener: _Listener) -> None:
        super().__init__(listener)
        self.silence: asyncio.TimerHandle | None = None

    def callback_data(self, data: bytes, addr: tuple[Any, ...] | None = None) -> int:
        if self.silence is not None:
            self.silence.cancel()
            self.silence = None
        used = super().callback_data(data, addr)
        if self.buffer:
            rtu = self.server.params.rtu
            gap = rtu.frame_gap_s if rtu is not None else 0.00175
            self.silence = self.loop.call_later(gap, self._frame_ended)
        return used

    def _frame_ended(self) -> None:
        self.silence = None
        frame = bytes(self.buffer)
        self.buffer.clear()
        self.partial_since = None
        out = bytearray()
        self._one(frame, out)
        if out and self.transport is not None:
            self.send(bytes(out))

    def take_frames(self) -> bytes:
        out = bytearray()
        while (length := rtu_request_length(bytes(self.buffer))) is not None and len(
            self.buffer
        ) >= length:
            frame = bytes(self.buffer[:length])
            del self.buffer[:length]
            self._one(frame, out)
        return bytes(out)

    def _one(self, frame: bytes, out: bytearray) -> None:
        try:
            address, pdu = decode_rtu(frame)
        except FramingError as error:
            self.server.dropped(error)
            return
        device_id = self.server.params.device_id
        if address not in (device_id, 0):
            return  # another device's frame on a shared line
        response, delay_s = self.server.answer(pdu)
        if response is None or address == 0:  # broadcast: executed, never answered
            return
        self.queue(out, encode_rtu(device_id, response), delay_s)


class _Listener(ModbusProtocol):
    """The TCP listener or the serial line opener."""

    def __init__(self, server: RequestServer, params: CommParams, rtu: bool) -> None:
        super().__init__(params, True)
        self.server = server
        self.rtu = rtu

    def callback_new_connection(self) -> ModbusProtocol:
        return _RtuConnection(self) if self.rtu else _TcpConnection(self)

    def callback_connected(self) -> None:  # pragma: no cover - listeners only listen
        pass

    def callback_disconnected(self, exc: Exception | None) -> None:  # pragma: no cover
        pass

    def callback_data(self, data: bytes, addr: tuple[Any, ...] | None = None) -> int:
        return 0  # pragma: no cover

    def bound_port(self) -> int:
        sockets = getattr(self.transport, "sockets", None)
        return int(sockets[0].getsockname()[1]) if sockets else 0

    def close_stale(self, timeout_s: float) -> None:
        now = self.loop.time()
        for connection in list(self.active_connections.values()):
            if not isinstance(connection, _TcpConnection) or connection.partial_since is None:
                continue
            if now - connection.partial_since > timeout_s:
                self.server.dropped(
                    FramingError(
                        "incomplete_frame",
                        f"a partial frame of {len(connection.buffer)} bytes for {timeout_s:g} s",
                    )
                )
                connection.close()


async def _serve(config: ServerConfig, conn: Connection) -> None:
    params = config.params
    image = RegisterImage.attach(config.image_name, config.layout)
    space = RegisterSpace(config.register_map, image, config.identity)
    server = RequestServer(space, params, conn.send, RequestFaults(config.register_map))
    listeners: list[_Listener] = []
    tcp = _Listener(
        server,
        _params("hilgw-modbus-tcp", CommType.TCP, source_address=(params.host, params.port)),
        False,
    )
    if not await tcp.listen():
        raise OSError(f"cannot listen on {params.host}:{params.port}")
    listeners.append(tcp)
    if params.rtu is not None:
        rtu = _Listener(
            server,
            _params(
                "hilgw-modbus-rtu",
                CommType.SERIAL,
                source_address=(params.rtu.port, 0),
                baudrate=params.rtu.baudrate,
                bytesize=8,
                parity=params.rtu.parity,
                stopbits=params.rtu.stopbits,
            ),
            True,
        )
        if not await rtu.listen():
            raise OSError(f"cannot open serial port {params.rtu.port}")
        listeners.append(rtu)
    conn.send(("ready", tcp.bound_port()))
    stop = asyncio.Event()
    loop = asyncio.get_running_loop()

    def on_pipe() -> None:
        try:
            message = conn.recv()
        except (EOFError, OSError):  # the gateway is gone
            stop.set()
            return
        if message == ("stop",):
            stop.set()
        elif message[0] == "faults":
            specs: dict[str, FaultSpec] = message[2]
            server.faults.update(specs)
            conn.send(("faults_applied", message[1]))

    loop.add_reader(conn.fileno(), on_pipe)
    try:
        while not stop.is_set():
            try:
                await asyncio.wait_for(stop.wait(), 0.5)
            except asyncio.TimeoutError:
                tcp.close_stale(params.incomplete_frame_timeout_s)
    finally:
        loop.remove_reader(conn.fileno())
        for listener in listeners:
            listener.close()
        image.close()


def serve(config: ServerConfig, conn: Connection) -> None:
    """The server process's main: serve until the gateway says stop or goes away."""
    try:
        asyncio.run(_serve(config, conn))
    except OSError as exc:
        with contextlib.suppress(OSError):
            conn.send(("error", str(exc)))
