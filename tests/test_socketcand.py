"""The socketcand server as a client meets it: raw TCP speaking the protocol and python-can's
socketcand interface, against a live gateway (and one server polled by hand, for the
per-poll bounds).

What must hold: a ``< send >`` with an ID that no CAN frame can carry is refused before
the bus or any other client sees it; every protocol error is counted by its reason and
the stream goes on at the next line; nothing a client sends or fails to read makes the
server's buffers grow past their bounds; a port that cannot be had is one line, exit 2.
"""

from __future__ import annotations

import re
import socket
import subprocess
import sys
import threading
import time
import uuid
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass

import can
import pytest

from hilgw.endpoints.can.endpoint import CanEndpoint
from hilgw.endpoints.can.socketcand import (
    MAX_LINES_PER_CLIENT,
    MAX_LINES_PER_POLL,
    MAX_PENDING_BYTES,
    MAX_READ_BYTES,
    SocketcandServer,
)
from hilgw.errors import ConfigError, EndpointError
from hilgw.launch import build_gateway
from hilgw.profile.artifacts import build_artifacts
from hilgw.profile.schema import Profile
from hilgw.runtime.gateway import Gateway
from livegateway import Running, free_port, wait_for

MARKER_ID = 0x7F0  # a valid standard ID that is no command frame: relayed, then unknown_id
PROTOCOL_REASONS = ("garbage", "overlong", "unknown_command", "hello_state")


@dataclass
class Live:
    gateway: Gateway
    server: SocketcandServer
    channel: str

    def count(self, name: str) -> int:
        return self.server.counters[name]


def _live_gateway() -> Live:
    """A realtime gateway (not started): an external controller (none connected), a
    virtual bus, its socketcand server on a free loopback port."""
    channel = f"hilgw-socketcand-{uuid.uuid4().hex}"
    gateway = build_gateway(
        None,
        controller="external",
        time_mode="realtime",
        can_interface="virtual",
        can_channel=channel,
        socketcand_port=free_port(),
        modbus_port=-1,
        zenoh_listen="off",
        opcua_port=-1,
    )
    server = next(e for e in gateway.endpoints if isinstance(e, SocketcandServer))
    return Live(gateway, server, channel)


@pytest.fixture(scope="module")
def live() -> Iterator[Live]:
    """One running gateway for the module (see :func:`_live_gateway`)."""
    running = _live_gateway()
    with Running(running.gateway):
        yield running


class RawClient:
    """A TCP socket speaking the socketcand protocol by hand."""

    def __init__(self, port: int, receive_buffer_bytes: int | None = None) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        if receive_buffer_bytes is not None:  # before connect: the window it offers
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, receive_buffer_bytes)
        self.sock.settimeout(5.0)
        self.sock.connect(("127.0.0.1", port))
        self.expect(b"< hi >")

    def expect(self, reply: bytes) -> bytes:
        """Read one handshake reply (the server sends each alone) that starts with ``reply``."""
        got = self.sock.recv(256)
        assert got.startswith(reply), got
        return got

    def open(self) -> None:
        self.send(b"< open vcan0 >")
        self.expect(b"< ok >")

    def rawmode(self) -> None:
        self.send(b"< rawmode >")
        self.expect(b"< ok >")

    def send(self, data: bytes) -> None:
        self.sock.sendall(data)

    def close(self) -> None:
        self.sock.close()

    def __enter__(self) -> RawClient:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _raw(live: Live, **kwargs: int) -> RawClient:
    """A raw client in raw mode."""
    client = RawClient(live.server.port, **kwargs)
    client.open()
    client.rawmode()
    return client


def _python_can_client(live: Live) -> can.BusABC:
    return can.Bus(
        interface="socketcand",
        host="127.0.0.1",
        port=live.server.port,
        channel="vcan0",
        tcp_tune=True,
    )


def _receive_until(bus: can.BusABC, frame_id: int, timeout_s: float) -> list[can.Message]:
    """Every frame ``bus`` receives until one with ``frame_id`` (included) or the timeout."""
    seen: list[can.Message] = []
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        message = bus.recv(timeout=0.05)
        if message is None:
            continue
        seen.append(message)
        if message.arbitration_id == frame_id and not message.is_error_frame:
            break
    return seen


@pytest.mark.parametrize(
    ("line", "frame_id", "extended", "valid"),
    [
        (b"< send 800 1 11 >", 0x800, False, False),  # 12 bits in a standard ID
        (b"< send FFF 2 11 22 >", 0xFFF, False, False),
        (b"< send 20000000 1 11 >", 0x20000000, True, False),  # 30 bits in an extended ID
        (b"< send FFFFFFFF 0  >", 0xFFFFFFFF, True, False),
        (b"< send 7FF 1 11 >", 0x7FF, False, True),  # the largest of each width: relayed
        (b"< send 1FFFFFFF 1 11 >", 0x1FFFFFFF, True, True),
    ],
)
def test_a_frame_with_an_invalid_id_reaches_neither_the_bus_nor_other_clients(
    live: Live, line: bytes, frame_id: int, extended: bool, valid: bool
) -> None:
    before = Counter(live.server.counters)
    with (
        can.Bus(interface="virtual", channel=live.channel) as peer,
        _python_can_client(live) as other,
        _raw(live) as sender,
    ):
        # the frame, then a valid marker (relayed in order: once it is through, so is all)
        sender.send(line + f"< send {MARKER_ID:03X} 1 AB >".encode())
        relayed = _receive_until(other, MARKER_ID, 5.0)
        on_bus = _receive_until(peer, MARKER_ID, 5.0)
    for seen in (relayed, on_bus):
        assert [bytes(m.data) for m in seen if m.arbitration_id == MARKER_ID] == [b"\xab"]
        hits = [m for m in seen if m.arbitration_id == frame_id and not m.is_error_frame]
        if valid:
            assert [(m.is_extended_id, bytes(m.data)) for m in hits] == [(extended, b"\x11")]
        else:
            assert hits == []
    counters = live.server.counters
    assert counters["rejected_invalid_id"] - before["rejected_invalid_id"] == (0 if valid else 1)
    # the marker (and a valid frame) reached the CAN endpoint's checks: no command frame
    unknown = counters["rejected_unknown_id"] - before["rejected_unknown_id"]
    assert unknown == (2 if valid else 1)
    assert counters["protocol_errors"] == before["protocol_errors"]


MARKER = f"< send {MARKER_ID:03X} 0 >".encode()


@pytest.mark.parametrize(
    ("payload", "expected"),
    [
        (b"hello world", {"protocol_garbage": 1}),  # one run of garbage, counted once
        (b"\x00\xff\x80 junk\r\n  more", {"protocol_garbage": 1}),
        (b"ab" + MARKER + b"cd", {"protocol_garbage": 2, "rejected_unknown_id": 1}),
        (b"  \r\n\t", {}),  # whitespace between lines is no error
        (b"< abc ", {"protocol_garbage": 1}),  # a "<" never closed, then the marker's
        (b"<" + b"A" * 300 + b">", {"protocol_overlong": 1}),
        (b"< send" + b" 11" * 200 + b" >", {"protocol_overlong": 1}),
        (b"<" + b"A" * 100_000 + b">", {"protocol_overlong": 1}),  # never buffered whole
        (b"< bogus >", {"protocol_unknown_command": 1}),
        (b"< rawmode >", {"protocol_unknown_command": 1}),  # already raw
        (b"<send>", {"rejected_malformed": 1}),
        (b"< send 7F0 >", {"rejected_malformed": 1}),
        (b"< send 7F0 1 1FF >", {"rejected_malformed": 1}),
        (b"< send 123456789 1 11 >", {"rejected_malformed": 1}),  # 9 hex digits
        (b"< send 7F0 2 01 >", {"rejected_wrong_dlc": 1}),
        (b"< send 7F0 9 1 2 3 4 5 6 7 8 9 >", {"rejected_wrong_dlc": 1}),
        (b"< send 7F0 1 \xc3\xa9 >", {"rejected_malformed": 1}),  # not ASCII
    ],
)
def test_protocol_errors_in_raw_mode_are_counted_by_reason(
    live: Live, payload: bytes, expected: dict[str, int]
) -> None:
    names = [f"protocol_{r}" for r in PROTOCOL_REASONS]
    names += ["rejected_malformed", "rejected_wrong_dlc", "rejected_invalid_id"]
    names.append("rejected_unknown_id")
    before = Counter(live.server.counters)
    with _raw(live) as client:
        client.send(payload)
        client.send(MARKER)  # the stream goes on at the next line
        want = 1 + expected.get("rejected_unknown_id", 0)
        assert wait_for(
            lambda: live.count("rejected_unknown_id") - before["rejected_unknown_id"] >= want,
            5.0,
        )
        assert all(len(c.inbox) <= MAX_READ_BYTES for c in list(live.server.clients))
    delta = {name: live.count(name) - before[name] for name in names}
    want_delta = dict.fromkeys(names, 0) | expected
    want_delta["rejected_unknown_id"] = want
    protocol = sum(n for name, n in expected.items() if name.startswith("protocol_"))
    assert delta == want_delta
    assert live.count("protocol_errors") - before["protocol_errors"] == protocol
    stats = live.server.stats()  # what health and the status JSON report
    for name in expected:
        assert stats[name] >= expected[name]


@pytest.mark.parametrize(
    ("state", "payload", "reason", "reply"),
    [
        ("hello", b"< send 7F0 0 >", "hello_state", b"< error "),
        ("hello", b"< rawmode >", "hello_state", b"< error "),
        ("hello", b"< open >", "hello_state", b"< error "),  # no channel
        ("open", b"< bogus >", "unknown_command", b"< error unknown command >"),
        ("open", b"< send 7F0 0 >", "unknown_command", b"< error unknown command >"),
    ],
)
def test_handshake_errors_are_answered_and_counted(
    live: Live, state: str, payload: bytes, reason: str, reply: bytes
) -> None:
    before = Counter(live.server.counters)
    with RawClient(live.server.port) as client:
        if state == "open":
            client.open()
        client.send(payload)
        client.expect(reply)
        if state == "hello":  # still at the start: open works after the error
            client.open()
        client.rawmode()
        client.send(MARKER)
        assert wait_for(
            lambda: live.count("rejected_unknown_id") > before["rejected_unknown_id"], 5.0
        )
    assert live.count(f"protocol_{reason}") - before[f"protocol_{reason}"] == 1
    assert live.count("protocol_errors") - before["protocol_errors"] == 1
    assert live.count("rejected_unknown_id") - before["rejected_unknown_id"] == 1  # the marker


def _frames(stream: bytes) -> list[bytes]:
    """The complete lines of a server's stream, each checked to be a whole frame."""
    complete = stream[: stream.rfind(b">") + 1]
    lines = re.findall(rb"<[^<>]*>", complete)
    assert b"".join(lines) == complete  # nothing between or inside frames was cut
    frame = re.compile(rb"< (frame [0-9A-F]{3}(?:[0-9A-F]{5})? \d+\.\d{6} [0-9A-F]*|error .*) >")
    assert all(frame.fullmatch(line) for line in lines)
    return lines


def test_a_client_that_does_not_read_has_a_bounded_queue_and_loses_frames_counted(
    live: Live,
) -> None:
    """A slow client (a small receive window, never read) while another floods the bus
    through the server: its queue stops at the bound, the frames that do not fit are
    dropped and counted, it stays connected, and what it reads later is whole frames."""
    assert wait_for(lambda: not live.server.clients, 5.0)  # the last test's have gone
    before = Counter(live.server.counters)
    lines = 20_000  # 38 bytes each, relayed as 50: far more than the queue and the kernel hold
    flood = (f"< send {MARKER_ID:03X} 8 " + " ".join(["5A"] * 8) + " >").encode() * lines
    with _raw(live, receive_buffer_bytes=4096) as slow, _raw(live) as sender:
        clients = len(live.server.clients)
        blasting = threading.Thread(target=sender.send, args=(flood,), daemon=True)
        blasting.start()
        assert wait_for(lambda: live.count("relay_dropped") > before["relay_dropped"], 20.0)
        queued = [len(c.outbox) for c in list(live.server.clients)]
        blasting.join(30.0)
        assert not blasting.is_alive()
        assert max(queued) <= MAX_PENDING_BYTES
        assert len(live.server.clients) == clients  # slow, not dropped
        assert live.count("disconnects") == before["disconnects"]
        chunks: list[bytes] = []
        slow.sock.settimeout(1.0)
        received = 0
        while received < MAX_PENDING_BYTES:
            chunk = slow.sock.recv(65536)
            chunks.append(chunk)
            received += len(chunk)
        relayed = _frames(b"".join(chunks))
        # every frame of the flood reaches the CAN endpoint, a bounded number a poll
        assert wait_for(
            lambda: live.count("rejected_unknown_id") - before["rejected_unknown_id"] >= lines,
            20.0,
        )
    assert sum(line.startswith(b"< frame 7F0 ") for line in relayed) > 1000
    assert live.count("rejected_unknown_id") - before["rejected_unknown_id"] == lines
    assert live.gateway.status().bench_time_s > 0.0


# -- one server polled by hand: the bounds of one poll --


@pytest.fixture()
def server(default_profile: Profile) -> Iterator[SocketcandServer]:
    layout = build_artifacts(default_profile).can
    size = 1 + max(s.channel.index for f in layout.frames for s in f.signals)
    endpoint = CanEndpoint(
        layout, [0.0] * size, interface="virtual", channel=f"hilgw-poll-{uuid.uuid4().hex}"
    )
    endpoint.start()
    server = SocketcandServer(endpoint, host="127.0.0.1", port=0)
    server.start()
    try:
        yield server
    finally:
        server.stop()
        endpoint.stop()


def _polled_handshake(server: SocketcandServer) -> socket.socket:
    """A raw client taken to raw mode, the server polled by hand in between."""
    sock = socket.create_connection(("127.0.0.1", server.port), timeout=5.0)
    for send, reply in (
        (b"", b"< hi >"),
        (b"< open vcan0 >", b"< ok >"),
        (b"< rawmode >", b"< ok >"),
    ):
        sock.sendall(send)
        got = b""
        deadline = time.monotonic() + 5.0
        while not got and time.monotonic() < deadline:
            server.poll()
            try:
                got = sock.recv(256, socket.MSG_DONTWAIT)
            except BlockingIOError:
                time.sleep(0.001)
        assert got == reply
    return sock


def _flood(server: SocketcandServer, clients: int, lines: int) -> tuple[list[int], list[float]]:
    """``clients`` raw clients each send ``lines`` markers at once; the server is polled
    until all are handled: (lines handled per poll, seconds per poll)."""
    socks = [_polled_handshake(server) for _ in range(clients)]
    handled: list[int] = []
    polls_s: list[float] = []
    try:
        for sock in socks:
            sock.sendall(MARKER * lines)  # 14 bytes a line: the kernel holds it
        time.sleep(0.2)
        while sum(handled) < clients * lines and len(handled) < 10 * clients * lines:
            before = server.counters["rejected_unknown_id"]
            start = time.perf_counter()
            server.poll()
            polls_s.append(time.perf_counter() - start)
            handled.append(server.counters["rejected_unknown_id"] - before)
            assert all(len(c.inbox) <= MAX_READ_BYTES for c in server.clients)
    finally:
        for sock in socks:
            sock.close()
    polls_s.sort()
    print(
        f"flood of {clients} x {lines}: {len(handled)} polls, median "
        f"{polls_s[len(polls_s) // 2] * 1e3:.2f} ms, longest {polls_s[-1] * 1e3:.2f} ms"
    )
    return handled, polls_s


def test_one_poll_handles_a_bounded_share_of_one_clients_flood(server: SocketcandServer) -> None:
    handled, _ = _flood(server, clients=1, lines=1000)
    assert sum(handled) == 1000
    assert max(handled) == MAX_LINES_PER_CLIENT  # a full poll handles the bound, no more
    assert len(handled) >= 1000 // MAX_LINES_PER_CLIENT


def test_many_flooding_clients_share_a_bounded_poll(server: SocketcandServer) -> None:
    clients = 1 + MAX_LINES_PER_POLL // MAX_LINES_PER_CLIENT  # more than one poll serves
    handled, _ = _flood(server, clients=clients, lines=200)
    assert sum(handled) == clients * 200  # every client served in its turn
    assert max(handled) == MAX_LINES_PER_POLL
    assert len(handled) >= clients * 200 // MAX_LINES_PER_POLL


# -- ports --


@pytest.mark.parametrize("port", [-1, -5, 65536, 70000])
def test_a_port_outside_the_tcp_range_is_a_config_error(port: int) -> None:
    with pytest.raises(ConfigError, match=rf"socketcand port {port}\b"):
        build_gateway(
            None,
            can_interface="virtual",
            can_channel=f"hilgw-port-{uuid.uuid4().hex}",
            socketcand_port=port,
            modbus_port=-1,
            zenoh_listen="off",
            opcua_port=-1,
        )


def test_a_port_in_use_is_an_endpoint_error_naming_the_address(server: SocketcandServer) -> None:
    busy = SocketcandServer(server.can_endpoint, host="127.0.0.1", port=server.port)
    with pytest.raises(EndpointError, match=f"cannot listen on 127.0.0.1:{server.port}: "):
        busy.start()
    assert busy.listener is None and not busy.running


def _hilgw_run(*options: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [
            *(sys.executable, "-m", "hilgw.cli", "run", "--duration", "2", "--quiet"),
            *("--modbus-port", "-1", "--zenoh-listen", "off", "--can-interface", "virtual"),
            *("--can-channel", f"hilgw-cli-{uuid.uuid4().hex}", *options),
        ],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )


def test_hilgw_run_on_a_port_in_use_says_so_in_one_line_and_exits_2() -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as holder:
        holder.bind(("127.0.0.1", 0))
        holder.listen(1)
        port = holder.getsockname()[1]
        done = _hilgw_run("--socketcand-port", str(port))
    assert done.returncode == 2, done.stderr
    assert "Traceback" not in done.stderr
    errors = [line for line in done.stderr.splitlines() if "error" in line.lower()]
    assert errors == [
        f"hilgw run: error: socketcand server cannot listen on 127.0.0.1:{port}: "
        "Address already in use"
    ]
    assert "not properly shut down" not in done.stderr  # what had started was closed


@pytest.mark.parametrize("port", ["-5", "70000"])
def test_hilgw_run_with_a_port_outside_the_range_exits_2_in_one_line(port: str) -> None:
    done = _hilgw_run("--socketcand-port", port)
    assert done.returncode == 2, done.stderr
    assert "Traceback" not in done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and port in lines[0] and "socketcand" in lines[0], lines


# -- clients that connect and never speak --


@pytest.fixture()
def small_server() -> Iterator[Live]:
    """A live gateway whose socketcand server has 2 slots and a 0.6 s handshake limit."""
    small = _live_gateway()
    small.server.max_clients = 2
    small.server.handshake_timeout_s = 0.6
    with Running(small.gateway):
        yield small


def _closed_by_server(sock: socket.socket, timeout_s: float) -> bool:
    """True when the server closes ``sock`` within ``timeout_s`` (after its ``< hi >``)."""
    sock.settimeout(timeout_s)
    try:
        while chunk := sock.recv(256):
            del chunk
        return True
    except TimeoutError:
        return False
    except OSError:  # a reset is a close too
        return True


def test_silent_clients_cannot_lock_out_a_new_one(small_server: Live) -> None:
    silent = [RawClient(small_server.server.port) for _ in range(2)]  # take every slot
    try:
        assert wait_for(lambda: len(small_server.server.clients) == 2, 2.0)
        started = time.monotonic()
        bus = _python_can_client(small_server)  # a third: the oldest silent one goes
        try:
            bus.send(can.Message(arbitration_id=MARKER_ID, data=b"\x01", is_extended_id=False))
            served_s = time.monotonic() - started
        finally:
            bus.shutdown()
        assert served_s < 1.0
        assert wait_for(lambda: small_server.count("clients_evicted") == 1, 1.0)
        assert _closed_by_server(silent[0].sock, 2.0)  # the oldest in its handshake
    finally:
        for client in silent:
            client.close()


def test_a_client_that_never_finishes_its_handshake_is_closed(small_server: Live) -> None:
    observer = _raw(small_server)  # in raw mode: quiet but never closed for it
    silent = RawClient(small_server.server.port)
    try:
        assert _closed_by_server(silent.sock, 3.0)
        # the server closes the socket, then counts: the count may follow a moment later
        assert wait_for(lambda: small_server.count("handshake_timeouts") == 1, 1.0)
        here = "{}:{}".format(*observer.sock.getsockname())
        assert here in [c.address for c in small_server.server.clients]
    finally:
        silent.close()
        observer.close()
