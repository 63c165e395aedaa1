"""A socketcand-protocol server: CAN over TCP for machines without SocketCAN.

Any python-can client joins with ``can.Bus(interface="socketcand", host=..., port=...,
channel=...)``. The server speaks the rawmode subset python-can uses:

    server: < hi >             client: < open CHANNEL >     server: < ok >
    client: < rawmode >        server: < ok >
    server: < frame ID SECS.USECS HEXDATA >   (every frame on the bus)
    server: < error CLASS SECS.USECS >        (an error frame on the bus)
    client: < send ID DLC B0 B1 ... >         (a frame onto the bus)

Frames a client sends are handled by the gateway's CAN endpoint as if they came from the
bus (checked and counted the same way), put on the real bus and relayed to the other
clients; frames on the bus reach every client. A ``< send >`` that is not a CAN frame --
malformed, a DLC that is not its byte count or above 8, an ID beyond 11 bits (3 hex
digits) or 29 bits (up to 8) -- is refused before anything else sees it, and counted as
a rejected command (``rejected_malformed``, ``rejected_wrong_dlc``,
``rejected_invalid_id``). Everything else a client gets wrong is counted by reason as
``protocol_<reason>`` (and in ``protocol_errors``): ``garbage`` (bytes outside ``< >``,
once per run of them), ``overlong`` (a line longer than :data:`MAX_LINE_BYTES`: dropped
up to its ``>``, never buffered), ``unknown_command``, ``hello_state`` (anything but
``< open CHANNEL >`` before the channel is open); handshake errors are answered with
``< error ... >``, raw-mode ones are not (python-can would read them as error frames).

Nothing a client does makes the cycle's work or the server's memory grow: per poll each
client is read at most :data:`MAX_READ_BYTES`, at most :data:`MAX_LINES_PER_CLIENT` of
its lines and :data:`MAX_LINES_PER_POLL` in all are handled (the clients take turns to go
first; the rest waits in the kernel's buffer, and TCP slows the sender down), and a
client that does not read has at most :data:`MAX_PENDING_BYTES` queued (its kernel send
buffer is fixed too); frames that do not fit are dropped for that client and counted
(``relay_dropped``).

A client must finish its handshake (``< open >``, ``< rawmode >``) within
``handshake_timeout_s`` (:data:`HANDSHAKE_TIMEOUT_S` by default) or it is closed
(``handshake_timeouts``), and when every slot is taken a newcomer closes the oldest
client still in its handshake (``clients_evicted``) rather than being refused, so
connections that never speak cannot lock the bench's controller out. A client in raw
mode that only listens (a candump-like observer) is never closed for being quiet.

python-can's handshake read fails when ``< ok >`` and the first frame arrive in one
read, so a client's frames are held back (queued) for a short pause after its handshake.
Loopback only by default. Clients should set TCP_NODELAY (python-can's
``tcp_tune=True``): with Nagle's algorithm each small frame waits for a delayed ACK.
"""

from __future__ import annotations

import logging
import re
import socket
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from hilgw.endpoints.base import CommandUpdate, Endpoint
from hilgw.endpoints.can.endpoint import CanEndpoint
from hilgw.errors import CommandRejectedError, ConfigError, EndpointError

if TYPE_CHECKING:
    import can

log = logging.getLogger(__name__)
HANDSHAKE_PAUSE_S = 0.05
#: from connecting to raw mode (python-can needs a few ms; a person typing, some seconds)
HANDSHAKE_TIMEOUT_S = 10.0
#: how often the handshake deadlines are looked at
HANDSHAKE_CHECK_S = 0.5
#: the longest line accepted; the longest of the protocol is an extended 8-byte frame,
#: ``< send 1FFFFFFF 8 FF FF FF FF FF FF FF FF >`` (43 bytes), or an open with a long name
MAX_LINE_BYTES = 256
#: read from one client per poll (a 1 kHz cycle: 4 MB/s, far above a CAN bus's traffic)
MAX_READ_BYTES = 4096
#: lines handled for one client per poll (at 1 kHz 8,000 frames/s: a saturated 1 Mbit/s
#: bus; a frame costs some 15 us to check, relay and put on the bus)
MAX_LINES_PER_CLIENT = 8
#: lines handled per poll for all clients together, the clients taking turns to go first
MAX_LINES_PER_POLL = 32
#: frames queued for one client that is not reading (some seconds of the bench's traffic)
MAX_PENDING_BYTES = 256 * 1024
#: the kernel's send buffer of a client socket, fixed (no autotuning to megabytes), so
#: what a client that does not read costs is the server's queue, bounded and counted
CLIENT_SEND_BUFFER_BYTES = 64 * 1024
STANDARD_ID_MAX = 0x7FF
EXTENDED_ID_MAX = 0x1FFFFFFF
SEND = re.compile(
    r"^<\s*send\s+([0-9A-Fa-f]{1,8})\s+([0-9A-Fa-f]{1,2})((?:\s+[0-9A-Fa-f]{1,2})*)\s*>$"
)
OPEN = re.compile(r"^<\s*open\s+(\S+)\s*>$")
RAWMODE = re.compile(r"^<\s*rawmode\s*>$")
COMMAND_NAME = re.compile(r"^<\s*([^\s>]*)")


@dataclass(slots=True)
class _Client:
    sock: socket.socket
    address: str
    state: str = "hello"  # hello -> open -> raw
    #: received bytes not yet handled: at most MAX_READ_BYTES
    inbox: bytearray = field(default_factory=bytearray)
    #: encoded frames not yet sent: at most MAX_PENDING_BYTES
    outbox: bytearray = field(default_factory=bytearray)
    ready_at: float = 0.0
    #: when it connected (monotonic): its handshake must be done by HANDSHAKE_TIMEOUT_S
    connected_at: float = 0.0
    #: inside an overlong line: drop everything up to its ">"
    skipping: bool = False
    #: the last bytes seen were garbage (a run of it is counted once)
    in_garbage: bool = False
    #: frames are being dropped for this client (logged once per episode)
    dropping: bool = False


class SocketcandServer(Endpoint):
    """Serves the CAN endpoint's bus over TCP."""

    kind = "socketcand"

    def __init__(
        self,
        can_endpoint: CanEndpoint,
        host: str = "127.0.0.1",
        port: int = 29536,
        max_clients: int = 16,
        handshake_timeout_s: float = HANDSHAKE_TIMEOUT_S,
    ) -> None:
        super().__init__()
        if not 0 <= port <= 65535:  # the TCP port range
            raise ConfigError(f"socketcand port {port} is outside 0..65535")
        if max_clients < 1:
            raise ConfigError(f"socketcand max_clients {max_clients}: at least 1")
        self.can_endpoint = can_endpoint
        self.host = host
        self.port = port
        self.max_clients = max_clients
        self.handshake_timeout_s = handshake_timeout_s
        self.clients: list[_Client] = []
        self.listener: socket.socket | None = None
        self._turn = 0  # which client is read first at the next poll
        self._next_handshake_check = 0.0
        can_endpoint.taps.append(self._relay)

    def _start(self) -> None:
        listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        try:
            listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            listener.bind((self.host, self.port))
            listener.listen(self.max_clients)
        except OSError as exc:
            listener.close()
            reason = exc.strerror or str(exc)
            raise EndpointError(
                f"socketcand server cannot listen on {self.host}:{self.port}: {reason}"
            ) from exc
        listener.setblocking(False)
        self.port = listener.getsockname()[1]
        self.listener = listener
        log.info("socketcand server on %s:%d", self.host, self.port)

    def _stop(self) -> None:
        for client in self.clients:
            client.sock.close()
        self.clients.clear()
        if self.listener is not None:
            self.listener.close()
            self.listener = None

    def _accept(self) -> None:
        listener = self.listener
        if listener is None:
            return
        while True:
            try:
                sock, address = listener.accept()
            except BlockingIOError:
                return
            except OSError:  # the peer gave up while queued (ECONNABORTED): the next one
                continue
            if len(self.clients) >= self.max_clients:
                waiting = [c for c in self.clients if c.state != "raw"]
                if not waiting:
                    sock.close()
                    self.counters["refused_clients"] += 1
                    continue
                self._drop(min(waiting, key=lambda c: c.connected_at))
                self.counters["clients_evicted"] += 1
            try:
                sock.setblocking(False)
                sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, CLIENT_SEND_BUFFER_BYTES)
            except OSError:  # gone already
                sock.close()
                continue
            client = _Client(sock, f"{address[0]}:{address[1]}", connected_at=time.monotonic())
            self.clients.append(client)
            self.counters["clients"] += 1
            self._reply(client, b"< hi >")

    def _poll_internal(self, timeout_s: float) -> list[CommandUpdate | CommandRejectedError]:
        self._accept()
        out: list[CommandUpdate | CommandRejectedError] = []
        clients = self.clients
        if not clients:
            return out
        now = time.monotonic()
        if now >= self._next_handshake_check:
            self._next_handshake_check = now + HANDSHAKE_CHECK_S
            for late in [
                c
                for c in clients
                if c.state != "raw" and now - c.connected_at > self.handshake_timeout_s
            ]:
                self._drop(late)
                self.counters["handshake_timeouts"] += 1
            if not clients:
                return out
        self._turn = (self._turn + 1) % len(clients)
        budget = MAX_LINES_PER_POLL
        for client in clients[self._turn :] + clients[: self._turn]:
            if budget <= 0:  # the others are read first next time; TCP holds their data
                break
            room = MAX_READ_BYTES - len(client.inbox)
            if room > 0:
                try:
                    data = client.sock.recv(room)
                except BlockingIOError:
                    data = None
                except OSError:
                    data = b""
                if data == b"":  # the client closed (or its socket failed)
                    self._drop(client)
                    continue
                if data:
                    client.inbox += data
            if client.inbox:
                budget -= self._lines(client, min(MAX_LINES_PER_CLIENT, budget), out)
        return out

    def _lines(
        self, client: _Client, limit: int, out: list[CommandUpdate | CommandRejectedError]
    ) -> int:
        """Handle up to ``limit`` lines of the client's inbox into ``out``; how many. What is
        not a line is counted, a line's unfinished start waits (up to MAX_LINE_BYTES)."""
        inbox = client.inbox
        handled = 0
        while handled < limit and inbox and client in self.clients:
            handled += 1
            if client.skipping:  # the rest of an overlong line, up to its ">"
                end = inbox.find(b">")
                if end == -1:
                    inbox.clear()
                    break
                del inbox[: end + 1]
                client.skipping = False
                continue
            start = inbox.find(b"<")
            if (start == -1 and inbox.strip()) or (start > 0 and inbox[:start].strip()):
                if not client.in_garbage:
                    self._protocol_error(client, "garbage")
                client.in_garbage = True
            if start == -1:
                inbox.clear()
                break
            client.in_garbage = False
            del inbox[:start]
            end = inbox.find(b">")
            reopened = inbox.find(b"<", 1, end if end != -1 else len(inbox))
            if reopened != -1:  # a "<" never closed: garbage up to the next one
                self._protocol_error(client, "garbage")
                del inbox[:reopened]
                continue
            if end == -1:
                if len(inbox) > MAX_LINE_BYTES:
                    self._protocol_error(client, "overlong")
                    inbox.clear()
                    client.skipping = True
                break
            if end + 1 > MAX_LINE_BYTES:
                self._protocol_error(client, "overlong")
                del inbox[: end + 1]
                continue
            line = inbox[: end + 1].decode("ascii", errors="replace")
            del inbox[: end + 1]
            out.extend(self._command(client, line))
        return handled

    def _protocol_error(self, client: _Client, reason: str, reply: bytes = b"") -> None:
        """Count a line-level error of a client by reason (and answer it, in the handshake)."""
        self.counters[f"protocol_{reason}"] += 1
        self.counters["protocol_errors"] += 1
        if reply:
            self._reply(client, reply)

    def _command(self, client: _Client, line: str) -> list[CommandUpdate | CommandRejectedError]:
        if client.state == "hello":
            if OPEN.match(line):
                client.state = "open"
                self._reply(client, b"< ok >")
            else:
                self._protocol_error(client, "hello_state", b"< error open a channel first >")
            return []
        if client.state == "open":
            if RAWMODE.match(line):
                client.state = "raw"
                self._reply(client, b"< ok >")
                client.ready_at = time.monotonic() + HANDSHAKE_PAUSE_S
            else:
                self._protocol_error(client, "unknown_command", b"< error unknown command >")
            return []
        name = COMMAND_NAME.match(line)
        if name is None or name.group(1) != "send":
            self._protocol_error(client, "unknown_command")
            return []
        return self._client_send(client, line)

    def _client_send(
        self, client: _Client, line: str
    ) -> list[CommandUpdate | CommandRejectedError]:
        """A ``< send >`` of a client in raw mode: a CAN frame, or refused before the bus
        and the other clients see it."""
        import can

        match = SEND.match(line)
        if match is None:
            return [CommandRejectedError("malformed", f"from {client.address}: {line[:60]}")]
        id_text, dlc_text, data_text = match.groups()
        data = bytes(int(b, 16) for b in data_text.split())
        if len(data) != int(dlc_text, 16) or len(data) > 8:  # classic CAN
            return [CommandRejectedError("wrong_dlc", f"from {client.address}: {line[:60]}")]
        frame_id = int(id_text, 16)
        extended = len(id_text) > 3  # socketcand: 3 hex digits = 11 bits
        if frame_id > (EXTENDED_ID_MAX if extended else STANDARD_ID_MAX):
            width = "29" if extended else "11"
            return [
                CommandRejectedError(
                    "invalid_id",
                    f"from {client.address}: 0x{frame_id:X} is not a {width}-bit CAN ID",
                )
            ]
        message = can.Message(arbitration_id=frame_id, data=data, is_extended_id=extended)
        self._relay(message, exclude=client)
        bus = self.can_endpoint.bus
        if bus is not None:
            try:
                bus.send(message, timeout=0.0)
            except can.CanError:
                self.counters["bus_send_errors"] += 1
        return self.can_endpoint.handle(message)

    def _relay(self, message: can.Message, exclude: _Client | None = None) -> None:
        """Queue a frame for every client in raw mode (dropped, counted, for a client
        whose queue is full)."""
        if not self.clients:
            return
        stamp = message.timestamp or time.time()
        if message.is_error_frame:  # socketcand's own form: the error class, no data
            encoded = f"< error {message.arbitration_id:03X} {stamp:.6f} >".encode()
        else:
            width = 8 if message.is_extended_id else 3
            data = bytes(message.data).hex().upper()
            encoded = f"< frame {message.arbitration_id:0{width}X} {stamp:.6f} {data} >".encode()
        for client in self.clients:
            if client is exclude or client.state != "raw":
                continue
            if len(client.outbox) + len(encoded) > MAX_PENDING_BYTES:
                self.counters["relay_dropped"] += 1
                if not client.dropping:
                    client.dropping = True
                    log.warning(
                        "socketcand client %s does not read: dropping its frames", client.address
                    )
                continue
            client.outbox += encoded

    def _reply(self, client: _Client, text: bytes) -> None:
        """A handshake answer, on its own segment (frames wait until after the pause)."""
        try:
            client.sock.sendall(text)
        except OSError:
            self._drop(client)

    def _publish_internal(self, t_s: float) -> int:
        return self._flush_internal()

    def _flush_internal(self) -> int:
        self._accept()
        sent = 0
        now = time.monotonic()
        for client in list(self.clients):
            if not client.outbox or now < client.ready_at:  # let the handshake be read first
                continue
            try:
                n = client.sock.send(client.outbox)
            except BlockingIOError:
                n = 0
            except OSError:
                self._drop(client)
                continue
            if n:
                del client.outbox[:n]
                sent += 1
                if client.dropping and len(client.outbox) < MAX_PENDING_BYTES // 2:
                    client.dropping = False
        return sent

    def _drop(self, client: _Client) -> None:
        client.sock.close()
        if client in self.clients:
            self.clients.remove(client)
            self.counters["disconnects"] += 1
