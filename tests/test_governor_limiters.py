"""The governor's limiters (hilgw.control.governor): n_T maxima, the exhaust-gas (T4)
limit, the acceleration/deceleration fuel schedules and the min/max select, and the
gas-generator overspeed trip behind them. Offline runs of the scenario runner and the
bench, nothing live."""

from __future__ import annotations

from pathlib import Path

import pytest

from hilgw.control.governor import LIMITER_CODES
from hilgw.control.governor_params import GovernorParams
from hilgw.plant.ambient import Ambient
from hilgw.profile.loader import load_profile
from hilgw.runtime.bench import Bench
from hilgw.scenarios.loader import load_scenario
from hilgw.scenarios.record import RunRecord
from hilgw.scenarios.runner import ScenarioResult, run_offline

PROFILE = load_profile()
GOVERNOR = PROFILE.controllers.governor
OVERSPEED_TRIP_RPM = next(
    t.above for t in PROFILE.protection.trips if t.name == "gg_overspeed" and t.above
)


def _column(record: RunRecord, name: str, t0_s: float, t1_s: float) -> list[float]:
    times = record.column("time_s")
    values = record.column(name)
    return [v for t, v in zip(times, values, strict=True) if t0_s <= t <= t1_s]


def _run_yaml(tmp_path: Path, text: str) -> ScenarioResult:
    path = tmp_path / "scenario.yaml"
    path.write_text(text)
    return run_offline(PROFILE, load_scenario(str(path)))


def _steady(ambient_c: float, power_kw: float, speed_rpm: float) -> Bench:
    bench = Bench(PROFILE, ambient=Ambient(ambient_c))
    sf = bench.ambient.speed_factor
    bench.set_steady(speed_rpm=speed_rpm * sf, power_kw=power_kw * bench.ambient.flow_factor)
    return bench


def test_the_trip_sits_above_the_governor_caps() -> None:
    assert GOVERNOR.n_t_physical_max_rpm < OVERSPEED_TRIP_RPM
    assert GOVERNOR.decel_fuel_ratio > PROFILE.engine.gas_generator.large_signal.lean_blowout_ratio


def test_schedules_are_validated() -> None:
    with pytest.raises(ValueError):
        GovernorParams(decel_fuel_ratio=1.2)
    with pytest.raises(ValueError):
        # a profile's governor section is validated on load
        raw = PROFILE.model_dump()
        raw["controllers"]["governor"]["accel_fuel_ratio"] = 0.9
        type(PROFILE).model_validate(raw)


def test_hot_day_maximum_is_held_by_the_t4_limiter_and_exceeds_nothing() -> None:
    result = run_offline(PROFILE, load_scenario("table2-acceptance-plus45"))
    assert result.passed, [a.message for a in result.failures]
    record = result.record
    # the maximum mode's settled part (1,980..2,280 s, settled from 2,040 s)
    limiter = _column(record, "governor_limiter", 2040.0, 2280.0)
    assert set(limiter) == {LIMITER_CODES["egt"]}
    power = _column(record, "n_e_kw", 2040.0, 2280.0)
    mean_kw = sum(power) / len(power)
    iso_maximum_kw = 13332.0 * Ambient(45.0).flow_factor
    assert 8000.0 < mean_kw < 0.75 * iso_maximum_kw  # a hot day loses available power
    egt = _column(record, "egt_c", 2040.0, 2280.0)
    assert max(egt) <= GOVERNOR.egt_max_c + 0.5
    # no limit exceeded over the whole run: n_T below both caps, T4 near its limit at most
    n_t = record.column("n_t_rpm")
    assert max(n_t) < GOVERNOR.n_t_physical_max_rpm
    assert max(record.column("egt_c")[3000:]) < GOVERNOR.egt_max_c + 5.0
    assert not any(e.text.startswith("TRIP") for e in result.timeline)


@pytest.mark.parametrize(
    ("ambient_c", "limiter"), [(-60.0, "n_t_corrected"), (15.0, "n_t_corrected"), (45.0, "egt")]
)
def test_full_demand_finds_the_ambients_limiter(ambient_c: float, limiter: str) -> None:
    """Asking for more than the engine gives: a cold day and ISO stop at the corrected n_T
    cap (ISO: the caps coincide, the corrected one reported when the physical is not
    lower), a hot day at the T4 limit; none is exceeded."""
    bench = _steady(ambient_c, 12000.0, 6500.0)
    bench.governor.set_mode("power", 30000.0)
    bench.run_for(200.0)
    snap = bench.plant.snapshot()
    expected = "n_t_physical" if ambient_c == 15.0 else limiter
    assert bench.governor.limiter == expected
    assert snap["governor_limiter"] == LIMITER_CODES[expected]
    assert snap["n_t_rpm"] <= GOVERNOR.n_t_physical_max_rpm + 1.0
    assert snap["n_t_corr_rpm"] <= GOVERNOR.n_t_max_rpm + 1.0
    assert snap["egt_c"] <= GOVERNOR.egt_max_c + 0.5


def test_hot_day_available_power_is_lower() -> None:
    powers = {}
    for ambient_c in (-60.0, 15.0, 45.0):
        bench = _steady(ambient_c, 12000.0, 6500.0)
        bench.governor.set_mode("power", 30000.0)
        bench.run_for(200.0)
        # corrected power: what similarity alone would keep constant
        powers[ambient_c] = bench.plant.snapshot()["n_e_kw"] / bench.ambient.flow_factor
    assert powers[45.0] < 0.7 * powers[15.0]
    assert powers[-60.0] == pytest.approx(powers[15.0], rel=0.01)  # both at the n_c cap


def test_n_t_setpoint_above_the_cap_is_held_at_the_physical_cap() -> None:
    bench = _steady(15.0, 12000.0, 6500.0)
    bench.governor.set_mode("n_t", 11500.0)
    bench.run_for(3.0)  # 10,650 -> 10,900 rpm at 40 rpm/s takes 6.25 s
    assert bench.governor.limiter == "acceleration"  # the n_T reference is still ramping
    bench.run_for(120.0)
    assert bench.governor.limiter == "n_t_physical"
    assert bench.plant.snapshot()["n_t_rpm"] == pytest.approx(10900.0, abs=2.0)


def test_fast_deceleration_keeps_the_flame() -> None:
    """A 5,000 rpm/s n_T reference drop would cut the fuel; the deceleration schedule holds
    it at the fuel floor, above the lean blow-out ratio, and the flame stays lit."""
    bench = _steady(15.0, 12000.0, 6500.0)
    bench.governor.set_mode("n_t", 8000.0, n_t_rate_rpm_s=5000.0)
    seen: set[str] = set()
    gg = bench.plant.gas_generator
    lowest_ratio = 10.0
    for _ in range(2000):
        bench.step()
        seen.add(bench.governor.limiter)
        x = bench.plant.state
        lowest_ratio = min(lowest_ratio, x[1] / gg.steady_fuel_kg_s(x[2]))
    assert "deceleration" in seen
    assert bench.plant.flame_on
    assert lowest_ratio > gg.large.lean_blowout_ratio
    assert bench.plant.snapshot()["n_t_rpm"] == pytest.approx(8000.0, abs=50.0)


def test_without_the_fuel_floor_the_same_drop_blows_the_flame_out() -> None:
    # the counter-test: the floor is what keeps the flame (a floor at 0.01 never acts)
    bench = Bench(PROFILE)
    bench.set_steady(speed_rpm=6500.0, power_kw=12000.0)
    bench.governor.params = GOVERNOR.model_copy(update={"decel_fuel_ratio": 0.01})
    bench.governor.set_mode("n_t", 8000.0, n_t_rate_rpm_s=5000.0)
    bench.run_for(20.0)
    assert not bench.plant.flame_on


STUCK_OVER_FUEL = """
name: stuck fuel valve with an over-delivering metering valve
reference: physical
start: {speed_rpm: 6730, power_kw: 13332}
steps:
  - name: maximum
    duration_s: 5
    governor: {mode: power, power_kw: 13332}
    dynamometer: {mode: speed, speed_rpm: 6730}
    expect: [{value: plant.gateway_protection_tripped, below: 0.5}]
  - name: n_T setpoint above the cap
    duration_s: 120
    governor: {mode: n_t, n_t_rpm: 11500}
    expect:
      - {name: held at the physical cap, value: plant.governor_limiter, within: [1, 1],
         after_s: 100}
      - {name: no trip at the cap, value: plant.gateway_protection_tripped, below: 0.5}
  - name: fuel valve stuck, metering valve over-delivers
    mark: regulator stuck at high fuel, 30 % extra fuel
    inject:
      - {id: stuck, kind: fuel_valve_stuck}
      - {id: rich, kind: hot_start, severity: 0.3}
    until: {value: plant.gateway_protection_tripped, above: 0.5, timeout_s: 30}
"""


def test_stuck_fuel_valve_at_high_fuel_trips_on_gas_generator_overspeed(tmp_path: Path) -> None:
    result = _run_yaml(tmp_path, STUCK_OVER_FUEL)
    assert result.passed, [a.message for a in result.failures]
    trips = [e for e in result.timeline if e.text.startswith("TRIP")]
    assert trips and trips[0].text.startswith("TRIP gg_overspeed"), [e.text for e in trips]
    n_t = result.record.column("n_t_rpm")
    assert max(n_t) > OVERSPEED_TRIP_RPM
    assert max(n_t) < OVERSPEED_TRIP_RPM + 150.0  # the fuel shut-off ends the rise
