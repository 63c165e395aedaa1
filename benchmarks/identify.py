"""Identification benchmark (issue 19): our staged fit vs least_squares over solve_ivp.

Two synthetic cases, each identified twice from the same start (the default profile's
coefficients) and the same static characteristics (from the records' steady points):

* ``program``: an 8-level program, 8 settled A_DIZ levels of 40 s each = 320 s at 0.1 s;
* ``joint``: a step increase (three levels up, 40 s each) and a step decrease starting
  where the increase ends (the same levels down), fitted jointly as two records.

The records are the plant's equations integrated by solve_ivp from a known parameter set
(:func:`hilgw.identification.synthetic.step_test_record`, a load pulse while each level is
held), with the issue's measurement noise: 5 rpm on n_T, 3 rpm on n_FR, 2 g/s on G_F,
40 kW on the load power (and 0.02 deg on A_DI). The methods:

* ours: :func:`hilgw.identification.identify.identify` (steady points, stage-by-stage
  output error on the vectorised exact discretisation, plus the adequacy replay, which
  its wall time includes); it also refines the ordinates of f2 and f3 at the steady
  points, a larger problem than the baseline's;
* baseline: one ``least_squares`` over all six coefficients, each residual evaluation a
  ``solve_ivp`` (RK45) run of the plant over every record (each from its own start),
  residuals of A_DI, G_F, n_T and n_FR scaled by their noise, with the characteristics
  fixed at the steady points. Its wall time is the fit's alone.

The truth's characteristics are the default profile's curves, of which the steady points
only sample a few points (identification cannot know the curve between).

Printed per case: each method's wall time, each coefficient's error against the truth
(in %, K_N's absolute, in rpm^2/W), Theil's C_T in % of n_T, n_FR and G_F (each
identified profile replayed through the plant on every record), and whether ours met
the issue's goal of <= 10 s. The baseline's evaluation count includes the runs for its
finite-difference Jacobian (``least_squares``' own ``nfev`` leaves them out).

Run: ``python benchmarks/identify.py [--case program|joint|both] [--seed 1]
[--max-nfev 60] [--quick]``; ``--quick`` caps the baseline at a few solve_ivp runs per
case (the whole run then takes under 2 min; the baseline's errors are then those of a
fit stopped early, near its start). Timings are only meaningful on a quiet machine.
"""

from __future__ import annotations

import argparse
import math
import time
from dataclasses import dataclass
from itertools import pairwise

import numpy as np

from hilgw.analysis.adequacy import theil_u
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
from hilgw.identification.synthetic import (
    DEFAULT_LEVELS_DEG,
    NoiseLevels,
    engine_with,
    step_test_record,
)
from hilgw.plant.plant import FT, GG
from hilgw.profile.loader import load_profile
from hilgw.profile.schema import Profile

CHANNELS = {"a_di_deg": GG, "g_f_kg_s": GG + 1, "n_t_rpm": GG + 2, "n_fr_rpm": FT}
#: the issue's measurement noise (A_DI's is the synthetic records' default)
ISSUE_NOISE = NoiseLevels(
    a_di_deg=0.02, g_f_kg_s=0.002, n_t_rpm=5.0, n_fr_rpm=3.0, load_power_kw=40.0
)
LEVEL_S = 40.0
SAMPLE_S = 0.1
PROGRAM_LEVELS_DEG = DEFAULT_LEVELS_DEG[:8]  # up and down steps, 36-55 deg
STEP_LEVELS_DEG = (40.0, 46.0, 52.0)
START_N_FR_RPM = 6000.0  # the synthetic records' default
#: the issue's goal for our wall time per case
GOAL_S = 10.0
#: --quick: solve_ivp runs per case for the baseline (one takes some 4-9 s here)
QUICK_EVALUATIONS = 4
#: the Theil coefficients printed, as the paper's Table 3
THEIL = {"n_t_rpm": "C_T n_T %", "n_fr_rpm": "C_T n_FR %", "g_f_kg_s": "C_T G_F %"}


@dataclass(frozen=True)
class Case:
    """Records fitted together, and how they were made (for the heading)."""

    name: str
    description: str
    records: list[Record]
    noise: NoiseLevels


@dataclass(frozen=True)
class Outcome:
    """One method's result on one case."""

    constants: EngineConstants
    theil: dict[str, float]
    wall_s: float


def level_record(
    truth: Profile, levels_deg: tuple[float, ...], n_fr0_rpm: float, seed: int
) -> Record:
    """A record of settled levels, 40 s each at 0.1 s, with the issue's noise."""
    return step_test_record(
        truth,
        duration_s=LEVEL_S * len(levels_deg),
        sample_s=SAMPLE_S,
        levels_deg=levels_deg,
        n_fr0_rpm=n_fr0_rpm,
        noise=ISSUE_NOISE,
        seed=seed,
    )


def program_case(truth: Profile, seed: int) -> Case:
    """The 8-level program: 8 settled levels of 40 s = 320 s at 0.1 s."""
    record = level_record(truth, PROGRAM_LEVELS_DEG, START_N_FR_RPM, seed)
    levels = ", ".join(f"{a:g}" for a in PROGRAM_LEVELS_DEG)
    text = f"8-level program ({levels} deg, {LEVEL_S:g} s each)"
    return Case("program", text, [record], ISSUE_NOISE)


def joint_case(truth: Profile, seed: int) -> Case:
    """A step increase and, from where it ends (level and speed), a step decrease."""
    increase = level_record(truth, STEP_LEVELS_DEG, START_N_FR_RPM, seed)
    # the decrease starts steady at the increase's last level and at its settled speed
    n_fr_end_rpm = float(np.mean(increase.column("n_fr_rpm")[-50:]))
    decrease = level_record(truth, STEP_LEVELS_DEG[::-1], n_fr_end_rpm, seed + 1)
    increase.source, decrease.source = "<step increase>", "<step decrease>"
    levels = ", ".join(f"{a:g}" for a in STEP_LEVELS_DEG)
    text = f"joint fit: step increase ({levels} deg) + step decrease (back), {LEVEL_S:g} s each"
    return Case("joint", text, [increase, decrease], ISSUE_NOISE)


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


class EvaluationCapError(Exception):
    """The baseline used its evaluation cap (``--quick``): stop at its best point."""


@dataclass
class Evaluations:
    """The baseline's residual evaluations: how many, the cap, the best point seen."""

    cap: int | None
    count: int = 0
    best_cost: float = math.inf
    best_x: FloatArray | None = None


def start_speeds(records: list[Record]) -> list[float]:
    """Each record's starting n_FR for the baseline: the mean of its first ten samples."""
    return [float(np.mean(record.column("n_fr_rpm")[:10])) for record in records]


@dataclass(frozen=True)
class Baseline:
    """The baseline's fit: its constants and profile, wall time and how it ended."""

    constants: EngineConstants
    profile: Profile
    wall_s: float
    #: stopped at the --quick cap (its wall time is then a lower bound)
    capped: bool
    summary: str


def baseline_fit(
    records: list[Record], prior: Profile, noise: NoiseLevels, max_nfev: int, cap: int | None
) -> Baseline:
    """Plain least_squares over solve_ivp of the six coefficients, same start and maps.

    Every evaluation simulates every record from its own start; their scaled residuals
    make one cost.
    """
    from scipy.optimize import least_squares

    start = prior_constants(prior)
    points = [p for record in records for p in find_steady_points(record, constants=start)]
    engine, _ = static_engine(records[0], prior, points, source="the benchmark's records")
    n0 = start_speeds(records)
    scales = {name: getattr(noise, name) for name in CHANNELS}
    seen = Evaluations(cap)

    def constants_of(p: FloatArray) -> EngineConstants:
        return EngineConstants(
            math.exp(p[0]), math.exp(p[1]), math.exp(p[2]), math.exp(p[3]), p[4], math.exp(p[5])
        )

    def residuals(p: FloatArray) -> FloatArray:
        if seen.cap is not None and seen.count >= seen.cap:
            raise EvaluationCapError
        seen.count += 1
        profile = engine_profile(prior, engine, constants_of(p))
        out = []
        for record, n_fr0 in zip(records, n0, strict=True):
            sim = simulate_ivp(record, profile, n_fr0)
            out += [(sim[n] - record.column(n)) / scales[n] for n in CHANNELS]
        r = np.concatenate(out)
        cost = 0.5 * float(np.dot(r, r))
        if cost < seen.best_cost:
            seen.best_cost, seen.best_x = cost, np.array(p, dtype=np.float64)
        return r

    s = start
    x0 = [math.log(s.t_di_s), math.log(s.t_gf_s), math.log(s.t_nt_s)]
    x0 += [math.log(s.t_nfr_w_s_per_rpm2), s.k_n, math.log(s.t_n_s)]
    lower = [math.log(0.02)] * 3 + [math.log(1e-4), 0.0, math.log(0.02)]
    upper = [math.log(100.0)] * 3 + [math.log(1e4), 100.0, math.log(100.0)]
    started = time.perf_counter()
    capped = False
    try:
        # a finite-difference step above the solver's tolerance, or the Jacobian is noise
        result = least_squares(
            residuals, x0, bounds=(lower, upper), x_scale="jac", diff_step=1e-4, max_nfev=max_nfev
        )
        x = np.asarray(result.x, dtype=np.float64)
        how = f"status {result.status}: {result.message}"
    except EvaluationCapError:
        capped = True
        x = seen.best_x if seen.best_x is not None else np.asarray(x0, dtype=np.float64)
        how = f"stopped at the cap of {seen.cap} (--quick), best point seen"
    wall = time.perf_counter() - started
    constants = constants_of(x)
    summary = (
        f"baseline: {seen.count} solve_ivp evaluations of all records, {how}; "
        f"its maps from {len(points)} steady points"
    )
    return Baseline(constants, engine_profile(prior, engine, constants), wall, capped, summary)


def replayed_theil(records: list[Record], profile: Profile) -> dict[str, float]:
    """Theil's C_T of each output over every record, ``profile`` replayed from the
    baseline's start (steady at the first A_DIZ, the first samples' n_FR)."""
    measured: dict[str, list[FloatArray]] = {}
    model: dict[str, list[FloatArray]] = {}
    for record, n_fr0 in zip(records, start_speeds(records), strict=True):
        result = replay(record, profile, n_fr0_rpm=n_fr0)
        for name in THEIL:
            measured.setdefault(name, []).append(record.column(name))
            model.setdefault(name, []).append(result.model[name])
    return {
        name: theil_u(np.concatenate(measured[name]), np.concatenate(model[name])) for name in THEIL
    }


def errors(found: EngineConstants, truth: EngineConstants) -> list[float]:
    """Each coefficient's error: in % of the truth, K_N's absolute (it may be 0)."""
    out = []
    for name, value in truth.as_dict().items():
        got = found.as_dict()[name]
        out.append(got - value if name == "k_n" else 100.0 * (got / value - 1.0))
    return out


HEADER = ("T_DI %", "T_GF %", "T_NT %", "T_NFR %", "K_N abs", "T_N %", *THEIL.values())


def print_table(truth: EngineConstants, rows: dict[str, Outcome]) -> None:
    """One line per method: wall time, coefficient errors, Theil's C_T."""
    print(f"{'method':10s} {'wall s':>8s} " + " ".join(f"{h:>10s}" for h in HEADER))
    for method, outcome in rows.items():
        found = errors(outcome.constants, truth)
        cells = [f"{e:+10.4f}" if k == 4 else f"{e:+10.2f}" for k, e in enumerate(found)]
        cells += [f"{100.0 * outcome.theil[name]:10.4f}" for name in THEIL]
        print(f"{method:10s} {outcome.wall_s:8.2f} " + " ".join(cells))
    t = truth
    print(
        f"truth: T_DI {t.t_di_s:g} s, T_GF {t.t_gf_s:g} s, T_NT {t.t_nt_s:g} s, "
        f"T_NFR {t.t_nfr_w_s_per_rpm2:.4g} W*s/rpm^2, K_N {t.k_n:g} rpm^2/W, T_N {t.t_n_s:g} s"
    )


def run_case(case: Case, prior: Profile, truth: Profile, max_nfev: int, cap: int | None) -> None:
    """Both methods on the case's records, the table and the goal."""
    rows = sum(r.time_s.size for r in case.records)
    length = " + ".join(f"{r.time_s[-1] - r.time_s[0]:.0f} s" for r in case.records)
    n = case.noise
    print(f"\n== {case.name}: {case.description}")
    print(
        f"records: {length} at {case.records[0].step_s:g} s, {rows} rows; noise n_T "
        f"{n.n_t_rpm:g} rpm, n_FR {n.n_fr_rpm:g} rpm, G_F {1e3 * n.g_f_kg_s:g} g/s, "
        f"load {n.load_power_kw:g} kW, A_DI {n.a_di_deg:g} deg"
    )
    records = case.records if len(case.records) > 1 else case.records[0]
    ours = identify(records, prior)
    theirs = baseline_fit(case.records, prior, case.noise, max_nfev, cap)
    print(theirs.summary)
    outcomes = {
        "ours": Outcome(ours.constants, ours.theil, ours.wall_s),
        "baseline": Outcome(
            theirs.constants, replayed_theil(case.records, theirs.profile), theirs.wall_s
        ),
    }
    print_table(prior_constants(truth), outcomes)
    at_least = ">= " if theirs.capped else ""  # a capped baseline's time is a lower bound
    print(f"speed-up: {at_least}{theirs.wall_s / ours.wall_s:.1f}x")
    print(f"goal: ours <= {GOAL_S:g} s: {'met' if ours.wall_s <= GOAL_S else 'missed'}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--max-nfev", type=int, default=60, help="baseline's least_squares cap")
    parser.add_argument("--case", choices=("program", "joint", "both"), default="both")
    parser.add_argument(
        "--quick",
        action="store_true",
        help=f"cap the baseline at {QUICK_EVALUATIONS} solve_ivp runs per case (< 2 min)",
    )
    args = parser.parse_args()
    prior = load_profile()
    truth = engine_with(
        prior, t_di_s=0.25, t_gf_s=0.12, t_nt_s=1.8, inertia_kg_m2=45.0, k_n=0.2, t_n_s=0.7
    )
    cap = QUICK_EVALUATIONS if args.quick else None
    makers = {"program": program_case, "joint": joint_case}
    for name in ("program", "joint"):
        if args.case in (name, "both"):
            run_case(makers[name](truth, args.seed), prior, truth, args.max_nfev, cap)


if __name__ == "__main__":
    main()
