"""Synthetic step-load records: the plant's own equations, integrated accurately.

A known engine (a profile) is driven by a staircase of gas-regulator angles with a load
power that steps with it and settles, through a first-order lag (the loading device's
response), at the engine's steady power for the new angle, so every step settles and
gives a steady point. While the angle is held, the load also steps up and back down
(a step increase and a step decrease of load, as in the paper's §5 tests, with ramps of
the brake's valve stroke): with the engine's power constant the free turbine answers
that pulse alone, which is what makes K_N and T_N observable; the angle steps, where the
load follows the engine, mostly show the gas generator. The pulse goes up and down by
the same amount, so the free turbine's speed comes back and the test stays in range.

The plant's equations (:meth:`Plant.rates_for_solver`) are integrated by ``solve_ivp``
(RK45, tight tolerances) between the kinks of the inputs, so the record does not inherit
the fixed-step integrator's error or the vectorised model's discretisation (no "inverse
crime"); measurement noise is added afterwards.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from itertools import pairwise

import numpy as np

from hilgw.identification.records import ANGLE, LOAD, FloatArray, Record
from hilgw.identification.replay import build_replay_plant
from hilgw.plant.plant import FT, GG
from hilgw.profile.schema import Profile

DEFAULT_LEVELS_DEG = (45.0, 50.0, 55.0, 48.0, 40.0, 36.0, 43.0, 52.0, 46.0, 38.0, 41.0, 54.0,
                      49.0, 44.0, 39.0)  # fmt: skip


@dataclass(frozen=True)
class NoiseLevels:
    """Standard deviations of the measurement noise, per channel."""

    a_di_deg: float = 0.02
    g_f_kg_s: float = 0.0005
    n_t_rpm: float = 2.0
    n_fr_rpm: float = 0.5
    load_power_kw: float = 0.0


@dataclass(frozen=True)
class LoadPulse:
    """A load step up and back down while the angle is held, in every segment.

    Trapezoids: from ``start_s`` into the segment the load ramps up by ``power_kw`` over
    ``ramp_s``, holds ``hold_s``, ramps down through the base load to ``-power_kw``,
    holds, and ramps back; its integral is zero. Knots fall on the record's sample grid
    when the times are whole multiples of the sample step, so a record's linear
    interpolation of the load is exact.
    """

    power_kw: float = 1000.0
    start_s: float = 6.0
    ramp_s: float = 0.3
    hold_s: float = 2.0

    def knots(self) -> tuple[list[float], list[float]]:
        """(time into the segment, load added in W) at the kinks of the pulse."""
        a, r, h, p = self.start_s, self.ramp_s, self.hold_s, 1000.0 * self.power_kw
        times = [a, a + r, a + r + h, a + 3 * r + h, a + 3 * r + 2 * h, a + 4 * r + 2 * h]
        return times, [0.0, p, p, -p, -p, 0.0]


NO_PULSE = LoadPulse(power_kw=0.0)


def step_test_record(
    profile: Profile,
    *,
    duration_s: float = 300.0,
    sample_s: float = 0.1,
    levels_deg: Sequence[float] = DEFAULT_LEVELS_DEG,
    load_lag_s: float = 2.2,
    pulse: LoadPulse | None = None,
    n_fr0_rpm: float = 6000.0,
    noise: NoiseLevels | None = None,
    seed: int = 1,
) -> Record:
    """A step-load test of ``profile``'s engine (eq. 7): A_DIZ staircase, settling load."""
    from scipy.integrate import solve_ivp

    plant, device = build_replay_plant(profile)
    if device is None:
        raise ValueError("synthetic step tests need the bench model (eq. 7)")
    gg = plant.gas_generator
    n = round(duration_s / sample_s) + 1
    time_s = np.arange(n) * sample_s
    hold = max(1, (n - 1) // len(levels_deg))
    a_diz = np.array([levels_deg[min(k // hold, len(levels_deg) - 1)] for k in range(n)])
    steady_w = [gg.available_power_w(gg.steady_from_angle(a)[2]) for a in levels_deg]

    a_di, g_f, n_t = gg.steady_from_angle(float(a_diz[0]))
    x = plant.initial_state()
    x[GG : GG + 3] = [a_di, g_f, n_t]
    x[FT] = n_fr0_rpm
    rows = np.empty((n, len(x)))
    rows[0] = x
    load_w = np.empty(n)
    power_w = steady_w[0]  # the load at the start of the current segment
    pulse_t, pulse_w = (pulse or LoadPulse()).knots()
    for segment in range((n - 1 + hold - 1) // hold):
        start, stop = segment * hold, min((segment + 1) * hold, n - 1)
        target = steady_w[min(segment, len(steady_w) - 1)]
        t0 = float(time_s[start])
        p0 = power_w

        def load(t: float, p0: float = p0, target: float = target, t0: float = t0) -> float:
            settling = target + (p0 - target) * math.exp(-(t - t0) / load_lag_s)
            return settling + float(np.interp(t - t0, pulse_t, pulse_w))

        def rates(t: float, y: list[float], load: object = load) -> list[float]:
            device.power_w = load(t)  # type: ignore[operator]
            return plant.rates_for_solver(t, list(y))

        plant.a_diz_deg = float(a_diz[start])
        t_end = float(time_s[stop])
        kinks = [t0 + k for k in pulse_t if 0.0 < k < t_end - t0]
        for piece_start, piece_stop in pairwise([t0, *kinks, t_end]):
            inside = (time_s >= piece_start - 1e-9) & (time_s <= piece_stop + 1e-9)
            solution = solve_ivp(
                rates,
                (piece_start, piece_stop),
                x,
                t_eval=np.clip(time_s[inside], piece_start, piece_stop),
                rtol=1e-9,
                atol=1e-9,
                method="RK45",
            )
            rows[inside] = solution.y.T
            x = list(solution.y[:, -1])
        span = time_s[start : stop + 1]
        load_w[start : stop + 1] = [load(float(t)) for t in span]
        power_w = load(t_end)
    noise = noise or NoiseLevels()
    rng = np.random.default_rng(seed)

    def noisy(values: FloatArray, sd: float) -> FloatArray:
        return values + rng.normal(0.0, sd, values.size) if sd > 0.0 else values

    columns = {
        ANGLE: a_diz,
        LOAD: noisy(load_w / 1000.0, noise.load_power_kw),
        "a_di_deg": noisy(rows[:, GG], noise.a_di_deg),
        "g_f_kg_s": noisy(rows[:, GG + 1], noise.g_f_kg_s),
        "n_t_rpm": noisy(rows[:, GG + 2], noise.n_t_rpm),
        "n_fr_rpm": noisy(rows[:, FT], noise.n_fr_rpm),
    }
    return Record(time_s=time_s.astype(np.float64), columns=columns, source="<synthetic step test>")


def engine_with(profile: Profile, **constants: float) -> Profile:
    """``profile`` with some engine coefficients replaced: ``t_di_s``, ``t_gf_s``,
    ``t_nt_s`` (gas generator), ``inertia_kg_m2``, ``k_n``, ``t_n_s`` (free turbine)."""
    data = profile.model_dump()
    gg_keys = {"t_di_s", "t_gf_s", "t_nt_s"}
    for key, value in constants.items():
        section = "gas_generator" if key in gg_keys else "free_turbine"
        data["engine"][section][key] = value
    return Profile.model_validate(data)
