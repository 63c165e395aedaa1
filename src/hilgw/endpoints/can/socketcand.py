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
Clients should set TCP_NODELAY (python-can's ``tcp_tune=True``): with Nagle's algorithm
each small frame waits for a delayed ACK.

Who may connect: loopback only by default. Bound to another address, the profile names
``allowed_clients`` (:class:`~hilgw.endpoints.can.params.SocketcandParams`); a client
from an address outside them is closed at accept, before it is sent anything. Behind
TLS (stunnel-style: TLS around the same line protocol) a client must finish a TLS
handshake first, with a certificate of the hall's CA when one is required. The TLS
handshakes are done off the cycle thread, by one worker thread per server
(:class:`_TlsHandshakes`: non-blocking, selector-driven, so a client that says nothing
holds up no other one; at most ``max_clients`` at once, a newcomer beyond closing the
oldest, ``clients_evicted``), each within ``handshake_timeout_s``
(``handshake_timeouts``), after which the protocol's handshake has its own
``handshake_timeout_s``; the cycle thread takes the finished ones at its poll, counts the
outcomes and serves the protocol as for plain TCP, its only TLS work the records'
encryption. The certificate's common name is the client's identity: every command it
sends carries it, with its address, to the audit log
(:class:`~hilgw.endpoints.base.CommandUpdate` ``peer``/``identity``), and when the
profile names ``senders`` only those identities' frames are taken: any other client
watches (its ``< send >`` is refused before the bus or another client sees it,
``rejected_not_sender``), as an observer may on Zenoh. Every refused
connection is counted by reason and in ``refused``: ``refused_address`` (not allowed),
``refused_tls`` (its TLS handshake failed: no certificate, another CA, not TLS at all),
``refused_clients`` (every slot held by a client in raw mode), and logged at most once a
minute per address (for at most :data:`MAX_LOGGED_ADDRESSES` addresses at a time).
"""

from __future__ import annotations

import contextlib
import logging
import queue
import re
import selectors
import socket
import ssl
import threading
import time
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from hilgw.endpoints.base import CommandUpdate, Endpoint
from hilgw.endpoints.can.endpoint import CanEndpoint
from hilgw.endpoints.listeners import AnyNetwork, is_allowed, loopback_networks
from hilgw.errors import CommandRejectedError, ConfigError, EndpointError

if TYPE_CHECKING:
    import can

    from hilgw.endpoints.can.params import SocketcandTls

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
#: the longest the TLS worker sleeps between looks at its handshakes' deadlines
TLS_WORKER_TICK_S = 0.25
#: bytes handed to one TLS write (a TLS record's payload at most): a write that could not
#: go out is retried with the same bytes first, as OpenSSL requires
TLS_WRITE_BYTES = 16 * 1024
#: a refused address is logged at most once per this many seconds ...
REFUSAL_LOG_INTERVAL_S = 60.0
#: ... and at most this many addresses are remembered for it (beyond: not logged, counted)
MAX_LOGGED_ADDRESSES = 256
TLS_WAITING = (ssl.SSLWantReadError, ssl.SSLWantWriteError)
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
    #: "host:port", the peer of its commands in the audit log
    address: str
    state: str = "hello"  # hello -> open -> raw
    #: the common name of its TLS client certificate ("" without one)
    identity: str = ""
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
        allowed_clients: Sequence[AnyNetwork] | None = None,
        tls: ssl.SSLContext | None = None,
        senders: Sequence[str] | None = None,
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
        #: who may connect (None: loopback only)
        self.allowed_clients: list[AnyNetwork] = list(
            loopback_networks() if allowed_clients is None else allowed_clients
        )
        #: the server side of TLS (:func:`server_tls_context`), None: plain TCP
        self.tls = tls
        #: the certificate names whose frames are taken (None: every client's)
        self.senders = None if senders is None else frozenset(senders)
        #: when each refused address was last logged (monotonic), at most MAX_LOGGED_ADDRESSES
        self._refusals_logged: dict[str, float] = {}
        self.clients: list[_Client] = []
        self.listener: socket.socket | None = None
        self._turn = 0  # which client is read first at the next poll
        #: the TLS handshakes' worker while the server runs with TLS
        self._handshakes: _TlsHandshakes | None = None
        self._next_handshake_check = 0.0
        can_endpoint.taps.append(self._relay)

    def _start(self) -> None:
        family = socket.AF_INET6 if ":" in self.host else socket.AF_INET
        listener = socket.socket(family, socket.SOCK_STREAM)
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
        if self.tls is not None:
            self._handshakes = _TlsHandshakes(self.tls, self.handshake_timeout_s, self.max_clients)
            self._handshakes.start()
        how = "TLS" if self.tls is not None else "TCP"
        log.info("socketcand server on %s:%d (%s)", self.host, self.port, how)

    def _stop(self) -> None:
        if self._handshakes is not None:
            self._handshakes.stop()
            self._handshakes = None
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
            host = str(address[0])
            if not is_allowed(host, self.allowed_clients):
                sock.close()
                self._refused("refused_address", host, "not in allowed_clients")
                continue
            if not self._make_room(host):
                sock.close()
                continue
            try:
                sock.setblocking(False)
                sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, CLIENT_SEND_BUFFER_BYTES)
            except OSError:  # gone already
                sock.close()
                continue
            self.counters["clients"] += 1
            if self._handshakes is not None:
                self._handshakes.submit(sock, host, int(address[1]))
            else:
                self._admit(sock, f"{host}:{address[1]}", "")

    def _make_room(self, host: str) -> bool:
        """Whether a newcomer from ``host`` gets a slot: when every one is taken, the
        oldest client still in its handshake is closed for it (``clients_evicted``); when
        every one is in raw mode, the newcomer is refused (``refused_clients``)."""
        if len(self.clients) < self.max_clients:
            return True
        waiting = [c for c in self.clients if c.state != "raw"]
        if not waiting:
            self._refused("refused_clients", host, "every slot is in raw mode")
            return False
        self._drop(min(waiting, key=lambda c: c.connected_at))
        self.counters["clients_evicted"] += 1
        return True

    def _admit(self, sock: socket.socket, address: str, identity: str) -> None:
        """A client (past its TLS handshake, if any) starts the protocol: ``< hi >``."""
        client = _Client(sock, address, identity=identity, connected_at=time.monotonic())
        self.clients.append(client)
        self._reply(client, b"< hi >")

    def _take_handshakes(self, handshakes: _TlsHandshakes) -> None:
        """The TLS handshakes the worker finished: admitted, or counted by reason."""
        done = handshakes.done
        while done:
            outcome = done.popleft()
            if outcome.sock is None:
                if outcome.reason == "refused_tls":
                    self._refused("refused_tls", outcome.host, outcome.detail)
                else:  # handshake_timeouts, clients_evicted: the handshake's own slots
                    self.counters[outcome.reason] += 1
                continue
            if not self._make_room(outcome.host):
                outcome.sock.close()
                continue
            self._admit(outcome.sock, f"{outcome.host}:{outcome.port}", outcome.identity)

    def _refused(self, reason: str, host: str, detail: str) -> None:
        """Count a refused connection by reason (and in ``refused``); log it, at most
        once a minute per address and for a bounded number of addresses."""
        self.counters[reason] += 1
        self.counters["refused"] += 1
        now = time.monotonic()
        logged = self._refusals_logged
        last = logged.get(host)
        if last is not None and now - last < REFUSAL_LOG_INTERVAL_S:
            return
        if last is None and len(logged) >= MAX_LOGGED_ADDRESSES:
            for old in [h for h, t in logged.items() if now - t >= REFUSAL_LOG_INTERVAL_S]:
                del logged[old]
            if len(logged) >= MAX_LOGGED_ADDRESSES:
                self.counters["refusals_not_logged"] += 1
                return
        logged[host] = now
        log.warning("socketcand: refused a connection from %s (%s): %s", host, reason, detail)

    def _poll_internal(self, timeout_s: float) -> list[CommandUpdate | CommandRejectedError]:
        self._accept()
        out: list[CommandUpdate | CommandRejectedError] = []
        clients = self.clients
        if self._handshakes is not None and self._handshakes.done:
            self._take_handshakes(self._handshakes)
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
                except (BlockingIOError, *TLS_WAITING):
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
        peer = client.address
        if self.senders is not None and client.identity not in self.senders:
            who = client.identity or "no certificate"
            return [CommandRejectedError("not_sender", f"from {peer} ({who}): only watches", peer)]
        if match is None:
            return [CommandRejectedError("malformed", f"from {peer}: {line[:60]}", peer)]
        id_text, dlc_text, data_text = match.groups()
        data = bytes(int(b, 16) for b in data_text.split())
        if len(data) != int(dlc_text, 16) or len(data) > 8:  # classic CAN
            return [CommandRejectedError("wrong_dlc", f"from {peer}: {line[:60]}", peer)]
        frame_id = int(id_text, 16)
        extended = len(id_text) > 3  # socketcand: 3 hex digits = 11 bits
        if frame_id > (EXTENDED_ID_MAX if extended else STANDARD_ID_MAX):
            width = "29" if extended else "11"
            return [
                CommandRejectedError(
                    "invalid_id", f"from {peer}: 0x{frame_id:X} is not a {width}-bit CAN ID", peer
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
        return self.can_endpoint.handle(message, peer=peer, identity=client.identity)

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
        tls = self.tls is not None
        for client in list(self.clients):
            if not client.outbox or now < client.ready_at:  # let the handshake be read first
                continue
            try:
                # TLS: a bounded prefix, so a write retried is the same bytes (and more)
                n = client.sock.send(
                    bytes(client.outbox[:TLS_WRITE_BYTES]) if tls else client.outbox
                )
            except (BlockingIOError, *TLS_WAITING):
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

    def _drop(self, client: _Client, *, counted: bool = True) -> None:
        """Close a client (``counted``: as a disconnect; a refusal is counted by reason)."""
        client.sock.close()
        if client in self.clients:
            self.clients.remove(client)
            if counted:
                self.counters["disconnects"] += 1


@dataclass(frozen=True, slots=True)
class _Handshake:
    """A TLS handshake's outcome, from the worker to the cycle thread: the socket and
    the certificate's name, or None and the counter's reason (``refused_tls``,
    ``handshake_timeouts``, ``clients_evicted``) with what went wrong."""

    host: str
    port: int
    sock: ssl.SSLSocket | None
    identity: str = ""
    reason: str = ""
    detail: str = ""


class _TlsHandshakes:
    """The TLS handshakes of one server, off the cycle thread: one worker thread steps
    every pending handshake without blocking as its bytes arrive (a selector), closes
    those not done within ``timeout_s``, and keeps at most ``max_pending`` (a newcomer
    beyond closes the oldest). The cycle thread hands accepted sockets to
    :meth:`submit` and takes the outcomes from :attr:`done`; the two share only the
    queue and the deque (thread-safe), never a socket at the same time."""

    def __init__(self, context: ssl.SSLContext, timeout_s: float, max_pending: int) -> None:
        self.context = context
        self.timeout_s = timeout_s
        self.max_pending = max_pending
        #: finished handshakes, for the cycle thread (at most max_pending + what it left)
        self.done: deque[_Handshake] = deque()
        self._incoming: queue.SimpleQueue[tuple[socket.socket, str, int]] = queue.SimpleQueue()
        self._stopping = threading.Event()
        self._wake_out, self._wake_in = socket.socketpair()
        self._wake_out.setblocking(False)
        self._wake_in.setblocking(False)
        self._thread = threading.Thread(target=self._run, name="socketcand-tls", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def submit(self, sock: socket.socket, host: str, port: int) -> None:
        """Hand an accepted (non-blocking) socket over for its handshake."""
        self._incoming.put((sock, host, port))
        self._wake()

    def stop(self) -> None:
        """End the worker (its pending sockets closed) and close what it left undone."""
        self._stopping.set()
        self._wake()
        self._thread.join(5.0)
        self._wake_out.close()
        self._wake_in.close()
        while self.done:
            outcome = self.done.popleft()
            if outcome.sock is not None:
                outcome.sock.close()

    def _wake(self) -> None:
        with contextlib.suppress(OSError):  # full (it is awake already), closed (stopping)
            self._wake_in.send(b"\0")

    def _run(self) -> None:
        selector = selectors.DefaultSelector()
        selector.register(self._wake_out, selectors.EVENT_READ)
        #: pending handshakes, oldest first: (host, port, deadline)
        pending: dict[ssl.SSLSocket, tuple[str, int, float]] = {}
        try:
            self._loop(selector, pending)
        except Exception:  # a bug: no handshake finishes from now on; say so once
            log.exception("socketcand: the TLS handshake worker stopped")
        finally:
            for sock in pending:
                sock.close()
            while True:
                try:
                    self._incoming.get_nowait()[0].close()
                except queue.Empty:
                    break
            selector.close()

    def _loop(
        self,
        selector: selectors.BaseSelector,
        pending: dict[ssl.SSLSocket, tuple[str, int, float]],
    ) -> None:
        """Until stopped: deadlines, new sockets, and a step of each that can take one."""
        while not self._stopping.is_set():
            now = time.monotonic()
            for sock, (_, _, deadline) in list(pending.items()):
                if now >= deadline:
                    self._finish(selector, pending, sock, "handshake_timeouts", "timed out")
            wait_s = TLS_WORKER_TICK_S
            if pending:
                wait_s = min(wait_s, max(0.0, min(d for _, _, d in pending.values()) - now))
            for key, _ in selector.select(wait_s):
                if key.fileobj is self._wake_out:
                    self._take_incoming(selector, pending)
                elif isinstance(key.fileobj, ssl.SSLSocket) and key.fileobj in pending:
                    self._step(selector, pending, key.fileobj)  # (not finished in this batch)

    def _take_incoming(
        self,
        selector: selectors.BaseSelector,
        pending: dict[ssl.SSLSocket, tuple[str, int, float]],
    ) -> None:
        with contextlib.suppress(BlockingIOError):
            while self._wake_out.recv(4096):
                pass
        while True:
            try:
                raw, host, port = self._incoming.get_nowait()
            except queue.Empty:
                return
            if len(pending) >= self.max_pending:
                oldest = next(iter(pending))
                self._finish(selector, pending, oldest, "clients_evicted", "evicted")
            try:
                sock = self.context.wrap_socket(
                    raw, server_side=True, do_handshake_on_connect=False
                )
            except (OSError, ValueError):  # gone already
                raw.close()
                continue
            pending[sock] = (host, port, time.monotonic() + self.timeout_s)
            selector.register(sock, selectors.EVENT_READ)
            self._step(selector, pending, sock)

    def _step(
        self,
        selector: selectors.BaseSelector,
        pending: dict[ssl.SSLSocket, tuple[str, int, float]],
        sock: ssl.SSLSocket,
    ) -> None:
        """One non-blocking step of a handshake, as far as the bytes that arrived allow."""
        try:
            sock.do_handshake()
        except ssl.SSLWantReadError:
            selector.modify(sock, selectors.EVENT_READ)
            return
        except ssl.SSLWantWriteError:
            selector.modify(sock, selectors.EVENT_WRITE)
            return
        except (OSError, ValueError) as exc:  # a bad certificate, none, not TLS, gone
            detail = str(getattr(exc, "reason", None) or exc)
            self._finish(selector, pending, sock, "refused_tls", detail)
            return
        selector.unregister(sock)
        host, port, _ = pending.pop(sock)
        self.done.append(_Handshake(host, port, sock, _common_name(sock.getpeercert())))

    def _finish(
        self,
        selector: selectors.BaseSelector,
        pending: dict[ssl.SSLSocket, tuple[str, int, float]],
        sock: ssl.SSLSocket,
        reason: str,
        detail: str,
    ) -> None:
        """A handshake that failed: closed, its outcome counted by the cycle thread."""
        selector.unregister(sock)
        host, port, _ = pending.pop(sock)
        sock.close()
        self.done.append(_Handshake(host, port, None, reason=reason, detail=detail))


def _common_name(certificate: Mapping[str, Any] | None) -> str:
    """The subject's common name of a peer certificate as ``getpeercert()`` gives it."""
    for rdn in (certificate or {}).get("subject", ()):
        for key, value in rdn:
            if key == "commonName":
                return str(value)
    return ""


def server_tls_context(tls: SocketcandTls) -> ssl.SSLContext:
    """The server side of socketcand's TLS from the profile's files: TLS 1.2 or later,
    the client's certificate checked against ``ca`` (required unless the profile says
    otherwise). A file that cannot be read is a ConfigError naming its field."""
    context = ssl.SSLContext(ssl.PROTOCOL_TLS_SERVER)
    context.minimum_version = ssl.TLSVersion.TLSv1_2
    where = "endpoints.can.socketcand.tls"
    try:
        context.load_cert_chain(tls.certificate, tls.private_key)
    except (OSError, ssl.SSLError) as exc:
        raise ConfigError(
            f"cannot load {tls.certificate} with its key {tls.private_key}: {exc}",
            field=f"{where}.certificate",
        ) from exc
    if tls.ca is None:
        return context
    try:
        context.load_verify_locations(cafile=tls.ca)
    except (OSError, ssl.SSLError) as exc:
        raise ConfigError(f"cannot load the CA {tls.ca}: {exc}", field=f"{where}.ca") from exc
    context.verify_mode = ssl.CERT_REQUIRED if tls.require_client_certificate else ssl.CERT_OPTIONAL
    return context
