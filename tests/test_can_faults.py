"""Bus faults on the CAN endpoint, as a peer on the bus sees them: dropped, stopped,
delayed, duplicated and corrupted frames, error frames, bus-off and recovery, faults on
received command frames, the socketcand relay and a live gateway.

The endpoint runs on a python-can ``virtual`` bus with a second Bus as the peer, on a bench
time grid the test drives (``publish(t_s)``), so nothing waits on the wall clock except
the socketcand and live-gateway tests.
"""

from __future__ import annotations

import threading
import time
import uuid
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass

import can
import cantools
import pytest

from hilgw.endpoints.can.codec import FrameCodec
from hilgw.endpoints.can.dbc import dbc_text
from hilgw.endpoints.can.endpoint import (
    BUS_OFF_BURST,
    CAN_ERR_BUSOFF,
    CanEndpoint,
)
from hilgw.endpoints.can.layout import CanLayout
from hilgw.endpoints.can.socketcand import SocketcandServer
from hilgw.endpoints.faults import BusFault, BusFaultKind
from hilgw.errors import ConfigError
from hilgw.launch import build_gateway
from hilgw.profile.artifacts import build_artifacts
from hilgw.profile.loader import load_profile
from hilgw.profile.schema import Profile
from livegateway import Running, free_port, wait_for

STEP_S = 0.001  # the bench-time grid of the tests: a 1 kHz runtime


def _default_frames() -> tuple[str, str, str]:
    """The frames the tests aim at, found by what they carry (a channel added to the
    profile renumbers the frames after it): the 10 ms frame with gateway_cycle, the first
    1 ms frame after it, and the first 20 ms frame."""
    frames = build_artifacts(load_profile()).can.frames
    target = next(f for f in frames if any(s.channel.name == "gateway_cycle" for s in f.signals))
    fast = next(f for f in frames if f.frame_id > target.frame_id and f.cycle_ms == 1.0)
    slow = next(f for f in frames if f.cycle_ms == 20.0 and f.name.startswith("SCP_"))
    return target.name, fast.name, slow.name


TARGET, FAST, SLOW_20MS = _default_frames()  # 10 ms (with gateway_cycle), 1 ms, 20 ms
COMMAND = "CMD_100"  # heartbeat, governor_mode, a_diz_deg, n_t_setpoint_rpm
GOOD_COMMAND = (1.0, 1.0, 30.0, 0.0)


@pytest.fixture(scope="module")
def layout(default_profile: Profile) -> CanLayout:
    return build_artifacts(default_profile).can


@pytest.fixture(scope="module")
def db(layout: CanLayout) -> cantools.database.can.Database:
    database = cantools.database.load_string(dbc_text(layout), "dbc")
    assert isinstance(database, cantools.database.can.Database)
    return database


def _frame_id(layout: CanLayout, name: str) -> int:
    return next(f.frame_id for f in layout.frames if f.name == name)


@dataclass
class Rig:
    """A started endpoint, a peer on its virtual bus and the readings it sends."""

    layout: CanLayout
    endpoint: CanEndpoint
    peer: can.BusABC
    readings: list[float]
    cycle_index: int  # the reading TARGET carries as gateway_cycle

    def run(self, start_s: float, stop_s: float) -> list[tuple[float, can.Message]]:
        """Publish on the grid in [start_s, stop_s) (gateway_cycle = the step), and return
        (bench time, frame) of everything the peer saw after each publish."""
        seen: list[tuple[float, can.Message]] = []
        for k in range(round(start_s / STEP_S), round(stop_s / STEP_S)):
            t_s = k * STEP_S
            self.readings[self.cycle_index] = float(k)
            self.endpoint.publish(t_s)
            while (message := self.peer.recv(timeout=0.0)) is not None:
                seen.append((t_s, message))
        return seen

    def send_command(self, name: str, values: tuple[float, ...], counter: int) -> bytes:
        """A valid command frame, encoded by the project's codec, sent by the peer."""
        frame = self.layout.frame(_frame_id(self.layout, name))
        data = FrameCodec(frame).encode(values, counter=counter)
        self.peer.send(can.Message(arbitration_id=frame.frame_id, data=data, is_extended_id=False))
        return data


def _rig(layout: CanLayout) -> Iterator[Rig]:
    channel = f"hilgw-faults-{uuid.uuid4().hex}"
    size = 1 + max(s.channel.index for f in layout.frames for s in f.signals)
    readings = [0.0] * size
    endpoint = CanEndpoint(layout, readings, interface="virtual", channel=channel)
    target = layout.frame(_frame_id(layout, TARGET))
    index = next(s.channel.index for s in target.signals if s.channel.name == "gateway_cycle")
    endpoint.start()
    try:
        with can.Bus(interface="virtual", channel=channel) as peer:
            yield Rig(layout, endpoint, peer, readings, index)
    finally:
        endpoint.stop()


@pytest.fixture()
def rig(layout: CanLayout) -> Iterator[Rig]:
    yield from _rig(layout)


@pytest.fixture()
def reference(layout: CanLayout) -> Iterator[Rig]:
    """A second rig that never has a fault, to compare with."""
    yield from _rig(layout)


def _ids(seen: list[tuple[float, can.Message]], layout: CanLayout, name: str) -> list[float]:
    """The bench times at which the peer saw data frame ``name``."""
    frame_id = _frame_id(layout, name)
    return [t_s for t_s, m in seen if m.arbitration_id == frame_id and not m.is_error_frame]


def _data_frames(seen: list[tuple[float, can.Message]]) -> list[tuple[float, int, bytes]]:
    return [(t, m.arbitration_id, bytes(m.data)) for t, m in seen if not m.is_error_frame]


# -- injecting --


def test_the_can_endpoint_applies_the_can_kinds(rig: Rig) -> None:
    assert rig.endpoint.fault_kinds == {
        "drop",
        "delay",
        "duplicate",
        "corrupt",
        "stop",
        "error_frames",
        "bus_off",
    }


@pytest.mark.parametrize(
    ("fault", "words"),
    [
        (BusFault("drop", targets=frozenset({"NO_SUCH_FRAME"})), ["NO_SUCH_FRAME", "SCP_200"]),
        (BusFault("stop", targets=frozenset({COMMAND})), [COMMAND, "direction rx"]),
        (BusFault("drop", targets=frozenset({TARGET}), direction="rx"), ["direction tx"]),
        (BusFault("delay", targets=frozenset({"SYNC"}), direction="rx", delay_s=0.1), ["SYNC"]),
        (BusFault("bus_off", targets=frozenset({TARGET})), ["whole CAN node"]),
        (BusFault("delay", delay_s=-0.1), ["delay_s"]),
        (BusFault("stale"), ["cannot apply"]),
    ],
    ids=["unknown", "command-as-tx", "measurement-as-rx", "sync", "node-kind", "delay", "kind"],
)
def test_faults_it_cannot_apply_are_config_errors(
    rig: Rig, fault: BusFault, words: list[str]
) -> None:
    with pytest.raises(ConfigError) as raised:
        rig.endpoint.inject_fault("f1", fault)
    for word in words:
        assert word in str(raised.value)
    assert rig.endpoint.faults == {}
    assert rig.run(0.0, 0.01)  # and it keeps sending


# -- measurement frames (direction tx) --


@pytest.mark.parametrize(
    ("kind", "counter"), [("drop", "fault_dropped"), ("stop", "fault_stopped")]
)
def test_drop_and_stop_remove_the_targets_only(
    rig: Rig, reference: Rig, kind: BusFaultKind, counter: str
) -> None:
    before = rig.run(0.0, 0.1)
    rig.endpoint.inject_fault("f1", BusFault(kind, targets=frozenset({TARGET})))
    during = rig.run(0.1, 0.2)
    rig.endpoint.clear_fault("f1")
    after = rig.run(0.2, 0.3)
    expected = reference.run(0.0, 0.3)
    assert len(_ids(before, rig.layout, TARGET)) == 10
    assert _ids(during, rig.layout, TARGET) == []
    assert len(_ids(after, rig.layout, TARGET)) == 10
    target_id = _frame_id(rig.layout, TARGET)
    others = [f for f in _data_frames(expected) if f[1] != target_id]
    assert [f for f in _data_frames(before + during + after) if f[1] != target_id] == others
    assert rig.endpoint.counters[counter] == 10
    assert rig.endpoint.counters["sent"] == reference.endpoint.counters["sent"] - 10


def test_drop_at_probability_one_half_drops_about_half(rig: Rig) -> None:
    fault = BusFault("drop", targets=frozenset({FAST}), probability=0.5, seed=7)
    rig.endpoint.inject_fault("f1", fault)
    seen = rig.run(0.0, 2.0)  # 2,000 frames of FAST
    received = len(_ids(seen, rig.layout, FAST))
    assert 900 <= received <= 1100  # 1,000 ± 4.5 sigma
    assert received + rig.endpoint.counters["fault_dropped"] == 2000
    assert len(_ids(seen, rig.layout, TARGET)) == 200  # the others all there


def test_a_fault_with_a_seed_hits_the_same_frames_every_run(rig: Rig, reference: Rig) -> None:
    for r in (rig, reference):
        r.endpoint.inject_fault("f1", BusFault("drop", probability=0.3, seed=11))
        r.endpoint.inject_fault("f2", BusFault("corrupt", probability=0.3, seed=12))
    first, second = rig.run(0.0, 0.2), reference.run(0.0, 0.2)
    assert _data_frames(first) == _data_frames(second)
    assert rig.endpoint.counters["fault_dropped"] > 0
    assert rig.endpoint.counters["fault_corrupted"] > 0


def test_a_delayed_frame_arrives_later_with_its_original_payload(
    rig: Rig, db: cantools.database.can.Database
) -> None:
    delay_s = 0.05
    rig.run(0.0, 0.1)
    rig.endpoint.inject_fault("f1", BusFault("delay", targets=frozenset({TARGET}), delay_s=delay_s))
    during = rig.run(0.1, 0.2)
    rig.endpoint.clear_fault("f1")  # frames already delayed are still in flight
    after = rig.run(0.2, 0.3)
    target_id = _frame_id(rig.layout, TARGET)
    arrivals = [
        (t_s, db.decode_message(TARGET, m.data)["gateway_cycle"])
        for t_s, m in during + after
        if m.arbitration_id == target_id
    ]
    # queued at 0.10 ... 0.19, each out 50 ms later with the cycle it was encoded at
    delayed = [(t_s, cycle) for t_s, cycle in arrivals if round(t_s / STEP_S) != cycle]
    assert [cycle for _, cycle in delayed] == list(range(100, 200, 10))
    for t_s, cycle in delayed:
        assert t_s == pytest.approx(cycle * STEP_S + delay_s, abs=1e-9)
    assert not any(t_s < 0.15 for t_s, _ in arrivals)  # nothing on time while delayed
    on_time = [round(t_s / STEP_S) for t_s, cycle in arrivals if round(t_s / STEP_S) == cycle]
    assert on_time == list(range(200, 300, 10))  # after the clear: on time again
    assert len(_ids(during, rig.layout, FAST)) == 100  # the others were not delayed
    assert rig.endpoint.counters["fault_delayed"] == 10
    assert rig.endpoint.counters["fault_delayed_released"] == 10
    assert rig.endpoint._delayed == []


def test_duplicated_frames_arrive_twice(rig: Rig) -> None:
    rig.endpoint.inject_fault("f1", BusFault("duplicate", targets=frozenset({TARGET})))
    seen = rig.run(0.0, 0.1)
    frames = _data_frames(seen)
    target_id = _frame_id(rig.layout, TARGET)
    copies = Counter((t, data) for t, frame_id, data in frames if frame_id == target_id)
    assert len(copies) == 10
    assert set(copies.values()) == {2}  # the same payload twice in its cycle
    fast = Counter(t for t, frame_id, _ in frames if frame_id == _frame_id(rig.layout, FAST))
    assert set(fast.values()) == {1}
    assert rig.endpoint.counters["fault_duplicated"] == 10


def test_a_corrupted_frame_differs_in_exactly_one_bit(rig: Rig) -> None:
    rig.endpoint.inject_fault("f1", BusFault("corrupt", targets=frozenset({TARGET}), seed=3))
    seen = rig.run(0.0, 0.2)
    target = rig.layout.frame(_frame_id(rig.layout, TARGET))
    codec = FrameCodec(target)
    flipped = set()
    for t_s, frame_id, data in _data_frames(seen):
        if frame_id != target.frame_id:
            continue
        values = [0.0] * len(target.signals)
        values[[s.channel.name for s in target.signals].index("gateway_cycle")] = round(
            t_s / STEP_S
        )
        sent = int.from_bytes(codec.encode(values), "little")
        difference = sent ^ int.from_bytes(data, "little")
        assert difference.bit_count() == 1
        flipped.add(difference)
    assert len(flipped) > 5  # the bit is drawn from the fault's generator, not fixed
    assert rig.endpoint.counters["fault_corrupted"] == 20


def test_error_frames_every_cycle_beside_the_normal_traffic(rig: Rig, reference: Rig) -> None:
    rig.endpoint.inject_fault("f1", BusFault("error_frames"))
    during = rig.run(0.0, 0.05)
    rig.endpoint.clear_fault("f1")
    after = rig.run(0.05, 0.1)
    errors = [t_s for t_s, m in during if m.is_error_frame]
    assert errors == [k * STEP_S for k in range(50)]  # one per cycle
    assert not any(m.is_error_frame for _, m in after)
    assert _data_frames(during + after) == _data_frames(reference.run(0.0, 0.1))
    assert rig.endpoint.counters["fault_error_frames"] == 50


def test_bus_off_a_burst_then_silence_both_ways_then_recovery(rig: Rig, reference: Rig) -> None:
    expected = reference.run(0.0, 0.4)
    rig.run(0.0, 0.1)
    rig.send_command(COMMAND, GOOD_COMMAND, counter=1)
    assert len(rig.endpoint.poll()) == 1
    rig.endpoint.inject_fault("off", BusFault("bus_off"))
    during = rig.run(0.1, 0.2)
    rig.send_command(COMMAND, GOOD_COMMAND, counter=2)
    assert rig.endpoint.poll() == []  # ignored: the node is off the bus
    # the burst at the start, then nothing at all
    assert all(t_s == pytest.approx(0.1) and m.is_error_frame for t_s, m in during)
    assert [m.arbitration_id for _, m in during] == [class_id for class_id, _ in BUS_OFF_BURST]
    assert len(during) == 32
    assert during[-1][1].arbitration_id & CAN_ERR_BUSOFF
    assert not any(m.arbitration_id & CAN_ERR_BUSOFF for _, m in during[:-1])
    rig.endpoint.clear_fault("off")
    after = rig.run(0.2, 0.4)
    # back on the grids, exactly as a node that never failed: no catch-up burst
    assert _data_frames(after) == [f for f in _data_frames(expected) if f[0] >= 0.2 - 1e-9]
    rig.send_command(COMMAND, GOOD_COMMAND, counter=3)
    assert len(rig.endpoint.poll()) == 1
    counters = rig.endpoint.counters
    assert counters["fault_bus_off"] == 1
    assert counters["fault_error_frames"] == 32
    assert counters["fault_bus_off_ignored"] == 1
    assert counters["accepted"] == 2
    suppressed = len([f for f in _data_frames(expected) if 0.1 - 1e-9 < f[0] < 0.2 - 1e-9])
    assert counters["fault_bus_off_suppressed"] == suppressed > 0


# -- command frames (direction rx) --


@pytest.mark.parametrize(
    ("kind", "counter", "accepted", "rejection"),
    [
        ("drop", "fault_rx_dropped", 0, None),
        ("stop", "fault_rx_stopped", 0, None),
        ("corrupt", "fault_rx_corrupted", 0, "rejected_checksum"),
        ("duplicate", "fault_rx_duplicated", 1, "rejected_counter_repeat"),
    ],
)
def test_faults_on_received_command_frames(
    rig: Rig, kind: BusFaultKind, counter: str, accepted: int, rejection: str | None
) -> None:
    endpoint = rig.endpoint
    rig.run(0.0, 0.01)
    rig.send_command(COMMAND, GOOD_COMMAND, counter=1)
    assert len(endpoint.poll()) == 1
    endpoint.inject_fault("f1", BusFault(kind, targets=frozenset({COMMAND}), direction="rx"))
    rig.run(0.01, 0.02)
    rig.send_command(COMMAND, (1.0, 2.0, 40.0, 0.0), counter=2)
    rig.send_command("CMD_101", (0.0, 0.0, 0.0), counter=1)  # not a target: applied
    updates = endpoint.poll()
    values = [u.values for u in updates]
    assert sum("a_diz_deg" in v for v in values) == accepted
    assert sum("power_setpoint_kw" in v for v in values) == 1
    assert endpoint.counters[counter] == 1
    assert endpoint.counters["accepted"] == 2 + accepted
    if rejection is not None:
        assert endpoint.counters[rejection] == 1
        assert endpoint.counters["rejected"] == 1
    else:
        assert endpoint.counters["rejected"] == 0
    endpoint.clear_fault("f1")
    rig.send_command(COMMAND, GOOD_COMMAND, counter=3)
    assert len(endpoint.poll()) == 1


def test_a_delayed_command_frame_is_decoded_later_in_bench_time(rig: Rig) -> None:
    endpoint = rig.endpoint

    def decoded_at(steps: range) -> list[float]:
        """Run cycle by cycle (publish, then poll); when a command update came out."""
        times = []
        for k in steps:
            rig.run(k * STEP_S, (k + 1) * STEP_S)
            for update in endpoint.poll():
                times.append(k * STEP_S)
                assert update.values["a_diz_deg"] == pytest.approx(40.0, abs=0.5)
        return times

    rig.run(0.0, 0.01)
    rig.send_command(COMMAND, (1.0, 2.0, 40.0, 0.0), counter=1)
    assert decoded_at(range(10, 20)) == [pytest.approx(0.010)]  # no fault: at once
    endpoint.inject_fault(
        "f1", BusFault("delay", targets=frozenset({COMMAND}), direction="rx", delay_s=0.05)
    )
    rig.send_command(COMMAND, (1.0, 2.0, 40.0, 0.0), counter=2)
    assert decoded_at(range(20, 100)) == [pytest.approx(0.020 + 0.05)]  # 50 ms later
    assert endpoint.counters["fault_rx_delayed"] == 1
    assert endpoint.counters["fault_rx_delayed_released"] == 1
    assert endpoint.counters["accepted"] == 2


# -- through the socketcand relay and a live gateway --


def _socketcand_client(server: SocketcandServer) -> can.BusABC:
    """A python-can socketcand client, its handshake served by polling the server."""
    made: list[can.BusABC] = []
    thread = threading.Thread(
        target=lambda: made.append(
            can.Bus(
                interface="socketcand",
                host="127.0.0.1",
                port=server.port,
                channel="can0",
                tcp_tune=True,
            )
        ),
        daemon=True,
    )
    thread.start()
    deadline = time.monotonic() + 5.0
    while thread.is_alive() and time.monotonic() < deadline:
        server.poll()
        server.flush()
        time.sleep(0.001)
    thread.join(0.1)
    if not made:
        pytest.fail("the socketcand handshake did not complete")
    return made[0]


def test_the_socketcand_relay_shows_what_went_on_the_bus(layout: CanLayout) -> None:
    rig_iter = _rig(layout)
    rig = next(rig_iter)
    server = SocketcandServer(rig.endpoint, host="127.0.0.1", port=free_port())
    server.start()
    client = _socketcand_client(server)
    try:  # (frames queued during the server's pause after the handshake are held, not lost)
        rig.endpoint.inject_fault("d", BusFault("drop", targets=frozenset({TARGET})))
        rig.endpoint.inject_fault("x", BusFault("duplicate", targets=frozenset({FAST})))
        rig.endpoint.inject_fault("e", BusFault("error_frames"))
        on_bus = rig.run(0.0, 0.05)
        server.flush()
        relayed: list[can.Message] = []
        deadline = time.monotonic() + 5.0
        while len(relayed) < len(on_bus) and time.monotonic() < deadline:
            server.flush()
            if (message := client.recv(timeout=0.05)) is not None:
                relayed.append(message)
        extra = client.recv(timeout=0.2)  # and nothing more
    finally:
        client.shutdown()
        server.stop()
        rig_iter.close()
    assert extra is None
    by_id = Counter(m.arbitration_id for m in relayed if not m.is_error_frame)
    assert by_id == Counter(m.arbitration_id for _, m in on_bus if not m.is_error_frame)
    assert by_id[_frame_id(layout, TARGET)] == 0  # dropped: not relayed
    assert by_id[_frame_id(layout, FAST)] == 100  # 50 cycles, each frame twice
    assert by_id[_frame_id(layout, SLOW_20MS)] == 3  # 20 ms: untouched
    assert sum(m.is_error_frame for m in relayed) == 50  # as error frames, not data frames
    fast = [bytes(m.data) for m in relayed if m.arbitration_id == _frame_id(layout, FAST)]
    assert fast[0::2] == fast[1::2]


def test_a_live_gateway_stops_a_message_on_a_fault_and_resumes_on_clear() -> None:
    channel = f"hilgw-faults-live-{uuid.uuid4().hex}"
    gateway = build_gateway(
        None,
        time_mode="realtime",
        can_interface="virtual",
        can_channel=channel,
        modbus_port=-1,
        zenoh_listen="off",
        socketcand_port=0,
        opcua_port=-1,
    )
    endpoint = gateway.endpoints[0]
    assert isinstance(endpoint, CanEndpoint)
    layout = gateway.artifacts.can
    target_id, fast_id = _frame_id(layout, TARGET), _frame_id(layout, FAST)

    def drain(bus: can.BusABC, seconds: float) -> Counter[int]:
        seen: Counter[int] = Counter()
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            if (message := bus.recv(timeout=0.01)) is not None:
                seen[message.arbitration_id] += 1
        return seen

    with Running(gateway), can.Bus(interface="virtual", channel=channel) as peer:
        assert drain(peer, 0.3)[target_id] > 0
        fault = BusFault("stop", targets=frozenset({TARGET}))
        gateway.call_soon(lambda: endpoint.inject_fault("stop-225", fault))
        assert wait_for(lambda: "stop-225" in endpoint.faults, 5.0)
        while peer.recv(timeout=0.0) is not None:  # sent before the fault
            pass
        stopped = drain(peer, 0.3)
        gateway.call_soon(lambda: endpoint.clear_fault("stop-225"))
        assert wait_for(lambda: not endpoint.faults, 5.0)
        resumed = drain(peer, 0.3)
    assert stopped[target_id] == 0
    assert stopped[fast_id] > 10  # the rest of the traffic went on
    assert resumed[target_id] > 0
    assert endpoint.counters["fault_stopped"] > 0
    assert gateway.health()["endpoints"]["can"]["counters"]["fault_stopped"] > 0
