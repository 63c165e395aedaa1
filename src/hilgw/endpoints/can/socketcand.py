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
clients; frames on the bus reach every client. python-can's handshake read fails when
``< ok >`` and the first frame arrive in one read, so a client's frames are held back
(queued, not dropped) for a short pause after its handshake. Loopback only by default;
a slow client is dropped, never waited for. Clients should set TCP_NODELAY (python-can's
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
from hilgw.errors import CommandRejectedError

if TYPE_CHECKING:
    import can

log = logging.getLogger(__name__)
HANDSHAKE_PAUSE_S = 0.05
MAX_PENDING_BYTES = 1 << 20
SEND = re.compile(r"^< send ([0-9A-Fa-f]{1,8}) ([0-9A-Fa-f]{1,2})((?: [0-9A-Fa-f]{1,2})*) >$")


@dataclass(slots=True)
class _Client:
    sock: socket.socket
    address: str
    state: str = "hello"  # hello -> open -> raw
    inbox: str = ""
    outbox: bytearray = field(default_factory=bytearray)
    ready_at: float = 0.0


class SocketcandServer(Endpoint):
    """Serves the CAN endpoint's bus over TCP."""

    kind = "socketcand"

    def __init__(
        self,
        can_endpoint: CanEndpoint,
        host: str = "127.0.0.1",
        port: int = 29536,
        max_clients: int = 16,
    ) -> None:
        super().__init__()
        self.can_endpoint = can_endpoint
        self.host = host
        self.port = port
        self.max_clients = max_clients
        self.clients: list[_Client] = []
        self.listener: socket.socket | None = None
        can_endpoint.taps.append(self._relay)

    def _start(self) -> None:
        listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        listener.bind((self.host, self.port))
        listener.listen(self.max_clients)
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
            if len(self.clients) >= self.max_clients:
                sock.close()
                self.counters["refused_clients"] += 1
                continue
            sock.setblocking(False)
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            client = _Client(sock, f"{address[0]}:{address[1]}")
            self._reply(client, b"< hi >")
            self.clients.append(client)
            self.counters["clients"] += 1

    def _poll_internal(self, timeout_s: float) -> list[CommandUpdate | CommandRejectedError]:
        self._accept()
        out: list[CommandUpdate | CommandRejectedError] = []
        for client in list(self.clients):
            try:
                data = client.sock.recv(65536)
            except BlockingIOError:
                continue
            except OSError:
                data = b""
            if not data:
                self._drop(client)
                continue
            client.inbox += data.decode("ascii", errors="replace")
            while True:
                start = client.inbox.find("<")
                end = client.inbox.find(">", start + 1)
                if start == -1 or end == -1:
                    if len(client.inbox) > 4096:
                        client.inbox = ""
                    break
                line = client.inbox[start : end + 1]
                client.inbox = client.inbox[end + 1 :]
                out.extend(self._command(client, line))
        return out

    def _command(self, client: _Client, line: str) -> list[CommandUpdate | CommandRejectedError]:
        import can

        if client.state == "hello":
            if line.startswith("< open "):
                client.state = "open"
                self._reply(client, b"< ok >")
            else:
                self._reply(client, b"< error unknown command >")
            return []
        if client.state == "open":
            if line == "< rawmode >":
                client.state = "raw"
                self._reply(client, b"< ok >")
                client.ready_at = time.monotonic() + HANDSHAKE_PAUSE_S
            return []
        match = SEND.match(line)
        if match is None:
            self.counters["malformed"] += 1
            return [CommandRejectedError("malformed", f"from {client.address}: {line[:60]}")]
        id_text, dlc_text, data_text = match.groups()
        data = bytes(int(b, 16) for b in data_text.split())
        if len(data) != int(dlc_text, 16) or len(data) > 8:
            return [CommandRejectedError("wrong_dlc", f"from {client.address}: {line[:60]}")]
        message = can.Message(
            arbitration_id=int(id_text, 16), data=data, is_extended_id=len(id_text) > 3
        )
        self._relay(message, exclude=client)
        bus = self.can_endpoint.bus
        if bus is not None:
            try:
                bus.send(message, timeout=0.0)
            except can.CanError:
                self.counters["bus_send_errors"] += 1
        return self.can_endpoint.handle(message)

    def _relay(self, message: can.Message, exclude: _Client | None = None) -> None:
        """Queue a frame for every client in raw mode."""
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
            if client is not exclude and client.state == "raw":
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
            del client.outbox[:n]
            sent += 1 if n else 0
            if len(client.outbox) > MAX_PENDING_BYTES:
                log.warning("socketcand client %s is too slow: dropped", client.address)
                self._drop(client)
        return sent

    def _drop(self, client: _Client) -> None:
        client.sock.close()
        if client in self.clients:
            self.clients.remove(client)
        self.counters["disconnects"] += 1
