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
``allowed_clients`` are closed at once.

What the gateway must know crosses over in the shared block (:mod:`image`), so that
the gateway's cycle does bounded work whatever clients send: every refusal is counted by
reason there (never a message per request), and an accepted write is one record in the
bounded write queue (:mod:`writes`); a write that finds the queue full is answered 06
(server device busy) and changes nothing. The pipe carries only the start-up report
and the fault sets.

Connection management (Modbus Messaging on TCP/IP Implementation Guide V1.0b, §4.2.1):
connections stay open while used; when ``max_connections`` are open, a new client closes
the oldest unused one (longest without traffic, none with an exchange in progress;
``connections_evicted``) and is refused only when every other one is mid-exchange
(``refused_limit``). A connection without traffic for ``idle_timeout_s`` is closed
(``connections_idle_closed``).

Output limits and fair service: a connection answers at most :data:`MAX_FRAMES_PER_TURN`
frames, then the other connections get their turn (``turns_bounded``); its requests are
not read meanwhile, so what it pipelines waits in the kernel, not here. When a client
does not read its answers and they pile up beyond :data:`OUTPUT_HIGH_WATER` bytes (after
the kernel's send buffer, fixed at :data:`SOCKET_SEND_BUFFER`), its requests are not read
(``output_paused``) until the answers drained below :data:`OUTPUT_LOW_WATER`: TCP flow
control holds the client back and the server's memory stays bounded whatever it
pipelines.

Bus faults (:mod:`faults`): the gateway sends ``("faults", generation, {id: FaultSpec})``
whenever its set changes, answered ``("faults_applied", generation)`` once they act. An
answer a delay fault holds back waits in its connection's outbox, and the answers after
it queue behind it (a connection's answers keep their order), while other connections
are served as usual; at most :data:`MAX_HELD_ANSWERS` wait before its requests wait too.
"""

from __future__ import annotations

import asyncio
import contextlib
import functools
import ipaddress
import logging
import socket
from collections import deque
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
from hilgw.endpoints.modbus.image import (
    REJECTION_INDEX,
    STAT_INDEX,
    ImageLayout,
    RegisterImage,
)
from hilgw.endpoints.modbus.params import ModbusParams
from hilgw.endpoints.modbus.pdu import (
    SERVER_DEVICE_BUSY,
    SERVER_DEVICE_FAILURE,
    WRITE_FUNCTIONS,
    ModbusExceptionError,
    exception_pdu,
)
from hilgw.endpoints.modbus.register_map import RegisterMap
from hilgw.endpoints.modbus.space import RegisterSpace

log = logging.getLogger(__name__)
GATEWAY_TARGET_FAILED = 0x0B  # a unit id that is not this device (TCP)
TCP_ANY_UNIT = (0x00, 0xFF)  # "this device" on a direct TCP connection
DUE_TOLERANCE_S = 1e-6  # a timer may fire this much before its time
#: frames one connection has taken (answered, refused or skipped) before the other
#: connections get their turn: a pipelining client delays another one's answer by at
#: most this many requests' work (about 1-2 ms), however much it sends
MAX_FRAMES_PER_TURN = 16
#: unsent answer bytes of one connection (its transport's write buffer) above which its
#: requests are no longer read; reading resumes below OUTPUT_LOW_WATER
OUTPUT_HIGH_WATER = 64 * 1024
OUTPUT_LOW_WATER = 16 * 1024
#: the kernel's send buffer of a connection (SO_SNDBUF), fixed instead of autotuned (up to
#: 4 MB on Linux), so that the answers a client leaves unread are bounded in the kernel too
#: and back-pressure starts after about this plus OUTPUT_HIGH_WATER, not megabytes later;
#: plenty for request-response traffic of at most 260-byte answers
SOCKET_SEND_BUFFER = 64 * 1024
#: answers a delay fault may hold back on one connection before its requests wait
MAX_HELD_ANSWERS = 256
#: the longest pause between two sweeps for partial frames and idle connections
SWEEP_MAX_S = 0.5
OTHER_REASON = REJECTION_INDEX["other"]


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
    """Transport-agnostic request handling: (unit, PDU) -> response PDU, counted in the
    shared block, accepted writes queued for the gateway's cycle."""

    def __init__(self, space: RegisterSpace, params: ModbusParams, faults: RequestFaults) -> None:
        self.space = space
        self.params = params
        self.faults = faults
        image = space.image
        self.stats = image.stats
        self.rejections = image.rejections
        self.writes = image.writes
        self.refused = image.refused

    def count(self, stat: str) -> None:
        self.stats[STAT_INDEX[stat]] += 1

    def set_level(self, stat: str, value: int) -> None:
        self.stats[STAT_INDEX[stat]] = value

    def reject(self, reason: str, detail: str, peer: bytes = b"") -> None:
        """Count one refusal by reason (the reason first, then the total the gateway
        watches, so the gateway never sees a total its reasons do not add up to), and
        queue it with its peer for the audit log (a full ring counts it lost)."""
        index = REJECTION_INDEX.get(reason, OTHER_REASON)
        self.rejections[index] += 1
        self.count("rejected")
        self.refused.put(index, peer, detail)
        if log.isEnabledFor(logging.DEBUG):
            log.debug("refused (%s): %s", reason, detail)

    def answer(self, pdu: bytes, peer: bytes = b"") -> tuple[bytes | None, float]:
        """The response to one request PDU from ``peer`` (None: no answer at all) and
        how many seconds it is to be held back (a delay fault; 0 otherwise)."""
        self.count("requests")
        if not pdu:
            self.count("dropped_frames")
            self.reject("empty_pdu", "a frame without a function code", peer)
            return None, 0.0
        if not self.faults:
            return self.execute(pdu, peer), 0.0
        verdict = self.faults.verdict(pdu)
        if verdict.drop:  # read and dropped: nothing executed, no answer
            self.count("fault_unanswered")
            return None, 0.0
        if verdict.delay_s > 0.0:
            self.count("fault_delayed")
        if verdict.exception_code is not None:  # nothing executed
            self.count("fault_exceptions")
            return exception_pdu(pdu[0], verdict.exception_code), verdict.delay_s
        return self.execute(pdu, peer), verdict.delay_s

    def execute(self, pdu: bytes, peer: bytes = b"") -> bytes:
        """Execute one (non-empty) request PDU of ``peer``: the response; an accepted
        write is queued for the cycle with its peer, a refusal counted."""
        if pdu[0] in WRITE_FUNCTIONS and self.writes.full():  # nothing executed: retry later
            self.count("writes_busy")
            self.count("exceptions")
            self.reject("device_busy", "the queue of accepted writes to the bench is full", peer)
            return exception_pdu(pdu[0], SERVER_DEVICE_BUSY)
        try:
            outcome = self.space.handle(pdu)
        except ModbusExceptionError as exc:
            self.count("exceptions")
            self.reject(exc.reason, exc.detail, peer)
            return exc.response()
        except Exception as exc:  # a bug must not take the server down: answer 04
            log.exception("request %s failed", pdu.hex())
            self.count("exceptions")
            self.reject("device_failure", f"{type(exc).__name__}: {exc}", peer)
            return exception_pdu(pdu[0], SERVER_DEVICE_FAILURE)
        if outcome.commands:
            self.writes.put(outcome.commands, peer)  # room was checked above (one producer)
            self.count("writes_queued")
        return outcome.response

    def dropped(self, error: FramingError, peer: bytes = b"") -> None:
        self.count("dropped_frames")
        self.reject(error.reason, str(error), peer)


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
    """One client connection (or the serial line): buffers bytes, answers frames in
    bounded turns."""

    #: frames one turn takes (the serial line: everything, it brings a few per ms at most)
    frames_per_turn = MAX_FRAMES_PER_TURN

    def __init__(self, listener: _Listener) -> None:
        super().__init__(listener.comm_params, True)
        self.server = listener.server
        self.max_buffer_size = 1 << 20  # frames are taken from our own buffer
        self.buffer = bytearray()
        self.partial_since: float | None = None
        #: loop time of the last request bytes, or of the last answers the client took
        self.last_active = self.loop.time()
        #: the transport's unsent answers are above OUTPUT_HIGH_WATER
        self.output_paused = False
        #: this connection's requests are not being read (back-pressure or a turn waits)
        self.reading_paused = False
        #: its next turn, while whole frames wait in the buffer
        self.turn: asyncio.Handle | None = None
        #: answers held back by a delay fault (and those after them): (loop time due, bytes)
        self.outbox: deque[tuple[float, bytes]] = deque()
        self.outbox_timer: asyncio.TimerHandle | None = None

    @property
    def in_exchange(self) -> bool:
        """Requests of this connection are still being worked on (frames waiting for their
        turn, answers a delay fault holds): it is in use, not to be closed for another."""
        return self.turn is not None or bool(self.outbox)

    @property
    def blocked(self) -> bool:
        """Its answers pile up: no more of its requests are taken until they drained."""
        return self.output_paused or len(self.outbox) >= MAX_HELD_ANSWERS

    def callback_new_connection(self) -> ModbusProtocol:  # pragma: no cover - not a listener
        raise RuntimeError("a connection does not accept connections")

    @functools.cached_property
    def peer(self) -> bytes:
        """Who is at the other end, for the audit log: ``host:port`` (``[v6]:port``) of
        a TCP client, the serial device of the line; b"" unknown."""
        rtu = self.server.params.rtu
        if not isinstance(self, _TcpConnection):
            return (rtu.port if rtu is not None else "").encode()
        transport = self.transport
        address = transport.get_extra_info("peername") if transport is not None else None
        if not address:
            return b""
        host, port = str(address[0]), address[1]
        return (f"[{host}]:{port}" if ":" in host else f"{host}:{port}").encode()

    def callback_connected(self) -> None:
        pass

    def _cancel_timers(self) -> None:
        if self.outbox_timer is not None:
            self.outbox_timer.cancel()
            self.outbox_timer = None
        if self.turn is not None:
            self.turn.cancel()
            self.turn = None
        self.outbox.clear()

    def callback_disconnected(self, exc: Exception | None) -> None:
        self._cancel_timers()
        self._update_level()

    def close(self, reconnect: bool = False) -> None:
        self._cancel_timers()
        if not self.transport:  # already lost: pymodbus has let go of it
            self.is_closing = True
            return
        super().close(reconnect)
        self._update_level()

    def _update_level(self) -> None:
        listener = self.listener
        if isinstance(listener, _Listener) and not listener.rtu:
            self.server.set_level("open_connections", len(listener.active_connections))

    # -- flow control (asyncio calls these on the transport's write buffer) --

    def pause_writing(self) -> None:
        if not self.output_paused:
            self.output_paused = True
            self.server.count("output_paused")
            self._update_reading()

    def resume_writing(self) -> None:
        self.output_paused = False
        self.last_active = self.loop.time()  # the client took its answers: in use
        self._schedule_turn()
        self._update_reading()

    def _schedule_turn(self) -> None:
        if self.turn is None and self.buffer and self.transport is not None:
            self.turn = self.loop.call_soon(self._take_turn)

    def _update_reading(self) -> None:
        """Read requests only while they can be answered at once."""
        transport = self.transport
        if transport is None or transport.is_closing():
            return
        pause = self.blocked or self.turn is not None
        if pause and not self.reading_paused:
            self.reading_paused = True
            transport.pause_reading()  # type: ignore[attr-defined]
        elif not pause and self.reading_paused:
            self.reading_paused = False
            transport.resume_reading()  # type: ignore[attr-defined]
            if self.partial_since is not None:  # we did not read: the client did not lag
                self.partial_since = self.loop.time()

    # -- requests and answers --

    def queue(self, out: bytearray, frame: bytes, delay_s: float) -> None:
        """Add one answer: to ``out`` (sent when this turn is done) or, when it is held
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
        was_blocked = self.blocked
        now = self.loop.time() + DUE_TOLERANCE_S
        due = bytearray()
        while self.outbox and self.outbox[0][0] <= now:
            due += self.outbox.popleft()[1]
        if due and self.transport is not None:
            self.send(bytes(due))
        if self.outbox and self.transport is not None:
            self.outbox_timer = self.loop.call_at(self.outbox[0][0], self._send_due)
        if was_blocked and not self.blocked:
            self._schedule_turn()
            self._update_reading()

    def callback_data(self, data: bytes, addr: tuple[Any, ...] | None = None) -> int:
        self.buffer += data
        self.last_active = self.loop.time()
        if self.turn is None:
            self._take_turn()
        return len(data)  # everything is in our buffer now

    def _take_turn(self) -> None:
        """Answer up to ``frames_per_turn`` frames; more wait for the next turn, after
        every other connection's (the loop runs ready callbacks in order)."""
        self.turn = None
        if not self.transport:
            return
        if self.blocked:
            self._update_reading()
            return
        out, taken, more = self.take_frames(self.frames_per_turn)
        if out and self.transport is not None:
            self.send(out)
        if not self.transport:  # closed on a bad header
            return
        if more:
            self.server.count("turns_bounded")
            self.partial_since = None  # whole frames wait: the lag is ours
            self.turn = self.loop.call_soon(self._take_turn)
        elif not self.buffer:
            self.partial_since = None
        elif taken or self.partial_since is None:
            self.partial_since = self.loop.time()  # frames were taken: a new partial one
        self._update_reading()

    def take_frames(self, limit: int) -> tuple[bytes, int, bool]:
        """(answers, frames taken, whether frames may be left for another turn)."""
        raise NotImplementedError


class _TcpConnection(_Connection):
    def callback_connected(self) -> None:
        peer = self.transport.get_extra_info("peername")
        host = peer[0] if peer else ""
        listener = self.listener
        params = self.server.params
        try:
            allowed = any(ipaddress.ip_address(host) in net for net in params.allowed_clients)
        except ValueError:
            allowed = False
        if not allowed:
            self._refuse("refused_address", f"{host} is not in allowed_clients")
            return
        if (
            isinstance(listener, _Listener)
            and len(listener.active_connections) > params.max_connections
        ):
            unused = listener.oldest_unused(self)
            if unused is None:
                self._refuse(
                    "refused_limit",
                    f"{host}: {params.max_connections} connections open, all in an exchange",
                )
                return
            unused.close()
            self.server.count("connections_evicted")
        self.transport.set_write_buffer_limits(  # type: ignore[attr-defined]
            high=OUTPUT_HIGH_WATER, low=OUTPUT_LOW_WATER
        )
        sock = self.transport.get_extra_info("socket")
        if sock is not None:
            with contextlib.suppress(OSError):
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, SOCKET_SEND_BUFFER)
        self.server.count("connections")
        self._update_level()

    def _refuse(self, reason: str, detail: str) -> None:
        self.server.count("refused_connections")
        self.server.reject(reason, detail, self.peer)  # the audit log names who it was
        self.close()

    def take_frames(self, limit: int) -> tuple[bytes, int, bool]:
        out = bytearray()
        buffer = self.buffer
        device_id = self.server.params.device_id
        offset = taken = 0
        try:
            while offset < len(buffer):
                if taken >= limit:
                    return bytes(out), taken, True
                try:
                    used, adu = split_mbap(buffer, offset)
                except FramingError as error:
                    self.server.dropped(error, self.peer)
                    taken += 1
                    if error.close:
                        offset = len(buffer)
                        if out and self.transport is not None:
                            self.send(bytes(out))  # the frames before the bad header
                        self.close()
                        return b"", taken, False
                    offset += mbap_frame_length(buffer, offset)
                    continue
                if adu is None:
                    break
                offset += used
                taken += 1
                if adu.unit_id != device_id and adu.unit_id not in TCP_ANY_UNIT:
                    self.server.count("requests")
                    self.server.reject(
                        "unknown_unit", f"unit id {adu.unit_id} is not {device_id}", self.peer
                    )
                    function = adu.pdu[0] if adu.pdu else 0
                    refusal = exception_pdu(function, GATEWAY_TARGET_FAILED)
                    self.queue(out, encode_mbap(adu.transaction_id, adu.unit_id, refusal), 0.0)
                    continue
                response, delay_s = self.server.answer(adu.pdu, self.peer)
                if response is not None:
                    self.queue(out, encode_mbap(adu.transaction_id, adu.unit_id, response), delay_s)
            return bytes(out), taken, False
        finally:
            del buffer[:offset]  # once per turn: what is left moves once, not per frame


class _RtuConnection(_Connection):
    """The serial line: frames end when their length is reached, or after t3.5 silence.

    A serial line brings at most baudrate/10 bytes a second, so a turn takes all it holds.
    The serial transport has no flow control; an answer that would pile more than
    OUTPUT_HIGH_WATER bytes of unsent output is dropped (``output_dropped``)."""

    frames_per_turn = 1 << 30

    def __init__(self, listener: _Listener) -> None:
        super().__init__(listener)
        self.silence: asyncio.TimerHandle | None = None

    def _cancel_timers(self) -> None:
        super()._cancel_timers()
        if self.silence is not None:
            self.silence.cancel()
            self.silence = None

    def send(self, data: bytes, addr: tuple[Any, ...] | None = None) -> None:
        pending = getattr(self.transport, "intern_write_buffer", None) or ()
        if sum(len(chunk) for chunk in pending) > OUTPUT_HIGH_WATER:
            self.server.count("output_dropped")
            return
        super().send(data, addr)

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

    def take_frames(self, limit: int) -> tuple[bytes, int, bool]:
        out = bytearray()
        taken = 0
        while (length := rtu_request_length(bytes(self.buffer[:11]))) is not None and len(
            self.buffer
        ) >= length:
            frame = bytes(self.buffer[:length])
            del self.buffer[:length]
            self._one(frame, out)
            taken += 1
        return bytes(out), taken, False

    def _one(self, frame: bytes, out: bytearray) -> None:
        try:
            address, pdu = decode_rtu(frame)
        except FramingError as error:
            self.server.dropped(error, self.peer)
            return
        device_id = self.server.params.device_id
        if address not in (device_id, 0):
            return  # another device's frame on a shared line
        response, delay_s = self.server.answer(pdu, self.peer)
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

    def _open(self, besides: _Connection | None = None) -> list[_TcpConnection]:
        return [
            c
            for c in self.active_connections.values()
            if isinstance(c, _TcpConnection) and c is not besides and c.transport is not None
        ]

    def oldest_unused(self, newcomer: _Connection) -> _TcpConnection | None:
        """The connection to close for a newcomer: the longest without traffic among those
        with no exchange in progress (None: every one is in an exchange)."""
        unused = [c for c in self._open(newcomer) if not c.in_exchange]
        return min(unused, key=lambda c: c.last_active) if unused else None

    def sweep(self, params: ModbusParams) -> None:
        """Close connections holding a partial frame too long, and idle ones."""
        now = self.loop.time()
        partial_s, idle_s = params.incomplete_frame_timeout_s, params.idle_timeout_s
        for connection in self._open():
            since = connection.partial_since
            if since is not None and not connection.reading_paused and now - since > partial_s:
                self.server.dropped(
                    FramingError(
                        "incomplete_frame",
                        f"a partial frame of {len(connection.buffer)} bytes for {partial_s:g} s",
                    )
                )
                connection.close()
            elif (
                idle_s is not None
                and not connection.in_exchange
                and now - connection.last_active > idle_s
            ):
                self.server.count("connections_idle_closed")
                connection.close()


def sweep_period_s(params: ModbusParams) -> float:
    """How often the timeouts are checked: a fifth of the shortest, at most SWEEP_MAX_S."""
    shortest = min(params.incomplete_frame_timeout_s, params.idle_timeout_s or SWEEP_MAX_S)
    return max(0.01, min(SWEEP_MAX_S, shortest / 5))


async def _serve(config: ServerConfig, conn: Connection) -> None:
    params = config.params
    image = RegisterImage.attach(config.image_name, config.layout)
    space = RegisterSpace(config.register_map, image, config.identity)
    server = RequestServer(space, params, RequestFaults(config.register_map))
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
    period = sweep_period_s(params)
    try:
        while not stop.is_set():
            try:
                await asyncio.wait_for(stop.wait(), period)
            except asyncio.TimeoutError:
                tcp.sweep(params)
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
