"""The engine's large-signal behaviour: eq. 7 untouched around operating points, power that
follows the fuel, an unfired run-down by drag and friction, no fuel-driven start from
standstill, no relight by itself, the exhaust temperature; and the full-load-loss and
run-down scenarios."""

from __future__ import annotations

import math
from functools import cache

import pytest
from pydantic import ValidationError

from hilgw.errors import ConfigError
from hilgw.plant.ambient import Ambient
from hilgw.plant.gas_turbine import GasGenerator
from hilgw.plant.gas_turbine_params import LargeSignalParams
from hilgw.profile.loader import load_profile
from hilgw.runtime.bench import Bench
from hilgw.scenarios.loader import load_scenario
from hilgw.scenarios.runner import ScenarioResult, run_offline

NEVER_EXCEED_RPM = 7500.0


@cache
def _scenario(name: str) -> ScenarioResult:
    return run_offline(load_profile(), load_scenario(name))


def _nominal(ambient_c: float = 15.0) -> Bench:
    bench = Bench(load_profile(), ambient=Ambient(ambient_c))
    factor = bench.ambient.speed_factor
    bench.set_steady(speed_rpm=6500 * factor, power_kw=12000 * bench.ambient.flow_factor)
    return bench


@pytest.mark.parametrize("ambient_c", [-60.0, 15.0, 45.0])
@pytest.mark.parametrize("fuel_share", [0.76, 1.0, 1.3])
@pytest.mark.parametrize("n_t_corr_rpm", [6000.0, 9500.0, 10650.0])
def test_eq7_is_unchanged_where_the_paper_identified_it(
    ambient_c: float, fuel_share: float, n_t_corr_rpm: float
) -> None:
    """From idle up and at a fuel ratio down to 0.75 (identification steps reach 0.77) the
    rates and N_E are eq. 7's exactly: n_TS = f2(G_F), dn_T/dt = (n_TS - n_T)/T_NT."""
    params = load_profile().engine.gas_generator
    ambient = Ambient(ambient_c)
    gg = GasGenerator(params, ambient)
    n_t = n_t_corr_rpm * ambient.speed_factor
    g_f = fuel_share * gg.steady_fuel_kg_s(n_t)
    dx = [0.0, 0.0, 0.0]
    n_e_w = gg.evaluate([20.0, g_f, n_t], 0, 20.0, dx)
    n_ts = gg.f2(g_f / ambient.flow_factor) * ambient.speed_factor
    assert dx[2] == pytest.approx((n_ts - n_t) / params.t_nt_s, rel=1e-12, abs=1e-9)
    assert n_e_w == pytest.approx(gg.available_power_w(n_t), rel=1e-12)


def test_steady_fuel_is_the_inverse_of_f2() -> None:
    gg = GasGenerator(load_profile().engine.gas_generator, Ambient())
    for g_f in (0.12, 0.3, 0.5, 0.7, 0.9):
        assert gg.steady_fuel_kg_s(gg.f2(g_f)) == pytest.approx(g_f, rel=0.01)


@pytest.mark.parametrize("ambient_c", [-60.0, 15.0, 45.0])
def test_a_fuel_cut_takes_the_power_within_tenths_of_a_second(ambient_c: float) -> None:
    bench = _nominal(ambient_c)
    n_e0 = bench.plant.snapshot()["n_e_kw"]
    bench.plant.fuel_shutoff_open = False
    bench.run_for(0.05)
    assert bench.plant.snapshot()["n_e_kw"] > 0.2 * n_e0  # combustion has not ended yet
    bench.run_for(0.15)
    snap = bench.plant.snapshot()
    assert snap["n_e_kw"] == 0.0  # 0.2 s after the cut: no power, whatever the rotor does
    assert snap["n_t_rpm"] > 0.9 * 10650.0 * bench.ambient.speed_factor  # it still spins
    assert not bench.plant.flame_on and snap["flame_intensity"] == 0.0


@pytest.mark.parametrize("ambient_c", [-60.0, 15.0, 45.0])
def test_unfired_run_down_takes_tens_of_seconds(ambient_c: float) -> None:
    bench = _nominal(ambient_c)
    n0 = bench.plant.n_t_rpm
    bench.plant.fuel_shutoff_open = False
    half_s = None
    while bench.plant.n_t_rpm > 100.0 and bench.time_s < 200.0:
        bench.step()
        if half_s is None and bench.plant.n_t_rpm < 0.5 * n0:
            half_s = bench.time_s
    assert half_s is not None and 3.0 < half_s < 10.0  # the fast, drag-dominated part
    assert 30.0 < bench.time_s < 70.0  # then the friction-ended coast
    bench.run_for(5.0)
    assert bench.plant.n_t_rpm == 0.0  # stops for good, never negative


def test_drag_and_friction_are_the_stated_decelerations() -> None:
    gg = GasGenerator(load_profile().engine.gas_generator, Ambient())
    large = gg.large
    assert gg.drag_decel_rpm_s(10650.0) == pytest.approx(
        large.drag_decel_rpm_s + large.friction_decel_rpm_s
    )
    assert gg.drag_decel_rpm_s(0.0) == 0.0
    gg.flame_on = False
    dx = [0.0, 0.0, 0.0]
    gg.evaluate([0.0, 0.0, 5325.0], 0, 0.0, dx)
    assert dx[2] == pytest.approx(-(large.drag_decel_rpm_s / 4 + large.friction_decel_rpm_s))


def test_fuel_at_standstill_turns_nothing_without_a_start() -> None:
    """Finding 4: the fuel followed A_DIZ from standstill; now a bench that is not started
    keeps its fuel gate closed, and fuel alone would light nothing anyway."""
    bench = Bench(load_profile())
    bench.governor.set_mode("angle", 30.0)
    bench.run_for(10.0)
    snap = bench.plant.snapshot()
    assert snap["a_diz_deg"] == 0.0 and snap["g_f_kg_s"] == 0.0
    assert snap["n_t_rpm"] == 0.0 and snap["n_e_kw"] == 0.0
    plant = bench.plant  # the plant alone, fuel forced in: still no flame, no speed
    plant.a_diz_deg = 30.0
    for _ in range(1000):
        plant.step(0.01)
    assert not plant.flame_on and plant.n_t_rpm == 0.0 and plant.snapshot()["g_f_kg_s"] > 0.3


def test_the_starter_cranks_to_its_equilibrium_unlit() -> None:
    bench = Bench(load_profile())
    gg = bench.plant.gas_generator
    gg.starter_on = True
    bench.run_for(60.0)
    n_t = bench.plant.n_t_rpm
    large = gg.large
    starter = large.starter_accel_rpm_s * (1.0 - n_t / large.starter_max_rpm)
    assert 2000.0 < n_t < 3000.0
    assert starter == pytest.approx(gg.drag_decel_rpm_s(n_t), rel=0.01)  # torque balance
    assert not bench.plant.flame_on and bench.plant.snapshot()["egt_c"] == 15.0


@pytest.mark.parametrize("n_t_corr_rpm", [1000.0, 4500.0, 9000.0])
def test_the_igniter_lights_only_inside_the_light_off_window(n_t_corr_rpm: float) -> None:
    gg = GasGenerator(load_profile().engine.gas_generator, Ambient())
    gg.flame_on = False
    gg.igniter_on = True
    large = gg.large
    x = [10.0, max(0.06, gg.steady_fuel_kg_s(n_t_corr_rpm)), n_t_corr_rpm]
    gg.update_flame(x, 0)
    inside = large.light_off_min_rpm <= n_t_corr_rpm <= large.light_off_max_rpm
    assert gg.flame_on == inside  # at 9,000 rpm nothing relights, igniter or not
    gg.flame_on = False
    gg.faults.no_light_off = True
    gg.update_flame(x, 0)
    assert not gg.flame_on


def test_exhaust_temperature_is_the_table_at_steady_state_and_ambient_unlit() -> None:
    bench = _nominal(45.0)
    snap = bench.plant.snapshot()
    table = bench.plant.gas_generator.large.egt_rise_c.build("egt")
    # T4/theta is a function of the corrected speed: the table's rise scales with theta
    theta = (45.0 + 273.15) / 288.15
    assert snap["egt_c"] == pytest.approx(45.0 + theta * table(snap["n_t_corr_rpm"]), rel=1e-3)
    bench.plant.flame_on = False
    assert bench.plant.snapshot()["egt_c"] == 45.0


def test_a_rich_light_off_is_hot() -> None:
    gg = GasGenerator(load_profile().engine.gas_generator, Ambient())
    n_t = 2500.0
    normal = gg.egt_c(0.046, n_t)
    rich = gg.egt_c(2 * 0.046, n_t)
    assert 450.0 < normal < 650.0 and rich > 800.0


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"lean_blowout_ratio": 0.5}, "lean_blowout_ratio <= combustion_zero_ratio"),
        ({"combustion_zero_ratio": 0.8}, "combustion_zero_ratio < combustion_full_ratio"),
        ({"efficiency_zero_rpm": 7000.0}, "below idle_rpm"),
        ({"light_off_min_rpm": 5000.0}, "light_off_min_rpm must be below"),
        ({"drag_decel_rpm_s": -1.0}, "greater than 0"),
    ],
)
def test_large_signal_parameters_are_checked(changes: dict[str, float], message: str) -> None:
    with pytest.raises(ValidationError, match=message):
        LargeSignalParams(**changes)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("name", "value"),
    [("starter_torque_loss", 1.5), ("starter_torque_loss", -0.1), ("fuel_metering_excess", -1)],
)
def test_start_fault_switches_are_range_checked(name: str, value: float) -> None:
    bench = Bench(load_profile())
    with pytest.raises(ConfigError):
        bench.plant.set_fault(name, value)


# -- scenarios --

FULL_LOAD_LOSS = ["full-load-loss-minus60", "full-load-loss", "full-load-loss-plus45"]


def _trip_and_peak(result: ScenarioResult) -> tuple[float, float, float]:
    """(fault onset, trip time, logged peak) from the run's timeline."""
    onset = next(e.t_s for e in result.timeline if e.kind == "mark")
    trip = next(e for e in result.timeline if e.text.startswith("TRIP ft_overspeed"))
    peak = next(e for e in result.timeline if e.text.startswith("ft_overspeed: peak"))
    peak_rpm = float(peak.text.split("peak ")[1].split(" rpm")[0])
    assert "below the 7500 rpm limit" in peak.text
    return onset, trip.t_s, peak_rpm


@pytest.mark.parametrize("name", FULL_LOAD_LOSS)
def test_full_load_loss_peaks_below_the_never_exceed_speed(name: str) -> None:
    result = _scenario(name)
    assert result.passed, [a.message for a in result.failures]
    onset, trip_s, peak_rpm = _trip_and_peak(result)
    assert 0.05 < trip_s - onset < 1.0  # the 1 kHz trip, within a second of the loss
    assert 7250.0 < peak_rpm < NEVER_EXCEED_RPM
    speeds = result.record.column("n_fr_rpm")
    assert max(speeds) < NEVER_EXCEED_RPM
    assert all(math.isfinite(v) for v in speeds)


def test_load_rejection_with_the_brake_commanded_off() -> None:
    result = _scenario("load-rejection-brake-off")
    assert result.passed, [a.message for a in result.failures]
    onset, trip_s, peak_rpm = _trip_and_peak(result)
    assert 1.0 < trip_s - onset < 10.0  # the brake empties over seconds
    assert peak_rpm < NEVER_EXCEED_RPM


def test_stop_and_trip_run_down_times() -> None:
    result = _scenario("stop-and-trip-rundown")
    assert result.passed, [a.message for a in result.failures]
    waits = {
        a.step: a.details["reached_after_s"]
        for a in result.assertions
        if "reached_after_s" in a.details
    }
    stop_s = 3.0 + waits["normal stop, coast"]  # from the fuel off to below 100 rpm
    trip_s = 3.0 + waits["trip, coast"]
    assert 25.0 < stop_s < 70.0 and 25.0 < trip_s < 70.0
    assert stop_s == pytest.approx(trip_s, abs=5.0)  # unfired either way
    texts = [e.text for e in result.timeline]
    assert any(t.startswith("TRIP ft_overspeed_voted") for t in texts)
    assert any(t.startswith("normal stop: fuel off") for t in texts)
