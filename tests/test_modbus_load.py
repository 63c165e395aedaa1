"""Modbus load against a live gateway: what clients send never grows the cycle's work, idle
clients never lock others out, and a client that does not read its answers never grows the
server's memory or starves the others (issue 13, "a day in a test hall").

Real parts only: a gateway (realtime, external controller) built from a profile file,
its server process as the gateway starts it, raw TCP sockets on 127.0.0.1 (floods come
from a client process of their own, so they never share the gateway's interpreter), and
a pymodbus client as the bystander. The cycle's side is observed by wrapping the Modbus
endpoint's ``poll`` (the gateway calls it once a cycle): how many command updates one
poll returned and how long it took.
"""

from __future__ import annotations

import contextlib
import os
import re
import socket
import struct
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest
import yaml
from pydantic import ValidationError
from pymodbus.client import ModbusTcpClient

from hilgw.endpoints.base import CommandUpdate
from hilgw.endpoints.modbus import framing, server
from hilgw.endpoints.modbus.endpoint import MAX_MESSAGES_PER_POLL, REJECTION_SYNC_S, ModbusEndpoint
from hilgw.endpoints.modbus.image import REJECTIONS, ImageLayout, RegisterImage
from hilgw.endpoints.modbus.params import ModbusParams
from hilgw.endpoints.modbus.pdu import EXCEPTION_REASONS
from hilgw.endpoints.modbus.writes import MAX_WRITES_PER_POLL, WRITE_QUEUE_SLOTS
from hilgw.errors import ConfigError
from hilgw.launch import build_gateway
from hilgw.profile.loader import bundled_dir, load_profile, resolve_profile
from hilgw.runtime.gateway import Gateway
from livegateway import Running, wait_for

HOST = "127.0.0.1"
DEVICE_ID = 1
SPEED = "n_fr_pickup_1_rpm"
COMMAND = "speed_setpoint_rpm"  # a holding register pair (float32, ABCD)
ILLEGAL_FUNCTION_FRAMES = 20_000
IDLE_TIMEOUT_S = 1.0
PARTIAL_TIMEOUT_S = 0.5

#: a client process: ``flood PORT N PDU_HEX ANSWER_BYTES`` pipelines N frames of one PDU
#: (transaction ids 0, 1, ...) and reads the answers meanwhile; ``hog PORT COUNT SECONDS``
#: pipelines reads of COUNT input registers for SECONDS and never reads an answer;
#: ``backlog PORT N COUNT`` pipelines N such reads and reads every answer once told to.
#: Each prints its numbers on one line.
CLIENT = r"""
import socket, struct, sys, threading, time

mode, port = sys.argv[1], int(sys.argv[2])
sock = socket.socket()
if mode != "flood":  # a fixed small window: no kernel autotuning takes the answers up
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 15)
sock.connect(("127.0.0.1", port))
sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)

def frames(first, n, pdu):
    return b"".join(
        struct.pack(">HHHB", k & 0xFFFF, 0, len(pdu) + 1, 1) + pdu for k in range(first, first + n)
    )

def read_pdu(count):
    return struct.pack(">BHH", 0x04, 0, count)

if mode == "flood":
    n, pdu, size = int(sys.argv[3]), bytes.fromhex(sys.argv[4]), int(sys.argv[5])
    got = [b""]
    def reader():
        data, want = bytearray(), n * size
        while len(data) < want:
            chunk = sock.recv(1 << 16)
            if not chunk:
                break
            data += chunk
        got[0] = bytes(data)
    thread = threading.Thread(target=reader)
    thread.start()
    started = time.monotonic()
    for first in range(0, n, 500):
        sock.sendall(frames(first, min(500, n - first), pdu))
    thread.join(120)
    data = got[0]
    answers = [data[k : k + size] for k in range(0, len(data), size)]
    in_order = all(a[:2] == struct.pack(">H", k & 0xFFFF) for k, a in enumerate(answers))
    print(len(answers), int(in_order), time.monotonic() - started, data[7:9].hex(), flush=True)
elif mode == "hog":
    count, seconds = int(sys.argv[3]), float(sys.argv[4])
    blob = memoryview(frames(0, 1000, read_pdu(count)))
    sock.setblocking(False)
    sent = at = 0
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        try:
            k = sock.send(blob[at:])
        except BlockingIOError:  # the server stopped reading us: wait
            time.sleep(0.002)
            continue
        sent, at = sent + k, (at + k) % len(blob)
    print(sent // 12, flush=True)
    sys.stdin.readline()  # hold the connection (unread) until told
elif mode == "backlog":
    n, count = int(sys.argv[3]), int(sys.argv[4])
    sender = threading.Thread(target=sock.sendall, args=(frames(0, n, read_pdu(count)),))
    sender.start()  # blocks once the server stops reading us: the reading must not wait
    sys.stdin.readline()  # read nothing until told
    size, data = 9 + 2 * count, bytearray()
    sock.settimeout(30)
    while len(data) < n * size:
        chunk = sock.recv(1 << 16)
        if not chunk:
            break
        data += chunk
    answers = [data[k : k + size] for k in range(0, len(data), size)]
    in_order = all(a[:2] == struct.pack(">H", k & 0xFFFF) for k, a in enumerate(answers))
    sender.join(10)
    print(len(answers), int(in_order), flush=True)
"""


def _client(*args: object, stdin: bool = False) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-c", CLIENT, *map(str, args)],
        stdout=subprocess.PIPE,
        stdin=subprocess.PIPE if stdin else None,
        text=True,
    )


# -- gateways built from a profile file --


def _profile(directory: Path, **modbus: Any) -> Path:
    """The bundled bench with its Modbus settings changed by ``modbus``."""
    data = resolve_profile(bundled_dir("device_profiles") / "gpu12-hydrobrake.yaml").data
    data["endpoints"]["modbus"].update(modbus)
    path = directory / "bench.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


@dataclass
class Bench:
    gateway: Gateway
    modbus: ModbusEndpoint
    received: list[dict[str, float]] = field(default_factory=list)

    @property
    def port(self) -> int:
        return self.modbus.port

    def stat(self, name: str) -> int:
        return int(self.modbus.stats().get(name, 0))

    def server_rss_kib(self) -> int:
        process = self.modbus.process
        assert process is not None
        for line in Path(f"/proc/{process.pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
        raise AssertionError("no VmRSS in /proc/<pid>/status")


@contextlib.contextmanager
def _bench(directory: Path, **modbus: Any) -> Iterator[Bench]:
    gateway = build_gateway(
        str(_profile(directory, port=0, **modbus)),
        controller="external",
        time_mode="realtime",
        can_interface="virtual",
        can_channel=f"mbload-{os.getpid()}-{directory.name}",
        socketcand_port=0,
        zenoh_listen="off",
        start_speed_rpm=6500,
        start_power_kw=12000,
        opcua_port=-1,
    )
    modbus_endpoint = next(e for e in gateway.endpoints if isinstance(e, ModbusEndpoint))
    bench = Bench(gateway, modbus_endpoint)
    receive = gateway.commands.receive

    def recording(values: dict[str, float], t_s: float) -> None:
        bench.received.append(dict(values))
        receive(values, t_s)

    gateway.commands.receive = recording  # type: ignore[method-assign]
    with Running(gateway):
        yield bench


@pytest.fixture(scope="module")
def bench(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Bench]:
    """The default connection settings (8 connections, idle timeout 60 s)."""
    with _bench(tmp_path_factory.mktemp("default")) as running:
        yield running


@pytest.fixture(scope="module")
def quick(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Bench]:
    """Short timeouts, set in the profile file."""
    directory = tmp_path_factory.mktemp("quick")
    with _bench(
        directory, idle_timeout_s=IDLE_TIMEOUT_S, incomplete_frame_timeout_s=PARTIAL_TIMEOUT_S
    ) as running:
        assert running.modbus.register_map.params.idle_timeout_s == IDLE_TIMEOUT_S
        yield running


@dataclass
class PollProbe:
    """Every poll of the endpoint while installed: its duration and the updates it returned."""

    durations_s: list[float] = field(default_factory=list)
    updates: list[int] = field(default_factory=list)

    def p99_s(self) -> float:
        ordered = sorted(self.durations_s)
        return ordered[min(len(ordered) - 1, int(0.99 * len(ordered)))]


@contextlib.contextmanager
def _probe(modbus: ModbusEndpoint) -> Iterator[PollProbe]:
    probe = PollProbe()
    poll = modbus.poll

    def timed(timeout_s: float = 0.0) -> list[CommandUpdate]:
        started = time.perf_counter()
        updates = poll(timeout_s)
        probe.durations_s.append(time.perf_counter() - started)
        probe.updates.append(len(updates))
        return updates

    modbus.poll = timed  # type: ignore[method-assign]
    try:
        yield probe
    finally:
        del modbus.poll  # the class's again


# -- raw sockets --


def _connect(port: int, timeout_s: float = 3.0) -> socket.socket:
    sock = socket.create_connection((HOST, port), timeout=timeout_s)
    sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    return sock


def _mbap(transaction_id: int, pdu: bytes) -> bytes:
    return struct.pack(">HHHB", transaction_id, 0, len(pdu) + 1, DEVICE_ID) + pdu


def _recv_exact(sock: socket.socket, n: int) -> bytes:
    data = b""
    while len(data) < n:
        chunk = sock.recv(n - len(data))
        if not chunk:
            raise AssertionError(f"connection closed after {data.hex(' ')!r}")
        data += chunk
    return data


def _read(bench: Bench, sock: socket.socket, transaction_id: int = 0x4242) -> bytes:
    """A read of SPEED on ``sock``: its answer PDU."""
    entry = next(e for e in bench.modbus.register_map.entries if e.channel.name == SPEED)
    sock.sendall(_mbap(transaction_id, struct.pack(">BHH", 0x04, entry.address, 2)))
    header = _recv_exact(sock, 7)
    assert header[:2] == struct.pack(">H", transaction_id), header.hex(" ")
    (length,) = struct.unpack_from(">H", header, 4)
    pdu = _recv_exact(sock, length - 1)
    assert pdu[:2] == b"\x04\x04", pdu.hex(" ")
    return pdu


def _closed_within(sock: socket.socket, timeout_s: float) -> float | None:
    """Seconds until the server closed ``sock`` (FIN or reset); None: still open then."""
    started = time.monotonic()
    sock.settimeout(timeout_s)
    try:
        data = sock.recv(4096)
    except TimeoutError:
        return None
    except ConnectionResetError:
        data = b""
    finally:
        sock.settimeout(3.0)
    assert data == b"", f"an answer nobody asked for: {data.hex(' ')}"
    return time.monotonic() - started


def _is_open(sock: socket.socket) -> bool:
    """The server has not closed ``sock`` (checked without waiting)."""
    sock.setblocking(False)
    try:
        return bool(sock.recv(1, socket.MSG_PEEK))  # data: open (nothing is expected)
    except BlockingIOError:
        return True  # nothing to read and no FIN: open
    except ConnectionError:
        return False
    finally:
        sock.setblocking(True)
        sock.settimeout(3.0)


# -- the shared block's parts, alone --


def test_write_queue_keeps_order_refuses_when_full_and_hands_out_a_bounded_number() -> None:
    layout = ImageLayout(n_words=2, n_bits=1, commands=("a", "b", "c"), write_slots=4)
    image = RegisterImage.create(layout)
    try:
        queue = image.writes
        for lap in range(3):  # around the ring more than once
            for k in range(4):
                assert queue.put({"a": lap, "c": k} if k % 2 else {"b": -k - 0.5})
            assert queue.full() and not queue.put({"a": 9.0}), "a fifth record in four slots"
            assert queue.take(3) == [{"b": -0.5}, {"a": lap, "c": 1}, {"b": -2.5}]
            assert queue.waiting() == 1
            assert queue.take(3) == [{"a": lap, "c": 3}]
            assert queue.take(3) == []
        assert queue.put({"c": 1.0, "b": 2.0, "a": 3.0})  # every command in one record
        assert queue.take(1) == [{"c": 1.0, "b": 2.0, "a": 3.0}]
    finally:
        image.close()


def test_every_refusal_reason_the_server_gives_has_its_own_counter() -> None:
    """A reason missing from REJECTIONS would be counted as ``other`` only."""
    given = set(EXCEPTION_REASONS.values())
    for module in (framing, server):
        text = Path(module.__file__ or "").read_text()
        given |= set(re.findall(r'(?:FramingError|reject|_refuse)\(\s*"(\w+)"', text))
    assert {"incomplete_frame", "refused_limit", "unknown_unit", "bad_crc"} <= given
    assert given <= set(REJECTIONS), given - set(REJECTIONS)


# -- the cycle's work is bounded whatever clients send --


def test_flood_of_bad_requests_leaves_the_cycle_a_bounded_poll(bench: Bench) -> None:
    """20,000 illegal-function frames from a client process: every one is answered 01 and
    counted by reason, yet no poll takes more than its fixed bound of items."""
    modbus = bench.modbus
    before = modbus.counters["rejected_illegal_function"], modbus.counters["rejected"]
    with _probe(modbus) as probe:
        client = _client("flood", bench.port, ILLEGAL_FUNCTION_FRAMES, "41", 9)
        out, _ = client.communicate(timeout=60)
        answers, in_order, elapsed_s, first_pdu = out.split()
        assert int(answers) == ILLEGAL_FUNCTION_FRAMES and in_order == "1", out
        assert first_pdu == "c101"  # 0x41 | 0x80, exception 01
        assert float(elapsed_s) < 30.0
        assert wait_for(
            lambda: (
                modbus.counters["rejected_illegal_function"] - before[0] == ILLEGAL_FUNCTION_FRAMES
            ),
            REJECTION_SYNC_S + 2.0,
        ), dict(modbus.counters)
    assert modbus.counters["rejected"] - before[1] == ILLEGAL_FUNCTION_FRAMES
    assert bench.stat("server_rejected") >= ILLEGAL_FUNCTION_FRAMES
    # what the cycle took: no command updates, and never more than the bound of items
    assert max(probe.updates) == 0
    assert modbus.counters["poll_items_max"] <= MAX_WRITES_PER_POLL + MAX_MESSAGES_PER_POLL
    assert len(probe.durations_s) > 100
    # one message per refusal took 30+ ms polls; what is left is a few tens of microseconds,
    # the bound leaves room for the scheduler of a loaded two-CPU machine
    assert probe.p99_s() < 5e-3, f"poll p99 {probe.p99_s() * 1e3:.2f} ms"


def _write_pdu(address: int, value: float) -> bytes:
    words = struct.unpack(">HH", struct.pack(">f", value))
    return struct.pack(">BHHB2H", 0x10, address, 2, 4, *words)


def test_flood_of_writes_reaches_the_cycle_a_bounded_number_per_poll(bench: Bench) -> None:
    """3,000 pipelined in-range writes: each is answered either as written (and then
    reaches the cycle, in order, at most MAX_WRITES_PER_POLL per poll) or with 06 (server
    device busy: nothing applied) once the write queue is full; none is lost."""
    modbus, commands = bench.modbus, bench.gateway.commands
    entry = next(e for e in modbus.register_map.entries if e.channel.name == COMMAND)
    n = 3000
    values = [6000.0 + (k % 997) for k in range(n)]
    blob = b"".join(_mbap(k, _write_pdu(entry.address, v)) for k, v in enumerate(values))
    accepted_before, received_before = modbus.counters["accepted"], len(bench.received)
    busy_before = bench.stat("server_writes_busy")
    echo = struct.pack(">BHH", 0x10, entry.address, 2)
    written: list[float] = []
    busy = 0
    with _probe(modbus) as probe, _connect(bench.port, timeout_s=30.0) as sock:
        sender = threading.Thread(target=sock.sendall, args=(blob,))
        sender.start()
        for k in range(n):
            header = _recv_exact(sock, 7)
            (length,) = struct.unpack_from(">H", header, 4)
            pdu = _recv_exact(sock, length - 1)
            assert header[:2] == struct.pack(">H", k), (k, header.hex(" "))
            if pdu == echo:
                written.append(values[k])
            else:
                assert pdu == b"\x90\x06", (k, pdu.hex(" "))
                busy += 1
        sender.join(10.0)
        assert wait_for(lambda: modbus.counters["accepted"] - accepted_before == len(written), 5.0)
    assert written, "no write was accepted"
    assert len(written) + busy == n
    assert bench.stat("server_writes_busy") - busy_before == busy
    # the cycle took every accepted write, in order, never more than the bound per poll
    got = [u[COMMAND] for u in bench.received[received_before:] if COMMAND in u]
    assert got == written
    assert max(probe.updates) <= MAX_WRITES_PER_POLL
    assert modbus.counters["poll_items_max"] <= MAX_WRITES_PER_POLL + MAX_MESSAGES_PER_POLL
    if len(written) > WRITE_QUEUE_SLOTS:  # the queue ran ahead of the cycle at some point
        assert modbus.counters["writes_deferred"] > 0
    assert wait_for(lambda: commands.values[COMMAND] == written[-1], 2.0)
    if busy:
        assert wait_for(lambda: modbus.counters["rejected_device_busy"] >= busy, 2.0)


# -- connection management --


def test_idle_clients_at_the_limit_do_not_lock_a_new_client_out(bench: Bench) -> None:
    """max_connections clients that never send: a new client is served at once and the
    oldest unused connection is closed for it (then the next oldest for the next one)."""
    limit = bench.modbus.register_map.params.max_connections
    assert wait_for(lambda: bench.stat("server_open_connections") == 0, 5.0), "left open before"
    evicted = bench.stat("server_connections_evicted")
    with contextlib.ExitStack() as stack:
        idle = []
        for _ in range(limit):
            idle.append(stack.enter_context(_connect(bench.port)))
            time.sleep(0.02)  # each one older than the next
        assert wait_for(lambda: bench.stat("server_open_connections") == limit, 2.0)
        newcomers = []
        for k in range(2):
            started = time.monotonic()
            client = ModbusTcpClient(HOST, port=bench.port, timeout=1, retries=0)
            stack.callback(client.close)
            assert client.connect()
            answer = client.read_input_registers(0, count=2, device_id=DEVICE_ID)
            assert not answer.isError(), answer
            assert time.monotonic() - started < 1.0
            newcomers.append(client)
            assert _closed_within(idle[k], 1.0) is not None, f"idle client {k} was not closed"
            assert all(_is_open(sock) for sock in idle[k + 1 :])
        assert bench.stat("server_connections_evicted") - evicted == 2
        for client in newcomers:  # still served
            assert not client.read_input_registers(0, count=2, device_id=DEVICE_ID).isError()
        _read(bench, idle[-1])  # and so is the youngest of the idle ones
    assert bench.modbus.counters["rejected_refused_limit"] == 0


def test_idle_connection_is_closed_after_the_idle_timeout(quick: Bench) -> None:
    """idle_timeout_s from the profile: a connection silent that long is closed, one that
    never sent anything too; one that keeps reading stays open and served."""
    closed = quick.stat("server_connections_idle_closed")
    with _connect(quick.port) as silent, _connect(quick.port) as mute, _connect(quick.port) as busy:
        _read(quick, silent)
        last_request = time.monotonic()
        closed_after: float | None = None
        for k in range(12):  # 3 s of a read every 0.25 s on `busy`
            _read(quick, busy, 0x100 + k)
            time.sleep(0.25)
            if closed_after is None and not _is_open(silent):
                closed_after = time.monotonic() - last_request
        assert closed_after is not None, "the silent connection was not closed"
        assert IDLE_TIMEOUT_S <= closed_after <= IDLE_TIMEOUT_S + 0.6, closed_after
        assert not _is_open(mute)
        _read(quick, busy, 0x200)
    assert quick.stat("server_connections_idle_closed") - closed == 2


# -- output limits and fair service --


def _input_words(bench: Bench) -> int:
    """How many input registers from address 0 are mapped without a gap (<= 125)."""
    entries = sorted(bench.modbus.register_map.table("input_register"), key=lambda e: e.address)
    end = 0
    for entry in entries:
        if entry.address != end:
            break
        end += entry.words
    return min(125, end - end % 2)


def test_client_that_never_reads_neither_grows_the_server_nor_starves_others(
    bench: Bench,
) -> None:
    """A client pipelines reads of 125 registers (an answer 21 times its request) for 4 s
    and reads nothing: its requests stop being read once its answers pile up, the server
    process's memory stays within 10 MB of where it was, and a bystander polling all the
    while gets every answer, p99 under 200 ms."""
    count = _input_words(bench)
    assert count >= 20
    bystander = ModbusTcpClient(HOST, port=bench.port, timeout=2, retries=0)
    assert bystander.connect()
    try:
        for _ in range(50):  # warm: the server's memory as it serves reads
            assert not bystander.read_input_registers(0, count=count, device_id=DEVICE_ID).isError()
        paused = bench.stat("server_output_paused")
        rss_before = peak = bench.server_rss_kib()
        hog = _client("hog", bench.port, count, 4.0, stdin=True)
        latencies: list[float] = []
        deadline = time.monotonic() + 4.0
        try:
            while time.monotonic() < deadline:
                started = time.perf_counter()
                answer = bystander.read_input_registers(0, count=count, device_id=DEVICE_ID)
                latencies.append(time.perf_counter() - started)
                assert not answer.isError(), answer
                peak = max(peak, bench.server_rss_kib())
                time.sleep(0.01)
            assert hog.stdout is not None
            sent = int(hog.stdout.readline())
            assert wait_for(lambda: bench.stat("server_output_paused") > paused, 10.0)
            peak = max(peak, bench.server_rss_kib())
        finally:
            hog.communicate("\n", timeout=10)
    finally:
        bystander.close()
    assert wait_for(lambda: bench.stat("server_open_connections") == 0, 5.0), "the hog stays"
    growth_mib = (peak - rss_before) / 1024
    latencies.sort()
    p99 = latencies[min(len(latencies) - 1, int(0.99 * len(latencies)))]
    assert sent * (9 + 2 * count) > 20 * 2**20, "the client did not pipeline enough to matter"
    assert growth_mib < 10.0, f"the server grew {growth_mib:.1f} MiB"
    assert len(latencies) > 50
    assert p99 < 0.2, f"bystander p99 {p99 * 1e3:.0f} ms"


def test_answers_held_back_by_back_pressure_all_arrive_in_order(bench: Bench) -> None:
    """Back-pressure only delays: 60,000 pipelined reads (15 MB of answers) whose client
    reads nothing until the server has stopped reading it are then all answered, in order."""
    count = _input_words(bench)
    paused = bench.stat("server_output_paused")
    client = _client("backlog", bench.port, 60_000, count, stdin=True)
    try:
        assert wait_for(lambda: bench.stat("server_output_paused") > paused, 30.0)
    finally:
        out, _ = client.communicate("\n", timeout=120)
    assert out.split() == ["60000", "1"], out


# -- params --


def test_idle_timeout_from_the_profile_is_validated(tmp_path: Path) -> None:
    assert ModbusParams().idle_timeout_s == 60.0
    profile = load_profile(_profile(tmp_path, idle_timeout_s=7.5))
    assert profile.endpoints.modbus.idle_timeout_s == 7.5
    with pytest.raises(ConfigError, match="shorter than incomplete_frame_timeout_s") as caught:
        load_profile(_profile(tmp_path, idle_timeout_s=2.0))  # below the default 5 s
    assert "endpoints.modbus" in str(caught.value)
    assert ModbusParams(idle_timeout_s=None).idle_timeout_s is None  # never (eviction still)
    assert ModbusParams(idle_timeout_s=2.0, incomplete_frame_timeout_s=1.0).idle_timeout_s == 2.0
    for bad, message in (
        (0, "greater than 0"),
        (-1.0, "greater than 0"),
        ("soon", "valid number"),
        (1e6, "less than or equal to 86400"),
    ):
        with pytest.raises(ValidationError, match=message):
            ModbusParams(idle_timeout_s=bad)
