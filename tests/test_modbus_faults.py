"""Bus faults on the Modbus endpoint, end to end on loopback: a running gateway's server
process, raw sockets and a pymodbus client.

Covered: exception answers with the configured code on the target registers only (reads
and writes, nothing executed); a delayed answer that does not hold up another connection
and keeps the order of its own connection's answers; no answer at all on a connection
that stays usable; stale measurements frozen while the readings move; a probability
that follows the seed's draws exactly; clearing restores service; the faults the
endpoint refuses (ConfigError); the counters the endpoint reports.

Faults start and end on the gateway's cycle thread (``Gateway.call_soon``), as the
scenario injector does, and each test waits until the server process applied them.
"""

from __future__ import annotations

import itertools
import os
import random
import select
import socket
import struct
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

import pytest
from pymodbus.client import ModbusTcpClient
from pymodbus.exceptions import ModbusIOException

from hilgw.endpoints.faults import BusFault
from hilgw.endpoints.modbus.endpoint import ModbusEndpoint
from hilgw.endpoints.modbus.register_map import RegisterEntry
from hilgw.errors import ConfigError
from hilgw.launch import build_gateway
from hilgw.runtime.gateway import Gateway
from livegateway import Running, wait_for

HOST = "127.0.0.1"
DEVICE_ID = 1
TARGET = "t_inlet_air_1_c"  # an input register pair (float32)
OTHER = "t_inlet_air_2_c"  # one that is never a target here
FAST = "n_fr_fast_rpm"  # a measurement that moves every few cycles
COMMAND = "speed_setpoint_rpm"  # a holding register pair
APPLY_TIMEOUT_S = 2.0
TRANSACTIONS = itertools.count(0x3000)


@dataclass
class Bench:
    """The shared gateway and its Modbus endpoint."""

    gateway: Gateway
    modbus: ModbusEndpoint

    def entry(self, name: str) -> RegisterEntry:
        return next(e for e in self.modbus.register_map.entries if e.channel.name == name)

    def on_cycle(self, call: Callable[[], None]) -> None:
        """Run ``call`` on the cycle thread and wait for it."""
        assert self.gateway.run_on_cycle(call, APPLY_TIMEOUT_S), "the cycle did not run it"

    def _applied(self) -> None:
        modbus = self.modbus
        assert wait_for(
            lambda: modbus.applied_fault_generation == modbus.fault_generation, APPLY_TIMEOUT_S
        ), "the server process did not apply the fault set"

    def inject(self, fault_id: str, fault: BusFault) -> None:
        self.on_cycle(lambda: self.modbus.inject_fault(fault_id, fault))
        self._applied()

    def clear(self, fault_id: str) -> None:
        self.on_cycle(lambda: self.modbus.clear_fault(fault_id))
        self._applied()

    def stats(self, name: str) -> int:
        return self.modbus.stats().get(name, 0)


@pytest.fixture(scope="module")
def bench() -> Iterator[Bench]:
    gateway = build_gateway(
        None,
        controller="external",
        time_mode="realtime",
        can_interface="virtual",
        can_channel=f"mbfault-{os.getpid()}",
        socketcand_port=0,
        modbus_port=0,
        zenoh_listen="off",
        start_speed_rpm=6500,
        start_power_kw=12000,
        opcua_port=-1,
    )
    modbus = next(e for e in gateway.endpoints if isinstance(e, ModbusEndpoint))
    with Running(gateway):
        yield Bench(gateway, modbus)
    assert modbus.faults == {}, "a test left a fault active"


@pytest.fixture()
def faults(bench: Bench) -> Iterator[Callable[[str, BusFault], None]]:
    """Inject faults; every one is cleared at the end of the test, even a failed one."""
    injected: list[str] = []

    def inject(fault_id: str, fault: BusFault) -> None:
        injected.append(fault_id)
        bench.inject(fault_id, fault)

    yield inject
    for fault_id in injected:
        bench.clear(fault_id)


# -- raw Modbus TCP --


def _connect(port: int) -> socket.socket:
    sock = socket.create_connection((HOST, port), timeout=3.0)
    sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    return sock


def _request(function: int, address: int, count_or_words: int | list[int]) -> bytes:
    if isinstance(count_or_words, list):
        words = count_or_words
        return struct.pack(
            f">BHHB{len(words)}H", function, address, len(words), 2 * len(words), *words
        )
    return struct.pack(">BHH", function, address, count_or_words)


def _send(sock: socket.socket, pdu: bytes) -> int:
    transaction_id = next(TRANSACTIONS) & 0xFFFF
    sock.sendall(struct.pack(">HHHB", transaction_id, 0, len(pdu) + 1, DEVICE_ID) + pdu)
    return transaction_id


def _recv_exact(sock: socket.socket, n: int) -> bytes:
    data = b""
    while len(data) < n:
        chunk = sock.recv(n - len(data))
        if not chunk:
            raise AssertionError(f"connection closed after {len(data)} of {n} bytes")
        data += chunk
    return data


def _recv_answer(sock: socket.socket) -> tuple[int, bytes]:
    """(transaction id, PDU) of the next answer."""
    header = _recv_exact(sock, 7)
    transaction_id, _, length, _ = struct.unpack(">HHHB", header)
    return transaction_id, _recv_exact(sock, length - 1)


def _silent(sock: socket.socket, wait_s: float) -> bool:
    """True when nothing arrives (and the connection is not closed) for ``wait_s``."""
    readable, _, _ = select.select([sock], [], [], wait_s)
    return not readable


def _exchange(sock: socket.socket, pdu: bytes) -> bytes:
    transaction_id = _send(sock, pdu)
    answered, response = _recv_answer(sock)
    assert answered == transaction_id
    return response


def _read(bench: Bench, sock: socket.socket, name: str) -> bytes:
    entry = bench.entry(name)
    function = 0x04 if entry.table == "input_register" else 0x03
    if entry.table == "discrete_input":
        function = 0x02
    return _exchange(sock, _request(function, entry.address, entry.words))


def _is_exception(response: bytes, function: int, code: int) -> bool:
    return response == bytes((function | 0x80, code))


# -- exception --


@pytest.mark.parametrize("code", [0x04, 0x06, 0x0B])
def test_exception_fault_answers_the_target_registers_only(
    bench: Bench, faults: Callable[[str, BusFault], None], code: int
) -> None:
    """Reads of the target measurement, reads and writes of the target command: the
    configured code, the write not executed; every other register is served."""
    target, command, other = bench.entry(TARGET), bench.entry(COMMAND), bench.entry(OTHER)
    faults("exc", BusFault("exception", frozenset({TARGET, COMMAND}), exception_code=code))
    before = bench.stats("server_fault_exceptions")
    accepted = bench.modbus.counters["accepted"]
    write = _request(0x10, command.address, [0x45CB, 0x2000])  # 6500.0 as float32
    with _connect(bench.modbus.port) as sock:
        assert _is_exception(_read(bench, sock, TARGET), 0x04, code)
        # a read that only overlaps the target's second register still touches it
        overlap = _exchange(sock, _request(0x04, target.address + 1, 3))
        assert _is_exception(overlap, 0x04, code)
        assert _is_exception(_read(bench, sock, COMMAND), 0x03, code)
        assert _is_exception(_exchange(sock, write), 0x10, code)
        served = _read(bench, sock, OTHER)
        assert served[:2] == bytes((0x04, 2 * other.words))
    assert bench.stats("server_fault_exceptions") - before == 4
    time.sleep(0.05)  # a late command report would show here
    assert bench.modbus.counters["accepted"] == accepted, "the refused write was executed"


def test_exception_fault_is_seen_by_a_pymodbus_client_and_cleared(bench: Bench) -> None:
    entry = bench.entry(TARGET)
    client = ModbusTcpClient(HOST, port=bench.modbus.port, timeout=2.0)
    assert client.connect()
    try:
        bench.inject("busy", BusFault("exception", exception_code=0x06))  # every request
        try:
            answer = client.read_input_registers(entry.address, count=2, device_id=DEVICE_ID)
            assert answer.isError() and answer.exception_code == 0x06
            other = bench.entry(OTHER)
            answer = client.read_input_registers(other.address, count=2, device_id=DEVICE_ID)
            assert answer.isError() and answer.exception_code == 0x06
        finally:
            bench.clear("busy")
        answer = client.read_input_registers(entry.address, count=2, device_id=DEVICE_ID)
        assert not answer.isError() and len(answer.registers) == 2
    finally:
        client.close()


# -- delay --


def test_delay_fault_answers_late_without_holding_up_other_connections(
    bench: Bench, faults: Callable[[str, BusFault], None]
) -> None:
    delay_s = 0.4
    faults("slow", BusFault("delay", frozenset({TARGET}), delay_s=delay_s))
    before = bench.stats("server_fault_delayed")
    target, other = bench.entry(TARGET), bench.entry(OTHER)
    port = bench.modbus.port
    with _connect(port) as slow, _connect(port) as quick:
        sent_at = time.monotonic()
        first = _send(slow, _request(0x04, target.address, 2))
        second = _send(slow, _request(0x04, other.address, 2))  # queued behind the first
        quick_start = time.monotonic()
        assert _read(bench, quick, OTHER)[0] == 0x04
        assert time.monotonic() - quick_start < delay_s / 2, "the other connection waited"
        assert _silent(slow, delay_s / 2), "an answer came before its delay"
        answered = [_recv_answer(slow), _recv_answer(slow)]
        late_s = time.monotonic() - sent_at
    assert [tid for tid, _ in answered] == [first, second]  # in request order
    assert all(pdu[0] == 0x04 for _, pdu in answered)
    assert delay_s <= late_s < delay_s + 0.3
    assert bench.stats("server_fault_delayed") - before == 1  # the untargeted one waited only


# -- no response --


def test_no_response_fault_leaves_the_client_to_time_out_on_an_open_connection(
    bench: Bench,
) -> None:
    before = bench.stats("server_fault_unanswered")
    client = ModbusTcpClient(HOST, port=bench.modbus.port, timeout=0.3, retries=0)
    with _connect(bench.modbus.port) as sock:
        bench.inject("mute", BusFault("no_response", frozenset({TARGET})))
        try:
            dropped = _send(sock, _request(0x04, bench.entry(TARGET).address, 2))
            assert _silent(sock, 0.5), "a dropped request was answered (or the socket closed)"
            assert client.connect()
            with pytest.raises(ModbusIOException, match="No response"):
                client.read_input_registers(
                    bench.entry(TARGET).address, count=2, device_id=DEVICE_ID
                )
            served = _read(bench, sock, OTHER)  # untargeted: still served on this connection
            assert served[0] == 0x04
        finally:
            bench.clear("mute")
            client.close()
        transaction_id = _send(sock, _request(0x04, bench.entry(TARGET).address, 2))
        answered, pdu = _recv_answer(sock)
    assert answered == transaction_id != dropped
    assert pdu[:2] == bytes((0x04, 4))
    assert bench.stats("server_fault_unanswered") - before >= 2


# -- stale --


def _words(bench: Bench, sock: socket.socket, names: list[str]) -> dict[str, bytes]:
    return {name: _read(bench, sock, name) for name in names}


def test_stale_fault_freezes_the_target_measurements_while_others_move(bench: Bench) -> None:
    frozen = [FAST, TARGET, "brake_full"]  # float32 measurements and a discrete input
    moving = ["gateway_cycle", "torque_fast_knm"]  # uint32 counter, another fast one
    fast_index = bench.entry(FAST).channel.index
    skipped = bench.modbus.counters["fault_stale_skipped"]
    with _connect(bench.modbus.port) as sock:
        bench.inject("stale", BusFault("stale", frozenset(frozen)))
        try:
            seen: list[dict[str, bytes]] = []
            readings: set[float] = set()  # what the gateway has meanwhile
            for _ in range(8):
                seen.append(_words(bench, sock, frozen + moving))
                readings.add(bench.modbus.readings[fast_index])
                time.sleep(0.03)
        finally:
            bench.clear("stale")
        assert wait_for(lambda: _read(bench, sock, FAST) != seen[-1][FAST], 1.0), (
            f"{FAST} stayed frozen after the clear"
        )
    assert len(readings) > 1, f"{FAST} did not move in the gateway"
    for name in frozen:
        assert len({s[name] for s in seen}) == 1, f"{name} moved while stale"
    for name in moving:
        assert len({s[name] for s in seen}) > 1, f"{name} did not move"
    refreshes = bench.modbus.counters["fault_stale_skipped"] - skipped
    assert refreshes >= 3 * 20, "fault_stale_skipped counts the 3 channels every cycle"
    assert refreshes % 3 == 0
    assert bench.modbus.stats()["fault_stale_skipped"] == skipped + refreshes


# -- probability --


def test_probability_follows_the_seeded_draws_per_request(
    bench: Bench, faults: Callable[[str, BusFault], None]
) -> None:
    """Every request on a target draws once from a generator seeded like the fault."""
    seed, probability, requests = 7, 0.3, 120
    faults("flaky", BusFault("exception", frozenset({TARGET}), probability=probability, seed=seed))
    rng = random.Random(seed)
    expected = [rng.random() < probability for _ in range(requests)]
    with _connect(bench.modbus.port) as sock:
        got = []
        for k in range(requests):
            got.append(_is_exception(_read(bench, sock, TARGET), 0x04, 0x04))
            if k % 10 == 0:
                assert _read(bench, sock, OTHER)[0] == 0x04  # untargeted: no draw, no fault
    assert got == expected


# -- refused faults and the counters --


@pytest.mark.parametrize(
    ("fault", "problem"),
    [
        (BusFault("drop"), "cannot apply a 'drop' fault"),
        (BusFault("bus_off"), "cannot apply a 'bus_off' fault"),
        (BusFault("corrupt", frozenset({TARGET})), "cannot apply a 'corrupt' fault"),
        (BusFault("exception", exception_code=0x07), "exception code 7"),
        (BusFault("exception", exception_code=0x00), "exception code 0"),
        (BusFault("exception", exception_code=0x0C), "exception code 12"),
        (BusFault("exception", frozenset({"no_such_channel"})), "not in the register map"),
        (BusFault("stale", frozenset({COMMAND})), "stale applies to measurements"),
        (BusFault("delay", delay_s=float("nan")), "delay_s nan"),
        (BusFault("no_response", probability=1.5), "probability 1.5"),
    ],
    ids=[
        "drop",
        "bus_off",
        "corrupt",
        "code-07",
        "code-00",
        "code-0C",
        "unknown-target",
        "stale-command",
        "delay-nan",
        "probability-1.5",
    ],
)
def test_faults_the_endpoint_cannot_apply_raise_config_error(
    bench: Bench, fault: BusFault, problem: str
) -> None:
    injected = bench.modbus.counters["faults_injected"]
    generation = bench.modbus.fault_generation
    with pytest.raises(ConfigError, match=problem):
        bench.modbus.inject_fault("bad", fault)
    assert bench.modbus.faults == {}
    assert bench.modbus.counters["faults_injected"] == injected
    assert bench.modbus.fault_generation == generation  # nothing was sent to the server


def test_defined_exception_codes_are_accepted(bench: Bench) -> None:
    endpoint = bench.modbus
    for code in (0x01, 0x02, 0x03, 0x04, 0x05, 0x06, 0x08, 0x0A, 0x0B):
        endpoint.check_fault(BusFault("exception", exception_code=code))


def test_server_fault_counters_are_always_reported(bench: Bench) -> None:
    """The server's counters are there from the start (zero until a fault acts), and
    injected exceptions are neither protocol refusals nor rejected commands."""
    stats: dict[str, Any] = bench.modbus.stats()
    for name in ("server_fault_exceptions", "server_fault_delayed", "server_fault_unanswered"):
        assert isinstance(stats[name], int) and stats[name] >= 0
    assert stats["server_exceptions"] == 0
    assert bench.modbus.counters["rejected"] == 0
