"""Identification benchmark: our staged fit vs a plain least_squares over solve_ivp.

A synthetic 300 s step-load test at 0.1 s (the plant's equations integrated by solve_ivp
from a known parameter set, measurement noise added) is identified twice from the same
start (the default profile's coefficients) and the same static characteristics (from
the record's steady points):

* ours: :func:`hilgw.identification.identify.identify` (steady points, stage-by-stage
  output error on the vectorised exact discretisation, two passes, plus the adequacy
  replay); it also refines the ordinates of f2 and f3 at the steady points, a larger
  problem than the baseline's;
* baseline: one ``least_squares`` over all six coefficients, each residual evaluation a
  ``solve_ivp`` (RK45) run of the plant over the whole record, residuals of A_DI, G_F,
  n_T and n_FR scaled by their noise, with the characteristics fixed at the steady
  points.

The truth's characteristics are the default profile's curves, of which the record's
steady points only sample 15 points (identification cannot know the curve between).

Printed: wall time, each coefficient's error in %, Theil's C_T of n_T, n_FR and G_F
(the identified profile replayed through the plant). Goal: ours >= 5x faster at equal or
better accuracy, < 30 s.

Run: ``python benchmarks/identify.py [--seed 1] [--max-nfev 60]``.
"""

from __future__ import annotations

import argparse
import math
import time
from itertools import pairwise

import numpy as np

from hilgw.identification.dynamics import EngineConstants
from hilgw.identification.identify import (
    engine_profile,
    identify,
    prior_constants,
    static_engine,
)
from hilgw.identification.records import ANGLE, LOAD, FloatArray, Record
from hilgw.identification.replay import build_replay_plant, replay
from hilgw.identification.steady_points import find_steady_points
from hilgw.identification.synthetic import NoiseLevels, engine_with, step_test_record
from hilgw.plant.plant import FT, GG
from hilgw.profile.loader import load_profile
from hilgw.profile.schema import Profile

CHANNELS = {"a_di_deg": GG, "g_f_kg_s": GG + 1, "n_t_rpm": GG + 2, "n_fr_rpm": FT}


def simulate_ivp(record: Record, profile: Profile, n_fr0_rpm: float) -> dict[str, FloatArray]:
    """The plant over the record by solve_ivp, segment by segment of constant A_DIZ."""
    from scipy.integrate import solve_ivp

    plant, device = build_replay_plant(profile)
    if device is None:
        raise SystemExit("the benchmark needs the bench model (eq. 7)")
    t, a_diz, load_kw = record.time_s, record.column(ANGLE), record.column(LOAD)
    gg = plant.gas_generator
    x = plant.initial_state()
    x[GG : GG + 3] = gg.steady_from_angle(float(a_diz[0]))
    x[FT] = n_fr0_rpm
    x[FT + 1] = gg.available_power_w(x[GG + 2]) - 1000.0 * load_kw[0]
    cuts = [0, *(np.flatnonzero(np.diff(a_diz) != 0.0) + 1).tolist(), t.size - 1]
    out = np.empty((t.size, len(x)))
    out[0] = x

    def rates(time_s: float, y: FloatArray) -> list[float]:
        device.power_w = 1000.0 * float(np.interp(time_s, t, load_kw))
        return plant.rates_for_solver(time_s, list(y))

    for start, stop in pairwise(cuts):
        if stop <= start:
            continue
        plant.a_diz_deg = float(a_diz[start])
        span = t[start : stop + 1]
        sol = solve_ivp(rates, (span[0], span[-1]), x, t_eval=span, rtol=1e-8, atol=1e-8)
        out[start : stop + 1] = sol.y.T
        x = list(sol.y[:, -1])
    return {name: out[:, index] for name, index in CHANNELS.items()}


def baseline_fit(
    record: Record, prior: Profile, max_nfev: int
) -> tuple[EngineConstants, Profile, float]:
    """Plain least_squares over solve_ivp of the six coefficients, same start and maps."""
    from scipy.optimize import least_squares

    points = find_steady_points(record, constants=prior_constants(prior))
    engine, _ = static_engine(record, prior, points)
    start = prior_constants(prior)
    n0 = float(np.mean(record.column("n_fr_rpm")[:10]))
    noise = NoiseLevels()
    scales = {name: getattr(noise, name) for name in CHANNELS}

    def constants_of(p: FloatArray) -> EngineConstants:
        return EngineConstants(
            math.exp(p[0]), math.exp(p[1]), math.exp(p[2]), math.exp(p[3]), p[4], math.exp(p[5])
        )

    def residuals(p: FloatArray) -> FloatArray:
        profile = engine_profile(prior, engine, constants_of(p))
        sim = simulate_ivp(record, profile, n0)
        return np.concatenate([(sim[n] - record.column(n)) / scales[n] for n in CHANNELS])

    s = start
    x0 = [math.log(s.t_di_s), math.log(s.t_gf_s), math.log(s.t_nt_s)]
    x0 += [math.log(s.t_nfr_w_s_per_rpm2), s.k_n, math.log(s.t_n_s)]
    lower = [math.log(0.02)] * 3 + [math.log(1e-4), 0.0, math.log(0.02)]
    upper = [math.log(100.0)] * 3 + [math.log(1e4), 100.0, math.log(100.0)]
    started = time.perf_counter()
    # a finite-difference step above the solver's tolerance, or the Jacobian is noise
    result = least_squares(
        residuals, x0, bounds=(lower, upper), x_scale="jac", diff_step=1e-4, max_nfev=max_nfev
    )
    print(f"baseline: {result.nfev} evaluations, status {result.status}: {result.message}")
    wall = time.perf_counter() - started
    constants = constants_of(result.x)
    return constants, engine_profile(prior, engine, constants), wall


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--max-nfev", type=int, default=60, help="baseline's evaluation cap")
    args = parser.parse_args()
    prior = load_profile()
    truth = engine_with(
        prior, t_di_s=0.25, t_gf_s=0.12, t_nt_s=1.8, inertia_kg_m2=45.0, k_n=0.2, t_n_s=0.7
    )
    record = step_test_record(truth, seed=args.seed)
    print(f"record: {record.time_s[-1]:.0f} s at {record.step_s:g} s, {record.time_s.size} rows")
    ours = identify(record, prior)
    theirs, theirs_profile, theirs_wall = baseline_fit(record, prior, args.max_nfev)
    theirs_theil = replay(record, theirs_profile).theil
    true = prior_constants(truth).as_dict()
    print(f"{'':22s} {'truth':>10s} {'ours':>10s} {'err %':>8s} {'baseline':>10s} {'err %':>8s}")
    for name, value in true.items():
        a, b = ours.constants.as_dict()[name], theirs.as_dict()[name]
        print(
            f"{name:22s} {value:10.4g} {a:10.4g} {100 * (a / value - 1):+8.2f} "
            f"{b:10.4g} {100 * (b / value - 1):+8.2f}"
        )
    for name in ("n_t_rpm", "n_fr_rpm", "g_f_kg_s"):
        print(
            f"C_T({name}) %{'':10s} {'':10s} {100 * ours.theil[name]:10.4f} {'':8s} "
            f"{100 * theirs_theil[name]:10.4f}"
        )
    print(f"{'wall time, s':22s} {'':10s} {ours.wall_s:10.2f} {'':8s} {theirs_wall:10.2f}")
    print(f"speed-up: {theirs_wall / ours.wall_s:.1f}x")


if __name__ == "__main__":
    main()
