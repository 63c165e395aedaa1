"""Identification of eq. 7 from step-load records (paper §4.1, §5).

Several records (and the segments of a record split at its gaps) are fitted jointly, as
the paper's §5 uses a step increase and a step decrease together: steady points from all
of them, each simulated from its own start on its own time axis, one cost summed over
them (never one concatenated time series).

1. Static characteristics f1, f2, f3 from the steady points
   (:mod:`hilgw.identification.steady_points`), converted to corrected (ISO) values with
   the profile's ambient, as the plant's tables are.
2. The time constants stage by stage, by output-error least squares with bounds
   (``scipy.optimize.least_squares``) on the vectorised model of
   :mod:`hilgw.identification.dynamics`; each stage is driven by the model output of the
   stages before it (already identified), never by a noisy measurement:

   * T_DI from the measured A_DI (given A_DIZ); without an A_DI column T_DI and T_GF are
     fitted together on G_F (then only their pair is well determined: with a near-linear
     f1 the two lags commute);
   * T_GF from G_F; T_NT and the ordinates of f2 at the steady points from n_T;
   * T_NFR, K_N, T_N, the starting speed n_FR(0) and the ordinates of f3 at the steady
     points from n_FR given N_E = f3(n_T) and the recorded load power.

   Time constants are fitted on a log scale (positive, scale-free). The ordinates of f2
   and f3 start at the steady points' means and are refined with the dynamics, from the
   whole record rather than a few seconds of each window: the free turbine integrates
   the small difference N_E - N_G, so a steady point's noise (a fraction of an rpm of
   n_T, a few kW of N_E) otherwise passes into K_N and T_N, which only shape short
   transients.
3. Adequacy: the identified profile replayed through the plant (:func:`replay`) on the
   record's inputs, Theil's C_T (paper eq. 9) for every measured output.
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from hilgw.analysis.adequacy import ChannelAdequacy
from hilgw.errors import ConfigError
from hilgw.identification.dynamics import (
    EngineConstants,
    FineGrid,
    StaticMaps,
    free_turbine_speed,
    fuel_flow,
    gas_generator_speed,
    lag_foh,
    regulator,
)
from hilgw.identification.records import (
    ANGLE,
    LOAD,
    POSITION,
    FloatArray,
    IntArray,
    Record,
    Segments,
    initial_state,
)
from hilgw.identification.replay import _device_inertia, replay
from hilgw.identification.report import Estimate, estimates_from_fit
from hilgw.identification.report import held as report_held
from hilgw.identification.steady_points import (
    SteadyPoint,
    characteristic_table,
    find_steady_points,
    noise_sigma,
)
from hilgw.plant.ambient import Ambient
from hilgw.plant.gas_turbine import RPM_TO_RAD_S
from hilgw.plant.gas_turbine_params import GasTurbineParams
from hilgw.plant.params import RisingTableParams
from hilgw.profile.schema import Profile

MIN_TIME_CONSTANT_S = 0.02  # twice the default solver step: the plant's own limit
MAX_TIME_CONSTANT_S = 100.0
#: T_N lags the imbalance-rate term, a transient of seconds; a longer one would turn the
#: term into a slow drift of n_FR (what a bias of N_E looks like) rather than shape it
MAX_RATE_LAG_S = 10.0
#: fit the imbalance-rate term's K_N and T_N: when the records excite it, always, never
RateTerm = Literal["auto", "fit", "hold"]


@dataclass
class Identification:
    """What identification found, and how well the identified model fits the record."""

    constants: EngineConstants
    engine: GasTurbineParams
    profile: Profile
    steady_points: list[SteadyPoint]
    n_fr0_rpm: float  # of the first segment
    n_fr0_segments_rpm: list[float] = field(default_factory=list)
    segments: int = 1
    gaps: int = 0
    #: parameters the records could not determine, held at the prior's value
    held: dict[str, float] = field(default_factory=dict)
    #: what the user should know about how the records were used (gaps, held values)
    notes: list[str] = field(default_factory=list)
    theil: dict[str, float] = field(default_factory=dict)
    #: every parameter's estimate, interval and verdict (:mod:`hilgw.identification.report`)
    estimates: list[Estimate] = field(default_factory=list)
    #: Theil's C_T with its decomposition, per output, over all segments
    adequacy: dict[str, ChannelAdequacy] = field(default_factory=dict)
    wall_s: float = 0.0


def prior_constants(profile: Profile) -> EngineConstants:
    """The profile's coefficients: the start of the fit."""
    gg = profile.engine.gas_generator
    ft = profile.engine.free_turbine
    if ft is None:
        raise ConfigError("identification fits the bench model (eq. 7)", field="engine.model")
    inertia = ft.inertia_kg_m2 + _device_inertia(profile)
    return EngineConstants(
        t_di_s=gg.t_di_s,
        t_gf_s=gg.t_gf_s,
        t_nt_s=gg.t_nt_s,
        t_nfr_w_s_per_rpm2=inertia * RPM_TO_RAD_S**2,
        k_n=ft.k_n,
        t_n_s=ft.t_n_s,
    )


@dataclass(frozen=True)
class StageFit:
    """One stage's optimum: the parameters, the Jacobian and residuals there, and the
    delete-one-block jackknife's standard deviation of the leading parameters."""

    x: FloatArray
    jacobian: FloatArray
    residuals: FloatArray
    jackknife_sd: FloatArray | None = None


BoolArray = NDArray[np.bool_]


#: a window of a segment: (segment index, first sample, last sample), both included
Window = tuple[int, int, int]


def transient_windows(segments: list[Record], *, min_samples: int = 20) -> list[Window]:
    """Each segment cut at the changes of A_DIZ (of the measured A_DI without one): one
    window per transient and its settling, in order, together covering every sample; a
    stretch shorter than ``min_samples`` is joined to the one before it."""
    windows: list[Window] = []
    for index, record in enumerate(segments):
        size = record.time_s.size
        angle = record.column(ANGLE if record.has(ANGLE) else POSITION)
        tolerance = 1e-3 if record.has(ANGLE) else 8.0 * noise_sigma(angle)
        bounds = [0]
        for cut in (np.flatnonzero(np.abs(np.diff(angle)) > tolerance) + 1).tolist():
            if cut - bounds[-1] >= min_samples and size - cut >= min_samples:
                bounds.append(cut)
        bounds.append(size)
        windows += [(index, first, last - 1) for first, last in itertools.pairwise(bounds)]
    return windows


def _window_masks(windows: list[Window]) -> list[BoolArray]:
    """The windows as masks over residuals laid out window after window (which is also
    segment after segment: the windows partition each segment in order)."""
    sizes = [last - first + 1 for _, first, last in windows]
    total = sum(sizes)
    masks = []
    offset = 0
    for size in sizes:
        mask = np.zeros(total, dtype=bool)
        mask[offset : offset + size] = True
        masks.append(mask)
        offset += size
    return masks


def windowed_speed(
    grid: FineGrid,
    imbalance_w: FloatArray,
    z_w: FloatArray,
    window: Window,
    t_nfr: float,
    k_n: float,
    n0_rpm: float,
) -> FloatArray:
    """n_FR at the samples of ``window``, integrated from ``n0_rpm`` at its first sample
    (eq. 7 in n^2, as :func:`free_turbine_speed`), the imbalance lag ``z_w`` taken from
    the whole segment's history."""
    _, first, last = window
    part = slice(first * grid.substeps, last * grid.substeps + 1)
    p_w, z = imbalance_w[part], z_w[part]
    h = grid.step_s
    integral = np.concatenate(([0.0], np.cumsum(0.5 * h * (p_w[1:] + p_w[:-1]))))
    square = n0_rpm**2 + (2.0 / t_nfr) * integral + 2.0 * k_n * (z - z[0])
    return np.asarray(np.sqrt(np.maximum(square, 0.0))[:: grid.substeps], dtype=np.float64)


def _jackknife(
    residuals: Callable[[FloatArray], FloatArray],
    x: FloatArray,
    leading: int,
    lower: list[float],
    upper: list[float],
    blocks: list[BoolArray],
) -> FloatArray | None:
    """The delete-one-block jackknife SD of the ``leading`` parameters (the rest held at
    the optimum): a model error that differs from transient to transient (f3 between its
    settled points, a record's own bias) shows as a spread the Jacobian does not see."""
    from scipy.optimize import least_squares

    if len(blocks) < 3:
        return None
    estimates = []
    for mask in blocks:
        keep = ~mask

        def partial(head: FloatArray, keep: BoolArray = keep) -> FloatArray:
            return residuals(np.concatenate((head, x[leading:])))[keep]

        result = least_squares(
            partial, x[:leading], bounds=(lower[:leading], upper[:leading]), xtol=1e-8
        )
        estimates.append(np.asarray(result.x, dtype=np.float64))
    values = np.array(estimates)
    b = len(blocks)
    spread = np.sqrt((b - 1) / b * np.sum((values - values.mean(axis=0)) ** 2, axis=0))
    return np.asarray(spread, dtype=np.float64)


def _fit(
    residuals: Callable[[FloatArray], FloatArray],
    start: list[float],
    lower: list[float],
    upper: list[float],
    *,
    blocks: list[BoolArray] | None = None,
    leading: int = 1,
) -> StageFit:
    """Bounded least squares from ``start``; with ``blocks`` also the jackknife of the
    ``leading`` parameters."""
    from scipy.optimize import least_squares

    x0 = np.clip(np.asarray(start, dtype=np.float64), lower, upper)
    result = least_squares(residuals, x0, bounds=(lower, upper), x_scale="jac", xtol=1e-10)
    x = np.asarray(result.x, dtype=np.float64)
    spread = _jackknife(residuals, x, leading, lower, upper, blocks) if blocks else None
    return StageFit(
        x,
        np.asarray(result.jac, dtype=np.float64),
        np.asarray(result.fun, dtype=np.float64),
        spread,
    )


def _log_bounds(n: int) -> tuple[list[float], list[float]]:
    return [math.log(MIN_TIME_CONSTANT_S)] * n, [math.log(MAX_TIME_CONSTANT_S)] * n


def static_engine(
    record: Record, prior: Profile, points: list[SteadyPoint], *, source: str | None = None
) -> tuple[GasTurbineParams, StaticMaps]:
    """The prior engine with f1, f2, f3 through the steady points (corrected tables).

    From three points up the tables go through them; with one or two the prior's curve
    is corrected locally (a gain through one point, a gain and an offset through two);
    with none the prior's tables are kept as they are. ``source`` names the records the
    points came from in errors (``record``'s otherwise).
    """
    source = record.source if source is None else source
    ambient = Ambient(prior.ambient.temperature_c, prior.ambient.pressure_kpa)
    sf, ff = ambient.speed_factor, ambient.flow_factor
    gg = prior.engine.gas_generator
    if not points:
        return prior.engine, StaticMaps(gg, sf, ff)
    a = np.array([p.a_di_deg for p in points])
    g = np.array([p.g_f_kg_s for p in points])
    n_t = np.array([p.n_t_rpm for p in points])
    n_e = np.array([p.n_e_kw for p in points])
    try:
        # chained nodes (f1's outputs are f2's inputs ...), so the model's steady power at
        # each recorded angle is the recorded steady power whatever the noise of G_F, n_T
        f1 = characteristic_table(a, g, gg.f1_fuel_flow, name="f1")
        f2 = characteristic_table(g / ff, n_t / sf, gg.f2_gas_generator_speed, name="f2")
        f3 = characteristic_table(n_t / sf, n_e / ff, gg.f3_available_power, name="f3")
    except ConfigError as exc:
        raise ConfigError(exc.reason, source=source, field=exc.field) from exc
    new_gg = gg.model_copy(
        update={"f1_fuel_flow": f1, "f2_gas_generator_speed": f2, "f3_available_power": f3}
    )
    engine = prior.engine.model_copy(update={"gas_generator": new_gg})
    return engine, StaticMaps(new_gg, sf, ff)


def _steady_nodes(table: RisingTableParams, points_x: FloatArray) -> IntArray:
    """Indices of ``table``'s nodes at the steady points (their ordinates are refined)."""
    if points_x.size == 0:
        return np.zeros(0, dtype=np.intp)
    x = np.asarray(table.x)
    distance = np.min(np.abs(x[:, None] - points_x[None, :]), axis=1)
    span = max(float(np.ptp(points_x)), 1e-6 * max(abs(float(points_x[0])), 1.0))
    return np.flatnonzero(distance <= 0.02 * span)


def _with_ordinates(table: RisingTableParams, nodes: IntArray, y: FloatArray) -> RisingTableParams:
    """``table`` with new y values at ``nodes`` (unvalidated: a trial point of a fit)."""
    values = np.asarray(table.y, dtype=np.float64).copy()
    values[nodes] = y
    return RisingTableParams.model_construct(x=table.x, y=values.tolist())


def _rising(table: RisingTableParams) -> RisingTableParams:
    """A fitted table made non-decreasing (noise may leave a step down) and validated."""
    y = np.maximum.accumulate(np.asarray(table.y, dtype=np.float64))
    return RisingTableParams(x=list(table.x), y=[float(v) for v in y])


def _grid(record: Record, substeps: int) -> FineGrid:
    """The fine grid of one segment, driven by A_DIZ or (without it) the measured A_DI."""
    position = not record.has(ANGLE)
    angle = record.column(POSITION if position else ANGLE)
    return FineGrid.from_record(
        record.time_s,
        angle,
        record.column(LOAD) if record.has(LOAD) else np.zeros_like(record.time_s),
        substeps,
        position=position,
        start=initial_state(record),
    )


def _stacked(
    grids: list[FineGrid], one: Callable[[FloatArray, int, FineGrid], FloatArray]
) -> Callable[[FloatArray], FloatArray]:
    """The residuals of every segment end to end: a cost summed over the segments."""
    return lambda p: np.concatenate([one(p, k, grid) for k, grid in enumerate(grids)])


def _lag_estimates(names: list[str], fit: StageFit) -> list[Estimate]:
    """The estimates of a stage's leading time constants (log scale, in s)."""
    return estimates_from_fit(
        [(name, "s") for name in names],
        fit.x,
        fit.jacobian,
        fit.residuals,
        log_scale=[True] * len(names),
        spread=fit.jackknife_sd,
    )


@dataclass
class GasGeneratorFit:
    """The gas generator's identified lags, the maps with f2 refined, and n_T on the grid."""

    t_di_s: float
    t_gf_s: float
    t_nt_s: float
    maps: StaticMaps
    #: the model's n_T on each segment's fine grid (drives the free turbine's fit)
    n_t_fine: list[FloatArray]
    estimates: list[Estimate] = field(default_factory=list)
    held: list[str] = field(default_factory=list)


def fit_gas_generator(
    segments: list[Record],
    grids: list[FineGrid],
    maps: StaticMaps,
    start_s: tuple[float, float, float],
    points: list[SteadyPoint],
) -> GasGeneratorFit:
    """T_DI, T_GF, T_NT (from ``start_s``) and f2's ordinates at the steady points.

    Stage by stage, jointly over ``segments`` (one fine grid each): T_DI from the segments
    with both A_DIZ and A_DI; without an A_DI column T_DI and T_GF together on G_F;
    without any A_DIZ (only the measured position) T_DI is held at ``start_s``'s. Each
    stage is driven by the model output of the stages before it. Shared by eq. 7 and
    eq. 8 (the same gas generator).
    """
    g_meas = [r.column("g_f_kg_s") for r in segments]
    lo1, hi1 = _log_bounds(1)
    held: list[str] = []
    estimates: list[Estimate] = []
    both = [k for k, r in enumerate(segments) if r.has(ANGLE) and r.has(POSITION)]
    blocks = _window_masks(transient_windows(segments))
    t_di, t_gf, t_nt = start_s
    if both:
        fit = _fit(
            lambda p: np.concatenate(
                [
                    grids[k].sample(regulator(grids[k], maps, math.exp(p[0])))
                    - segments[k].columns[POSITION]
                    for k in both
                ]
            ),
            [math.log(t_di)],
            lo1,
            hi1,
            blocks=_window_masks(transient_windows([segments[k] for k in both])),
        )
        t_di = math.exp(fit.x[0])
        estimates += _lag_estimates(["t_di_s"], fit)
    elif all(r.has(ANGLE) for r in segments):

        def fuel_residual(p: FloatArray, k: int, grid: FineGrid) -> FloatArray:
            a = regulator(grid, maps, math.exp(p[0]))
            return grid.sample(fuel_flow(grid, maps, a, math.exp(p[1]))) - g_meas[k]

        lo2, hi2 = _log_bounds(2)
        fit = _fit(
            _stacked(grids, fuel_residual),
            [math.log(t_di), math.log(t_gf)],
            lo2,
            hi2,
            blocks=blocks,
            leading=2,
        )
        t_di, t_gf = math.exp(fit.x[0]), math.exp(fit.x[1])
        estimates += _lag_estimates(["t_di_s", "t_gf_s"], fit)
    else:
        held.append("t_di_s")
        estimates.append(
            report_held(
                "t_di_s", t_di, "s", f"no commanded angle {ANGLE}: the lag behind it is unseen"
            )
        )
    if both or held:
        a_di = [regulator(grid, maps, t_di) for grid in grids]
        fit = _fit(
            _stacked(
                grids,
                lambda p, k, grid: (
                    grid.sample(fuel_flow(grid, maps, a_di[k], math.exp(p[0]))) - g_meas[k]
                ),
            ),
            [math.log(t_gf)],
            lo1,
            hi1,
            blocks=blocks,
        )
        t_gf = math.exp(fit.x[0])
        estimates += _lag_estimates(["t_gf_s"], fit)
    g_f = [fuel_flow(grid, maps, regulator(grid, maps, t_di), t_gf) for grid in grids]
    nt_meas = [r.column("n_t_rpm") for r in segments]
    f2 = maps.tables.f2_gas_generator_speed
    g_corrected = np.array([p.g_f_kg_s for p in points]) / maps.flow_factor
    f2_nodes = _steady_nodes(f2, g_corrected)

    def speed_residual(p: FloatArray) -> FloatArray:
        trial = maps.replaced(f2=_with_ordinates(f2, f2_nodes, p[1:]))
        return np.concatenate(
            [
                grid.sample(gas_generator_speed(grid, trial, g_f[k], math.exp(p[0]))) - nt_meas[k]
                for k, grid in enumerate(grids)
            ]
        )

    f2_y = np.asarray(f2.y)[f2_nodes]
    fit = _fit(
        speed_residual,
        [math.log(t_nt), *f2_y],
        [*lo1, *(f2_y - np.inf)],
        [*hi1, *(f2_y + np.inf)],
        blocks=blocks,
    )
    t_nt = math.exp(fit.x[0])
    estimates += _lag_estimates(["t_nt_s"], fit)
    maps = maps.replaced(f2=_rising(_with_ordinates(f2, f2_nodes, fit.x[1:])))
    n_t = [gas_generator_speed(grid, maps, g_f[k], t_nt) for k, grid in enumerate(grids)]
    return GasGeneratorFit(t_di, t_gf, t_nt, maps, n_t, estimates, held)


def _pulse_indices(record: Record, quiet_s: float) -> IntArray:
    """The samples after which the load steps at a held gas-regulator angle.

    That is what excites K_N and T_N (the paper's §5 steps the load at a held A_DIZ): a
    change between two samples of more than ten times the noise of such a change and 2 %
    of the record's mean load, not within ``quiet_s`` of a change of A_DIZ. A power loop
    that steps its setpoint with each A_DIZ step, or the slow change of a speed-dependent
    load after one, is not a pulse: there the term is confounded with the gas generator's
    transient and would absorb a bias of N_E instead.
    """
    load = record.column(LOAD)
    step = np.abs(np.diff(load))
    sigma = 1.4826 * float(np.median(np.abs(step - np.median(step))))
    threshold = max(10.0 * sigma, 0.02 * abs(float(np.mean(load))))
    angle = record.column(ANGLE if record.has(ANGLE) else POSITION)
    moving = np.abs(np.diff(angle)) > (1e-3 if record.has(ANGLE) else 8.0 * noise_sigma(angle))
    t = record.time_s[1:]
    near = np.zeros(t.size, dtype=bool)
    for when in t[moving]:
        near |= np.abs(t - when) <= quiet_s
    return np.flatnonzero((step > threshold) & ~near)


def pulse_windows(
    segments: list[Record], *, quiet_s: float = 2.0, before_s: float = 1.0, after_s: float = 15.0
) -> list[tuple[int, int, int]]:
    """The stretches around the load pulses as (segment, first sample, last sample):
    ``before_s`` to ``after_s`` around each, overlapping ones joined, cut at the next
    A_DIZ change. There K_N and T_N show while f3's interpolation between the settled
    points hardly does (the gas generator is near a settled point)."""
    windows: list[tuple[int, int, int]] = []
    for index, record in enumerate(segments):
        t = record.time_s
        angle = record.column(ANGLE if record.has(ANGLE) else POSITION)
        changes = t[1:][np.abs(np.diff(angle)) > 1e-3] if record.has(ANGLE) else t[:0]
        spans: list[list[float]] = []
        for i in _pulse_indices(record, quiet_s):
            lo, hi = float(t[i]) - before_s, float(t[i]) + after_s
            later = changes[changes > t[i]]
            if later.size:
                hi = min(hi, float(later[0]) - record.step_s)
            if spans and lo <= spans[-1][1]:
                spans[-1][1] = max(spans[-1][1], hi)
            else:
                spans.append([lo, hi])
        for lo, hi in spans:
            first = int(np.searchsorted(t, lo))
            last = int(np.searchsorted(t, hi, side="right")) - 1
            if last - first >= 10:
                windows.append((index, first, last))
    return windows


def _fit_rate_term(
    windows: list[Window],
    grids: list[FineGrid],
    segments: list[Record],
    n_e_w: list[FloatArray],
    t_nfr: float,
    start: EngineConstants,
) -> tuple[float, float, list[Estimate]]:
    """K_N and T_N from the ``windows``, with T_NFR (from ``t_nfr``: the pulses show it
    too, and held it would pass its error into K_N) and each window's starting n_FR.

    The imbalance lag z runs over the whole segment (its state at a window's start is
    the history's, not an assumed balance); n_FR is integrated from each window's start
    only, so what f3's interpolation leaves over a long record does not drift into it.
    """
    imbalance = [n_e_w[k] - grid.load_power_w for k, grid in enumerate(grids)]
    measured = [segments[k].column("n_fr_rpm")[first : last + 1] for k, first, last in windows]
    n0 = [float(np.mean(n[:3])) for n in measured]

    def residual(p: FloatArray) -> FloatArray:
        t_n = math.exp(p[1])
        z = [lag_foh(w, g.step_s, t_n, float(w[0])) for w, g in zip(imbalance, grids, strict=True)]
        return np.concatenate(
            [
                windowed_speed(
                    grids[w[0]], imbalance[w[0]], z[w[0]], w, math.exp(p[2]), p[0], p[3 + j]
                )
                - measured[j]
                for j, w in enumerate(windows)
            ]
        )

    lower = [0.0, math.log(MIN_TIME_CONSTANT_S), math.log(1e-4), *(0.5 * v for v in n0)]
    upper = [100.0, math.log(MAX_RATE_LAG_S), math.log(1e4), *(1.5 * v for v in n0)]
    fit = _fit(residual, [start.k_n, math.log(start.t_n_s), math.log(t_nfr), *n0], lower, upper)
    estimates = estimates_from_fit(
        [("k_n", "rpm^2/W"), ("t_n_s", "s")],
        fit.x,
        fit.jacobian,
        fit.residuals,
        log_scale=[False, True],
        # K_N at 0 is an answer (no term), T_N at a bound is not
        bounds=([-math.inf, lower[1]], [math.inf, upper[1]]),
    )
    k_n = estimates[0]
    if k_n.low <= 0.0:
        estimates[0] = replace(k_n, determined=False, note="consistent with 0: no term seen")
    return float(fit.x[0]), math.exp(fit.x[1]), estimates


def _load_noise_bootstrap(
    grids: list[FineGrid],
    segments: list[Record],
    n_e_w: list[FloatArray],
    x: FloatArray,
    k_n: float,
    t_n_s: float,
    *,
    draws: int = 8,
) -> float:
    """The SD of log T_NFR under fresh measurement noise on the load and on n_FR.

    The recorded load is integrated open loop, so its white noise becomes a random walk
    of n_FR that the residuals do not show as white (the Jacobian's interval misses it).
    Noise of each column's own robust sigma is added ``draws`` times (a fixed seed: the
    report is reproducible) and T_NFR and the starting speeds refitted, the rest held.
    """
    from scipy.optimize import least_squares

    rng = np.random.default_rng(19)
    count = len(grids)
    logs = []
    for _ in range(draws):
        loads, speeds = [], []
        for grid, record in zip(grids, segments, strict=True):
            load = record.column(LOAD)
            extra = rng.normal(0.0, noise_sigma(load), load.size)
            samples = np.arange(load.size)
            fine = np.arange(grid.load_power_w.size) / grid.substeps
            loads.append(grid.load_power_w + 1000.0 * np.interp(fine, samples, extra))
            n_fr = record.column("n_fr_rpm")
            speeds.append(n_fr + rng.normal(0.0, noise_sigma(n_fr), n_fr.size))

        def residual(
            p: FloatArray, loads: list[FloatArray] = loads, speeds: list[FloatArray] = speeds
        ) -> FloatArray:
            return np.concatenate(
                [
                    grid.sample(
                        free_turbine_speed(
                            grid, n_e_w[k] - loads[k], math.exp(p[0]), k_n, t_n_s, p[1 + k]
                        )
                    )
                    - speeds[k]
                    for k, grid in enumerate(grids)
                ]
            )

        result = least_squares(residual, x[: 1 + count], x_scale="jac", xtol=1e-8)
        logs.append(float(result.x[0]))
    return float(np.std(logs, ddof=1))


@dataclass
class ConstantsFit:
    """Every time constant of eq. 7, each segment's n_FR(0), the refined maps, the report."""

    constants: EngineConstants
    n_fr0_rpm: list[float]
    maps: StaticMaps
    held: list[str]
    estimates: list[Estimate]
    notes: list[str] = field(default_factory=list)


def fit_constants(
    records: Record | list[Record],
    maps: StaticMaps,
    start: EngineConstants,
    *,
    substeps: int = 10,
    points: list[SteadyPoint] | None = None,
    rate_term: RateTerm = "auto",
) -> ConstantsFit:
    """The time constants, stage by stage, jointly over ``records`` (segments).

    Each segment is simulated from its own start on its own time axis; the residuals of
    all of them make one cost. The gas generator as :func:`fit_gas_generator`; then
    T_NFR, each segment's n_FR(0) and f3's ordinates at the steady points from n_FR, given
    N_E = f3(n_T) and the recorded load power. K_N and T_N (the imbalance-rate term) are
    fitted only when the records excite them (``rate_term`` "auto": load pulses, see
    :func:`pulse_windows`; "fit" always, "hold" never); otherwise they are held at
    ``start``'s and reported as not identifiable: after A_DIZ steps alone they would
    absorb any bias of N_E (a slow drift of n_FR) instead of shaping transients.
    """
    segments = records if isinstance(records, list) else [records]
    points = points or []
    grids = [_grid(r, substeps) for r in segments]
    gas = fit_gas_generator(
        segments, grids, maps, (start.t_di_s, start.t_gf_s, start.t_nt_s), points
    )
    maps = gas.maps
    estimates = list(gas.estimates)
    held = list(gas.held)
    notes: list[str] = []
    windows = pulse_windows(segments)
    free = rate_term == "fit" or (rate_term == "auto" and bool(windows))
    nfr_meas = [r.column("n_fr_rpm") for r in segments]
    n0 = [grid.start.get("n_fr_rpm", float(n[0])) for grid, n in zip(grids, nfr_meas, strict=True)]
    f3 = maps.tables.f3_available_power
    f3_nodes = _steady_nodes(f3, np.array([p.n_t_rpm for p in points]) / maps.speed_factor)
    first_y = 1 + len(grids)  # p: T_NFR, n_FR(0) of every segment, f3's ordinates
    f3_y = np.asarray(f3.y)[f3_nodes]
    shots = transient_windows(segments)
    blocks = _window_masks(shots)

    def turbine_fit(k_n: float, t_n_s: float, t_nfr: float) -> StageFit:
        def residual(p: FloatArray) -> FloatArray:
            trial = maps.replaced(f3=_with_ordinates(f3, f3_nodes, p[first_y:]))
            out = []
            for k, grid in enumerate(grids):
                imbalance_w = trial.n_e_w(gas.n_t_fine[k]) - grid.load_power_w
                n = free_turbine_speed(grid, imbalance_w, math.exp(p[0]), k_n, t_n_s, p[1 + k])
                out.append(grid.sample(n) - nfr_meas[k])
            return np.concatenate(out)

        return _fit(
            residual,
            [math.log(t_nfr), *n0, *f3_y],
            [math.log(1e-4), *(0.5 * v for v in n0), *(f3_y - np.inf)],
            [math.log(1e4), *(1.5 * v for v in n0), *(f3_y + np.inf)],
            blocks=blocks,
        )

    fit = turbine_fit(start.k_n, start.t_n_s, start.t_nfr_w_s_per_rpm2)
    k_n, t_n = start.k_n, start.t_n_s
    if free:
        # on the pulses (else on everything): near a settled point, n_FR from each start;
        # then T_NFR and f3 once more over everything with the term as found
        refined = maps.replaced(f3=_with_ordinates(f3, f3_nodes, fit.x[first_y:]))
        n_e_w = [refined.n_e_w(n_t) for n_t in gas.n_t_fine]
        k_n, t_n, rate = _fit_rate_term(
            windows or shots, grids, segments, n_e_w, math.exp(fit.x[0]), start
        )
        fit = turbine_fit(k_n, t_n, math.exp(fit.x[0]))
        notes.append(
            f"K_N and T_N from {len(windows)} load-pulse window(s) at a held A_DIZ"
            if windows
            else "K_N and T_N fitted on request over the whole records (no load pulses)"
        )
    x = fit.x
    refined = maps.replaced(f3=_with_ordinates(f3, f3_nodes, x[first_y:]))
    noise_sd = _load_noise_bootstrap(
        grids, segments, [refined.n_e_w(n_t) for n_t in gas.n_t_fine], x, k_n, t_n
    )
    spread = np.array(
        [max(noise_sd, float(fit.jackknife_sd[0]) if fit.jackknife_sd is not None else 0.0)]
    )
    maps = maps.replaced(f3=_rising(_with_ordinates(f3, f3_nodes, x[first_y:])))
    estimates += estimates_from_fit(
        [("t_nfr_w_s_per_rpm2", "W*s/rpm^2")],
        x,
        fit.jacobian,
        fit.residuals,
        log_scale=[True],
        spread=spread,
    )
    if free:
        estimates += rate
    else:
        reason = (
            "no load pulses at a held A_DIZ in the records: the imbalance-rate term is not excited"
            if rate_term == "auto"
            else "held on request"
        )
        held += ["k_n", "t_n_s"]
        estimates += [
            report_held("k_n", k_n, "rpm^2/W", reason),
            report_held("t_n_s", t_n, "s", reason),
        ]
        notes.append(f"K_N and T_N held at the prior's {k_n:.6g} rpm^2/W, {t_n:.6g} s: {reason}")
    constants = EngineConstants(
        t_di_s=gas.t_di_s,
        t_gf_s=gas.t_gf_s,
        t_nt_s=gas.t_nt_s,
        t_nfr_w_s_per_rpm2=math.exp(x[0]),
        k_n=k_n,
        t_n_s=t_n,
    )
    n0_fit = [float(v) for v in x[1:first_y]]
    return ConstantsFit(constants, n0_fit, maps, held, estimates, notes)


def engine_profile(prior: Profile, engine: GasTurbineParams, constants: EngineConstants) -> Profile:
    """``prior`` with the identified engine: characteristics and coefficients."""
    device_inertia = _device_inertia(prior)
    inertia = constants.t_nfr_w_s_per_rpm2 / RPM_TO_RAD_S**2 - device_inertia
    if inertia <= 0.0:
        raise ConfigError(
            f"identified shaft inertia {inertia + device_inertia:.3g} kg*m^2 is below the "
            f"loading device's own {device_inertia:.3g} kg*m^2: the record does not fit "
            "this profile's device",
            field="engine.free_turbine.inertia_kg_m2",
        )
    data = prior.model_dump(mode="json")
    eng = engine.model_dump(mode="json")
    eng["gas_generator"].update(
        t_di_s=constants.t_di_s, t_gf_s=constants.t_gf_s, t_nt_s=constants.t_nt_s
    )
    eng["free_turbine"].update(
        inertia_kg_m2=float(f"{inertia:.12g}"), k_n=constants.k_n, t_n_s=constants.t_n_s
    )
    data["engine"] = eng
    return Profile.model_validate(data)


def _segments(records: Record | list[Record] | Segments) -> Segments:
    if isinstance(records, Segments):
        return records
    return Segments(records=records if isinstance(records, list) else [records])


def _check_columns(record: Record) -> None:
    """The columns identification needs; the angle either commanded or measured."""
    if not (record.has(ANGLE) or record.has(POSITION)):
        raise ConfigError(
            f"the record has no column '{ANGLE}' (the command) nor '{POSITION}' "
            "(the measured regulator position)",
            source=record.source,
            field=ANGLE,
        )
    for name in (LOAD, "g_f_kg_s", "n_t_rpm", "n_fr_rpm"):
        record.column(name)


def adequacy_over_segments(
    records: list[Record], profile: Profile, n_fr0_rpm: list[float]
) -> dict[str, ChannelAdequacy]:
    """Theil's C_T and its decomposition for every measured output over all segments.

    Each segment is replayed from the states measured at its start
    (:func:`initial_state`) and the segments' series are joined for the figures. A
    segment without A_DIZ is replayed with its measured A_DI as the command: the plant
    then lags it by T_DI once more (held, not fitted), a small extra error in C_T.
    """
    from hilgw.analysis.adequacy import assess_channel

    measured: dict[str, list[FloatArray]] = {}
    model: dict[str, list[FloatArray]] = {}
    for record, n0 in zip(records, n_fr0_rpm, strict=True):
        driven = record
        if not record.has(ANGLE):
            columns = {**record.columns, ANGLE: record.columns[POSITION]}
            driven = Record(record.time_s, columns, record.source)
        result = replay(driven, profile, n_fr0_rpm=n0, start_state=initial_state(record))
        for name in result.theil:
            measured.setdefault(name, []).append(record.columns[name])
            model.setdefault(name, []).append(result.model[name])
    return {
        name: assess_channel(name, np.concatenate(measured[name]), np.concatenate(model[name]))
        for name in measured
    }


def identify(
    records: Record | list[Record] | Segments,
    prior: Profile,
    *,
    substeps: int = 10,
    window_s: float = 5.0,
    drift_tolerance: float = 0.002,
    assess: bool = True,
    passes: int = 2,
    rate_term: RateTerm = "auto",
) -> Identification:
    """Identify eq. 7 of ``prior``'s engine from step-load records, fitted jointly.

    ``records``: one record, several, or the segments of :func:`read_records` (records
    split at their gaps); steady points are sought in each, the dynamics fitted over all.
    Where the records have few settled points the prior's characteristics are corrected
    locally (:func:`static_engine`); ``rate_term`` says when K_N and T_N are fitted
    (:func:`fit_constants`).
    """
    started = time.perf_counter()
    segments = _segments(records)
    for record in segments.records:
        _check_columns(record)
    sources = ", ".join(dict.fromkeys(record.source for record in segments.records))
    constants = prior_constants(prior)
    for _ in range(passes):  # the steady points need the constants, the fit the points
        points = [
            point
            for record in segments.records
            for point in find_steady_points(
                record, window_s=window_s, drift_tolerance=drift_tolerance, constants=constants
            )
        ]
        engine, maps = static_engine(segments.records[0], prior, points, source=sources)
        fit = fit_constants(
            segments.records,
            maps,
            constants,
            substeps=substeps,
            points=points,
            rate_term=rate_term,
        )
        constants = fit.constants
    engine = engine.model_copy(update={"gas_generator": fit.maps.tables})
    profile = engine_profile(prior, engine, constants)
    notes = list(segments.notes)
    levels = _steady_nodes(fit.maps.tables.f1_fuel_flow, np.array([p.a_di_deg for p in points]))
    if levels.size < 3:
        kind = "kept as they are" if not points else "corrected locally around them"
        notes.append(
            f"{levels.size} settled point(s) in the records: the prior's f1, f2, f3 {kind}"
        )
    if "t_di_s" in fit.held:
        notes.append(
            f"no commanded angle {ANGLE}: the measured {POSITION} drives the model and "
            f"T_DI is held at the prior's {constants.t_di_s:.6g} s"
        )
    notes += fit.notes
    inertia = _inertia_estimate(fit.estimates)
    result = Identification(
        constants=constants,
        engine=profile.engine,
        profile=profile,
        steady_points=points,
        n_fr0_rpm=fit.n_fr0_rpm[0],
        n_fr0_segments_rpm=fit.n_fr0_rpm,
        segments=len(segments.records),
        gaps=segments.gaps,
        held={name: constants.as_dict()[name] for name in fit.held},
        notes=notes,
        estimates=[*fit.estimates, *inertia],
    )
    if assess:
        result.adequacy = adequacy_over_segments(segments.records, profile, fit.n_fr0_rpm)
        result.theil = {name: figures.theil_u for name, figures in result.adequacy.items()}
    result.wall_s = time.perf_counter() - started
    return result


def _inertia_estimate(estimates: list[Estimate]) -> list[Estimate]:
    """T_NFR as the shaft's total inertia J = T_NFR/(pi/30)^2 (the number a user knows)."""
    scale = RPM_TO_RAD_S**2
    for e in estimates:
        if e.name == "t_nfr_w_s_per_rpm2":
            return [
                Estimate(
                    "inertia_kg_m2",
                    e.value / scale,
                    "kg*m^2 (shaft total)",
                    e.low / scale,
                    e.high / scale,
                    e.determined,
                    e.held,
                    e.note,
                )
            ]
    return []
