"""External commands applied to the bench at the cycle boundary, through CommandState."""

from __future__ import annotations

import pytest

from hilgw.plant.loads.hydraulic_brake import HydraulicBrake
from hilgw.profile.artifacts import build_registry
from hilgw.profile.loader import load_profile
from hilgw.runtime.bench import Bench
from hilgw.runtime.commands import CommandState


def _state(reaction: str = "trip") -> CommandState:
    profile = load_profile()
    bench = Bench(profile)
    bench.set_steady(speed_rpm=6500, power_kw=12000)
    return CommandState(build_registry(profile), bench, reaction, idle_power_kw=1000.0)


def test_nothing_is_applied_before_the_first_heartbeat() -> None:
    state = _state()
    state.receive({"governor_mode": 0.0}, 0.0)  # no heartbeat in it
    state.apply(0.0)
    assert state.bench.governor.mode == "power"  # the static mode's preset still rules


def test_modes_and_setpoints_reach_the_controllers() -> None:
    state = _state()
    state.receive(
        {
            "heartbeat": 1,
            "governor_mode": 2,
            "n_t_setpoint_rpm": 10250.0,
            "loading_mode": 2,
            "torque_setpoint_knm": 12.5,
        },
        0.0,
    )
    assert state.bench.governor.mode == "power"  # pending until the cycle boundary
    state.apply(0.0)
    assert state.bench.governor.mode == "n_t"
    assert state.bench.governor.setpoint == 10250.0
    assert state.bench.dyno.mode == "torque"
    assert state.bench.dyno.torque_nm == pytest.approx(12500.0)


def test_valves_mode_drives_the_brake_and_gives_the_loop_back() -> None:
    state = _state()
    bench = state.bench
    assert isinstance(bench.device, HydraulicBrake)
    state.receive(
        {
            "heartbeat": 1,
            "governor_mode": 1,
            "a_diz_deg": 40.0,
            "loading_mode": 5,
            "brake_inlet_valve_cmd": 0.3,
            "brake_outlet_valve_cmd": 0.6,
        },
        0.0,
    )
    state.apply(0.0)
    assert bench.torque_loop is None
    assert (bench.device.commands.inlet_valve, bench.device.commands.outlet_valve) == (0.3, 0.6)
    assert bench.governor.mode == "angle" and bench.governor.setpoint == 40.0
    state.receive({"heartbeat": 2, "loading_mode": 1, "speed_setpoint_rpm": 6000.0}, 0.01)
    state.apply(0.01)
    assert bench.torque_loop is not None
    assert bench.dyno.mode == "speed" and bench.dyno.speed_rpm == 6000.0


def test_stop_shuts_the_engine_down() -> None:
    state = _state()
    state.receive(
        {
            "heartbeat": 1,
            "governor_mode": 3,
            "power_setpoint_kw": 12000.0,
            "loading_mode": 1,
            "speed_setpoint_rpm": 6500.0,
            "stop": 1.0,
        },
        0.0,
    )
    state.apply(0.0)
    assert state.bench.governor.mode == "off"
    assert state.bench.dyno.mode == "speed" and state.bench.dyno.speed_rpm == 0.0


@pytest.mark.parametrize(
    ("reaction", "governor", "speed_rpm"), [("trip", "off", 0.0), ("idle", "power", 6500.0)]
)
def test_watchdog_reaction_and_trip_reset(reaction: str, governor: str, speed_rpm: float) -> None:
    state = _state(reaction)
    state.receive(
        {
            "heartbeat": 1,
            "governor_mode": 3,
            "power_setpoint_kw": 12000.0,
            "loading_mode": 1,
            "speed_setpoint_rpm": 6500.0,
        },
        0.0,
    )
    state.apply(0.0)
    state.bench.dyno.speed_ref.value = 6500.0
    state.apply(0.4)
    assert not state.watchdog.fired  # the timeout is 0.5 s
    state.apply(0.6)
    assert state.watchdog.fired and state.watchdog.fired_at_s == 0.6
    assert state.bench.governor.mode == governor
    assert state.bench.dyno.speed_rpm == pytest.approx(speed_rpm)
    if reaction == "idle":
        assert state.bench.governor.setpoint == 1000.0
    state.receive({"heartbeat": 2, "trip_reset": 1.0}, 0.7)
    state.apply(0.7)
    assert not state.watchdog.fired
    assert state.bench.governor.mode == "power" and state.bench.governor.setpoint == 12000.0
    assert any("trip reset" in event for event in state.watchdog.events)


def test_a_stall_of_the_bench_is_not_the_controllers_silence() -> None:
    """After the gateway skipped 2 s of cycles (a stalled machine), the heartbeat's timeout
    counts from where the bench stopped, not from the last beat's bench time."""
    state = _state("trip")
    state.receive({"heartbeat": 1, "governor_mode": 3, "power_setpoint_kw": 6000.0}, 0.0)
    state.apply(0.0)
    state.watchdog.stalled(2.0)  # bench time jumps from 0.001 s to 2.3 s
    state.apply(2.3)
    assert not state.watchdog.fired  # 0.3 s of bench that ran
    state.apply(2.6)
    assert state.watchdog.fired and state.watchdog.fired_at_s == 2.6
