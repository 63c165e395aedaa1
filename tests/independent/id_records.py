"""Records for the identification tests from an engine that is not the package's.

Issue 19 asks that ``hilgw identify`` be tested on records made by a small simulator
written for the tests only: it shares no code and no curves with the package. The model
and the integrator are :mod:`independent.engine_sim`'s (imports nothing from hilgw's
plant, control or runtime); this module gives it its *own* truth and writes the records:

* :func:`own_params`: static characteristics f1, f2, f3 that are analytic curves of this
  file (:func:`f1_kg_s`, :func:`f2_rpm`, :func:`f3_kw`), tabulated on nodes of this file, in
  the default profile's physical ranges but apart from its tables over the working range
  (A_DI 20-55 deg, G_F 0.2-0.8 kg/s, n_T 8,300-10,900 rpm): f1 by -4 to +8 %, f2 by -2 to
  +4 % in speed (-12 to +14 % in fuel flow at a speed), f3 by +4 to +12 %, so the default
  profile is a sensible but wrong prior; the issue's time constants
  (T_DI 0.35 s, T_GF 0.15 s, T_NT 1.2 s), 180 kg*m^2 of rotor inertia, K_N = 0 unless
  overridden (:data:`TRUTH_K_N` for a truth that has one); a Froude brake whose torque
  coefficient puts the nominal point (12,000 kW at 6,500 rpm) at half fill, without
  bearing friction, so at a held fill the load is exactly N_G = c*n_FR^3.
* :func:`program_record`: settled A_DIZ levels, starting steady, the loading system either
  a brake at a held fill (``load="cube"``, N_G follows n_FR^3) or a dynamometer's power
  loop (``load="power"``: N_G follows its setpoint through a 1 s lag; the setpoint steps at
  each level's start to that level's steady engine power, so every level settles, n_FR
  where the transient left it: the free turbine has no speed-dependent load to return it).
* :func:`step_records` (a step up and a step down, two or three levels),
  :func:`load_pulse_record` (fill or power-setpoint pulses at a settled point, which excite
  K_N's imbalance-rate term when the truth has one), :func:`write_csv`.

Measurement noise is the issue's (:data:`ISSUE_NOISE`): Gaussian, independent per sample,
5 rpm on n_T, 3 rpm on n_FR, 2 g/s on G_F, 40 kW on N_G, 0.02 deg on A_DI; the command
A_DIZ is exact. The seed only draws the noise: the noiseless run is simulated once per
program and cached (:func:`_trajectory`), so records with five seeds cost one simulation.

Integration: the simulator's RK4 at 10 ms (:data:`DT_S`), checked against 2.5 ms on the
default program (:data:`DEFAULT_LEVELS_DEG`, 320 s, both loads): the largest differences
are 5.6e-6 rpm on n_T, 1.2e-6 rpm on n_FR, 1.0e-8 kg/s on G_F, 2.9e-8 deg on A_DI and
1.8e-6 kW on N_G, six orders below the noise (at 5 ms: 3.2e-7 rpm, 6.2e-8 rpm, 6.5e-10
kg/s, 1.7e-9 deg, 1.0e-7 kW). A 320 s record took 1.0-2.4 s at 10 ms and 2.9-6 s at 5 ms
on the shared two-core test machine, hence 10 ms. A step down of more than about 15 deg
from 52 deg takes the fuel ratio G_F/G_ss(n_T) under 0.75 (0.74 at 16 deg, 0.71 at 18),
where the simulator's combustion factor cuts N_E (the package models the same limit): the
records then leave eq. 7 alone, and the factor's kink raised the 10 ms error to 5e-3-1e-2
rpm on n_FR on a program with a 20 deg step down (still under 1 % of the noise). The
default program's ratio stays above 0.8.

Rows follow run.csv's convention: a row's ``a_diz_deg`` is the command in effect from that
row's time on, so the row where a level starts carries the new command and the state from
before the step.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, fields, replace
from functools import cache
from pathlib import Path
from typing import Any, Literal

import numpy as np
from scipy.optimize import brentq

from independent.engine_sim import (
    LARGE_SIGNAL_DEFAULTS,
    RPM,
    EngineSim,
    Params,
    Steady,
    Table,
    brake_torque_nm,
)

#: what loads the free turbine: a brake at a held fill, or a power loop
Load = Literal["cube", "power"]
Record = dict[str, np.ndarray]
#: a record's columns, in the order :func:`write_csv` writes them
COLUMNS = ("time_s", "a_diz_deg", "a_di_deg", "g_f_kg_s", "n_t_rpm", "n_fr_rpm", "load_power_kw")

NOMINAL_RPM = 6500.0
NOMINAL_KW = 12000.0
NOMINAL_FILL = 0.5  # the brake's fill at the nominal point: mid-range
BRAKE_EMPTY_SHARE = 0.015
#: the speeds the records must stay inside (the brake's and the test program's range)
SPEED_RANGE_RPM = (3000.0, 7000.0)
#: where a power-loop record starts: above mid-range, since a program up and down in turn
#: drifts down (see :func:`program_record`)
POWER_START_RPM = 6000.0
DT_S = 0.01
#: eight levels, up and down in turn (no step down over 10 deg), n_FR between about 3,970
#: and 6,680 rpm on the cube load (4,830 to 6,000 rpm on the power loop from 6,000 rpm)
DEFAULT_LEVELS_DEG = (30.0, 42.0, 36.0, 50.0, 40.0, 53.0, 44.0, 34.0)
#: K_N [rpm^2/W] for a truth with the imbalance-rate term (own_params(k_n=TRUTH_K_N))
TRUTH_K_N = 0.05


@dataclass(frozen=True)
class Noise:
    """Standard deviations of the measurement noise, per measured column."""

    a_di_deg: float = 0.02
    g_f_kg_s: float = 0.002
    n_t_rpm: float = 5.0
    n_fr_rpm: float = 3.0
    load_power_kw: float = 40.0

    def sigmas(self) -> dict[str, float]:
        return {f.name: float(getattr(self, f.name)) for f in fields(self)}


ISSUE_NOISE = Noise()
NO_NOISE = Noise(0.0, 0.0, 0.0, 0.0, 0.0)


# -- the truth's own static characteristics ------------------------------------------


def f1_kg_s(a_di_deg: float) -> float:
    """The metering valve: a gently convex polynomial, G_FS = 7.317e-3*A + 1.2167e-4*A^2
    (0.195 kg/s at 20 deg, 0.67 kg/s at 50 deg)."""
    return 7.317e-3 * a_di_deg + 1.2167e-4 * a_di_deg * a_di_deg


def f2_rpm(g_f_kg_s: float) -> float:
    """The gas generator's speed line: a concave power law, n_TS = 10,450*(G/0.65)^0.191."""
    return 10450.0 * (g_f_kg_s / 0.65) ** 0.191 if g_f_kg_s > 0.0 else 0.0


def f3_kw(n_t_rpm: float) -> float:
    """The available power: a power law, N_E = 12,600 kW*(n_T/10,650)^10.25."""
    return 12600.0 * (n_t_rpm / 10650.0) ** 10.25 if n_t_rpm > 0.0 else 0.0


F1_NODES_DEG = (0.0, 3.0, 7.0, 11.0, 16.0, 21.0, 26.0, 31.0, 36.0, 41.0, 46.0, 51.0, 56.0, 60.0)
F2_NODES_KG_S = (0.0, 0.02, 0.04, 0.08, 0.13, 0.2, 0.28, 0.37, 0.46, 0.56, 0.66, 0.76, 0.86, 0.96)
F3_NODES_RPM = (
    *(0.0, 4500.0, 5500.0, 6500.0, 7250.0, 7750.0, 8250.0, 8750.0, 9250.0),
    *(9600.0, 9900.0, 10150.0, 10400.0, 10600.0, 10800.0, 11000.0, 11200.0),
)


def _tabulate(curve: Callable[[float], float], nodes: Sequence[float]) -> Table:
    return Table(nodes, [curve(x) for x in nodes])


def _brake_coefficient_nm_per_rpm2() -> float:
    """k of M = k*n^2*(e + (1 - e)*fill) absorbing the nominal power at the nominal
    speed at :data:`NOMINAL_FILL`."""
    torque = 1000.0 * NOMINAL_KW / (NOMINAL_RPM * RPM)
    share = BRAKE_EMPTY_SHARE + (1.0 - BRAKE_EMPTY_SHARE) * NOMINAL_FILL
    return torque / (NOMINAL_RPM**2 * share)


@cache
def own_params(**overrides: Any) -> Params:
    """The truth of issue 19's example, its own curves; ``overrides`` replace fields
    (e.g. ``k_n=TRUTH_K_N``). Cached, so equal overrides give the same object (and the
    records' cache its hits)."""
    truth = Params(
        t_di_s=0.35,
        t_gf_s=0.15,
        t_nt_s=1.2,
        a_di_max_deg=60.0,
        f1=_tabulate(f1_kg_s, F1_NODES_DEG),
        f2=_tabulate(f2_rpm, F2_NODES_KG_S),
        f3=_tabulate(f3_kw, F3_NODES_RPM),
        inertia_kg_m2=180.0,
        k_n=0.0,
        t_n_s=0.5,
        n_floor_rpm=300.0,
        brake_k_nm_per_rpm2=_brake_coefficient_nm_per_rpm2(),
        brake_empty_share=BRAKE_EMPTY_SHARE,
        brake_max_torque_nm=28000.0,
        brake_max_power_w=16.0e6,
        brake_friction_nm=0.0,
        **LARGE_SIGNAL_DEFAULTS,
    )
    return replace(truth, **overrides)


# -- steady states -------------------------------------------------------------------


def engine_power_kw(p: Params, a_di_deg: float) -> float:
    """N_E at rest with the metering valve at ``a_di_deg``: f3(f2(f1(A_DI))), ambient
    corrected as the simulator does."""
    n_t = p.f2(p.f1(a_di_deg) / p.flow_factor) * p.speed_factor
    return p.f3(n_t / p.speed_factor) * p.flow_factor


def steady_at(p: Params, a_di_deg: float, n_fr_rpm: float, fill: float) -> Steady:
    """The engine at rest at ``a_di_deg``, the free turbine at ``n_fr_rpm``."""
    g_f = p.f1(a_di_deg)
    n_t = p.f2(g_f / p.flow_factor) * p.speed_factor
    return Steady(a_di_deg, g_f, n_t, n_fr_rpm, fill)


def cube_speed_rpm(p: Params, a_di_deg: float, fill: float = NOMINAL_FILL) -> float:
    """The speed at which the brake at ``fill`` absorbs the engine's power at ``a_di_deg``."""
    target_w = 1000.0 * engine_power_kw(p, a_di_deg)

    def surplus(n_rpm: float) -> float:
        return brake_torque_nm(p, n_rpm, fill) * n_rpm * RPM - target_w

    low, high = p.n_floor_rpm, 12000.0
    if surplus(high) <= 0.0:
        raise ValueError(f"the brake at fill {fill} cannot absorb {target_w / 1e3:.0f} kW")
    return float(brentq(surplus, low, high, xtol=1e-10))


# -- the runs ------------------------------------------------------------------------

#: one stretch of a program: (duration_s, A_DIZ [deg], load factor), the factor
#: multiplying the held fill (cube) or the level's steady power (power loop)
Segment = tuple[float, float, float]


@cache
def _trajectory(
    p: Params,
    segments: tuple[Segment, ...],
    load: Load,
    start_rpm: float,
    sample_s: float,
    dt_s: float,
) -> Record:
    """The noiseless record of a program (read-only arrays; cached: seeds reuse it)."""
    every = round(sample_s / dt_s)
    if every < 1 or not math.isclose(every * dt_s, sample_s, rel_tol=1e-9):
        raise ValueError(f"sample_s {sample_s} is not a multiple of the step {dt_s}")
    for duration, angle, factor in segments:
        if not 0.0 <= angle <= p.a_di_max_deg:
            raise ValueError(f"A_DIZ {angle} deg outside 0..{p.a_di_max_deg} deg")
        if not math.isclose(duration / sample_s, round(duration / sample_s), abs_tol=1e-9):
            raise ValueError(f"a stretch of {duration} s is not a whole number of samples")
        if factor <= 0.0:
            raise ValueError(f"load factor {factor} must be positive")
    first_angle, first_factor = segments[0][1], segments[0][2]
    if load == "cube":
        fill = NOMINAL_FILL * first_factor
        start = steady_at(p, first_angle, cube_speed_rpm(p, first_angle, fill), fill)
        sim = EngineSim(p, start, hold="fill")
    else:
        sim = EngineSim(p, steady_at(p, first_angle, start_rpm, NOMINAL_FILL), hold="power")
    rows: list[tuple[float, ...]] = []
    factor_before = first_factor
    for duration, angle, factor in segments:
        sim.a_diz_deg = angle  # in effect from this row on (run.csv's convention)
        # a pulse of the load is not clocked with the recorder: it acts half a sample
        # after the row (the brake's valve or the power loop runs on its own clock), so
        # the load taken linear between rows has the pulse's energy right on average;
        # a level's own setpoint steps with its A_DIZ, at the row
        delay = every // 2 if factor != factor_before else 0
        factor_before = factor
        steps = round(duration / dt_s)
        start_s = sim.time_s
        for k in range(steps):
            if k % every == 0:
                rows.append(_row(sim.sample(), angle))
            if k == delay:
                if load == "cube":
                    sim.set_fill(NOMINAL_FILL * factor)
                else:
                    sim.set_power_kw(engine_power_kw(p, angle) * factor)
            sim.step(dt_s)
            sim.time_s = start_s + (k + 1) * dt_s
    rows.append(_row(sim.sample(), segments[-1][1]))
    table = np.array(rows)
    table[:, 0] = np.arange(len(rows)) * sample_s
    n_fr = table[:, COLUMNS.index("n_fr_rpm")]
    if n_fr.min() < SPEED_RANGE_RPM[0] or n_fr.max() > SPEED_RANGE_RPM[1]:
        raise ValueError(
            f"n_FR runs {n_fr.min():.0f}..{n_fr.max():.0f} rpm, outside "
            f"{SPEED_RANGE_RPM[0]:.0f}..{SPEED_RANGE_RPM[1]:.0f} rpm: choose other levels"
        )
    table.flags.writeable = False
    return {name: table[:, k] for k, name in enumerate(COLUMNS)}


def _row(sample: dict[str, float], a_diz_deg: float) -> tuple[float, ...]:
    load_kw = sample["torque_knm"] * sample["n_fr_rpm"] * RPM
    return (
        *(sample["t_s"], a_diz_deg, sample["a_di_deg"], sample["g_f_kg_s"]),
        *(sample["n_t_rpm"], sample["n_fr_rpm"], load_kw),
    )


def _record(
    p: Params,
    segments: Sequence[Segment],
    rng_key: tuple[int, int],
    load: Load,
    noise: Noise,
    sample_s: float,
    start_rpm: float,
    dt_s: float = DT_S,
) -> Record:
    """The cached truth plus fresh noise from the generator seeded with ``rng_key``
    (seed, stream: the records a seed makes draw from different streams)."""
    truth = _trajectory(p, tuple(segments), load, start_rpm, sample_s, dt_s)
    rng = np.random.default_rng(rng_key)
    record = {name: np.array(values) for name, values in truth.items()}
    for name, sigma in noise.sigmas().items():
        record[name] = record[name] + rng.normal(0.0, sigma, record[name].size)
    return record


def program_record(
    params: Params,
    *,
    seed: int,
    levels_deg: Sequence[float] = DEFAULT_LEVELS_DEG,
    hold_s: float = 40.0,
    sample_s: float = 0.1,
    load: Load = "cube",
    noise: Noise = ISSUE_NOISE,
    start_rpm: float = POWER_START_RPM,
    dt_s: float = DT_S,
) -> Record:
    """A program of settled A_DIZ levels of ``hold_s`` each, starting steady at the first.

    ``load="cube"``: the brake's fill held at :data:`NOMINAL_FILL` (the start at the
    speed where it absorbs the first level's power). ``load="power"``: the power loop's
    setpoint steps at each level's start to that level's steady power, the run starting
    at ``start_rpm``. The engine's power lags the setpoint's (its chain of lags is slower
    than the loop's 1 s), so a step up of dP leaves the rotor about dP*0.95 s of energy
    poorer and n_FR lower, a step down about dP*0.6 s richer and n_FR higher (as measured
    on the default program); levels up and down in turn keep n_FR
    bounded. Raises ValueError if n_FR leaves :data:`SPEED_RANGE_RPM`."""
    segments = [(hold_s, float(angle), 1.0) for angle in levels_deg]
    return _record(params, segments, (seed, 0), load, noise, sample_s, start_rpm, dt_s)


def step_records(
    params: Params,
    *,
    seed: int,
    from_deg: float = 40.0,
    step_deg: float = 4.0,
    levels: int = 2,
    hold_s: float = 40.0,
    sample_s: float = 0.1,
    load: Load = "cube",
    noise: Noise = ISSUE_NOISE,
    start_rpm: float = POWER_START_RPM,
) -> dict[str, Record]:
    """A step increase and a step decrease over the same angles: ``"increase"`` settles at
    ``from_deg`` and steps up by ``step_deg`` (``levels`` - 1 times), ``"decrease"`` settles
    at the top and steps down to ``from_deg``. ``levels=3`` is the three-level variant.
    The two draw their noise from different streams of ``seed``."""
    angles = [from_deg + k * step_deg for k in range(levels)]
    return {
        name: _record(
            params,
            [(hold_s, angle, 1.0) for angle in program],
            *((seed, stream), load, noise, sample_s, start_rpm),
        )
        for name, program, stream in (("increase", angles, 1), ("decrease", angles[::-1], 2))
    }


def load_pulse_record(
    params: Params,
    *,
    seed: int,
    angle_deg: float = 45.0,
    pulses: Sequence[float] = (0.15, -0.15, 0.2, -0.2, 0.1, -0.1),
    pulse_s: float = 3.0,
    settle_s: float = 20.0,
    sample_s: float = 0.1,
    load: Load = "cube",
    noise: Noise = ISSUE_NOISE,
    start_rpm: float = POWER_START_RPM,
) -> Record:
    """A settled point at ``angle_deg`` (A_DIZ held) with load pulses: for ``pulse_s`` the
    fill (cube) or the power setpoint (power loop) is (1 + f) times its settled value, f
    each of ``pulses``, with ``settle_s`` settled before the first and after each. A
    pulse is a step of the imbalance N_E - N_G, the input K_N's term differentiates."""
    segments: list[Segment] = [(settle_s, angle_deg, 1.0)]
    for fraction in pulses:
        segments += [(pulse_s, angle_deg, 1.0 + fraction), (settle_s, angle_deg, 1.0)]
    return _record(params, segments, (seed, 3), load, noise, sample_s, start_rpm)


def write_csv(path: Path, record: Record) -> Path:
    """The record as CSV with our column names, every value at full precision (repr)."""
    names = [name for name in COLUMNS if name in record] + [
        name for name in record if name not in COLUMNS
    ]
    with path.open("w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        writer.writerow(names)
        for row in zip(*(record[name] for name in names), strict=True):
            writer.writerow([repr(float(value)) for value in row])
    return path
