"""Loading-device physics: Froude's law, envelope, cavitation, heat, accumulator, machines."""

from __future__ import annotations

import math
from collections.abc import Callable

import pytest

from hilgw.plant.loads.hydraulic_brake import HydraulicBrake
from hilgw.plant.loads.synchronous_generator import SynchronousGenerator
from hilgw.profile.schema import Profile
from hilgw.runtime.bench import Bench


def _brake(profile: Profile) -> HydraulicBrake:
    assert profile.loading_device is not None
    return HydraulicBrake(profile.loading_device)  # type: ignore[arg-type]


def _torque(brake: HydraulicBrake, x: list[float], n_rpm: float) -> float:
    return brake.evaluate(x, 0, n_rpm, [0.0] * len(x))


def test_power_follows_the_cube_of_speed_at_fixed_fill(default_profile: Profile) -> None:
    brake = _brake(default_profile)
    x = brake.steady_state(3000.0, 5000.0)
    friction = brake.params.friction_nm
    powers = [(_torque(brake, x, n) - friction) * n for n in (2000.0, 3000.0, 4000.0)]
    assert powers[2] / powers[0] == pytest.approx(2.0**3, rel=1e-9)
    assert powers[1] / powers[0] == pytest.approx(1.5**3, rel=1e-9)


def test_envelope_clips_power_and_torque(default_profile: Profile) -> None:
    brake = _brake(default_profile)
    p = brake.params
    x = brake.initial_state()
    x[2] = 1.0  # full brake
    at_6000 = _torque(brake, x, 6000.0) - p.friction_nm
    assert at_6000 * 6000.0 * math.pi / 30 == pytest.approx(p.max_power_kw * 1000.0)
    assert brake.measurements(x, 0, 6000.0)["envelope_exceeded"] == 1.0
    x[2] = 0.3
    assert brake.measurements(x, 0, 6000.0)["envelope_exceeded"] == 0.0
    small = HydraulicBrake(p.model_copy(update={"max_torque_knm": 15.0}))
    x[2] = 1.0
    assert _torque(small, x, 5000.0) - p.friction_nm == pytest.approx(15000.0)


def test_cavitation_limits_torque_at_low_inlet_pressure(default_profile: Profile) -> None:
    brake = _brake(default_profile)
    x = brake.steady_state(6500.0, 17000.0)
    normal = _torque(brake, x, 6500.0)
    low = list(x)
    low[5] *= 0.35  # less air in the cushion: inlet pressure drops to about 100 kPa
    pressure = brake.measurements(low, 0, 6500.0)["inlet_pressure_kpa"]
    assert 30.0 < pressure < 150.0
    assert _torque(brake, low, 6500.0) < 0.8 * normal
    low[5] *= 0.1
    assert brake.measurements(low, 0, 6500.0)["cavitation_factor"] == 0.0


def test_outlet_water_heats_by_the_design_rise(default_profile: Profile) -> None:
    brake = _brake(default_profile)
    x = brake.steady_state(6500.0, 17630.0)
    m = brake.measurements(x, 0, 6500.0)
    power_w = (17630.0 - brake.params.friction_nm) * 6500.0 * math.pi / 30
    # m_dot = P / (c_p * dT)
    assert m["water_flow_kg_s"] == pytest.approx(power_w / (4186.0 * 30.0), rel=1e-6)
    assert m["outlet_water_c"] == pytest.approx(m["inlet_water_c"] + 30.0, abs=1e-6)


def test_losing_the_water_supply_drains_the_accumulator(make_bench: Callable[..., Bench]) -> None:
    bench = make_bench()
    before = bench.set_steady(speed_rpm=6500, power_kw=12000)
    assert isinstance(bench.device, HydraulicBrake)
    bench.device.commands.water_supply_on = False
    bench.torque_loop = None  # valves held where they are, as if the controller froze
    bench.run_for(20.0)
    draining = bench.plant.snapshot()
    assert draining["inlet_pressure_kpa"] < before["inlet_pressure_kpa"] - 50.0
    bench.run_for(60.0)
    dry = bench.plant.snapshot()
    assert dry["accumulator_air_m3"] == pytest.approx(bench.device.params.accumulator.volume_m3)
    assert dry["inlet_flow_kg_s"] == 0.0
    assert dry["brake_fill"] < 0.5 * before["brake_fill"]
    assert dry["n_fr_rpm"] > 7500.0  # unloaded: the free turbine overspeeds (no protection yet)
    assert all(math.isfinite(v) for v in dry.values())


def test_synchronous_generator_open_circuit_absorbs_only_friction(
    make_bench: Callable[..., Bench],
) -> None:
    bench = make_bench("gpu12-syncgen")
    bench.set_steady(speed_rpm=6500, power_kw=12000)
    generator = bench.device
    assert isinstance(generator, SynchronousGenerator)
    x = bench.plant.state
    i = bench.plant.device_offset
    loaded = generator.evaluate(x, i, 6500.0, [0.0] * len(x))
    generator.commands.sections_connected = 0
    open_circuit = generator.evaluate(x, i, 6500.0, [0.0] * len(x))
    assert open_circuit == pytest.approx(generator.params.friction_nm)
    assert loaded > 100 * open_circuit
    m = generator.measurements(x, i, 6500.0)
    assert m["frequency_hz"] == pytest.approx(50.0, rel=1e-3)  # 3,000 rpm, one pole pair


def test_dc_generator_eq1_to_4(make_bench: Callable[..., Bench]) -> None:
    bench = make_bench("gpu12-dcgen")
    state = bench.set_steady(speed_rpm=6500, power_kw=12000)
    r_l = state["load_resistance_ohm"]
    # I = U/R_L (1), U = E - R_S*I (2, generator convention)
    assert state["armature_current_a"] == pytest.approx(state["armature_voltage_v"] / r_l)
    assert state["generator_speed_rpm"] == pytest.approx(1000.0)
