"""The protection system on a running gateway (fast time mode): trips from their physical
causes, voting, persistence, arming, the shutdown, commands while tripped, the reset."""

from __future__ import annotations

import copy
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from numpy.typing import NDArray

from hilgw.errors import ConfigError
from hilgw.plant.loads.hydraulic_brake import HydraulicBrake
from hilgw.profile.artifacts import build_artifacts
from hilgw.profile.loader import bundled_dir, load_profile, resolve_profile, validate
from hilgw.profile.schema import Profile
from hilgw.runtime.gateway import ControllerKind, Gateway

PROFILE_DATA = resolve_profile(bundled_dir("device_profiles") / "gpu12-hydrobrake.yaml").data


def _gateway(
    controller: ControllerKind = "internal", steady: tuple[float, float] | None = (6500, 12000)
) -> Gateway:
    gateway = Gateway(load_profile(), controller=controller, time_mode="fast")
    if steady is not None:
        gateway.bench.set_steady(speed_rpm=steady[0], power_kw=steady[1])
    return gateway


def _run(gateway: Gateway, duration_s: float, until: Callable[[], bool] | None = None) -> float:
    """Run cycle by cycle for ``duration_s`` (or until ``until``); the peak true n_FR."""
    end_s = gateway.clock.bench_time_s + duration_s
    peak = gateway.bench.plant.n_fr_rpm
    while gateway.clock.bench_time_s < end_s - 1e-9:
        gateway.clock.wait(gateway.stop_event)
        gateway.cycle()
        peak = max(peak, gateway.bench.plant.n_fr_rpm)
        if until is not None and until():
            break
    return peak


def _brake(gateway: Gateway) -> HydraulicBrake:
    assert isinstance(gateway.bench.device, HydraulicBrake)
    return gateway.bench.device


def _fail_pickups(gateway: Gateway, *names: str, offset_rpm: float = 2000.0) -> None:
    """Pickups that read high (a test double of a failed sensor: its offset)."""
    scp = gateway.acquisition.scp
    for name in names:
        k = [spec.name for spec in scp.specs].index(name)
        scp.chains[k].offset += offset_rpm  # type: ignore[union-attr]


def _vibrate(gateway: Gateway, names: list[str], gain: float) -> Callable[[float], None]:
    """A test double of rising casing vibration: the named RCP channels' samples times a
    gain (what a bearing failure does to their accelerometers); returns a gain setter."""
    rcp = gateway.acquisition.rcp
    rows = [k for k, spec in enumerate(rcp.specs) if spec.name in names]
    gains = np.ones((len(rcp.specs), 1), dtype=np.float32)
    original = rcp.block

    def block(n_samples: int, n_t_rpm: float, n_fr_rpm: float) -> NDArray[np.float32]:
        out: NDArray[np.float32] = original(n_samples, n_t_rpm, n_fr_rpm) * gains
        return out

    def set_gain(value: float) -> None:
        gains[rows] = value

    rcp.block = block  # type: ignore[method-assign]
    set_gain(gain)
    return set_gain


def test_losing_the_brake_water_trips_on_low_inlet_pressure_before_overspeed() -> None:
    """The supply fails at nominal: the accumulator's cushion expands, the inlet pressure
    falls below the cavitation onset and the pressure trip shuts the engine down while
    the brake still holds most of its torque; the overspeed trip is never needed."""
    gateway = _gateway()
    protection = gateway.protection
    overspeed = next(t for t in gateway.profile.protection.trips if t.name == "ft_overspeed")
    assert overspeed.above is not None
    _run(gateway, 1.0)
    _brake(gateway).faults.water_supply_lost = True
    lost_s = gateway.clock.bench_time_s
    peak = _run(gateway, 90.0, until=lambda: protection.tripped)
    assert protection.tripped and protection.cause == "brake_inlet_pressure_low"
    assert protection.tripped_at_s is not None and 40.0 < protection.tripped_at_s - lost_s < 60.0
    assert gateway.acquisition.scp.reading("accumulator_pressure_low")[0] == 1.0  # alarmed
    peak = max(peak, _run(gateway, 3.0))
    assert peak < overspeed.above
    assert gateway.bench.plant.snapshot()["g_f_kg_s"] < 0.01  # fuel shut off
    _run(gateway, 260.0, until=lambda: protection.shutdown_complete)
    assert protection.shutdown_complete
    texts = [e.text for e in gateway.event_log if e.kind == "protection"]
    assert texts[0].startswith("TRIP brake_inlet_pressure_low")
    assert "shutdown complete" in texts[-1]
    assert not any("ft_overspeed" in text for text in texts)


def test_a_dumped_brake_trips_on_overspeed_below_the_limit() -> None:
    """The headline overspeed: the brake dumps its water at nominal (inlet shut, outlet
    open: the loading controller's valve outputs fail), the unloaded rotor runs away; the
    trip holds the peak under the never-exceed speed and brings the bench to standstill."""
    gateway = _gateway()
    protection = gateway.protection
    overspeed = next(t for t in gateway.profile.protection.trips if t.name == "ft_overspeed")
    assert overspeed.limit_rpm is not None and overspeed.above is not None
    _run(gateway, 1.0)
    gateway.bench.torque_loop = None
    _brake(gateway).commands.inlet_valve = 0.0
    _brake(gateway).commands.outlet_valve = 1.0
    peak = _run(gateway, 30.0, until=lambda: protection.tripped)
    assert protection.tripped and protection.cause == "ft_overspeed"
    assert gateway.bench.plant.n_fr_rpm == pytest.approx(overspeed.above, abs=10.0)  # 1 ms late
    peak = max(peak, _run(gateway, 3.0))
    assert peak < overspeed.limit_rpm
    assert gateway.bench.plant.snapshot()["g_f_kg_s"] < 0.01  # fuel shut off
    _run(gateway, 400.0, until=lambda: protection.shutdown_complete)
    assert protection.shutdown_complete
    standstill = gateway.profile.protection.standstill_rpm  # measured, 0.5 rpm noise
    assert gateway.bench.plant.n_fr_rpm < standstill["n_fr_fast_rpm"] + 2.0
    assert gateway.bench.plant.n_t_rpm < standstill["n_t_fast_rpm"] + 2.0
    texts = [e.text for e in gateway.event_log if e.kind == "protection"]
    assert texts[0].startswith("TRIP ft_overspeed") and "shutdown complete" in texts[-1]
    status = gateway.status()
    assert status.protection_tripped and status.trip_cause == "ft_overspeed"
    assert "TRIP ft_overspeed" in status.line()
    assert gateway.acquisition.scp.reading("protection_tripped")[0] == 1.0  # on every bus


def test_a_stuck_inlet_valve_overheats_the_outlet_water() -> None:
    """Low power, the inlet valve sticks, the engine goes to 7 MW: the throughflow stays
    at the low-power opening and the water heats past 70 °C."""
    gateway = _gateway(steady=(4500, 3790))
    _run(gateway, 1.0)
    _brake(gateway).faults.inlet_valve_stuck = True
    gateway.bench.governor.set_mode("power", 7000.0)
    _run(gateway, 40.0, until=lambda: gateway.protection.tripped)
    assert gateway.protection.cause == "brake_water_hot"
    assert gateway.bench.plant.snapshot()["outlet_water_c"] > 70.0


def test_an_accumulator_air_leak_trips_on_low_inlet_pressure_only_while_running() -> None:
    standstill = _gateway(steady=None)
    _brake(standstill).faults.air_leak_per_s = 0.1
    _run(standstill, 15.0)
    assert standstill.acquisition.scp.reading("p_brake_inlet_1_kpa")[0] < 150.0
    assert not standstill.protection.tripped  # not armed: the free turbine stands still

    running = _gateway()
    _brake(running).faults.air_leak_per_s = 0.1
    _run(running, 15.0, until=lambda: running.protection.tripped)
    assert running.protection.cause == "brake_inlet_pressure_low"


FT_CASING = [f"acc_ft_{i}_g" for i in range(1, 7)]


def test_vibration_trips_on_two_of_six_after_its_delay() -> None:
    gateway = _gateway()
    set_gain = _vibrate(gateway, FT_CASING[:1], 10.0)  # one accelerometer: no trip
    _run(gateway, 2.0)
    assert gateway.acquisition.scp.reading("acc_ft_1_rms_g")[0] > 2.5
    assert not gateway.protection.tripped
    set_gain(1.0)
    _vibrate(gateway, FT_CASING[:2], 10.0)  # two of six: trip after the 1 s delay
    onset_s = gateway.clock.bench_time_s
    _run(gateway, 3.0, until=lambda: gateway.protection.tripped)
    assert gateway.protection.cause == "vibration_ft"
    assert gateway.protection.tripped_at_s is not None
    assert 1.0 <= gateway.protection.tripped_at_s - onset_s < 1.25  # delay + sampling


def test_a_shorter_excursion_than_the_delay_does_not_trip() -> None:
    gateway = _gateway()
    set_gain = _vibrate(gateway, FT_CASING, 10.0)
    _run(gateway, 0.6)
    set_gain(1.0)
    _run(gateway, 2.0)
    assert not gateway.protection.tripped
    assert gateway.protection.trips[0].since_s is None


def test_one_failed_pickup_does_not_trip_the_voted_overspeed_two_do() -> None:
    gateway = _gateway()
    _fail_pickups(gateway, "n_fr_pickup_1_rpm")
    _run(gateway, 1.0)
    assert gateway.acquisition.scp.reading("n_fr_pickup_1_rpm")[0] > 8000.0
    assert not gateway.protection.tripped
    _fail_pickups(gateway, "n_fr_pickup_2_rpm")
    _run(gateway, 0.5, until=lambda: gateway.protection.tripped)
    assert gateway.protection.cause == "ft_overspeed_voted"


class _Program:
    """A test program that keeps commanding nominal (as a program step would)."""

    def __init__(self, gateway: Gateway) -> None:
        self.bench = gateway.bench

    def update(self, t_s: float) -> None:
        self.bench.governor.set_mode("power", 12000.0)
        self.bench.dyno.set_mode("speed", speed_rpm=6500.0)


NOMINAL: dict[str, float] = {
    "governor_mode": 3,
    "power_setpoint_kw": 12000.0,
    "loading_mode": 1,
    "speed_setpoint_rpm": 6500.0,
}


def _controller(gateway: Gateway, duration_s: float, **values: float) -> None:
    """An external controller: heartbeats (and ``values``) every 10 ms for ``duration_s``."""
    for _ in range(round(duration_s / 0.01)):
        beat = (gateway.clock.cycle // 10) % 256
        gateway.commands.receive(
            {**NOMINAL, **values, "heartbeat": beat}, gateway.clock.bench_time_s
        )
        _run(gateway, 0.01)


def test_commands_and_the_program_cannot_reopen_the_fuel_while_tripped() -> None:
    gateway = _gateway(controller="external")
    _controller(gateway, 0.5)
    assert gateway.bench.governor.mode == "power"
    _fail_pickups(gateway, "n_fr_pickup_1_rpm", "n_fr_pickup_2_rpm")
    _controller(gateway, 0.5)
    assert gateway.protection.tripped
    gateway.program = _Program(gateway)
    _controller(gateway, 1.0, power_setpoint_kw=13000.0, loading_mode=5)  # valves direct
    bench = gateway.bench
    assert bench.governor.mode == "off" and not bench.plant.fuel_shutoff_open
    assert bench.dyno.mode == "speed" and bench.dyno.speed_rpm == 0.0
    assert bench.torque_loop is not None  # the loading controller keeps braking
    assert bench.plant.snapshot()["g_f_kg_s"] < 0.01
    assert bench.plant.n_fr_rpm < 6400.0
    assert not gateway.commands.watchdog.fired  # the heartbeat kept coming


def test_reset_is_rejected_while_the_cause_persists_and_accepted_after() -> None:
    gateway = _gateway(controller="external")
    _controller(gateway, 0.2)
    _fail_pickups(gateway, "n_fr_pickup_1_rpm", "n_fr_pickup_2_rpm")
    _controller(gateway, 0.5)
    protection = gateway.protection
    assert protection.tripped and protection.cause == "ft_overspeed_voted"
    _controller(gateway, 0.2, trip_reset=1.0)  # rising edge, cause still there
    assert protection.tripped
    assert "rejected: ft_overspeed_voted" in gateway.event_log[-1].text
    _fail_pickups(gateway, "n_fr_pickup_1_rpm", "n_fr_pickup_2_rpm", offset_rpm=-2000.0)
    _controller(gateway, 0.3, trip_reset=1.0)  # held high: no new edge, still latched
    assert protection.tripped
    _controller(gateway, 0.1, trip_reset=0.0)
    _controller(gateway, 0.1, trip_reset=1.0)
    assert (protection.tripped, protection.cause) == (False, "")
    assert gateway.bench.plant.fuel_shutoff_open
    assert gateway.bench.governor.mode == "power"  # the controller's commands apply again
    assert any(e.text.startswith("trip reset") for e in gateway.event_log)


def test_reset_method_and_status_quantity() -> None:
    gateway = _gateway()
    _fail_pickups(gateway, "n_fr_pickup_1_rpm", "n_fr_pickup_3_rpm")
    _run(gateway, 0.5)
    assert gateway.status_quantities()["gateway_protection_tripped"] == 1.0
    assert gateway.protection.active() == ["ft_overspeed_voted"]
    assert not gateway.protection.reset()
    _fail_pickups(gateway, "n_fr_pickup_1_rpm", "n_fr_pickup_3_rpm", offset_rpm=-2000.0)
    _run(gateway, 0.3)
    assert gateway.protection.reset()
    assert gateway.status_quantities()["gateway_protection_tripped"] == 0.0
    assert not gateway.status().protection_tripped and gateway.status().trip_cause == ""


def _profile_with(**changes: Any) -> dict[str, Any]:
    data: dict[str, Any] = copy.deepcopy(PROFILE_DATA)
    data["protection"]["trips"][0].update(changes)
    return data


@pytest.mark.parametrize(
    ("changes", "field", "message"),
    [
        ({"vote": 2}, "protection.trips.0", "vote 2 exceeds the 1 channels"),
        ({"below": 100.0}, "protection.trips.0", "exactly one of above and below"),
        ({"limit_rpm": 7000.0}, "protection.trips.0", "limit_rpm needs an 'above'"),
        ({"delay_s": -1.0}, "protection.trips.0.delay_s", "greater than or equal to 0"),
        ({"name": "Overspeed"}, "protection.trips.0.name", "should match pattern"),
        ({"colour": "red"}, "protection.trips.0.colour", "Extra inputs"),
    ],
)
def test_protection_schema_errors_name_the_field(
    changes: dict[str, Any], field: str, message: str
) -> None:
    with pytest.raises(ConfigError) as err:
        validate(Profile, _profile_with(**changes), "<test>")
    assert err.value.field == field
    assert message in str(err.value)


def test_duplicate_trip_names_are_rejected() -> None:
    data = _profile_with(name="ft_overspeed_voted")
    with pytest.raises(ConfigError, match="duplicate trip names") as err:
        validate(Profile, data, "<test>")
    assert err.value.field == "protection"


@pytest.mark.parametrize(
    ("changes", "field", "message"),
    [
        (
            {"channels": ["n_fr_fast_rpm", "n_fr_nope_rpm"]},
            "protection.trips.0.channels.1",
            "no SCP",
        ),
        ({"channels": ["acc_ft_1_g"]}, "protection.trips.0.channels.0", "is a rcp channel"),
        ({"channels": ["stop"]}, "protection.trips.0.channels.0", "is a command channel"),
        (
            {"armed_when": {"channel": "n_x_rpm", "above": 1.0}},
            "protection.trips.0.armed_when.channel",
            "'n_x_rpm' is no SCP channel",
        ),
    ],
)
def test_unknown_channels_fail_at_gateway_build(
    changes: dict[str, Any], field: str, message: str
) -> None:
    profile = validate(Profile, _profile_with(**changes), "<test>")
    with pytest.raises(ConfigError, match=message) as err:
        Gateway(profile, time_mode="fast")
    assert err.value.field == field


def test_profile_check_lists_every_bad_protection_channel() -> None:
    """``hilgw profile check`` (the artifacts' problem list) names each one, not the first."""
    data = _profile_with(channels=["n_fr_nope_rpm", "stop"])
    data["protection"]["trips"][1]["armed_when"] = {"channel": "n_x_rpm", "above": 1.0}
    problems = build_artifacts(validate(Profile, data, "<test>")).problems
    fields = {field for field, _ in problems}
    assert {
        "protection.trips.0.channels.0",
        "protection.trips.0.channels.1",
        "protection.trips.1.armed_when.channel",
    } <= fields, problems
