"""The gateway on a CAN bus with an external controller: closed loop, reproducibility,
bad frames, the heartbeat watchdog, and the socketcand server across processes."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from collections import Counter
from collections.abc import Iterator

import can
import cantools
import pytest

from hilgw.endpoints.can.codec import FrameCodec
from hilgw.endpoints.can.dbc import dbc_text
from hilgw.launch import build_gateway
from hilgw.refcontroller.can_link import CanLink
from hilgw.refcontroller.controller import MEASURED, ReferenceController, parse_schedule
from hilgw.runtime.gateway import Gateway
from livegateway import Running, free_port, wait_for

CHANNELS = iter(range(10_000))


def _gateway(**kwargs: object) -> tuple[Gateway, str]:
    channel = f"hilgw-test-{os.getpid()}-{next(CHANNELS)}"
    gateway = build_gateway(
        None,
        controller="external",
        can_interface="virtual",
        can_channel=channel,
        socketcand_port=kwargs.pop("socketcand_port", 0),
        modbus_port=-1,
        zenoh_listen="off",
        **kwargs,  # type: ignore[arg-type]
        opcua_port=-1,
    )
    return gateway, channel


@pytest.fixture()
def lockstep() -> Iterator[tuple[Gateway, str]]:
    # start steady in mode 10,500 (6,200 rpm, 10.3 MW), one mode below nominal
    gateway, channel = _gateway(time_mode="lockstep", start_speed_rpm=6200, start_power_kw=10343)
    yield gateway, channel


def _controller(gateway: Gateway, bus: can.BusABC, schedule: str) -> ReferenceController:
    db = cantools.database.load_string(dbc_text(gateway.artifacts.can), "dbc")
    link = CanLink(db, bus, MEASURED)
    return ReferenceController([link], parse_schedule(schedule), lockstep_cycles=10)


def test_external_controller_holds_nominal_after_a_mode_change(
    lockstep: tuple[Gateway, str],
) -> None:
    gateway, channel = lockstep
    with Running(gateway), can.Bus(interface="virtual", channel=channel) as bus:
        controller = _controller(gateway, bus, "0:mode-10500,5:nominal")
        speeds, torques = [], []
        for _ in range(6000):  # 60 s of bench time, the bench clock granted by SYNC
            controller.step()
            if controller.time_s > 40.0:
                status = gateway.status()
                speeds.append(status.n_fr_rpm)
                torques.append(status.torque_knm)
    assert min(speeds) > 6400.0 and max(speeds) < 6600.0  # 6,500 ± 100 rpm
    assert min(torques) > 15.5 and max(torques) < 22.5  # Table 2's nominal band
    assert gateway.endpoints[0].counters["rejected"] == 0
    assert controller.latest["power_kw"] == pytest.approx(12000.0, rel=0.02)


def _capture(steps: int) -> list[tuple[int, bytes]]:
    gateway, channel = _gateway(time_mode="lockstep", start_speed_rpm=6500, start_power_kw=12000)
    frames: list[tuple[int, bytes]] = []
    with (
        Running(gateway),
        can.Bus(interface="virtual", channel=channel) as bus,
        can.Bus(interface="virtual", channel=channel) as listener,
    ):
        controller = _controller(gateway, bus, "0:nominal")
        for _ in range(steps):
            controller.step()
            message = listener.recv(timeout=0.0)
            while message is not None:
                frames.append((message.arbitration_id, bytes(message.data)))
                message = listener.recv(timeout=0.0)
    return frames


def test_lockstep_runs_are_bit_for_bit_reproducible() -> None:
    first, second = _capture(300), _capture(300)
    assert len(first) > 1000
    assert first == second


def _inject(bus: can.BusABC, frame_id: int, data: bytes) -> None:
    bus.send(can.Message(arbitration_id=frame_id, data=data, is_extended_id=False))


def test_bad_frames_are_rejected_counted_and_harmless() -> None:
    gateway, channel = _gateway(time_mode="realtime", start_speed_rpm=6500, start_power_kw=12000)
    layout = gateway.artifacts.can
    codec = FrameCodec(layout.frame(0x100))
    good = codec.encode([1, 1, 30.0, 0.0], counter=1)
    with Running(gateway), can.Bus(interface="virtual", channel=channel) as bus:
        _inject(bus, 0x7F0, bytes(8))  # unknown ID
        _inject(bus, 0x100, good[:5])  # wrong DLC
        _inject(bus, 0x100, good[:7] + bytes([good[7] ^ 0xFF]))  # corrupted CRC
        _inject(bus, 0x100, codec.encode([1, 1, 65.0, 0.0], counter=2))  # 65 deg > 60
        _inject(bus, 0x100, codec.encode([1, 9, 30.0, 0.0], counter=3))  # mode 9 of 0..3
        _inject(bus, 0x100, good)  # the one good frame, then the same counter again
        _inject(bus, 0x100, good)
        bus.send(can.Message(arbitration_id=0x100, is_remote_frame=True, is_extended_id=False))
        time.sleep(0.3)
        counters = gateway.endpoints[0].counters
        assert counters["rejected_unknown_id"] == 1
        assert counters["rejected_wrong_dlc"] == 1
        assert counters["rejected_checksum"] == 1
        assert counters["rejected_out_of_range"] == 2
        assert counters["rejected_counter_repeat"] == 1
        assert counters["accepted"] == 1
        assert gateway.status().rejected_commands == 6
        n_fr = gateway.status().n_fr_rpm
    assert 6000.0 < n_fr < 7000.0  # the bench kept running


def _socketcand_client(gateway: Gateway) -> can.BusABC:
    server = next(e for e in gateway.endpoints if e.kind == "socketcand")
    return can.Bus(
        interface="socketcand", host="127.0.0.1", port=server.port, channel="vcan0", tcp_tune=True
    )


@pytest.mark.parametrize("transport", ["can", "socketcand"])
def test_the_rolling_counter_accepts_only_a_bounded_forward_step(transport: str) -> None:
    """Repeats, steps back and steps beyond max_counter_step (7) are rejected by reason;
    a controller lost for 16 command cycles resynchronises with its next frame.

    In lockstep the bench clock stands still until SYNC grants cycles, so the frames sent
    back to back are checked at one bench time (the bound does not widen)."""
    gateway, channel = _gateway(
        time_mode="lockstep",
        start_speed_rpm=6500,
        start_power_kw=12000,
        socketcand_port=free_port() if transport == "socketcand" else 0,
    )
    codec = FrameCodec(gateway.artifacts.can.frame(0x100))
    sequence = [
        (1, "accepted"),  # the first frame: synchronises
        (2, "accepted"),
        (2, "rejected_counter_repeat"),
        (1, "rejected_counter_jump"),  # one step back
        (12, "rejected_counter_jump"),  # 2 -> 12: +10
        (10, "rejected_counter_jump"),  # 2 -> 10: +8, one more than the bound
        (9, "accepted"),  # 2 -> 9: +7, frames lost up to the bound
        (0, "accepted"),  # 9 -> 0: +7 through the wrap
        (15, "rejected_counter_jump"),  # 0 -> 15: one step back through the wrap
    ]
    with Running(gateway):
        endpoint = next(e for e in gateway.endpoints if e.kind == transport)
        bus = (
            _socketcand_client(gateway)
            if transport == "socketcand"
            else can.Bus(interface="virtual", channel=channel)
        )
        with bus:

            def send_and_wait(counter: int) -> str:
                before = Counter(endpoint.counters)
                _inject(bus, 0x100, codec.encode([1, 1, 30.0, 0.0], counter=counter))
                assert wait_for(
                    lambda: (
                        endpoint.counters["accepted"] + endpoint.counters["rejected"]
                        > before["accepted"] + before["rejected"]
                    ),
                    5.0,
                )
                changed = [k for k in endpoint.counters if endpoint.counters[k] != before[k]]
                return next(k for k in changed if k.startswith("rejected_") or k == "accepted")

            outcomes = [(counter, send_and_wait(counter)) for counter, _ in sequence]
            assert outcomes == sequence
            # the controller is lost for 20 command cycles (200 ms of bench time) ...
            start_s = gateway.status().bench_time_s
            _inject(bus, 0x080, (200).to_bytes(2, "little"))  # SYNC: 200 cycles
            assert wait_for(lambda: gateway.status().bench_time_s >= start_s + 0.2 - 1e-9, 10.0)
            # ... and comes back with the counter it stopped at: accepted, in sync again
            assert send_and_wait(0) == "accepted"
            assert send_and_wait(0) == "rejected_counter_repeat"
            assert send_and_wait(1) == "accepted"


@pytest.mark.parametrize(("reaction", "governor_mode"), [("trip", "off"), ("hold", "angle")])
def test_heartbeat_watchdog(reaction: str, governor_mode: str) -> None:
    gateway, channel = _gateway(time_mode="lockstep", start_speed_rpm=6500, start_power_kw=12000)
    gateway.commands.reaction = reaction
    with Running(gateway), can.Bus(interface="virtual", channel=channel) as bus:
        controller = _controller(gateway, bus, "0:nominal")
        for _ in range(100):  # 1 s with heartbeats
            controller.step()
        assert not gateway.commands.watchdog.fired
        assert isinstance(controller.clock_link, CanLink)
        sync = controller.clock_link.sync
        assert sync is not None
        for _ in range(100):  # 1 s more of bench time without any command frame
            target = controller.latest["gateway_cycle"] + 10
            bus.send(
                can.Message(
                    arbitration_id=sync.frame_id,
                    data=sync.encode({"sync_cycles": 10}),
                    is_extended_id=False,
                )
            )
            while controller.latest.get("gateway_cycle", 0) < target:
                controller.receive(timeout_s=0.05)
    watchdog = gateway.commands.watchdog
    assert watchdog.fired
    assert watchdog.fired_at_s is not None and 1.45 < watchdog.fired_at_s < 1.6  # 0.5 s timeout
    assert any("heartbeat lost" in event for event in watchdog.events)
    assert gateway.bench.governor.mode == governor_mode
    assert controller.latest["gateway_watchdog_fired"] == 1.0  # the status reached the bus


def test_controller_in_another_process_through_socketcand() -> None:
    gateway, _ = _gateway(
        time_mode="lockstep",
        start_speed_rpm=6200,
        start_power_kw=10343,
        socketcand_port=29536 + (os.getpid() % 1000) + 1,
    )
    port = 29536 + (os.getpid() % 1000) + 1
    with Running(gateway):
        done = subprocess.run(
            [
                sys.executable,
                "-m",
                "hilgw.cli",
                "controller",
                "--interface",
                "socketcand",
                "--port",
                str(port),
                "--schedule",
                "0:mode-10500,2:nominal",
                "--duration",
                "30",
                "--lockstep-cycles",
                "10",
            ],
            capture_output=True,
            text=True,
            timeout=240,
            check=False,
        )
        status = gateway.status()
    assert done.returncode == 0, done.stderr
    assert status.bench_time_s == pytest.approx(30.0, abs=0.02)
    assert 6400.0 < status.n_fr_rpm < 6600.0
    socketcand = gateway.endpoints[1]
    assert socketcand.counters["clients"] == 1
    assert socketcand.counters["accepted"] > 5000
    assert socketcand.counters["rejected"] == 0


def test_frames_of_one_period_are_spread_over_the_cycles() -> None:
    """Frames sharing a cycle time go out in different runtime cycles, every period."""
    gateway, channel = _gateway(time_mode="fast")
    periods = [frame.cycle_ms for frame in gateway.artifacts.can.frames if frame.direction == "tx"]
    per_cycle: list[int] = []
    sent_by_id: dict[int, int] = {}
    with can.Bus(interface="virtual", channel=channel) as rx:
        gateway.endpoints[0].start()
        for _ in range(400):
            gateway.clock.wait(gateway.stop_event)
            gateway.cycle()
            count = 0
            while (message := rx.recv(0.0)) is not None:
                count += 1
                sent_by_id[message.arbitration_id] = sent_by_id.get(message.arbitration_id, 0) + 1
            per_cycle.append(count)
        gateway.endpoints[0].stop()
    steady = per_cycle[100:]  # after the first period of the slowest frames
    # a frame of period p shares its slot with at most ceil(n_p / p) others of that period
    bound = sum(-(-periods.count(p) // max(1, round(p))) for p in set(periods))
    assert max(steady) <= bound
    assert max(steady) < len(periods) // 4  # not the bunching of one period in one cycle
    for frame in gateway.artifacts.can.frames:
        if frame.direction == "tx":  # still every frame at its own rate
            # t = 0, then every point of its grid: floor(400 / p) or one more
            assert 0 <= sent_by_id[frame.frame_id] - 400 // frame.cycle_ms <= 2
