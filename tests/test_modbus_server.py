"""The gateway's Modbus endpoint end to end, over real sockets and a pty, on loopback only.

A running gateway (realtime, external controller, steady at 6,500 rpm) serves Modbus TCP
from its server process. Covered: a third-party master (``mbpoll``, libmodbus) reading
floats and writing commands; a corpus of hostile byte streams on raw sockets, each with
the exact answer (or silence, or the close) the Modbus TCP guides prescribe and the
rejected counter it must raise, while another client keeps being served; a seeded fuzz
of request PDUs; concurrent pymodbus clients; atomic multi-register writes; the
allow-list and the connection limit (the oldest unused connection is closed for a new
client; a newcomer is refused only when every connection is mid-exchange); Modbus RTU on a
pty pair; and a port already in use. Load (floods, idle clients, clients that never read)
is in ``test_modbus_load.py``.

Refusals reach the endpoint's counters aggregated (at most every REJECTION_SYNC_S), so a
check that nothing was refused waits that long first.

Register addresses are looked up by channel name in the register map, never hard-coded.
"""

from __future__ import annotations

import contextlib
import itertools
import math
import os
import random
import re
import select
import shutil
import socket
import struct
import subprocess
import threading
import time
import tty
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from ipaddress import ip_network
from typing import Any

import pytest
from pymodbus.client import ModbusTcpClient

from hilgw.endpoints.faults import BusFault
from hilgw.endpoints.modbus.endpoint import REJECTION_SYNC_S, ModbusEndpoint
from hilgw.endpoints.modbus.framing import crc16_modbus, encode_rtu
from hilgw.endpoints.modbus.params import RtuParams
from hilgw.endpoints.modbus.register_map import RegisterEntry
from hilgw.errors import EndpointError
from hilgw.launch import build_gateway
from hilgw.runtime.gateway import Gateway

HOST = "127.0.0.1"
DEVICE_ID = 1
SPEED = "n_fr_pickup_1_rpm"
PICKUPS = ("n_fr_pickup_1_rpm", "n_fr_pickup_2_rpm", "n_fr_pickup_3_rpm")
START_TIMEOUT_S = 30.0
STALE_TIMEOUT_S = 0.5  # incomplete_frame_timeout_s of the shared gateway
SPEED_TOLERANCE_RPM = 10.0  # one count of the pickup's resolution
CHANNELS = itertools.count()
TRANSACTIONS = itertools.count(0x2000)
MBPOLL = shutil.which("mbpoll")


# -- gateways --


@dataclass
class Running:
    """A gateway running in a background thread, with its Modbus endpoint."""

    gateway: Gateway
    modbus: ModbusEndpoint
    received: list[dict[str, float]] = field(default_factory=list)
    error: BaseException | None = None
    thread: threading.Thread | None = None

    @property
    def port(self) -> int:
        return self.modbus.port

    def entry(self, name: str) -> RegisterEntry:
        return next(e for e in self.modbus.register_map.entries if e.channel.name == name)

    def reading(self, name: str) -> float:
        return float(self.gateway.acquisition.scp.reading(name)[0])

    def rejected(self, reason: str | None = None) -> int:
        return self.modbus.counters["rejected" if reason is None else f"rejected_{reason}"]

    def _run(self) -> None:
        try:
            self.gateway.run()
        except BaseException as exc:  # reported by start()
            self.error = exc

    def start(self) -> None:
        commands = self.gateway.commands
        receive = commands.receive

        def recording(values: dict[str, float], t_s: float) -> None:
            self.received.append(dict(values))
            receive(values, t_s)

        commands.receive = recording  # type: ignore[method-assign]
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()
        deadline = time.monotonic() + START_TIMEOUT_S
        while not (self.modbus.running and math.isfinite(self.reading(SPEED))):
            if not self.thread.is_alive():
                raise AssertionError(f"the gateway stopped while starting: {self.error!r}")
            if time.monotonic() > deadline:
                raise AssertionError(f"the Modbus endpoint did not start in {START_TIMEOUT_S} s")
            time.sleep(0.01)
        # the reading is finite from the cycle's sampling on; the image has it once that
        # cycle published: wait for the next cycle boundary
        assert self.gateway.run_on_cycle(lambda: None, 10.0)
        assert self.port > 0

    def stop(self) -> None:
        self.gateway.stop_event.set()
        if self.thread is not None:
            self.thread.join(10.0)
            assert not self.thread.is_alive(), "the gateway thread did not stop"
        assert self.modbus.process is None, "the Modbus server process was left behind"
        assert self.error is None, f"the gateway failed: {self.error!r}"


def _build(modbus_port: int = 0, **updates: Any) -> tuple[Gateway, ModbusEndpoint]:
    """A gateway steady at 6,500 rpm, its Modbus params changed by ``updates``."""
    gateway = build_gateway(
        None,
        controller="external",
        time_mode="realtime",
        can_interface="virtual",
        can_channel=f"mb-{os.getpid()}-{next(CHANNELS)}",
        socketcand_port=0,
        modbus_port=modbus_port,
        zenoh_listen="off",
        start_speed_rpm=6500,
        start_power_kw=12000,
        opcua_port=-1,
    )
    modbus = next(e for e in gateway.endpoints if isinstance(e, ModbusEndpoint))
    if updates:
        params = gateway.artifacts.modbus.params.model_copy(update=updates)
        gateway.artifacts.modbus.params = params
        modbus.register_map.params = params
    return gateway, modbus


@contextlib.contextmanager
def _running(**updates: Any) -> Iterator[Running]:
    running = Running(*_build(**updates))
    try:
        running.start()
        yield running
    finally:
        running.stop()


@pytest.fixture(scope="module")
def gw() -> Iterator[Running]:
    """The shared gateway: reads and refused requests only, nothing it accepts."""
    with _running(incomplete_frame_timeout_s=STALE_TIMEOUT_S) as running:
        yield running


@pytest.fixture(scope="module")
def writer() -> Iterator[Running]:
    """A gateway that accepts command writes (kept apart from the shared one)."""
    with _running() as running:
        yield running


@pytest.fixture()
def fresh() -> Iterator[Callable[..., Running]]:
    """Gateways with their own Modbus params, stopped at the end of the test."""
    with contextlib.ExitStack() as stack:
        yield lambda **updates: stack.enter_context(_running(**updates))


def _wait_for(condition: Callable[[], bool], timeout_s: float = 2.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            return False
        time.sleep(0.005)
    return True


# -- Modbus TCP on raw sockets --


def _mbap(
    transaction_id: int,
    unit_id: int,
    pdu: bytes,
    *,
    protocol_id: int = 0,
    length: int | None = None,
) -> bytes:
    size = len(pdu) + 1 if length is None else length
    return struct.pack(">HHHB", transaction_id, protocol_id, size, unit_id) + pdu


def _read_pdu(function: int, address: int, count: int) -> bytes:
    return struct.pack(">BHH", function, address, count)


def _exception(transaction_id: int, unit_id: int, function: int, code: int) -> bytes:
    return _mbap(transaction_id, unit_id, bytes((function | 0x80, code)))


def _float(words: bytes) -> float:
    """A float32 from two big-endian registers, high word first (ABCD)."""
    value: float = struct.unpack(">f", words)[0]
    return value


def _float_words(value: float) -> list[int]:
    return list(struct.unpack(">HH", struct.pack(">f", value)))


def _connect(port: int, timeout_s: float = 3.0) -> socket.socket:
    sock = socket.create_connection((HOST, port), timeout=timeout_s)
    sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    return sock


def _recv_exact(sock: socket.socket, n: int) -> bytes:
    data = b""
    while len(data) < n:
        chunk = sock.recv(n - len(data))
        if not chunk:
            raise AssertionError(f"connection closed after {data.hex(' ')!r}, wanted {n} bytes")
        data += chunk
    return data


def _recv_frame(sock: socket.socket) -> bytes:
    """One whole MBAP frame (header and PDU)."""
    header = _recv_exact(sock, 7)
    (length,) = struct.unpack_from(">H", header, 4)
    assert 2 <= length <= 254, f"bad MBAP length in the answer {header.hex(' ')}"
    return header + _recv_exact(sock, length - 1)


def _recv_silence(sock: socket.socket, wait_s: float) -> bytes:
    """Whatever arrives within ``wait_s`` (b'' for silence); fails if the peer closes."""
    sock.settimeout(wait_s)
    try:
        data = sock.recv(4096)
    except TimeoutError:
        return b""
    finally:
        sock.settimeout(3.0)
    if not data:
        raise AssertionError("the server closed a connection it should keep open")
    return data


def _recv_until_closed(sock: socket.socket, timeout_s: float) -> bytes:
    """Everything until the server closes the connection cleanly (FIN, not RST)."""
    deadline = time.monotonic() + timeout_s
    data = b""
    while True:
        left = deadline - time.monotonic()
        if left <= 0:
            raise AssertionError(f"the server did not close the connection; got {data.hex(' ')}")
        sock.settimeout(left)
        try:
            chunk = sock.recv(4096)
        except TimeoutError:
            continue
        except ConnectionResetError as exc:
            raise AssertionError("the server reset the connection instead of closing it") from exc
        if not chunk:
            return data
        data += chunk


def _assert_near(value: float, before: float, after: float) -> None:
    """``value`` is the reading sampled between two readings of the gateway."""
    low, high = min(before, after), max(before, after)
    assert low - SPEED_TOLERANCE_RPM <= value <= high + SPEED_TOLERANCE_RPM, (value, before, after)


def _check_read_answer(
    gw: Running, frame: bytes, transaction_id: int, unit_id: int, before: float
) -> None:
    """``frame`` answers a read of SPEED (2 input registers) sent after the gateway's
    reading was ``before``, and shows its value."""
    assert frame[:7] == struct.pack(">HHHB", transaction_id, 0, 7, unit_id), frame.hex(" ")
    assert frame[7:9] == b"\x04\x04", frame.hex(" ")
    _assert_near(_float(frame[9:13]), before, gw.reading(SPEED))


def _valid_read(gw: Running, sock: socket.socket, transaction_id: int = 0x4242) -> None:
    """A read of SPEED on ``sock`` is answered correctly."""
    before = gw.reading(SPEED)
    sock.sendall(_mbap(transaction_id, DEVICE_ID, _read_pdu(0x04, gw.entry(SPEED).address, 2)))
    _check_read_answer(gw, _recv_frame(sock), transaction_id, DEVICE_ID, before)


@dataclass(frozen=True)
class ReadAnswer:
    """An expected answer: the read of SPEED with this transaction and unit id."""

    transaction_id: int
    unit_id: int = DEVICE_ID


Answer = bytes | ReadAnswer


@dataclass(frozen=True)
class Hostile:
    """One entry of the corpus: what is sent, and how the server must take it.

    ``outcome``: ``answers`` (exactly ``answers``, then the connection stays open),
    ``silent`` (no answer; a valid request afterwards on the same connection is
    answered), ``closed`` (``answers`` and then a clean close, no sooner than
    ``min_close_s`` and within ``close_s``).
    ``reason``: the ``rejected_<reason>`` counter it raises (None: no rejection).
    """

    name: str
    data: Callable[[dict[str, int]], bytes]
    outcome: str
    reason: str | None
    answers: tuple[Answer, ...] = ()
    close_s: float = 2.0
    min_close_s: float = 0.0


def _garbage(seed: int, size: int) -> bytes:
    blob = random.Random(seed).randbytes(size)
    (length,) = struct.unpack_from(">H", blob, 4)
    assert not 2 <= length <= 254, "corpus precondition: the garbage has an impossible length"
    return blob


def _unknown(function: int, data: bytes = b"") -> Hostile:
    tid = 0x1000 + function
    return Hostile(
        f"unknown_function_{function:02x}",
        lambda a: _mbap(tid, DEVICE_ID, bytes((function,)) + data),
        "answers",
        "illegal_function",
        (_exception(tid, DEVICE_ID, function, 0x01),),
    )


def _refused(
    name: str, function: int, pdu: Callable[[dict[str, int]], bytes], code: int, reason: str
) -> Hostile:
    """A well-framed request (``pdu`` starts with ``function``) answered with ``code``."""
    tid = next(TRANSACTIONS)

    def data(a: dict[str, int]) -> bytes:
        request = pdu(a)
        assert request[0] == function
        return _mbap(tid, DEVICE_ID, request)

    return Hostile(name, data, "answers", reason, (_exception(tid, DEVICE_ID, function, code),))


def _read_speed(transaction_id: int, unit_id: int = DEVICE_ID) -> Callable[[dict[str, int]], bytes]:
    return lambda a: _mbap(transaction_id, unit_id, _read_pdu(0x04, a[SPEED], 2))


CORPUS = [
    _unknown(0x07),
    _unknown(0x08, b"\x00\x00\x12\x34"),
    _unknown(0x11),
    _unknown(0x14, b"\x07\x06\x00\x01\x00\x00\x00\x02"),
    _unknown(0x41, b"\x01\x02\x03"),
    _unknown(0x7F),
    Hostile(
        "unknown_mei_type",
        lambda a: _mbap(0x3001, DEVICE_ID, b"\x2b\x0d\x01\x00"),
        "answers",
        "illegal_function",
        (_exception(0x3001, DEVICE_ID, 0x2B, 0x01),),
    ),
    _refused(
        "read_input_quantity_0", 0x04, lambda a: _read_pdu(0x04, a[SPEED], 0), 3, "illegal_value"
    ),
    _refused(
        "read_input_quantity_126",
        0x04,
        lambda a: _read_pdu(0x04, a[SPEED], 126),
        3,
        "illegal_value",
    ),
    _refused("read_holding_quantity_0", 0x03, lambda a: _read_pdu(0x03, 0, 0), 3, "illegal_value"),
    _refused(
        "read_coils_quantity_2001", 0x01, lambda a: _read_pdu(0x01, 0, 2001), 3, "illegal_value"
    ),
    _refused("truncated_read", 0x04, lambda a: b"\x04\x00\x01", 3, "illegal_value"),
    _refused("function_code_only", 0x03, lambda a: b"\x03", 3, "illegal_value"),
    _refused(
        "overlong_read", 0x04, lambda a: _read_pdu(0x04, a[SPEED], 2) + b"\x00", 3, "illegal_value"
    ),
    _refused("truncated_write_multiple", 0x10, lambda a: b"\x10\x00\x00\x00", 3, "illegal_value"),
    _refused(
        "write_multiple_byte_count_mismatch",
        0x10,
        lambda a: struct.pack(">BHHB2H", 0x10, a["speed_setpoint_rpm"], 1, 4, 0, 0),
        3,
        "illegal_value",
    ),
    _refused(
        "write_multiple_data_short",
        0x10,
        lambda a: struct.pack(">BHHBH", 0x10, a["speed_setpoint_rpm"], 2, 4, 0),
        3,
        "illegal_value",
    ),
    _refused(
        "write_multiple_quantity_124",
        0x10,
        lambda a: struct.pack(">BHHB", 0x10, 0, 124, 248),  # 248 bytes would not fit an ADU
        3,
        "illegal_value",
    ),
    _refused(
        "write_multiple_beyond_the_map",
        0x10,
        lambda a: struct.pack(">BHHB", 0x10, 0, 123, 246) + bytes(246),
        2,
        "illegal_address",
    ),
    _refused(
        "write_half_a_float",
        0x06,
        lambda a: struct.pack(">BHH", 0x06, a["speed_setpoint_rpm"], 0x45BB),
        2,
        "illegal_address",
    ),
    _refused(
        "read_unmapped_input_register",
        0x04,
        lambda a: _read_pdu(0x04, a["end"], 2),
        2,
        "illegal_address",
    ),
    _refused("read_past_65535", 0x04, lambda a: _read_pdu(0x04, 0xFFFF, 2), 2, "illegal_address"),
    Hostile(
        "protocol_id_1",
        lambda a: _mbap(0x3101, DEVICE_ID, _read_pdu(0x04, a[SPEED], 2), protocol_id=1),
        "silent",
        "bad_protocol_id",
    ),
    Hostile(
        "protocol_id_ffff",
        lambda a: _mbap(0x3102, DEVICE_ID, _read_pdu(0x04, a[SPEED], 2), protocol_id=0xFFFF),
        "silent",
        "bad_protocol_id",
    ),
    Hostile(
        "mbap_length_0",
        lambda a: _mbap(0x3201, DEVICE_ID, b"", length=0),
        "closed",
        "bad_mbap_length",
    ),
    Hostile(
        "mbap_length_1",
        lambda a: _mbap(0x3202, DEVICE_ID, b"", length=1),
        "closed",
        "bad_mbap_length",
    ),
    Hostile(
        "mbap_length_255",
        lambda a: _mbap(0x3203, DEVICE_ID, bytes(254), length=255),
        "closed",
        "bad_mbap_length",
    ),
    Hostile(
        "mbap_length_ffff",
        lambda a: _mbap(0x3204, DEVICE_ID, b"\x04", length=0xFFFF),
        "closed",
        "bad_mbap_length",
    ),
    Hostile(
        "valid_read_then_bad_length",
        lambda a: _read_speed(0x3205)(a) + _mbap(0x3206, DEVICE_ID, b"", length=0),
        "closed",
        "bad_mbap_length",
        (ReadAnswer(0x3205),),
    ),
    Hostile(
        "partial_header_then_silence",
        lambda a: b"\x00\x01\x00",
        "closed",
        "incomplete_frame",
        close_s=STALE_TIMEOUT_S + 2.0,
        min_close_s=STALE_TIMEOUT_S,
    ),
    Hostile(
        "partial_pdu_then_silence",
        lambda a: _read_speed(0x3301)(a)[:9],
        "closed",
        "incomplete_frame",
        close_s=STALE_TIMEOUT_S + 2.0,
        min_close_s=STALE_TIMEOUT_S,
    ),
    *(
        Hostile(
            f"garbage_{seed}", lambda a, s=seed, n=size: _garbage(s, n), "closed", "bad_mbap_length"
        )
        for seed, size in ((1, 7), (2, 64), (3, 1500))
    ),
    Hostile(
        "two_pipelined_reads",
        lambda a: _read_speed(0x3401)(a) + _read_speed(0x3402)(a),
        "answers",
        None,
        (ReadAnswer(0x3401), ReadAnswer(0x3402)),
    ),
    Hostile(
        "pipelined_read_unknown_read",
        lambda a: (
            _read_speed(0x3501)(a) + _mbap(0x3502, DEVICE_ID, b"\x07") + _read_speed(0x3503)(a)
        ),
        "answers",
        "illegal_function",
        (ReadAnswer(0x3501), _exception(0x3502, DEVICE_ID, 0x07, 0x01), ReadAnswer(0x3503)),
    ),
    Hostile(
        "bad_protocol_id_between_reads",
        lambda a: (
            _read_speed(0x3601)(a)
            + _mbap(0x3602, DEVICE_ID, _read_pdu(0x04, a[SPEED], 2), protocol_id=7)
            + _read_speed(0x3603)(a)
        ),
        "answers",
        "bad_protocol_id",
        (ReadAnswer(0x3601), ReadAnswer(0x3603)),
    ),
    *(
        Hostile(
            f"unit_id_{unit}",
            _read_speed(0x3700 + unit, unit),
            "answers",
            "unknown_unit",
            (_exception(0x3700 + unit, unit, 0x04, 0x0B),),
        )
        for unit in (2, 100, 247, 254)
    ),
    *(
        Hostile(
            f"unit_id_{unit}_is_this_device",
            _read_speed(0x3800 + unit, unit),
            "answers",
            None,
            (ReadAnswer(0x3800 + unit, unit),),
        )
        for unit in (0, 255)
    ),
]


def _addresses(gw: Running) -> dict[str, int]:
    entries = gw.modbus.register_map.entries
    addresses = {e.channel.name: e.address for e in entries}
    inputs = gw.modbus.register_map.table("input_register")
    addresses["end"] = max(e.address + e.words for e in inputs)  # the first unmapped one
    return addresses


@pytest.mark.parametrize("case", CORPUS, ids=[c.name for c in CORPUS])
def test_hostile_input_is_answered_as_the_spec_says(gw: Running, case: Hostile) -> None:
    rejected, by_reason = gw.rejected(), gw.rejected(case.reason)
    with _connect(gw.port) as other, _connect(gw.port) as hostile:
        _valid_read(gw, other, 1)  # the bystander is connected and served
        before = gw.reading(SPEED)
        hostile.sendall(case.data(_addresses(gw)))
        sent = time.monotonic()
        if case.outcome == "closed":
            got = _recv_until_closed(hostile, case.close_s)
            assert time.monotonic() - sent >= case.min_close_s, "closed too early"
            frames = []
            while got:
                (length,) = struct.unpack_from(">H", got, 4)
                frames.append(got[: 6 + length])
                got = got[6 + length :]
        else:
            frames = [_recv_frame(hostile) for _ in case.answers]
        assert len(frames) == len(case.answers), [f.hex(" ") for f in frames]
        for frame, expected in zip(frames, case.answers, strict=True):
            if isinstance(expected, ReadAnswer):
                _check_read_answer(gw, frame, expected.transaction_id, expected.unit_id, before)
            else:
                assert frame.hex(" ") == expected.hex(" ")
        if case.outcome == "answers":
            assert _recv_silence(hostile, 0.2) == b"", "more answers than requests"
            _valid_read(gw, hostile, 2)
        elif case.outcome == "silent":
            assert _recv_silence(hostile, 0.3) == b"", "a frame that is not Modbus was answered"
            _valid_read(gw, hostile, 3)
        _valid_read(gw, other, 4)  # meanwhile, the bystander is still served
    if case.reason is None:
        time.sleep(REJECTION_SYNC_S + 0.05)  # refusals are counted aggregated
        assert gw.rejected() == rejected, dict(gw.modbus.counters)
    else:
        assert _wait_for(lambda: gw.rejected(case.reason) > by_reason), dict(gw.modbus.counters)
        assert gw.rejected() > rejected


def test_idle_connection_is_not_closed_by_the_stale_frame_timeout(gw: Running) -> None:
    with _connect(gw.port) as sock:
        _valid_read(gw, sock)
        assert _recv_silence(sock, 3 * STALE_TIMEOUT_S + 0.5) == b""
        _valid_read(gw, sock)


def test_stream_split_across_frames_is_not_taken_for_a_stale_frame(gw: Running) -> None:
    """Every segment completes one frame and starts the next: the buffer is never empty for
    3 x the stale-frame timeout, yet no partial frame is held longer than 0.1 s."""
    rejected = gw.rejected("incomplete_frame")
    frames = [_read_speed(0x5200 + k)(_addresses(gw)) for k in range(16)]
    half = len(frames[0]) // 2
    with _connect(gw.port) as sock:
        sock.sendall(frames[0][:half])
        for k in range(1, len(frames)):
            time.sleep(0.1)
            before = gw.reading(SPEED)
            sock.sendall(frames[k - 1][half:] + frames[k][:half])
            _check_read_answer(gw, _recv_frame(sock), 0x5200 + k - 1, DEVICE_ID, before)
        before = gw.reading(SPEED)
        sock.sendall(frames[-1][half:])
        _check_read_answer(gw, _recv_frame(sock), 0x5200 + len(frames) - 1, DEVICE_ID, before)
    assert gw.rejected("incomplete_frame") == rejected


def test_request_then_half_close_is_answered(gw: Running) -> None:
    with _connect(gw.port) as sock:
        before = gw.reading(SPEED)
        sock.sendall(_read_speed(0x5301)(_addresses(gw)))
        sock.shutdown(socket.SHUT_WR)
        answer = _recv_until_closed(sock, 2.0)
        _check_read_answer(gw, answer, 0x5301, DEVICE_ID, before)


def test_request_split_into_single_bytes_is_answered(gw: Running) -> None:
    request = _read_speed(0x5151)(_addresses(gw))
    with _connect(gw.port) as sock:
        before = gw.reading(SPEED)
        for byte in request:
            sock.sendall(bytes((byte,)))
            time.sleep(0.005)
        _check_read_answer(gw, _recv_frame(sock), 0x5151, DEVICE_ID, before)


def test_fuzzed_requests_get_one_answer_each(gw: Running) -> None:
    """Seeded random PDUs (reads and unknown functions, never a write) in one stream."""
    rng = random.Random(20240611)
    writes = {0x05, 0x06, 0x0F, 0x10, 0x17}
    end = _addresses(gw)["end"]
    requests: list[tuple[int, int]] = []
    stream = bytearray()
    for k in range(300):
        if rng.random() < 0.6:
            function = rng.choice((0x01, 0x02, 0x03, 0x04, 0x2B))
            if function == 0x2B:
                pdu = bytes((0x2B, 0x0E, rng.randint(0, 5), rng.randint(0, 8)))
            else:
                address = rng.randint(0, end + 4)
                pdu = _read_pdu(function, address, rng.randint(0, 130))
            if rng.random() < 0.1:
                pdu = pdu[: rng.randint(1, len(pdu))] + rng.randbytes(rng.randint(0, 3))
        else:
            function = rng.choice([f for f in range(1, 0x80) if f not in writes])
            pdu = bytes((function,)) + rng.randbytes(rng.randint(0, 12))
        tid = 0x6000 + k
        requests.append((tid, function))
        stream += _mbap(tid, DEVICE_ID, pdu)
    requests_before = gw.modbus.server_stats()["requests"]
    rejected = gw.rejected()
    exceptions = 0
    with _connect(gw.port, timeout_s=5.0) as sock:
        offset = 0
        while offset < len(stream):  # random segments: frames split and merged
            size = rng.randint(1, 300)
            sock.sendall(stream[offset : offset + size])
            offset += size
        for tid, function in requests:
            frame = _recv_frame(sock)
            assert frame[:4] == struct.pack(">HH", tid, 0), (tid, frame.hex(" "))
            assert frame[6] == DEVICE_ID
            pdu = frame[7:]
            if pdu[0] == function | 0x80:
                exceptions += 1
                assert len(pdu) == 2 and pdu[1] in (0x01, 0x02, 0x03), (tid, pdu.hex(" "))
            else:
                assert pdu[0] == function, (tid, pdu.hex(" "))
                if function != 0x2B:
                    assert pdu[1] == len(pdu) - 2, (tid, pdu.hex(" "))
        assert _recv_silence(sock, 0.2) == b""
    assert gw.modbus.server_stats()["requests"] - requests_before == len(requests)
    assert _wait_for(lambda: gw.rejected() - rejected == exceptions), (exceptions, rejected)


# -- mbpoll (libmodbus) --


def _mbpoll(*args: str) -> subprocess.CompletedProcess[str]:
    if MBPOLL is None:
        pytest.fail(
            "mbpoll is not installed (Debian package mbpoll): the third-party test needs it"
        )
    return subprocess.run(
        [MBPOLL, "-m", "tcp", "-a", str(DEVICE_ID), "-0", "-1", "-o", "2", *args],
        capture_output=True,
        text=True,
        timeout=15,
        check=False,
    )


def _mbpoll_values(output: str) -> dict[int, float]:
    return {int(m[1]): float(m[2]) for m in re.finditer(r"^\[(\d+)\]:\s+(\S+)", output, re.M)}


def test_mbpoll_reads_float_input_registers(gw: Running) -> None:
    first = gw.entry(SPEED)
    second = next(
        e
        for e in gw.modbus.register_map.table("input_register")
        if e.address == first.address + first.words
    )
    assert first.data_type == second.data_type == "float32"
    assert gw.modbus.register_map.params.word_order == "big"
    expected = [gw.reading(first.channel.name), gw.reading(second.channel.name)]
    result = _mbpoll(
        "-t", "3:float", "-B", "-r", str(first.address), "-c", "2", "-p", str(gw.port), HOST
    )
    assert result.returncode == 0, result.stdout + result.stderr
    values = _mbpoll_values(result.stdout)
    assert sorted(values) == [first.address, second.address], result.stdout
    after = [gw.reading(first.channel.name), gw.reading(second.channel.name)]
    for entry, before, now in zip((first, second), expected, after, strict=True):
        _assert_near(values[entry.address], before, now)
        assert 6000 < values[entry.address] < 7000


MBPOLL_WRITES = [
    ("speed_setpoint_rpm", "4:float", 6000.0),
    ("speed_setpoint_rpm", "4:float", 8000.0),
    ("loading_mode", "4", 2.0),
    ("start", "0", 1.0),
]


@pytest.mark.parametrize(("name", "table", "value"), MBPOLL_WRITES)
def test_mbpoll_writes_a_command(writer: Running, name: str, table: str, value: float) -> None:
    entry = writer.entry(name)
    commands = writer.gateway.commands
    text = f"{value:g}"
    result = _mbpoll(
        "-t", table, "-B", "-r", str(entry.address), "-p", str(writer.port), HOST, text
    )
    assert result.returncode == 0, result.stdout + result.stderr
    assert "Written 1 references" in result.stdout, result.stdout
    assert _wait_for(lambda: commands.pending.get(name, commands.values[name]) == value, 1.0), (
        commands.values[name],
        commands.pending,
    )


MBPOLL_REFUSED = [
    ("speed_setpoint_rpm", "4:float", 9000.0),
    ("speed_setpoint_rpm", "4:float", -1.0),
    ("loading_mode", "4", 9.0),
    ("heartbeat", "4", 256.0),
]


@pytest.mark.parametrize(("name", "table", "value"), MBPOLL_REFUSED)
def test_mbpoll_out_of_range_write_is_refused(
    writer: Running, name: str, table: str, value: float
) -> None:
    entry = writer.entry(name)
    commands = writer.gateway.commands
    before = commands.pending.get(name, commands.values[name])
    rejected, received = writer.rejected("illegal_value"), len(writer.received)
    args = ["-t", table, "-B", "-r", str(entry.address), "-p", str(writer.port), HOST]
    result = _mbpoll(*args, *(["--"] if value < 0 else []), f"{value:g}")
    assert result.returncode != 0, result.stdout
    assert "Illegal data value" in result.stderr, result.stdout + result.stderr
    assert _wait_for(lambda: writer.rejected("illegal_value") > rejected, 1.0)
    assert commands.pending.get(name, commands.values[name]) == before
    assert len(writer.received) == received
    kind = "4:float" if entry.words == 2 else "4"
    readback = _mbpoll("-t", kind, "-B", "-r", str(entry.address), "-p", str(writer.port), HOST)
    assert readback.returncode == 0, readback.stderr
    assert _mbpoll_values(readback.stdout)[entry.address] == pytest.approx(before)


# -- concurrent clients --


def test_concurrent_pymodbus_clients_read_consistent_floats(gw: Running) -> None:
    entries = [gw.entry(name) for name in PICKUPS]
    first = entries[0].address
    assert [e.address - first for e in entries] == [0, 2, 4]
    count, reads, deadline = 10, 200, time.monotonic() + 30.0
    errors: list[str] = []
    values: list[float] = []
    requests_before = gw.modbus.server_stats()["requests"]

    def client_thread(k: int) -> None:
        client = ModbusTcpClient(HOST, port=gw.port, timeout=3, retries=0)
        try:
            if not client.connect():
                errors.append(f"client {k} could not connect")
                return
            for _ in range(reads):
                if time.monotonic() > deadline:
                    errors.append(f"client {k} ran out of time")
                    return
                response = client.read_input_registers(first, count=count, device_id=DEVICE_ID)
                if response.isError() or len(response.registers) != count:
                    errors.append(f"client {k}: {response}")
                    return
                raw = struct.pack(f">{count}H", *response.registers)
                for offset in (0, 4, 8):
                    values.append(_float(raw[offset : offset + 4]))
        except Exception as exc:
            errors.append(f"client {k}: {exc!r}")
        finally:
            client.close()

    threads = [threading.Thread(target=client_thread, args=(k,)) for k in range(4)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(40.0)
    assert not any(t.is_alive() for t in threads)
    assert errors == []
    assert len(values) == 4 * reads * 3
    bad = [v for v in values if not (math.isfinite(v) and 0.0 <= v <= 20000.0)]
    assert bad == []
    assert gw.modbus.server_stats()["requests"] - requests_before >= 4 * reads


# -- atomic multi-register writes --


def _block(writer: Running, first: str, last: str) -> list[RegisterEntry]:
    holding = sorted(writer.modbus.register_map.table("holding_register"), key=lambda e: e.address)
    start = next(k for k, e in enumerate(holding) if e.channel.name == first)
    stop = next(k for k, e in enumerate(holding) if e.channel.name == last)
    block = holding[start : stop + 1]
    for left, right in itertools.pairwise(block):
        assert left.address + left.words == right.address, "the block must be contiguous"
    return block


def _words(block: list[RegisterEntry], values: dict[str, float]) -> list[int]:
    words: list[int] = []
    for entry in block:
        value = values[entry.channel.name]
        if entry.data_type == "float32":
            words += _float_words(value)
        else:
            conv = entry.channel.conversion
            words.append(round((value - conv.offset) / conv.scale) & 0xFFFF)
    return words


def _write_registers(sock: socket.socket, tid: int, address: int, words: list[int]) -> bytes:
    pdu = struct.pack(f">BHHB{len(words)}H", 0x10, address, len(words), 2 * len(words), *words)
    sock.sendall(_mbap(tid, DEVICE_ID, pdu))
    return _recv_frame(sock)


def _read_holding(sock: socket.socket, address: int, count: int) -> bytes:
    sock.sendall(_mbap(0x7777, DEVICE_ID, _read_pdu(0x03, address, count)))
    frame = _recv_frame(sock)
    assert frame[7:9] == bytes((0x03, 2 * count)), frame.hex(" ")
    return frame[9:]


BLOCK_VALUES = {
    "heartbeat": 42.0,
    "governor_mode": 3.0,
    "a_diz_deg": 12.5,
    "n_t_setpoint_rpm": 9000.0,
    "power_setpoint_kw": 12000.0,
    "loading_mode": 1.0,
    "speed_setpoint_rpm": 6500.0,
}


def test_multi_register_write_lands_as_one_update(writer: Running) -> None:
    block = _block(writer, "heartbeat", "speed_setpoint_rpm")
    assert [e.channel.name for e in block] == list(BLOCK_VALUES)
    words = _words(block, BLOCK_VALUES)
    received, accepted = len(writer.received), writer.modbus.counters["accepted"]
    with _connect(writer.port) as sock:
        answer = _write_registers(sock, 0x0A0A, block[0].address, words)
        echo = struct.pack(">BHH", 0x10, block[0].address, len(words))
        assert answer == _mbap(0x0A0A, DEVICE_ID, echo)
        assert _read_holding(sock, block[0].address, len(words)) == struct.pack(
            f">{len(words)}H", *words
        )
    commands = writer.gateway.commands
    assert _wait_for(lambda: all(commands.values[k] == v for k, v in BLOCK_VALUES.items()), 1.0)
    new = writer.received[received:]
    assert new == [BLOCK_VALUES], new  # one update carrying every value of the write
    assert writer.modbus.counters["accepted"] == accepted + 1


OTHER_BLOCK_VALUES = {  # all in range, all different from BLOCK_VALUES
    "heartbeat": 43.0,
    "governor_mode": 2.0,
    "a_diz_deg": 13.5,
    "n_t_setpoint_rpm": 9001.0,
    "power_setpoint_kw": 12001.0,
    "loading_mode": 2.0,
    "speed_setpoint_rpm": 6501.0,
}


def test_multi_coil_write_lands_as_one_update(writer: Running) -> None:
    coils = sorted(writer.modbus.register_map.table("coil"), key=lambda e: e.address)
    for left, right in itertools.pairwise(coils):
        assert left.address + 1 == right.address, "the coils must be contiguous"
    bits = [1 if k % 2 == 0 else 0 for k in range(len(coils))]
    packed = sum(bit << k for k, bit in enumerate(bits)).to_bytes((len(bits) + 7) // 8, "little")
    expected = {e.channel.name: float(bit) for e, bit in zip(coils, bits, strict=True)}
    received = len(writer.received)
    request = struct.pack(">BHHB", 0x0F, coils[0].address, len(coils), len(packed)) + packed
    with _connect(writer.port) as sock:
        sock.sendall(_mbap(0x0C0C, DEVICE_ID, request))
        echo = struct.pack(">BHH", 0x0F, coils[0].address, len(coils))
        assert _recv_frame(sock) == _mbap(0x0C0C, DEVICE_ID, echo)
        sock.sendall(_mbap(0x0C0D, DEVICE_ID, _read_pdu(0x01, coils[0].address, len(coils))))
        assert _recv_frame(sock) == _mbap(0x0C0D, DEVICE_ID, bytes((0x01, len(packed))) + packed)
    commands = writer.gateway.commands
    assert _wait_for(lambda: all(commands.values[k] == v for k, v in expected.items()), 1.0)
    assert writer.received[received:] == [expected]


BAD_BLOCKS = [
    ("speed_setpoint_rpm", 9000.0),
    ("loading_mode", 7.0),
    ("heartbeat", 300.0),
    ("a_diz_deg", math.nan),
    ("n_t_setpoint_rpm", math.inf),
]


@pytest.mark.parametrize(("name", "bad"), BAD_BLOCKS)
def test_multi_register_write_with_one_bad_value_changes_nothing(
    writer: Running, name: str, bad: float
) -> None:
    block = _block(writer, "heartbeat", "speed_setpoint_rpm")
    values = OTHER_BLOCK_VALUES | {name: bad}
    words = _words(block, values)
    commands = writer.gateway.commands
    rejected, received = writer.rejected("illegal_value"), len(writer.received)
    with _connect(writer.port) as sock:
        before = _read_holding(sock, block[0].address, len(words))
        state = dict(commands.values)
        answer = _write_registers(sock, 0x0B0B, block[0].address, words)
        assert answer == _exception(0x0B0B, DEVICE_ID, 0x10, 0x03)
        assert _read_holding(sock, block[0].address, len(words)) == before
    assert _wait_for(lambda: writer.rejected("illegal_value") > rejected, 1.0)
    time.sleep(0.02)
    assert len(writer.received) == received
    assert commands.values == state


# -- who may connect --


def test_client_outside_the_allow_list_is_refused(fresh: Callable[..., Running]) -> None:
    running = fresh(allowed_clients=[ip_network("10.1.2.3/32")])
    for _ in range(2):
        with _connect(running.port) as sock:
            started = time.monotonic()  # sending nothing: unread bytes would turn FIN to RST
            assert _recv_until_closed(sock, 2.0) == b""
            assert time.monotonic() - started < 1.0
    assert _wait_for(lambda: running.rejected("refused_address") == 2)
    stats = running.modbus.server_stats()
    assert stats["refused_connections"] == 2
    assert stats["connections"] == 0
    assert stats["requests"] == 0


def test_new_client_beyond_the_limit_closes_the_oldest_unused_connection(
    fresh: Callable[..., Running],
) -> None:
    """Implementation Guide V1.0b §4.2.1: at ``max_connections`` a new client is served and
    the connection unused for longest is closed (cleanly) for it, not the newcomer."""
    running = fresh(max_connections=2)
    with _connect(running.port) as first, _connect(running.port) as second:
        _valid_read(running, first, 1)
        _valid_read(running, second, 2)
        _valid_read(running, first, 3)  # `second` is now the one unused for longest
        with _connect(running.port) as third:
            _valid_read(running, third, 4)
            assert _recv_until_closed(second, 2.0) == b""
            _valid_read(running, first, 5)
            _valid_read(running, third, 6)  # `first` is the oldest unused now
            with _connect(running.port) as fourth:
                _valid_read(running, fourth, 7)
                assert _recv_until_closed(first, 2.0) == b""
                _valid_read(running, third, 8)
    stats = running.modbus.server_stats()
    assert stats["connections_evicted"] == 2
    assert stats["connections"] == 4
    assert stats["refused_connections"] == 0
    assert running.rejected("refused_limit") == 0


def test_connection_beyond_the_limit_is_refused_while_every_one_is_in_an_exchange(
    fresh: Callable[..., Running],
) -> None:
    """A connection whose answer a delay fault holds back is in an exchange: it is not
    closed for a newcomer, the newcomer is refused (and counted) instead."""
    running = fresh(max_connections=1)
    modbus = running.modbus
    fault = BusFault("delay", frozenset({SPEED}), delay_s=1.5)
    assert running.gateway.run_on_cycle(lambda: modbus.inject_fault("slow", fault), 2.0)
    assert _wait_for(lambda: modbus.applied_fault_generation == modbus.fault_generation)
    try:
        with _connect(running.port) as first:
            before = running.reading(SPEED)
            first.sendall(_read_speed(0x0D01)(_addresses(running)))  # held for 1.5 s
            time.sleep(0.1)
            with _connect(running.port) as second:
                started = time.monotonic()
                assert _recv_until_closed(second, 1.0) == b""
                assert time.monotonic() - started < 1.0
            _check_read_answer(running, _recv_frame(first), 0x0D01, DEVICE_ID, before)
    finally:
        assert running.gateway.run_on_cycle(lambda: modbus.clear_fault("slow"), 2.0)
    assert _wait_for(lambda: running.rejected("refused_limit") == 1)
    assert modbus.server_stats()["connections_evicted"] == 0
    with _connect(running.port) as again:  # the exchange is over: a newcomer is served
        _valid_read(running, again, 9)


# -- Modbus RTU on a pty --


@dataclass
class RtuLine:
    running: Running
    master: int


@pytest.fixture(scope="module")
def rtu() -> Iterator[RtuLine]:
    master, slave = os.openpty()
    try:
        tty.setraw(master)
        tty.setraw(slave)
        params = RtuParams(port=os.ttyname(slave), baudrate=115200, parity="N")
        with _running(rtu=params) as running:
            yield RtuLine(running, master)
    finally:
        os.close(master)
        os.close(slave)


def _rtu_exchange(line: RtuLine, frame: bytes, expect: int, wait_s: float = 1.0) -> bytes:
    """Write ``frame`` to the line; read until ``expect`` bytes or ``wait_s`` of silence."""
    while select.select([line.master], [], [], 0.0)[0]:  # nothing stale on the line
        os.read(line.master, 1024)
    os.write(line.master, frame)
    data = b""
    deadline = time.monotonic() + wait_s
    while len(data) < expect or expect == 0:
        left = deadline - time.monotonic()
        if left <= 0 or not select.select([line.master], [], [], left)[0]:
            break
        data += os.read(line.master, 1024)
    return data


def _check_crc(frame: bytes) -> bytes:
    assert len(frame) >= 4, frame.hex(" ")
    assert struct.unpack("<H", frame[-2:])[0] == crc16_modbus(frame[:-2]), frame.hex(" ")
    return frame[:-2]


def test_rtu_read_input_registers(rtu: RtuLine) -> None:
    running = rtu.running
    entry = running.entry(SPEED)
    before = running.reading(SPEED)
    answer = _rtu_exchange(rtu, encode_rtu(DEVICE_ID, _read_pdu(0x04, entry.address, 2)), 9)
    body = _check_crc(answer)
    assert body[:3] == bytes((DEVICE_ID, 0x04, 0x04)), answer.hex(" ")
    _assert_near(_float(body[3:7]), before, running.reading(SPEED))


RTU_EXCEPTIONS = [
    ("unknown_function", b"\x07", 0x01, "illegal_function"),
    ("unknown_function_with_data", b"\x41\x00\x01", 0x01, "illegal_function"),
    ("quantity_0", b"\x04\x00\x00\x00\x00", 0x03, "illegal_value"),
    ("quantity_126", b"\x04\x00\x00\x00\x7e", 0x03, "illegal_value"),
]


@pytest.mark.parametrize(("name", "pdu", "code", "reason"), RTU_EXCEPTIONS)
def test_rtu_exception_response(
    rtu: RtuLine, name: str, pdu: bytes, code: int, reason: str
) -> None:
    running = rtu.running
    rejected = running.rejected(reason)
    answer = _rtu_exchange(rtu, encode_rtu(DEVICE_ID, pdu), 5)
    assert answer.hex(" ") == encode_rtu(DEVICE_ID, bytes((pdu[0] | 0x80, code))).hex(" ")
    assert _wait_for(lambda: running.rejected(reason) > rejected)


def _bad_crc(frame: bytes) -> bytes:
    return frame[:-1] + bytes((frame[-1] ^ 0x5A,))


RTU_SILENT = [
    ("other_address", lambda a: encode_rtu(DEVICE_ID + 1, _read_pdu(0x04, a, 2)), None),
    ("other_address_unknown_function", lambda a: encode_rtu(DEVICE_ID + 1, b"\x07"), None),
    ("bad_crc", lambda a: _bad_crc(encode_rtu(DEVICE_ID, _read_pdu(0x04, a, 2))), "bad_crc"),
    ("truncated_frame", lambda a: encode_rtu(DEVICE_ID, _read_pdu(0x04, a, 2))[:6], "bad_crc"),
    ("short_frame", lambda a: bytes((DEVICE_ID, 0x07)), "short_frame"),
]


@pytest.mark.parametrize(("name", "frame", "reason"), RTU_SILENT, ids=[c[0] for c in RTU_SILENT])
def test_rtu_frame_without_answer(
    rtu: RtuLine, name: str, frame: Callable[[int], bytes], reason: str | None
) -> None:
    running = rtu.running
    rejected, by_reason = running.rejected(), running.rejected(reason)
    address = running.entry(SPEED).address
    assert _rtu_exchange(rtu, frame(address), 0, wait_s=0.3) == b""
    if reason is None:
        time.sleep(REJECTION_SYNC_S + 0.05)
        assert running.rejected() == rejected
    else:
        assert _wait_for(lambda: running.rejected(reason) > by_reason)
    # the line still works afterwards
    answer = _rtu_exchange(rtu, encode_rtu(DEVICE_ID, _read_pdu(0x04, address, 2)), 9)
    assert _check_crc(answer)[:3] == bytes((DEVICE_ID, 0x04, 0x04))


def test_rtu_broadcast_write_is_executed_without_answer(rtu: RtuLine) -> None:
    running = rtu.running
    entry = running.entry("loading_mode")
    commands = running.gateway.commands
    frame = encode_rtu(0, struct.pack(">BHH", 0x06, entry.address, 3))
    assert _rtu_exchange(rtu, frame, 0, wait_s=0.3) == b""
    assert _wait_for(
        lambda: commands.pending.get("loading_mode", commands.values["loading_mode"]) == 3.0
    )
    answer = _rtu_exchange(rtu, encode_rtu(DEVICE_ID, _read_pdu(0x03, entry.address, 1)), 7)
    assert _check_crc(answer) == bytes((DEVICE_ID, 0x03, 0x02, 0x00, 0x03))


def test_rtu_and_tcp_serve_together(rtu: RtuLine) -> None:
    running = rtu.running
    with _connect(running.port) as sock:
        _valid_read(running, sock)
        answer = _rtu_exchange(
            rtu, encode_rtu(DEVICE_ID, _read_pdu(0x04, running.entry(SPEED).address, 2)), 9
        )
        assert _check_crc(answer)[:3] == bytes((DEVICE_ID, 0x04, 0x04))
        _valid_read(running, sock)


# -- start failure --


@pytest.mark.parametrize("occupant", ["gateway", "socket"])
def test_port_in_use_raises_endpoint_error(
    gw: Running, monkeypatch: pytest.MonkeyPatch, occupant: str
) -> None:
    with contextlib.ExitStack() as stack:
        if occupant == "gateway":
            port = gw.port
        else:
            listener = stack.enter_context(socket.socket())
            listener.bind((HOST, 0))
            listener.listen()
            port = listener.getsockname()[1]
        gateway, modbus = _build(modbus_port=port)
        started: list[subprocess.Popen[bytes]] = []
        popen = subprocess.Popen

        def recording(*args: Any, **kwargs: Any) -> subprocess.Popen[bytes]:
            process: subprocess.Popen[bytes] = popen(*args, **kwargs)
            started.append(process)
            return process

        monkeypatch.setattr(subprocess, "Popen", recording)
        t0 = time.monotonic()
        with pytest.raises(EndpointError, match=re.escape(f"{HOST}:{port}")):
            gateway.run(duration_s=2.0)
        assert time.monotonic() - t0 < 20.0
        assert not modbus.running
        assert modbus.process is None
        assert len(started) == 1
        assert started[0].poll() is not None, "the server process is still alive"
    with _connect(gw.port) as sock:  # the gateway holding the port is unharmed
        _valid_read(gw, sock)
