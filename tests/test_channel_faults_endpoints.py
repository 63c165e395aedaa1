"""Every channel-fault kind is observable through each endpoint that carries the channel.

One live gateway (real time, steady at 6,500 rpm, every endpoint on loopback) serves the
whole module. Each case injects one fault on the cycle thread (``Gateway.call_soon``),
reads the channel through CAN (a python-can virtual peer decoding with the exported DBC),
Modbus (pymodbus on the channel's registers from the register map) and Zenoh (a
subscriber on the channel's key, loopback only, no scouting), then clears the fault and
sees the healthy reading come back. CAN and Modbus carry values only (a NaN travels as
the lowest CAN code; a value beyond the range as the CAN code's limit; Modbus float32 as
it is); Zenoh carries the status bits too, so NE43, saturation and stale bits are
checked there. Every wait is bounded.
"""

from __future__ import annotations

import json
import math
import os
import statistics
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any, Literal

import can
import cantools
import numpy as np
import pytest
import zenoh
from pymodbus.client import ModbusTcpClient

from hilgw.channels.chain import Reading
from hilgw.channels.faults import (
    ChannelFault,
    Drift,
    Dropout,
    Noise,
    Offset,
    OpenCircuit,
    Saturation,
    Spikes,
    StuckAt,
)
from hilgw.channels.registry import ChannelSpec
from hilgw.channels.status import (
    STATUS_FAULT_HIGH,
    STATUS_FAULT_LOW,
    STATUS_OK,
    STATUS_SATURATED,
    STATUS_STALE,
)
from hilgw.endpoints.can.dbc import dbc_text
from hilgw.endpoints.modbus.encoding import words_float
from hilgw.endpoints.modbus.endpoint import ModbusEndpoint
from hilgw.endpoints.modbus.register_map import RegisterEntry
from hilgw.endpoints.zenoh.codec import RcpBlock, ScpSample, decode
from hilgw.endpoints.zenoh.endpoint import ZenohEndpoint
from hilgw.launch import build_gateway
from hilgw.runtime.gateway import Gateway
from livegateway import Running, free_port, wait_for

ENDPOINTS = ("can", "modbus", "zenoh")
WAIT_S = 5.0  # for a fault (or its end) to show at an endpoint
READ_TIMEOUT_S = 2.0  # for one fresh frame or sample
Check = Literal["level", "held", "growing", "noisy", "spiky"]


@dataclass(frozen=True)
class Observed:
    """One reading as an endpoint shows it (``status`` None: it carries no status)."""

    value: float
    status: int | None


@dataclass(frozen=True)
class Case:
    """A fault on a channel and what the gateway's reading becomes."""

    id: str
    channel: str
    fault: Callable[[], ChannelFault]
    #: the faulted reading from the reading at injection: (value, tolerance, status)
    expect: Callable[[Reading], tuple[float, float, int]]
    check: Check = "level"
    size: float = 0.0  # growing: rate per s; noisy: sigma; spiky: amplitude


def _level(value: float, tolerance: float, status: int = STATUS_OK) -> Callable[..., Any]:
    return lambda _: (value, tolerance, status)


CASES = [
    Case("stuck_at", "t_exhaust_05_c", lambda: StuckAt(612.5), _level(612.5, 0.05)),
    Case(
        "offset",
        "t_inlet_air_2_c",
        lambda: Offset(40.0),
        lambda before: (before[0] + 40.0, 1.0, STATUS_OK),
    ),
    Case("drift", "t_inlet_air_3_c", lambda: Drift(10.0), _level(0, 0), "growing", 10.0),
    Case("noise", "p_oil_supply_kpa", lambda: Noise(20.0, 7), _level(0, 0), "noisy", 20.0),
    Case(
        "spikes", "p_oil_bearing_1_kpa", lambda: Spikes(150.0, 0.5, 3), _level(0, 0), "spiky", 150.0
    ),
    Case("dropout", "p_brake_outlet_kpa", Dropout, _level(math.nan, 0.0, STATUS_STALE)),
    Case(
        "dropout_hold",
        "p_fuel_supply_kpa",  # 20 Hz with 2 kPa of noise: a held value stands out
        lambda: Dropout(hold_last=True),
        lambda before: (before[0], 1e-9, before[2] | STATUS_STALE),
        "held",
    ),
    Case(
        "open_loop",
        "p_fuel_manifold_1_kpa",
        OpenCircuit,
        _level(-1000.0, 0.2, STATUS_FAULT_LOW),  # 0 mA on 0..4000 kPa
    ),
    Case(
        "open_thermocouple",
        "t_ft_inlet_04_c",
        OpenCircuit,
        # the ADC's top: 10 V / gain 0.1 = 100 mV, 100/0.041 + 25 °C cold junction + 0.3 °C
        _level(100.0 / 0.041 + 25.0 + 0.3, 0.01, STATUS_FAULT_HIGH | STATUS_SATURATED),
    ),
    Case(
        "saturation_low",
        "a_di_pos_2_deg",
        lambda: Saturation(high=False),
        _level(-60.0, 1e-6, STATUS_SATURATED),  # -10 V on a 0..10 V = 0..60 deg sensor
    ),
    Case("discrete_stuck", "brake_empty", lambda: StuckAt(1.0), _level(1.0, 0.0)),
    Case("discrete_dropout", "flame_detected_1", Dropout, _level(math.nan, 0.0, STATUS_STALE)),
    Case("pickup_stuck", "n_t_pickup_3_rpm", lambda: StuckAt(4320.0), _level(4320.0, 1e-9)),
    Case(
        "pickup_disagreement",
        "n_fr_pickup_3_rpm",
        lambda: Offset(300.0),
        lambda before: (before[0] + 300.0, 25.0, STATUS_OK),
    ),
]


class Live:
    """The module's running gateway and one client per endpoint."""

    def __init__(self) -> None:
        self.can_channel = f"hilgw-faults-{os.getpid()}"
        self.zenoh_port = free_port()
        self.gateway: Gateway = build_gateway(
            None,
            time_mode="realtime",
            can_interface="virtual",
            can_channel=self.can_channel,
            modbus_port=0,
            zenoh_listen=f"tcp/127.0.0.1:{self.zenoh_port}",
            socketcand_port=0,
            start_speed_rpm=6500,
            start_power_kw=12000,
            opcua_port=-1,
        )
        artifacts = self.gateway.artifacts
        self.db = cantools.database.load_string(dbc_text(artifacts.can), "dbc")
        self.can_frame = {
            s.channel.name: f.frame_id
            for f in artifacts.can.frames
            if f.direction == "tx"
            for s in f.signals
        }
        self.registers: dict[str, RegisterEntry] = {
            e.channel.name: e for e in artifacts.modbus.entries
        }
        self.word_order = artifacts.modbus.params.word_order
        self.keys = {
            k.channel.name: k.key
            for k in artifacts.zenoh
            if k.channel is not None and k.kind == "publication"
        }
        self.specs = {spec.name: spec for spec in self.gateway.acquisition.registry}
        self.running = Running(self.gateway)
        self.modbus: ModbusTcpClient | None = None
        self.session: Any = None
        self._subscribers: list[Any] = []
        self._latest: dict[str, tuple[int, Any]] = {}
        self._lock = threading.Lock()

    def start(self, zenoh_channels: list[str]) -> None:
        self.running.start()
        endpoint = next(e for e in self.gateway.endpoints if isinstance(e, ModbusEndpoint))
        self.modbus = ModbusTcpClient("127.0.0.1", port=endpoint.port, timeout=2.0)
        assert self.modbus.connect()
        assert any(isinstance(e, ZenohEndpoint) for e in self.gateway.endpoints)
        config = zenoh.Config()
        config.insert_json5("mode", json.dumps("peer"))
        config.insert_json5("listen/endpoints", json.dumps([]))
        config.insert_json5("connect/endpoints", json.dumps([f"tcp/127.0.0.1:{self.zenoh_port}"]))
        config.insert_json5("scouting/multicast/enabled", "false")
        config.insert_json5("scouting/gossip/enabled", "false")
        self.session = zenoh.open(config)
        for name in zenoh_channels:
            key = self.keys[name]
            self._subscribers.append(
                self.session.declare_subscriber(key, lambda s, key=key: self._store(key, s))
            )

    def _store(self, key: str, sample: Any) -> None:
        item = decode(sample.payload.to_bytes())
        with self._lock:
            seq = self._latest.get(key, (0, None))[0]
            self._latest[key] = (seq + 1, item)

    def stop(self) -> None:
        for subscriber in self._subscribers:
            subscriber.undeclare()
        if self.session is not None:
            self.session.close()
        if self.modbus is not None:
            self.modbus.close()
        self.running.stop()

    # -- the cycle thread --

    def on_cycle(self, call: Callable[[], None]) -> None:
        """Run ``call`` on the gateway's cycle thread and wait for it (errors come back)."""
        assert self.gateway.run_on_cycle(call, WAIT_S), "the cycle thread did not run the call"

    def reading(self, name: str) -> Reading:
        return self.gateway.acquisition.scp.reading(name)

    def wait_for_new_sample(self, name: str) -> None:
        """Until the gateway has sampled channel ``name`` again (a 2 Hz channel keeps a
        faulted sample for up to 0.5 s after the fault is cleared)."""
        scp = self.gateway.acquisition.scp
        k = [spec.name for spec in scp.specs].index(name)
        last = scp.sample_time_s[k]
        assert wait_for(lambda: scp.sample_time_s[k] > last, WAIT_S), f"{name} not sampled"

    # -- the endpoints --

    def read(self, endpoint: str, name: str) -> Observed:
        """The channel's value now, as ``endpoint`` shows it (a fresh frame or sample)."""
        if endpoint == "can":
            return self._read_can(name)
        if endpoint == "modbus":
            return self._read_modbus(name)
        sample = self._fresh(self.keys[name])
        assert isinstance(sample, ScpSample)
        return Observed(sample.value, sample.status)

    def _read_can(self, name: str) -> Observed:
        frame_id = self.can_frame[name]
        deadline = time.monotonic() + READ_TIMEOUT_S
        with can.Bus(interface="virtual", channel=self.can_channel) as bus:
            while time.monotonic() < deadline:
                message = bus.recv(timeout=0.2)
                if message is not None and message.arbitration_id == frame_id:
                    decoded = self.db.decode_message(frame_id, message.data, decode_choices=False)
                    return Observed(float(decoded[name]), None)
        pytest.fail(f"no CAN frame 0x{frame_id:X} ({name}) within {READ_TIMEOUT_S} s")

    def _read_modbus(self, name: str) -> Observed:
        client, entry = self.modbus, self.registers[name]
        assert client is not None
        if entry.data_type == "bool":
            bits = client.read_discrete_inputs(entry.address, count=1, device_id=1)
            assert not bits.isError(), bits
            return Observed(float(bits.bits[0]), None)
        response = client.read_input_registers(entry.address, count=entry.words, device_id=1)
        assert not response.isError(), response
        assert entry.data_type == "float32", entry.data_type  # the default profile's format
        return Observed(words_float(response.registers, self.word_order), None)

    def _fresh(self, key: str) -> Any:
        """The next sample published on ``key`` after this call."""
        with self._lock:
            seen = self._latest.get(key, (0, None))[0]
        deadline = time.monotonic() + READ_TIMEOUT_S
        while time.monotonic() < deadline:
            with self._lock:
                seq, item = self._latest.get(key, (0, None))
            if seq > seen:
                return item
            time.sleep(0.005)
        pytest.fail(f"no Zenoh sample on {key} within {READ_TIMEOUT_S} s")


def carried(endpoint: str, spec: ChannelSpec, value: float, entry: RegisterEntry) -> float:
    """What ``endpoint`` shows for the gateway value ``value``: the CAN code's value (NaN:
    the lowest code; saturated at the code's limits), Modbus float32 or discrete input,
    Zenoh's f64 as it is."""
    if endpoint == "can":
        conversion = spec.conversion
        return conversion.to_value(conversion.to_raw(value))
    if endpoint == "modbus":
        if entry.data_type == "bool":
            return 1.0 if value >= 0.5 else 0.0  # NaN is no contact
        return float(np.float32(value))
    return value


def resolution(endpoint: str, spec: ChannelSpec, value: float) -> float:
    """Half a step of the endpoint's encoding at ``value`` (what it shows; NaN: none)."""
    if math.isnan(value):
        return 0.0
    if endpoint == "can":
        return 0.5 * spec.conversion.scale + 1e-9
    if endpoint == "modbus":
        return 1e-6 * abs(value) + 1e-9
    return 1e-9


def matches(observed: Observed, expected: float, tolerance: float, status: int | None) -> bool:
    if math.isnan(expected):
        value_ok = math.isnan(observed.value)
    else:
        value_ok = abs(observed.value - expected) <= tolerance
    status_ok = observed.status is None or status is None or observed.status == status
    return value_ok and status_ok


def wait_until(read: Callable[[], Observed], ok: Callable[[Observed], bool], what: str) -> Observed:
    """Read until ``ok`` (at most WAIT_S); fail with the last readings otherwise."""
    deadline = time.monotonic() + WAIT_S
    seen: list[Observed] = []
    while time.monotonic() < deadline:
        observed = read()
        if ok(observed):
            return observed
        seen = [*seen[-4:], observed]
        time.sleep(0.02)
    pytest.fail(f"{what}: not seen within {WAIT_S} s; last readings {seen}")


@pytest.fixture(scope="module")
def live() -> Iterator[Live]:
    gateway = Live()
    gateway.start(sorted({case.channel for case in CASES} | {"acc_gg_1_rms_g", "acc_gg_1_g"}))
    try:
        yield gateway
    finally:
        gateway.stop()


def _check_faulted(live: Live, case: Case, endpoint: str, before: Reading) -> None:
    spec, entry = live.specs[case.channel], live.registers[case.channel]

    def read() -> Observed:
        return live.read(endpoint, case.channel)

    what = f"{case.id} on {case.channel} via {endpoint}"
    if case.check in ("level", "held"):
        value, tolerance, status = case.expect(before)
        shown = carried(endpoint, spec, value, entry)
        slack = tolerance + resolution(endpoint, spec, shown)
        wait_until(read, lambda o: matches(o, shown, slack, status), what)
        if case.check == "held":  # and it stays there, sample after sample
            for _ in range(5):
                time.sleep(1.0 / spec.rate_hz)
                observed = read()
                assert matches(observed, shown, slack, status), f"{what}: {observed}"
    elif case.check == "growing":  # a drift: above the start, then higher still
        first = wait_until(read, lambda o: o.value > before[0] + 0.2 * case.size, what)
        wait_until(read, lambda o: o.value > first.value + 0.2 * case.size, f"{what} growing")
    elif case.check == "noisy":
        values: list[float] = []
        deadline = time.monotonic() + WAIT_S
        while len(set(values)) < 12 and time.monotonic() < deadline:
            values.append(read().value)
        distinct = sorted(set(values))
        assert len(distinct) >= 12, f"{what}: only {distinct}"
        assert statistics.stdev(distinct) > 0.3 * case.size, f"{what}: {distinct}"
        assert all(abs(v - before[0]) < 8 * case.size for v in distinct), f"{what}: {distinct}"
    else:  # spiky: a sample off by the amplitude (either way)

        def spike(o: Observed) -> bool:
            return abs(abs(o.value - before[0]) - case.size) < 0.1 * case.size

        wait_until(read, spike, what)


@pytest.mark.parametrize("endpoint", ENDPOINTS)
@pytest.mark.parametrize("case", CASES, ids=lambda case: case.id)
def test_every_fault_kind_is_observable_through_each_endpoint(
    live: Live, case: Case, endpoint: str
) -> None:
    spec = live.specs[case.channel]
    if endpoint not in spec.fieldbuses:
        pytest.skip(f"{case.channel} is not on {endpoint}")
    fault_id = f"{case.id}-{endpoint}"
    scp = live.gateway.acquisition.scp
    before: list[Reading] = []

    def inject() -> None:
        before.append(scp.reading(case.channel))
        scp.inject(case.channel, fault_id, case.fault())

    live.on_cycle(inject)
    try:
        assert scp.active_faults() == {fault_id: [case.channel]}
        _check_faulted(live, case, endpoint, before[0])
    finally:
        live.on_cycle(lambda: scp.clear(fault_id))
    assert scp.active_faults() == {}
    live.wait_for_new_sample(case.channel)  # the gateway's own reading is healthy again
    entry = live.registers[case.channel]

    def healthy(observed: Observed) -> bool:  # back to what the gateway reads now
        value = live.reading(case.channel)[0]
        shown = carried(endpoint, spec, value, entry)
        slack = 0.01 * (spec.high - spec.low) + resolution(endpoint, spec, shown)
        return matches(observed, shown, slack, STATUS_OK)

    wait_until(lambda: live.read(endpoint, case.channel), healthy, f"{case.id} cleared")


@pytest.mark.parametrize("endpoint", ENDPOINTS)
def test_a_stuck_rcp_channel_shows_in_its_rms_channel_and_its_blocks(
    live: Live, endpoint: str
) -> None:
    rcp = live.gateway.acquisition.rcp
    fault_id = f"rcp-stuck-{endpoint}"
    live.on_cycle(lambda: rcp.inject("acc_gg_1_g", fault_id, StuckAt(5.0)))
    try:  # a constant 5 g block has an RMS of 5 g, on every endpoint that carries it
        wait_until(
            lambda: live.read(endpoint, "acc_gg_1_rms_g"),
            lambda o: matches(o, 5.0, 0.01, STATUS_OK),
            f"acc_gg_1_rms_g via {endpoint}",
        )
        if endpoint == "zenoh":
            deadline = time.monotonic() + WAIT_S
            block: Any = None
            while time.monotonic() < deadline:
                block = live._fresh(live.keys["acc_gg_1_g"])
                if isinstance(block, RcpBlock) and np.allclose(block.samples, 5.0, atol=1e-5):
                    break
            assert isinstance(block, RcpBlock)
            assert np.allclose(block.samples, 5.0, atol=1e-5), block.samples[:8]
    finally:
        live.on_cycle(lambda: rcp.clear(fault_id))
    live.wait_for_new_sample("acc_gg_1_rms_g")
    wait_until(
        lambda: live.read(endpoint, "acc_gg_1_rms_g"),
        lambda o: o.value < 2.0,  # about 0.4 g at 6,500 rpm
        f"acc_gg_1_rms_g via {endpoint} cleared",
    )
