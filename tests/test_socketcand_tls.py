"""socketcand behind TLS, as a hall's clients meet it: Python ``ssl`` sockets speaking the
line protocol, and python-can's socketcand interface through a client-side stunnel.

What must hold: a client without a certificate, with one of another CA, or not speaking
TLS at all is refused at the handshake (``refused_tls``) and never sees ``< hi >``; a
client with the hall's certificate is served, and its certificate's common name arrives
with its address as the identity of the commands it sends; a client that connects and
says nothing holds neither the cycle (the server goes on being polled, the others
served) nor a slot for longer than the handshake timeout.
"""

from __future__ import annotations

import contextlib
import json
import shutil
import socket
import ssl
import subprocess
import sys
import threading
import time
import uuid
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import can
import pytest
import yaml

from hilgw.endpoints.base import CommandUpdate
from hilgw.endpoints.can.codec import FrameCodec
from hilgw.endpoints.can.endpoint import CanEndpoint
from hilgw.endpoints.can.layout import CanLayout
from hilgw.endpoints.can.params import SocketcandTls
from hilgw.endpoints.can.socketcand import SocketcandServer, server_tls_context
from hilgw.endpoints.faults import BusFault
from hilgw.errors import CommandRejectedError, ConfigError
from hilgw.profile.artifacts import build_artifacts
from hilgw.profile.schema import Profile
from hilgw.security.pki import certificate_path, init_hall, key_path
from livegateway import free_port, wait_for

COMMAND = "CMD_100"  # heartbeat, governor_mode, a_diz_deg, n_t_setpoint_rpm
GOOD_COMMAND = (1.0, 1.0, 30.0, 0.0)
CONTROLLER = "controller-b1"
HANDSHAKE_TIMEOUT_S = 1.5
STUNNEL = shutil.which("stunnel4") or shutil.which("stunnel")


@dataclass(frozen=True)
class Pair:
    """A certificate and its key, as PEM files."""

    certificate: Path
    key: Path


def _pair(directory: Path, name: str) -> Pair:
    return Pair(certificate_path(directory, name), key_path(directory, name))


@dataclass(frozen=True)
class Hall:
    """The hall's CA and certificates, and a client certificate of another CA."""

    ca: Path
    server: Pair
    controller: Pair
    stranger: Pair


@pytest.fixture(scope="module")
def hall(tmp_path_factory: pytest.TempPathFactory) -> Hall:
    root = tmp_path_factory.mktemp("hall")
    ours, other = root / "hall", root / "other"
    init_hall(ours, ["b1"])
    init_hall(other, ["b1"])  # the stranger: the controller's very name, from another CA
    return Hall(
        ours / "ca.pem", _pair(ours, "bench-b1"), _pair(ours, CONTROLLER), _pair(other, CONTROLLER)
    )


@dataclass
class Polled:
    """A TLS socketcand server and its CAN endpoint polled by a thread of their own, as
    the cycle thread does: every command update the server's polls returned, the polls'
    count and the longest one."""

    server: SocketcandServer
    endpoint: CanEndpoint
    updates: list[CommandUpdate] = field(default_factory=list)
    polls: int = 0
    longest_poll_s: float = 0.0
    stop: threading.Event = field(default_factory=threading.Event)

    def run(self) -> None:
        while not self.stop.is_set():
            started = time.perf_counter()
            self.updates.extend(self.server.poll())
            self.endpoint.poll()  # frames on the bus, relayed to the clients
            self.server.flush()
            self.longest_poll_s = max(self.longest_poll_s, time.perf_counter() - started)
            self.polls += 1
            time.sleep(0.001)

    def count(self, name: str) -> int:
        return self.server.counters[name]


@pytest.fixture()
def layout(default_profile: Profile) -> CanLayout:
    return build_artifacts(default_profile).can


@contextlib.contextmanager
def _polled(layout: CanLayout, hall: Hall, max_clients: int = 16) -> Iterator[Polled]:
    """A TLS server with the hall's certificates, requiring a client certificate."""
    size = 1 + max(s.channel.index for f in layout.frames for s in f.signals)
    endpoint = CanEndpoint(
        layout, [0.0] * size, interface="virtual", channel=f"hilgw-tls-{uuid.uuid4().hex}"
    )
    endpoint.start()
    tls = SocketcandTls(
        certificate=hall.server.certificate, private_key=hall.server.key, ca=hall.ca
    )
    server = SocketcandServer(
        endpoint,
        host="127.0.0.1",
        port=0,
        max_clients=max_clients,
        handshake_timeout_s=HANDSHAKE_TIMEOUT_S,
        tls=server_tls_context(tls),
    )
    server.start()
    running = Polled(server, endpoint)
    thread = threading.Thread(target=running.run, daemon=True)
    thread.start()
    try:
        yield running
    finally:
        running.stop.set()
        thread.join(5.0)
        server.stop()
        endpoint.stop()
    print(f"longest poll {running.longest_poll_s * 1e3:.2f} ms over {running.polls} polls")


@pytest.fixture()
def polled(layout: CanLayout, hall: Hall) -> Iterator[Polled]:
    with _polled(layout, hall) as running:
        yield running


def _client_context(hall: Hall, pair: Pair | None) -> ssl.SSLContext:
    context = ssl.create_default_context(ssl.Purpose.SERVER_AUTH, cafile=str(hall.ca))
    if pair is not None:
        context.load_cert_chain(pair.certificate, pair.key)
    return context


def _connect(port: int, hall: Hall, pair: Pair | None) -> ssl.SSLSocket:
    raw = socket.create_connection(("127.0.0.1", port), timeout=5.0)
    return _client_context(hall, pair).wrap_socket(raw, server_hostname="localhost")


def _read_until(sock: socket.socket, text: bytes, timeout_s: float = 5.0) -> bytes:
    """What ``sock`` receives until it holds ``text`` (b"" prefix when it closed)."""
    sock.settimeout(timeout_s)
    got = b""
    while text not in got:
        chunk = sock.recv(256)
        if not chunk:
            break
        got += chunk
    return got


def _refused(sock: socket.socket) -> bytes:
    """What a refused client reads before the server's close (an alert, a reset or EOF)."""
    try:
        return _read_until(sock, b"< hi >", 5.0)
    except (ssl.SSLError, ConnectionResetError):
        return b""


def _command_line(layout: CanLayout, counter: int) -> bytes:
    frame = layout.frame(next(f.frame_id for f in layout.frames if f.name == COMMAND))
    data = FrameCodec(frame).encode(GOOD_COMMAND, counter=counter)
    body = " ".join(f"{b:02X}" for b in data)
    return f"< send {frame.frame_id:03X} {len(data)} {body} >".encode()


def test_the_halls_certificate_is_served_and_its_name_is_the_commands_identity(
    polled: Polled, hall: Hall, layout: CanLayout
) -> None:
    with _connect(polled.server.port, hall, hall.controller) as sock:
        assert _read_until(sock, b"< hi >").endswith(b"< hi >")
        sock.sendall(b"< open vcan0 >")
        assert _read_until(sock, b"< ok >") == b"< ok >"
        sock.sendall(b"< rawmode >")
        assert _read_until(sock, b"< ok >") == b"< ok >"
        sock.sendall(_command_line(layout, counter=1))
        here = "{}:{}".format(*sock.getsockname())
        assert wait_for(lambda: len(polled.updates) == 1, 5.0)
        with can.Bus(interface="virtual", channel=polled.endpoint.channel) as peer:
            peer.send(can.Message(arbitration_id=0x7F0, data=b"\x01", is_extended_id=False))
            frames = _read_until(sock, b"< frame 7F0 ")  # the bus's frames reach it, in TLS
        assert b"< frame 7F0 " in frames
    update = polled.updates[0]
    assert update.identity == CONTROLLER
    assert update.peer == here
    assert update.values["a_diz_deg"] == pytest.approx(30.0, abs=0.1)
    assert polled.count("refused") == 0


@pytest.mark.parametrize("who", ["no certificate", "another CA", "no TLS"])
def test_a_client_without_the_halls_certificate_is_refused_at_the_handshake(
    polled: Polled, hall: Hall, who: str
) -> None:
    if who == "no TLS":
        with socket.create_connection(("127.0.0.1", polled.server.port), timeout=5.0) as raw:
            raw.sendall(b"< open vcan0 >")
            got = _refused(raw)
    else:
        pair = None if who == "no certificate" else hall.stranger
        try:
            sock = _connect(polled.server.port, hall, pair)
        except (ssl.SSLError, ConnectionResetError):  # TLS 1.2: refused in the handshake
            got = b""
        else:
            with sock:  # TLS 1.3: the client is done first, the server refuses after
                got = _refused(sock)
    assert b"< hi >" not in got
    assert wait_for(lambda: polled.count("refused_tls") == 1, 5.0)
    assert polled.count("refused") == 1
    assert polled.server.clients == []
    assert polled.count("disconnects") == 0  # refused, not counted as a client that left


def test_a_silent_connection_holds_neither_the_cycle_nor_a_slot(polled: Polled, hall: Hall) -> None:
    with socket.create_connection(("127.0.0.1", polled.server.port), timeout=5.0) as silent:
        assert wait_for(lambda: polled.count("clients") == 1, 2.0)  # accepted, in TLS
        polls = polled.polls
        with _connect(polled.server.port, hall, hall.controller) as sock:  # served meanwhile
            assert _read_until(sock, b"< hi >").endswith(b"< hi >")
        time.sleep(0.3)
        assert polled.polls > polls + 30  # the polls went on while one says nothing
        assert polled.longest_poll_s < 0.25  # a blocking handshake: the 1.5 s timeout
        assert polled.server.clients == []  # its handshake holds no slot of the protocol
        started = time.monotonic()
        silent.settimeout(HANDSHAKE_TIMEOUT_S + 3.0)
        assert silent.recv(256) == b""  # closed by the server at the handshake timeout
        waited_s = time.monotonic() - started
    assert waited_s < HANDSHAKE_TIMEOUT_S + 1.0
    assert wait_for(lambda: polled.count("handshake_timeouts") == 1, 2.0)


def test_silent_connections_beyond_the_slots_cannot_lock_the_controller_out(
    layout: CanLayout, hall: Hall
) -> None:
    with _polled(layout, hall, max_clients=2) as running, contextlib.ExitStack() as stack:
        port = running.server.port
        for _ in range(3):  # every handshake slot taken, then one more
            stack.enter_context(socket.create_connection(("127.0.0.1", port), timeout=5.0))
        assert wait_for(lambda: running.count("clients_evicted") == 1, 2.0)
        started = time.monotonic()
        with _connect(port, hall, hall.controller) as sock:  # the oldest silent one goes
            assert _read_until(sock, b"< hi >").endswith(b"< hi >")
        assert time.monotonic() - started < 1.0  # not after the handshake timeout
        assert wait_for(lambda: running.count("clients_evicted") == 2, 2.0)


def test_a_missing_certificate_file_is_a_config_error_naming_the_field(tmp_path: Path) -> None:
    tls = SocketcandTls(
        certificate=tmp_path / "none.pem",
        private_key=tmp_path / "none-key.pem",
        ca=None,
        require_client_certificate=False,
    )
    with pytest.raises(ConfigError) as caught:
        server_tls_context(tls)
    assert caught.value.field == "endpoints.can.socketcand.tls.certificate"
    assert "none.pem" in str(caught.value)


def test_client_certificates_without_a_ca_is_refused_by_the_schema(hall: Hall) -> None:
    with pytest.raises(ValueError, match="require_client_certificate needs ca"):
        SocketcandTls(certificate=hall.server.certificate, private_key=hall.server.key)


def _stunnel_config(directory: Path, hall: Hall, accept: int, connect: int) -> Path:
    """A client-side stunnel: plain TCP on ``accept``, TLS with the controller's
    certificate to the server on ``connect``, the server checked against the hall's CA."""
    config = directory / "stunnel.conf"
    config.write_text(
        "\n".join(
            [
                "foreground = yes",
                "pid =",
                "debug = notice",
                "[socketcand]",
                "client = yes",
                f"accept = 127.0.0.1:{accept}",
                f"connect = 127.0.0.1:{connect}",
                f"cert = {hall.controller.certificate}",
                f"key = {hall.controller.key}",
                f"CAfile = {hall.ca}",
                "verifyChain = yes",
                "checkHost = localhost",
                "",
            ]
        ),
        encoding="utf-8",
    )
    return config


def _wait_configured(tunnel: subprocess.Popen[str], lines: list[str], timeout_s: float) -> bool:
    """Read stunnel's log (in a thread, into ``lines``) until it says it listens."""
    assert tunnel.stdout is not None
    stdout = tunnel.stdout
    threading.Thread(target=lambda: lines.extend(stdout), daemon=True).start()
    return wait_for(lambda: any("Configuration successful" in line for line in lines), timeout_s)


def test_python_can_reaches_the_tls_server_through_a_client_side_stunnel(
    polled: Polled, hall: Hall, layout: CanLayout, tmp_path: Path
) -> None:
    assert STUNNEL is not None, "stunnel4 is a test dependency (apt install stunnel4)"
    accept = free_port()
    config = _stunnel_config(tmp_path, hall, accept, polled.server.port)
    log: list[str] = []
    with subprocess.Popen(
        [STUNNEL, str(config)], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
    ) as tunnel:
        try:
            assert _wait_configured(tunnel, log, 10.0), log
            bus = can.Bus(
                interface="socketcand",
                host="127.0.0.1",
                port=accept,
                channel="vcan0",
                tcp_tune=True,
            )
            try:
                frame = layout.frame(next(f.frame_id for f in layout.frames if f.name == COMMAND))
                data = FrameCodec(frame).encode(GOOD_COMMAND, counter=1)
                message = can.Message(
                    arbitration_id=frame.frame_id, data=data, is_extended_id=False
                )
                bus.send(message)
                assert wait_for(lambda: len(polled.updates) == 1, 5.0), log
            finally:
                bus.shutdown()
        finally:
            tunnel.terminate()
            tunnel.wait(timeout=10.0)
    update = polled.updates[0]
    assert update.identity == CONTROLLER
    assert update.peer.startswith("127.0.0.1:")
    assert polled.count("refused_tls") == 0, log


def test_a_commands_origin_survives_a_delay_fault_and_the_bus_is_named_as_peer(
    layout: CanLayout,
) -> None:
    """The peer and identity ride with the frame through the received faults: a frame
    a delay fault holds comes out later with them; a frame heard on the bus names it."""
    size = 1 + max(s.channel.index for f in layout.frames for s in f.signals)
    channel = f"hilgw-origin-{uuid.uuid4().hex}"
    endpoint = CanEndpoint(layout, [0.0] * size, interface="virtual", channel=channel)
    endpoint.start()
    frame = layout.frame(next(f.frame_id for f in layout.frames if f.name == COMMAND))
    codec = FrameCodec(frame)
    try:
        with can.Bus(interface="virtual", channel=channel) as peer:
            data = codec.encode(GOOD_COMMAND, counter=1)
            peer.send(can.Message(arbitration_id=frame.frame_id, data=data, is_extended_id=False))
            endpoint.publish(0.0)
            (heard,) = endpoint.poll(timeout_s=1.0)
        assert (heard.peer, heard.identity) == (f"virtual/{channel}", "")
        repeat = can.Message(arbitration_id=frame.frame_id, data=data, is_extended_id=False)
        (rejected,) = endpoint.handle(repeat, peer="10.231.0.2:40000", identity=CONTROLLER)
        assert isinstance(rejected, CommandRejectedError)  # the same counter again
        assert rejected.peer == "10.231.0.2:40000"
        endpoint.inject_fault(
            "f1", BusFault("delay", targets=frozenset({COMMAND}), direction="rx", delay_s=0.05)
        )
        data = codec.encode(GOOD_COMMAND, counter=2)
        message = can.Message(arbitration_id=frame.frame_id, data=data, is_extended_id=False)
        assert endpoint.handle(message, peer="10.231.0.2:40000", identity=CONTROLLER) == []
        endpoint.publish(0.1)
        (delayed,) = endpoint.poll()
        assert (delayed.peer, delayed.identity) == ("10.231.0.2:40000", CONTROLLER)
        assert endpoint.counters["fault_rx_delayed_released"] == 1
    finally:
        endpoint.stop()


def _raw_mode(sock: ssl.SSLSocket) -> None:
    """Take a connected client through ``< hi >``, ``< open >`` and ``< rawmode >``."""
    assert _read_until(sock, b"< hi >").endswith(b"< hi >")
    for line in (b"< open vcan0 >", b"< rawmode >"):
        sock.sendall(line)
        assert _read_until(sock, b"< ok >") == b"< ok >"


def _connect_when_up(port: int, hall: Hall, pair: Pair, timeout_s: float) -> ssl.SSLSocket:
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            return _connect(port, hall, pair)
        except ConnectionRefusedError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.1)


def test_hilgw_run_serves_socketcand_with_the_halls_pki_and_only_the_controller_sends(
    tmp_path: Path, layout: CanLayout
) -> None:
    """``hilgw security init`` and ``hilgw run`` as a user runs them: the bench's
    certificate serves, the controller's and the observer's are served (both watch the
    bench's frames), only the controller's frames are taken, no certificate is refused."""
    directory = tmp_path / "hall"
    made = subprocess.run(
        [sys.executable, "-m", "hilgw.cli", "security", "init", str(directory), "--bench", "b1"],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert made.returncode == 0, made.stderr

    hall = Hall(
        directory / "ca.pem",
        _pair(directory, "bench-b1"),
        _pair(directory, CONTROLLER),
        _pair(directory, "observer"),
    )
    tls = {
        "certificate": str(hall.server.certificate),
        "private_key": str(hall.server.key),
        "ca": str(hall.ca),
        "senders": [CONTROLLER],
    }
    profile = tmp_path / "tls.yaml"
    profile.write_text(
        yaml.safe_dump(
            {"extends": "gpu12-hydrobrake", "endpoints": {"can": {"socketcand": {"tls": tls}}}}
        ),
        "utf-8",
    )
    port, status = free_port(), tmp_path / "status.json"
    command = [
        *(sys.executable, "-m", "hilgw.cli", "run", str(profile), "--duration", "12"),
        *("--quiet", "--catalog", "none", "--modbus-port", "-1", "--zenoh-listen", "off"),
        *("--opcua-port", "-1", "--can-interface", "virtual"),
        *("--can-channel", f"hilgw-tls-{uuid.uuid4().hex}", "--socketcand-port", str(port)),
        *("--status-json", str(status)),
    ]
    with subprocess.Popen(command, stderr=subprocess.PIPE, text=True) as gateway:
        try:
            with (
                _connect_when_up(port, hall, hall.controller, 30.0) as controller,
                _connect(port, hall, hall.stranger) as watcher,  # the observer's certificate
            ):
                _raw_mode(controller)
                _raw_mode(watcher)
                for sock in (controller, watcher):  # the bench's frames, through TLS
                    assert b"< frame " in _read_until(sock, b"< frame ")
                watcher.sendall(_command_line(layout, counter=1))
                with _connect(port, hall, None) as anonymous:
                    assert b"< hi >" not in _refused(anonymous)
            _, errors = gateway.communicate(timeout=60)
        finally:
            gateway.kill()
    assert gateway.returncode == 0, errors
    counters = json.loads(status.read_text("utf-8"))["endpoints"]["socketcand"]
    assert counters["rejected_not_sender"] == 1
    assert counters["refused_tls"] == 1
    assert counters["refused"] == 1
