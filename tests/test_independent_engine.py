"""The package's engine and brake held against an independent simulator.

``tests/independent/engine_sim.py`` is a small implementation of the paper's eq. 7 and a
Froude brake written from the paper and the brief (its docstring states what it models,
leaves out and reads), with its own parameters read as plain numbers from the profile's
YAML and its own RK4 integrator. Here the package's bench (:class:`hilgw.runtime.bench.Bench`,
explicit Euler at the profile's 10 ms solver step) and that simulator run the same cases
side by side: Table 1's steady states, a gas-regulator step, a torque step on the free
turbine, a full fuel cut and the overspeed trip after a full load loss.

Tolerances come from the differences known between the two, never from the result:

* The package integrates by explicit Euler at h = 10 ms, the simulator by RK4 at 0.5-2 ms
  (its own error is below 1e-4 of every change here). Euler on a first-order lag tau
  follows the lag with tau_eff = -h/ln(1 - h/tau) ~ tau - h/2, i.e. each lag of a chain
  runs h/2 = 5 ms early. So a response through k lags lies within a time shift of k*h/2
  of the exact one: its deviation is at most k*h/2 times the response's largest slope.
  :func:`test_the_residual_is_the_packages_euler_step` checks that the deviation shrinks
  with the package's step, so it is integration error, not a model difference.
* "Brake holding its fill": the package's brake fills and empties by its water balance
  with its valves held (its fill changes within seconds as the speed changes, the
  brake's self-regulation). The simulator's brake has no water balance, so the package
  runs with its working-chamber volume made 10^6 m^3 (the fill then moves < 1e-7 in the
  tests) and its torque loop off (valves held): the same Froude brake at a fixed fill.
"""

from __future__ import annotations

import math
from dataclasses import replace
from functools import cache
from itertools import pairwise

import pytest

from hilgw.plant.ambient import Ambient
from hilgw.profile.loader import load_profile
from hilgw.profile.schema import Profile
from hilgw.runtime.bench import Bench
from hilgw.scenarios.loader import load_scenario
from hilgw.scenarios.runner import run_offline
from independent.engine_sim import (
    RPM,
    EngineSim,
    Hold,
    Params,
    Sample,
    fill_for_torque,
    params_from_profile,
    steady_state,
    unfired_run_down_rpm,
    unfired_stop_time_s,
)

NOMINAL_RPM = 6500.0
NOMINAL_KW = 12000.0
PACKAGE_STEP_S = 0.01  # the profile's simulation.solver_step_s
HELD_FILL_VOLUME_M3 = 1e6


@cache
def _sim_params() -> Params:
    return params_from_profile()


@cache
def _package_profile(fill_held: bool, k_n: float | None = None) -> Profile:
    profile = load_profile()
    if fill_held:
        device = profile.loading_device
        assert device is not None
        device = device.model_copy(update={"working_volume_m3": HELD_FILL_VOLUME_M3})
        profile = profile.model_copy(update={"loading_device": device})
    if k_n is not None:
        engine = profile.engine
        assert engine.free_turbine is not None
        turbine = engine.free_turbine.model_copy(update={"k_n": k_n})
        profile = profile.model_copy(
            update={"engine": engine.model_copy(update={"free_turbine": turbine})}
        )
    return profile


def _package_bench(
    hold: Hold, k_n: float | None = None, solver_step_s: float | None = None
) -> Bench:
    """The package at nominal with the governor holding the steady angle (angle mode).
    ``fill``: the brake at a fixed fill (see the module docstring); ``speed``: the bench
    as configured, its loading-system controller holding 6,500 rpm."""
    bench = Bench(_package_profile(hold == "fill", k_n), solver_step_s=solver_step_s)
    snapshot = bench.set_steady(speed_rpm=NOMINAL_RPM, power_kw=NOMINAL_KW)
    bench.governor.set_mode("angle", snapshot["a_di_deg"])
    if hold == "fill":
        bench.torque_loop = None  # no torque loop: the brake's valves stay where they are
    return bench


def _record(bench: Bench, duration_s: float) -> list[dict[str, float]]:
    """A snapshot at the start and after every solver step."""
    records = [bench.plant.snapshot()]
    for _ in range(round(duration_s / bench.dt_s)):
        bench.step()
        records.append(bench.plant.snapshot())
    return records


def _sim(hold: Hold = "fill", params: Params | None = None) -> EngineSim:
    p = params or _sim_params()
    return EngineSim(p, steady_state(p, NOMINAL_RPM, NOMINAL_KW), hold=hold)


def _time_to_share(times: list[float], values: list[float], share: float) -> float:
    """When ``values`` first covers ``share`` of its change from the first to the last
    value (linear interpolation between samples)."""
    start, end = values[0], values[-1]
    level = start + share * (end - start)
    for k in range(1, len(values)):
        a, b = values[k - 1] - level, values[k] - level
        if a * b <= 0.0 and a != b:
            return times[k - 1] + (times[k] - times[k - 1]) * a / (a - b)
    raise AssertionError(f"never reached {share:.0%} of the change")


def _largest_slope(samples: list[Sample], key: str) -> float:
    return max(abs(b[key] - a[key]) / (b["t_s"] - a["t_s"]) for a, b in pairwise(samples))


def _worst(package: list[dict[str, float]], mine: list[Sample], key: str) -> float:
    assert len(package) == len(mine)
    return max(abs(a[key] - b[key]) for a, b in zip(package, mine, strict=True))


# -- 1. Table 1's steady states ------------------------------------------------------

# (free-turbine rpm, kW, ambient °C, Table 2's torque band kN*m at that mode)
TABLE_1 = [
    pytest.param(4500.0, 3790.0, 15.0, (6.0, 12.5), id="minimum"),
    pytest.param(6500.0, 12000.0, 15.0, (15.5, 22.5), id="nominal"),
    pytest.param(6730.0, 13332.0, 15.0, (16.5, 23.5), id="maximum"),
    # Table 1 states its maximum row "with input temperature +5 °C"
    pytest.param(6730.0, 13332.0, 5.0, (16.5, 23.5), id="maximum-plus5C"),
]


@pytest.mark.parametrize(("speed_rpm", "power_kw", "ambient_c", "torque_band"), TABLE_1)
def test_table1_steady_states_agree(
    speed_rpm: float, power_kw: float, ambient_c: float, torque_band: tuple[float, float]
) -> None:
    p = replace(_sim_params(), ambient_c=ambient_c)
    bench = Bench(load_profile(), ambient=Ambient(ambient_c))
    package = bench.set_steady(speed_rpm=speed_rpm, power_kw=power_kw)
    mine = steady_state(p, speed_rpm, power_kw)
    # The same PCHIP tables inverted by two root finders (the package's bisection, brentq
    # at 1e-12 here): equal to rounding; 1e-7 leaves the root finders' tolerances room.
    assert package["n_t_rpm"] == pytest.approx(mine.n_t_rpm, rel=1e-7)
    assert package["g_f_kg_s"] == pytest.approx(mine.g_f_kg_s, rel=1e-7)
    assert package["a_di_deg"] == pytest.approx(mine.a_di_deg, rel=1e-7)
    assert package["n_e_kw"] == pytest.approx(power_kw, rel=1e-7)
    assert package["brake_fill"] == pytest.approx(mine.fill, rel=1e-7)
    low, high = torque_band
    assert low < package["torque_knm"] < high  # M = N/w inside Table 2's band

    # forward: the simulator's own eq. 7 at the package's angle, started 3 % off, settles
    # on Table 1's power (30 s = 20 T_NT: the start's error has decayed to 1e-9)
    start = replace(mine, g_f_kg_s=0.97 * mine.g_f_kg_s, n_t_rpm=0.97 * mine.n_t_rpm)
    sim = EngineSim(p, start, hold="speed")
    sim.a_diz_deg = package["a_di_deg"]
    settled = sim.run(30.0, dt_s=0.01, every=3000)[-1]
    assert settled["n_e_kw"] == pytest.approx(power_kw, rel=1e-6)
    assert settled["n_t_rpm"] == pytest.approx(package["n_t_rpm"], rel=1e-7)

    # and the package, left running 30 s (governor in power mode, brake holding the speed),
    # stays on that point: a steady state of its dynamics, not only of its inversion
    bench.run_for(30.0)
    after = bench.plant.snapshot()
    assert after["n_t_rpm"] == pytest.approx(package["n_t_rpm"], abs=0.5)
    assert after["n_e_kw"] == pytest.approx(power_kw, rel=1e-4)
    assert after["n_fr_rpm"] == pytest.approx(speed_rpm, abs=0.5)


# -- 2. small signal: a step of the gas-regulator angle ------------------------------


@pytest.mark.parametrize("step_deg", [2.0, -2.0])
@pytest.mark.parametrize("hold", ["fill", "speed"])
def test_gas_regulator_step_response_agrees(hold: Hold, step_deg: float) -> None:
    """A_DIZ steps by +-2 deg (about +-8 % power, the combustion factor stays 1) from
    nominal. n_T and N_E do not depend on the free turbine (eq. 7 below the power knee),
    so they must agree whatever holds it; n_FR is compared at a fixed fill."""
    bench = _package_bench(hold)
    a_diz = bench.plant.snapshot()["a_di_deg"] + step_deg
    bench.governor.set_mode("angle", a_diz)
    package = _record(bench, 20.0)
    sim = _sim(hold)
    sim.a_diz_deg = a_diz
    mine = sim.run(20.0, dt_s=0.002, every=5)  # a sample every 10 ms, as the package's
    times = [s["t_s"] for s in mine]
    # lags in the chain to each quantity: T_DI, T_GF, T_NT (+ the rotor for n_FR)
    chains = {"n_t_rpm": 3, "n_e_kw": 3} | ({"n_fr_rpm": 4} if hold == "fill" else {})
    for key, lags in chains.items():
        change = mine[-1][key] - mine[0][key]
        assert abs(change) > {"n_t_rpm": 50.0, "n_e_kw": 800.0, "n_fr_rpm": 100.0}[key]
        assert package[-1][key] - package[0][key] == pytest.approx(change, rel=1e-3)
        # the Euler time shift (module docstring) times the largest slope
        band = lags * PACKAGE_STEP_S / 2.0 * _largest_slope(mine, key)
        assert _worst(package, mine, key) < band, key
        # time to 63 %: about 2 s; Euler's lags run k*5 ms early (< 1 %), so 2 %
        t63_package = _time_to_share(times, [r[key] for r in package], 1.0 - math.exp(-1.0))
        t63_mine = _time_to_share(times, [s[key] for s in mine], 1.0 - math.exp(-1.0))
        assert t63_package == pytest.approx(t63_mine, rel=0.02), key


def test_the_residual_is_the_packages_euler_step() -> None:
    """The deviation of the gas-regulator step is integration error: at a 5x finer package
    step it shrinks about 5x (Euler is first order); a model difference would stay."""
    sim = _sim("fill")
    a_diz = sim.state[0] + 2.0
    sim.a_diz_deg = a_diz
    mine = sim.run(10.0, dt_s=0.002, every=1)  # every 2 ms
    worst: dict[float, float] = {}
    for step_s in (0.01, 0.002):
        bench = _package_bench("fill", solver_step_s=step_s)
        bench.governor.set_mode("angle", a_diz)
        package = _record(bench, 10.0)
        stride = round(step_s / 0.002)
        worst[step_s] = _worst(package, mine[::stride], "n_fr_rpm")
    assert worst[0.002] < worst[0.01] / 3.0


# -- 3. the free turbine's response to a torque step ---------------------------------


@pytest.mark.parametrize("k_n", [None, 0.0], ids=["profile-k_n", "k_n=0"])
@pytest.mark.parametrize("torque_step_knm", [1.0, -1.0])
def test_free_turbine_torque_step(torque_step_knm: float, k_n: float | None) -> None:
    """The brake's fill steps so that its torque steps by +-1 kN*m at 6,500 rpm with the
    engine's power held (angle mode: N_E = f3(n_T) does not see the free turbine)."""
    p = _sim_params() if k_n is None else replace(_sim_params(), k_n=k_n)
    delta_nm = 1000.0 * torque_step_knm
    start = steady_state(p, NOMINAL_RPM, NOMINAL_KW)
    torque0 = 1000.0 * NOMINAL_KW / (NOMINAL_RPM * RPM)
    new_fill = fill_for_torque(p, NOMINAL_RPM, torque0 + delta_nm)

    bench = _package_bench("fill", k_n=k_n)
    state = list(bench.plant.state)
    state[bench.plant.device_offset + 2] = new_fill  # the brake's fill state
    bench.plant.state = state
    package = _record(bench, 10.0)
    sim = EngineSim(p, start)
    sim.set_fill(new_fill)
    initial_rate = sim.rates(sim.state)[3]
    mine = sim.run(10.0, dt_s=0.002, every=5)

    # J from the profile: the free turbine's 38 kg*m^2 plus the brake rotor's 12
    assert p.inertia_kg_m2 == 50.0
    # acceleration = -dM/(J*pi/30); eq. 7's imbalance-rate term adds its jump
    # dN_C = K_N*dP/(T_N*n) = -K_N*dM*(pi/30)/T_N (about 5 % of it at the profile's K_N)
    expected = -delta_nm / (p.inertia_kg_m2 * RPM) - p.k_n * delta_nm * RPM / p.t_n_s
    assert initial_rate == pytest.approx(expected, rel=1e-9)
    # the package's first Euler step moves by its rate at the step: exactly that rate
    package_rate = (package[1]["n_fr_rpm"] - package[0]["n_fr_rpm"]) / PACKAGE_STEP_S
    assert package_rate == pytest.approx(expected, rel=1e-6)
    assert package[-1]["n_e_kw"] == pytest.approx(NOMINAL_KW, rel=1e-9)  # power held

    # the new Froude equilibrium, M(n)*w = N_E: about -/+ 120 rpm
    final = mine[-1]["n_fr_rpm"]
    assert final == pytest.approx(package[-1]["n_fr_rpm"], abs=0.05)
    residual = NOMINAL_KW * 1000.0 - mine[-1]["torque_knm"] * 1000.0 * final * RPM
    assert abs(residual) < 100.0  # W: settled (10 s is 15 mechanical time constants)
    # the trajectory: one first-order mechanical mode (plus the K_N lag), Euler-shifted
    band = 2 * PACKAGE_STEP_S / 2.0 * _largest_slope(mine, "n_fr_rpm")
    assert _worst(package, mine, "n_fr_rpm") < band
    times = [s["t_s"] for s in mine]
    t63_package = _time_to_share(times, [r["n_fr_rpm"] for r in package], 1.0 - math.exp(-1.0))
    t63_mine = _time_to_share(times, [s["n_fr_rpm"] for s in mine], 1.0 - math.exp(-1.0))
    assert t63_package == pytest.approx(t63_mine, rel=0.05)


# -- 4. large signal: a full fuel cut at nominal, the brake holding its fill ---------


def test_full_fuel_cut_power_follows_the_fuel_and_the_rotors_run_down() -> None:
    p = _sim_params()
    bench = _package_bench("fill")
    bench.plant.fuel_shutoff_open = False
    package = _record(bench, 10.0)
    bench_coast = _record(bench, 50.0)  # the gas generator's coast to standstill
    sim = _sim("fill")
    sim.fuel_on = False
    mine = sim.run(0.5, dt_s=0.0005, every=20)  # fine while the combustion ends
    mine += sim.run(9.5, dt_s=0.002, every=5)[1:]
    times = [s["t_s"] for s in mine]

    # Power follows the fuel (T_GF = 0.1 s and the combustion factor), not the rotor lag:
    # half the power is gone after ~0.05 s, all of it (flame out) within 0.2 s. Euler
    # runs the fuel line's lag 5 % fast (tau_eff = 0.095 s): 3 ms at the half-power time,
    # plus the 10 ms sample grid.
    half_package = _time_to_share(times, [r["n_e_kw"] for r in package], 0.5)
    half_mine = _time_to_share(times, [s["n_e_kw"] for s in mine], 0.5)
    assert 0.03 < half_mine < 0.08
    assert half_package == pytest.approx(half_mine, abs=0.015)
    assert package[20]["n_e_kw"] == 0.0 and mine[20]["n_e_kw"] == 0.0  # at 0.2 s
    assert not bench.plant.flame_on and not sim.lit

    # The gas generator: while the flame still burns lean (fuel ratio 0.75 -> 0.3, i.e.
    # T_GF*ln(0.75/0.3) = 0.092 s) the package blends its rate toward the unfired drag -D
    # with the combustion factor, the simulator keeps eq. 7's rate (floored at -D): the
    # two differ by at most D(10,650 rpm) = 2,060 rpm/s over 0.092 s, 190 rpm; after that
    # both run down unfired, dn_T/dt = -D, by the same closed form.
    lean_s = p.t_gf_s * math.log(p.combustion_full_ratio / p.lean_blowout_ratio)
    bound_rpm = (p.drag_decel_rpm_s + p.friction_decel_rpm_s) * lean_s
    assert _worst(package, mine, "n_t_rpm") < bound_rpm
    # Neither runs down faster than the unfired drag from the cut (its closed form), nor
    # later than that closed form started after the lean phase; Euler on dn/dt = -D at
    # 10 ms drifts by under 5 rpm over the whole coast.
    for sample in mine:
        assert sample["n_t_rpm"] >= unfired_run_down_rpm(p, 10650.0, sample["t_s"]) - 0.01
    coast = package + bench_coast[1:]
    coast_times = [k * PACKAGE_STEP_S for k in range(len(coast))]
    for t_s, record in zip(coast_times, coast, strict=True):
        fastest = unfired_run_down_rpm(p, 10650.0, t_s)
        slowest = unfired_run_down_rpm(p, 10650.0, max(t_s - lean_s, 0.0))
        assert fastest - 5.0 <= record["n_t_rpm"] <= slowest + 5.0
    # the docstring's numbers: half speed in about 5 s, standstill in about 45 s
    # (closed form: 4.97 s and 43.0 s); the package within the lean phase's delay
    stop_s = unfired_stop_time_s(p, 10650.0)
    half_s = stop_s - unfired_stop_time_s(p, 5325.0)
    assert 4.5 < half_s < 5.5 and 40.0 < stop_s < 50.0
    below_half = [t for t, r in zip(coast_times, coast, strict=True) if r["n_t_rpm"] < 5325.0]
    stopped = [t for t, r in zip(coast_times, coast, strict=True) if r["n_t_rpm"] <= 0.0]
    assert half_s - 0.02 <= below_half[0] <= half_s + lean_s + 0.02
    assert stop_s - 0.5 <= stopped[0] <= stop_s + lean_s + 0.5

    # The free turbine: with the power gone the brake decelerates it along Froude's law,
    # J*w*dw/dt = -M(n)*w (about 3,400 rpm/s at first, 1,030 rpm after 10 s). The
    # difference is the power's tail (Euler's 5 % faster fuel line: ~5 ms of 12 MW,
    # 60 kJ, ~17 rpm) plus Euler on the deceleration itself (h/2 times the largest
    # deceleration, 17 rpm).
    omega = NOMINAL_RPM * RPM
    energy_rpm = NOMINAL_KW * 1000.0 * 0.05 * p.t_gf_s / (p.inertia_kg_m2 * omega * RPM)
    band = energy_rpm + PACKAGE_STEP_S / 2.0 * _largest_slope(mine, "n_fr_rpm")
    assert _worst(package, mine, "n_fr_rpm") < band
    for k in (100, 500, 1000):  # decelerations at 1, 5 and 10 s within 2 %
        rate_package = (package[k]["n_fr_rpm"] - package[k - 1]["n_fr_rpm"]) / PACKAGE_STEP_S
        rate_mine = (mine[k]["n_fr_rpm"] - mine[k - 1]["n_fr_rpm"]) / PACKAGE_STEP_S
        assert rate_package == pytest.approx(rate_mine, rel=0.02)


# -- 5. large signal: the free-turbine overspeed trip after a full load loss ---------


def _peak_after_cut(p: Params, cut_after_s: float) -> tuple[float, float]:
    """(crossing time of 7,250 rpm, peak n_FR) of the simulator after a total load loss at
    nominal (the brake's water torque gone, its windage and friction left), the fuel cut
    ``cut_after_s`` after the load loss."""
    sim = _sim("fill", p)
    sim.set_fill(0.0)  # M = k*n^2*e + friction: what a fully cavitated brake keeps
    crossing, peak, dt = math.inf, 0.0, 0.0005
    while sim.time_s < 1.0:
        if sim.fuel_on and sim.time_s >= cut_after_s - 1e-9:
            sim.fuel_on = False
        sim.run(dt, dt_s=dt, every=1)
        if crossing == math.inf and sim.state[3] >= 7250.0:
            crossing = sim.time_s
        peak = max(peak, sim.state[3])
    return crossing, peak


def test_full_load_loss_overspeed_peak_agrees() -> None:
    """The package's bundled scenario (complete cavitation at 12 MW, the 1 kHz trip at
    7,250 rpm shuts the fuel off) against the simulator's rotor and combustion."""
    p = _sim_params()
    result = run_offline(load_profile(), load_scenario("full-load-loss"))
    onset = next(e.t_s for e in result.timeline if e.kind == "mark")
    trip = next(e.t_s for e in result.timeline if e.text.startswith("TRIP ft_overspeed:"))
    peak_text = next(e.text for e in result.timeline if e.text.startswith("ft_overspeed: peak"))
    peak_package = float(peak_text.split("peak ")[1].split(" rpm")[0])
    # (the logged peak is the 1 kHz speed channel's, followed every control cycle; the
    # record's 0.1 s save step misses it)
    assert max(result.record.column("n_fr_rpm")) <= peak_package + 1.0
    trip_after_s = trip - onset
    # the unloaded rotor: (N_E - M_windage*w)/(J*w) plus K_N's jump, ~3,430 rpm/s
    crossing, _ = _peak_after_cut(p, math.inf)
    assert 0.2 < crossing < 0.27
    # the package sees the crossing at its next 10 ms control cycle (1 kHz channel, 0.5 rpm
    # noise: a few ms of 3,430 rpm/s at most)
    assert crossing - 0.002 <= trip_after_s <= crossing + PACKAGE_STEP_S + 0.002
    # The peak with the fuel cut at the package's trip instant, and one solver step later
    # (the shut-off acts on the plant's next step): ~7,420 and ~7,450 rpm. The package's
    # Euler fuel line runs 5 % fast (T_GF 0.095 s): ~60 kJ less of the power's tail, 15
    # rpm lower; 20 rpm covers it.
    _, peak_at_trip = _peak_after_cut(p, trip_after_s)
    _, peak_late = _peak_after_cut(p, trip_after_s + PACKAGE_STEP_S)
    assert peak_at_trip - 20.0 <= peak_package <= peak_late + 20.0
    assert peak_late < 7500.0  # the never-exceed speed, in the simulator too
