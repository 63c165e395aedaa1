"""The record generator for the identification tests, checked by itself (not hilgw).

:mod:`independent.id_records` makes the records issue 19's identification tests fit:
an engine with its own curves and the issue's time constants, on a cube-law brake or a
power loop, with the issue's noise. These tests hold it to what those tests rely on: the
levels settle, the loads are the laws they claim, the noise has the asked sigma and the
seeds differ, the curves are not the profile's, the integrator step is fine enough.
"""

from __future__ import annotations

import csv
import math
from itertools import pairwise
from pathlib import Path

import numpy as np
import pytest

from independent.engine_sim import InverseTable, Table, params_from_profile
from independent.id_records import (
    COLUMNS,
    DEFAULT_LEVELS_DEG,
    ISSUE_NOISE,
    NO_NOISE,
    NOMINAL_FILL,
    NOMINAL_KW,
    NOMINAL_RPM,
    POWER_START_RPM,
    SPEED_RANGE_RPM,
    TRUTH_K_N,
    Load,
    Record,
    cube_speed_rpm,
    engine_power_kw,
    load_pulse_record,
    own_params,
    program_record,
    step_records,
    write_csv,
)

HOLD_S = 40.0
SAMPLE_S = 0.1
ROWS_PER_LEVEL = round(HOLD_S / SAMPLE_S)
MEASURED = tuple(ISSUE_NOISE.sigmas())


def _truth(load: Load) -> Record:
    return program_record(own_params(), seed=0, load=load, noise=NO_NOISE)


def _level(record: Record, k: int) -> dict[str, np.ndarray]:
    """Level k's rows (its command in effect), the last row going with the last level."""
    stop = (k + 1) * ROWS_PER_LEVEL + (1 if k == len(DEFAULT_LEVELS_DEG) - 1 else 0)
    return {name: values[k * ROWS_PER_LEVEL : stop] for name, values in record.items()}


@pytest.mark.parametrize("load", ["cube", "power"])
def test_every_level_settles_and_the_levels_differ(load: Load) -> None:
    record = _truth(load)
    assert record["time_s"].size == len(DEFAULT_LEVELS_DEG) * ROWS_PER_LEVEL + 1
    assert np.array_equal(record["time_s"], np.arange(record["time_s"].size) * SAMPLE_S)
    ends = []
    for k, angle in enumerate(DEFAULT_LEVELS_DEG):
        level = _level(record, k)
        assert np.all(level["a_diz_deg"] == angle)
        last = {name: values[-round(10.0 / SAMPLE_S) :] for name, values in level.items()}
        for name, sigma in ISSUE_NOISE.sigmas().items():
            drift = float(np.ptp(last[name]))
            assert drift < sigma, (k, name, drift)
        ends.append({name: float(level[name][-1]) for name in MEASURED})
    first = _level(record, 0)  # starts steady: nothing moves before the first step
    for name in MEASURED:
        assert np.ptp(first[name]) < 1e-6 * abs(first[name][0]), name
    for before, after in pairwise(ends):  # each step moves the engine
        for name in ("a_di_deg", "g_f_kg_s", "n_t_rpm", "load_power_kw"):
            assert abs(after[name] - before[name]) > 10.0 * ISSUE_NOISE.sigmas()[name], name
    n_fr = record["n_fr_rpm"]
    assert SPEED_RANGE_RPM[0] <= n_fr.min() and n_fr.max() <= SPEED_RANGE_RPM[1]


def test_the_engine_stays_on_eq7_without_the_combustion_limit() -> None:
    """The fuel ratio G_F/G_ss(n_T) stays above 0.75 (the combustion factor's full
    ratio) on the default program, so the records are eq. 7 alone."""
    p = own_params()
    steady_fuel = InverseTable(p.f2)
    for load in ("cube", "power"):
        record = _truth(load)
        ratio = [
            g / steady_fuel(n) for g, n in zip(record["g_f_kg_s"], record["n_t_rpm"], strict=True)
        ]
        assert min(ratio) > p.combustion_full_ratio


def test_at_a_held_fill_the_load_follows_the_cube_law() -> None:
    record = _truth("cube")
    coefficient = record["load_power_kw"] / record["n_fr_rpm"] ** 3
    nominal = NOMINAL_KW / NOMINAL_RPM**3  # the fill is the one of the nominal point
    assert np.max(np.abs(coefficient / nominal - 1.0)) < 1e-9
    assert np.ptp(record["n_fr_rpm"]) > 2000.0  # over a wide range of speeds
    assert record["n_fr_rpm"][0] == pytest.approx(cube_speed_rpm(own_params(), 30.0))


def test_the_power_loop_holds_its_setpoint_through_its_lag() -> None:
    record = _truth("power")
    assert record["n_fr_rpm"][0] == POWER_START_RPM
    previous = engine_power_kw(own_params(), DEFAULT_LEVELS_DEG[0])
    assert record["load_power_kw"][0] == pytest.approx(previous, rel=1e-12)  # balanced
    for k, angle in enumerate(DEFAULT_LEVELS_DEG):
        setpoint = engine_power_kw(own_params(), angle)
        power = _level(record, k)["load_power_kw"]
        assert power[-1] == pytest.approx(setpoint, rel=1e-9), k
        if k:  # one second into the level: the first-order lag of 1 s, 63.2 % of the step
            expected = previous + (1.0 - math.exp(-1.0)) * (setpoint - previous)
            assert power[round(1.0 / SAMPLE_S)] == pytest.approx(expected, rel=1e-6), k
        previous = setpoint
    # the speed is left where each transient put it: it moves, and stays in range
    ends = [float(_level(record, k)["n_fr_rpm"][-1]) for k in range(len(DEFAULT_LEVELS_DEG))]
    assert max(abs(b - a) for a, b in pairwise(ends)) > 100.0


@pytest.mark.parametrize("load", ["cube", "power"])
def test_the_noise_has_the_asked_sigma_and_no_bias(load: Load) -> None:
    truth = _truth(load)
    for seed in range(5):
        record = program_record(own_params(), seed=seed, load=load)
        assert np.array_equal(record["time_s"], truth["time_s"])
        assert np.array_equal(record["a_diz_deg"], truth["a_diz_deg"])  # the command: exact
        for name, sigma in ISSUE_NOISE.sigmas().items():
            error = record[name] - truth[name]
            assert np.std(error) == pytest.approx(sigma, rel=0.2), (seed, name)
            assert abs(np.mean(error)) < 4.0 * sigma / math.sqrt(error.size), (seed, name)


def test_seeds_and_streams_draw_different_noise() -> None:
    p = own_params()
    truth = _truth("cube")
    noise = {seed: program_record(p, seed=seed)["n_t_rpm"] - truth["n_t_rpm"] for seed in (1, 2)}
    again = program_record(p, seed=1)["n_t_rpm"] - truth["n_t_rpm"]
    assert np.array_equal(noise[1], again)  # a seed reproduces its record
    assert abs(np.corrcoef(noise[1], noise[2])[0, 1]) < 0.1
    steps = step_records(p, seed=1, step_deg=0.0)  # the same program in both streams
    inc, dec = (steps[name]["n_t_rpm"] for name in ("increase", "decrease"))
    assert abs(np.corrcoef(inc - inc.mean(), dec - dec.mean())[0, 1]) < 0.1
    # the records were simulated once: the seeds share the cached noiseless run
    record = program_record(p, seed=3)
    record["n_t_rpm"][:] = 0.0  # a caller's edit touches its own copy only
    assert np.array_equal(_truth("cube")["n_t_rpm"], truth["n_t_rpm"])


def _relative_gap(mine: Table, prior: Table, xs: np.ndarray) -> float:
    own = np.array([mine(float(x)) for x in xs])
    theirs = np.array([prior(float(x)) for x in xs])
    return float(np.max(np.abs(own / theirs - 1.0)))


def test_the_curves_are_not_the_profiles_but_in_its_ranges() -> None:
    """Over the working range (A_DI 20-55 deg, G_F 0.2-0.8 kg/s, n_T 8,300-10,900 rpm) each
    curve is more than 3 % off the default profile's somewhere and never 30 % off: the
    profile is a sensible but wrong prior. The tables have their own nodes."""
    mine, prior = own_params(), params_from_profile()
    ranges = {
        "f1": np.linspace(20.0, 55.0, 71),
        "f2": np.linspace(0.2, 0.8, 61),
        "f3": np.linspace(8300.0, 10900.0, 53),
    }
    for name, xs in ranges.items():
        gap = _relative_gap(getattr(mine, name), getattr(prior, name), xs)
        assert 0.03 < gap < 0.30, (name, gap)
        ours, theirs = getattr(mine, name), getattr(prior, name)
        assert ours.xs[1:-1] != theirs.xs[1:-1]
        assert ours.xs[0] == theirs.xs[0] and abs(ours.xs[-1] / theirs.xs[-1] - 1.0) < 0.05
    # the steady power at an angle: the composition differs too, by 3-30 %
    gaps = [engine_power_kw(mine, a) / engine_power_kw(prior, a) - 1.0 for a in (30, 40, 50)]
    assert max(abs(g) for g in gaps) > 0.03 and max(abs(g) for g in gaps) < 0.3


def test_the_truth_has_the_issues_time_constants() -> None:
    """Read off noiseless records: A_DI reaches 63.2 % of a step after T_DI = 0.35 s, and
    a torque step at rest decelerates the rotor as 180 kg*m^2 would."""
    truth = own_params()
    records = step_records(truth, seed=0, noise=NO_NOISE, from_deg=40.0, step_deg=4.0)
    up = records["increase"]
    start = ROWS_PER_LEVEL  # the row where the step's command starts
    t = up["time_s"][start:] - up["time_s"][start]
    rise = np.interp(truth.t_di_s, t, up["a_di_deg"][start:])
    assert rise == pytest.approx(40.0 + (1.0 - math.exp(-1.0)) * 4.0, abs=0.02)
    assert (truth.t_di_s, truth.t_gf_s, truth.t_nt_s) == (0.35, 0.15, 1.2)
    assert truth.inertia_kg_m2 == 180.0 and truth.k_n == 0.0
    # a fill step of 15 % at rest: n_FR starts falling at dM/(J*pi/30) rpm/s, J = 180 kg*m^2
    pulse = load_pulse_record(truth, seed=0, noise=NO_NOISE, pulses=(0.15,), sample_s=0.01)
    at = round(20.0 / 0.01)  # the pulse's first row
    n_fr = pulse["n_fr_rpm"]
    torque_step = (
        truth.brake_k_nm_per_rpm2
        * n_fr[at] ** 2
        * (1.0 - truth.brake_empty_share)
        * NOMINAL_FILL
        * 0.15
    )
    slope = (n_fr[at + 1] - n_fr[at]) / 0.01
    assert slope == pytest.approx(-torque_step / (180.0 * math.pi / 30.0), rel=0.01)


@pytest.mark.parametrize("levels", [2, 3])
@pytest.mark.parametrize("load", ["cube", "power"])
def test_step_records_go_up_and_down_over_the_same_levels(levels: int, load: Load) -> None:
    records = step_records(own_params(), seed=0, levels=levels, load=load, noise=NO_NOISE)
    up, down = records["increase"], records["decrease"]
    angles = [40.0 + 4.0 * k for k in range(levels)]
    assert up["time_s"].size == down["time_s"].size == levels * ROWS_PER_LEVEL + 1
    for k in range(levels):
        rows = slice(k * ROWS_PER_LEVEL, (k + 1) * ROWS_PER_LEVEL)
        assert np.all(up["a_diz_deg"][rows] == angles[k])
        assert np.all(down["a_diz_deg"][rows] == angles[::-1][k])
    # the step's row carries the new command and the state from before it
    assert up["a_diz_deg"][ROWS_PER_LEVEL] == angles[1]
    assert up["a_di_deg"][ROWS_PER_LEVEL] == pytest.approx(angles[0], abs=1e-9)
    # each settles where the other starts (the same steady engine: eq. 7 at rest)
    for name in ("a_di_deg", "g_f_kg_s", "n_t_rpm", "load_power_kw"):
        assert up[name][-1] == pytest.approx(down[name][0], rel=1e-6), name
        assert down[name][-1] == pytest.approx(up[name][0], rel=1e-6), name
    if load == "cube":  # on the cube law the speed is set by the level too
        assert up["n_fr_rpm"][-1] == pytest.approx(down["n_fr_rpm"][0], rel=1e-6)


@pytest.mark.parametrize("load", ["cube", "power"])
def test_load_pulses_excite_the_imbalance_rate_term_when_the_truth_has_one(load: Load) -> None:
    """The n_FR difference a K_N truth makes is K_N*dP/n_FR after a step of the imbalance
    (the lag's integral): ~10 rpm here, over three times the noise."""
    plain, with_k_n = own_params(), own_params(k_n=TRUTH_K_N)
    a = load_pulse_record(plain, seed=0, noise=NO_NOISE, load=load)
    b = load_pulse_record(with_k_n, seed=0, noise=NO_NOISE, load=load)
    settled = round(20.0 / SAMPLE_S)
    assert np.array_equal(a["n_fr_rpm"][:settled], b["n_fr_rpm"][:settled])  # steady alike
    power = a["load_power_kw"]
    # the pulses are 10-20 % of the settled load (the power loop's after its 1 s lag)
    peak = np.max(np.abs(power / power[0] - 1.0))
    assert 0.15 < peak < 0.25
    difference = np.abs(b["n_fr_rpm"] - a["n_fr_rpm"])
    expected = TRUTH_K_N * 1000.0 * np.max(np.abs(power - power[0])) / a["n_fr_rpm"][0]
    assert 0.5 * expected < difference.max() < 1.5 * expected
    assert difference.max() > 2.0 * ISSUE_NOISE.n_fr_rpm
    # and it fades out (on the power loop, where nothing returns the speed, to what the
    # pulses up and down leave over: their terms cancel but for the 1/n_FR of each)
    assert np.abs(b["n_fr_rpm"][-1] - a["n_fr_rpm"][-1]) < 0.1 * ISSUE_NOISE.n_fr_rpm
    assert a["a_diz_deg"].min() == a["a_diz_deg"].max() == 45.0


def test_the_integrator_step_is_fine_enough() -> None:
    """The default 10 ms RK4 step against 2.5 ms on a step up and down: the difference
    stays below a hundredth of every column's noise."""
    p = own_params()
    for load in ("cube", "power"):
        coarse, fine = (
            program_record(
                p,
                seed=0,
                levels_deg=(40.0, 48.0, 40.0),
                hold_s=15.0,
                load=load,
                noise=NO_NOISE,
                dt_s=dt_s,
            )
            for dt_s in (0.01, 2.5e-3)
        )
        for name, sigma in ISSUE_NOISE.sigmas().items():
            assert np.max(np.abs(coarse[name] - fine[name])) < 0.01 * sigma, (load, name)


@pytest.mark.parametrize("levels", [(20.0,), (56.0,), (58.0,)])
def test_a_program_outside_the_benchs_range_is_refused(levels: tuple[float, ...]) -> None:
    """20 deg settles under 3,000 rpm on the cube law, 56 deg over 7,000 rpm; at 58 deg the
    brake at its held fill cannot absorb the engine's power at all."""
    with pytest.raises(ValueError, match=r"3000\.\.7000 rpm|cannot absorb"):
        program_record(own_params(), seed=0, levels_deg=levels)


def test_write_csv_keeps_every_value(tmp_path: Path) -> None:
    record = step_records(own_params(), seed=4)["decrease"]
    path = write_csv(tmp_path / "dec.csv", record)
    with path.open(encoding="utf-8", newline="") as handle:
        rows = list(csv.reader(handle))
    assert tuple(rows[0]) == COLUMNS
    table = np.array([[float(v) for v in row] for row in rows[1:]])
    for k, name in enumerate(COLUMNS):
        assert np.array_equal(table[:, k], record[name]), name
