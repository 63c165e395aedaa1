"""Synthetic step-load records: the plant's own equations, integrated accurately.

A known engine (a profile) is driven by a staircase of gas-regulator angles with a load
power that steps with it and settles, through a first-order lag (the loading device's
response), at the engine's steady power for the new angle, so every step settles and
gives a steady point. The plant's equations (:meth:`Plant.rates_for_solver`) are
integrated by ``solve_ivp`` (RK45, tight tolerances) between the command changes, so the
record does not inherit the fixed-step integrator's error or the vectorised model's
discretisation (no "inverse crime"); measurement noise is added afterwards.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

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


def step_test_record(
    profile: Profile,
    *,
    duration_s: float = 300.0,
    sample_s: float = 0.1,
    levels_deg: Sequence[float] = DEFAULT_LEVELS_DEG,
    load_lag_s: float = 2.2,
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
    for segment in range((n - 1 + hold - 1) // hold):
        start, stop = segment * hold, min((segment + 1) * hold, n - 1)
        target = steady_w[min(segment, len(steady_w) - 1)]
        t0 = float(time_s[start])
        p0 = power_w

        def load(t: float, p0: float = p0, target: float = target, t0: float = t0) -> float:
            return target + (p0 - target) * math.exp(-(t - t0) / load_lag_s)

        def rates(t: float, y: list[float], load: object = load) -> list[float]:
            device.power_w = load(t)  # type: ignore[operator]
            return plant.rates_for_solver(t, list(y))

        plant.a_diz_deg = float(a_diz[start])
        span = time_s[start : stop + 1]
        solution = solve_ivp(
            rates, (span[0], span[-1]), x, t_eval=span, rtol=1e-9, atol=1e-9, method="RK45"
        )
        rows[start : stop + 1] = solution.y.T
        load_w[start : stop + 1] = [load(float(t)) for t in span]
        x = list(solution.y[:, -1])
        power_w = load(float(span[-1]))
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


def engine_sampled_at(profile: Profile, levels_deg: Sequence[float]) -> Profile:
    """``profile`` with f1, f2, f3 re-tabulated with nodes at the steady points of
    ``levels_deg`` (and the original nodes outside their range), same curves at the nodes.

    A map measured at a test's operating points is what identification can recover;
    a truth of this kind lets a test check the dynamic coefficients without the
    (unrecoverable) shape of a characteristic between the record's steady points.
    """
    from hilgw.plant.characteristic import Characteristic

    gg = profile.engine.gas_generator
    tables = [gg.f1_fuel_flow, gg.f2_gas_generator_speed, gg.f3_available_power]
    curves = [Characteristic(t.x, t.y) for t in tables]
    nodes = sorted(set(levels_deg))
    new: list[dict[str, list[float]]] = []
    for table, curve in zip(tables, curves, strict=True):
        lo, hi = nodes[0], nodes[-1]
        margin = 0.01 * (hi - lo)
        xs = (
            [x for x in table.x if x < lo - margin]
            + nodes
            + [x for x in table.x if x > hi + margin]
        )
        new.append({"x": xs, "y": [curve(x) for x in xs]})
        nodes = [curve(x) for x in nodes]  # the next characteristic's inputs
    data = profile.model_dump()
    g = data["engine"]["gas_generator"]
    g["f1_fuel_flow"], g["f2_gas_generator_speed"], g["f3_available_power"] = new
    return Profile.model_validate(data)
