"""Identification of eq. 8, the field gas pumping unit (paper §4.2.2, §5; issue 19).

The gas generator is eq. 7's (A_DI, G_F, n_T lag behind f1, f2, f3); the free turbine
drives the pipeline compressor, whose load is folded into a static characteristic::

    n_FRZ = f4(N_E);   dn_FR/dt = (n_FRZ - n_FR)/(T_NFR' * n_FR)

A field record has no load power (there is no loading device to measure it): it needs
``time_s``, ``a_diz_deg`` (or only the measured ``a_di_deg``), ``g_f_kg_s``, ``n_t_rpm``
and ``n_fr_rpm``; ``n_e_kw`` (the free turbine's power, where the unit measures or
computes it) is optional, and a ``load_power_kw`` column is ignored.

What the records determine, and so what is fitted:

1. Steady points: the settled end of every constant-A_DIZ segment, found as for eq. 7
   (:func:`~hilgw.identification.steady_points.find_steady_points`, with the measured
   N_E, or nothing, in the place of the load power, so only measured signals are tested
   for drift).
2. The gas generator, as for eq. 7 (:func:`~hilgw.identification.identify.fit_gas_generator`,
   shared): f1 and f2 through the steady points, T_DI, T_GF, T_NT and f2's ordinates by
   output-error least squares; f3 through the steady points only with a measured N_E.
   Without ``n_e_kw`` f3 cannot be seen: at rest, n_T -> n_FR is f4(f3(n_T)), and any f3
   with a matching f4 gives the same records. f3 then stays the prior's, and f4 is
   identified through N_E = f3(n_T): the pair reproduces the records, f4 alone is only as
   true as the prior's f3 (said in ``notes``).
3. f4's ordinates at the steady points: n_FRZ = n_FR + T_NFR'*n_FR*dn_FR/dt over the
   settled window (the small rest of the transient corrected through eq. 8) against the
   model's N_E at rest there, f3(f2(f1(A_DI))), both corrected as the plant corrects them
   (:class:`~hilgw.plant.gas_turbine.FieldFreeTurbine`: f4 takes N_E/(delta*sqrt(theta))
   and gives n_FRZ/sqrt(theta)); outside their range the prior's table, scaled to meet
   them (:func:`~hilgw.identification.steady_points.characteristic_table`).
4. T_NFR' with f4's ordinates at the steady points, by output-error least squares
   (``scipy.optimize.least_squares``, bounded, T_NFR' on a log scale) on n_FR simulated
   by :func:`field_turbine_speed` from the model's n_T (never the noisy measured one);
   each segment starts from its measured n_FR. The steady points need the lags and the
   fits the points, so 1.-4. run twice. The 95 % intervals come from the fit's Jacobian
   (:func:`~hilgw.identification.report.estimates_from_fit`).
5. Adequacy: the identified profile replayed through the package's plant on each
   segment, Theil's C_T (paper eq. 9) for every measured output.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import numpy as np

from hilgw.analysis.adequacy import ChannelAdequacy
from hilgw.errors import ConfigError
from hilgw.identification.dynamics import (
    EngineConstants,
    FineGrid,
    StaticMaps,
)
from hilgw.identification.identify import (
    adequacy_over_segments,
    fit_gas_generator,
    static_engine,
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
from hilgw.identification.report import Estimate, estimates_from_fit
from hilgw.identification.steady_points import (
    SteadyPoint,
    characteristic_table,
    find_steady_points,
)
from hilgw.plant.ambient import Ambient
from hilgw.plant.gas_turbine_params import FieldUnitParams
from hilgw.plant.params import RisingTableParams
from hilgw.profile.schema import Profile

#: the columns a field record must carry besides the angle (commanded or measured): what
#: ``hilgw identify`` passes to :func:`~hilgw.identification.records.read_records`
FIELD_REQUIRED = ("time_s", "g_f_kg_s", "n_t_rpm", "n_fr_rpm")
POWER = "n_e_kw"
#: bounds of T_NFR' [s/rpm]: at 6,000 rpm a time constant from 6 ms to 10 min
MIN_T_NFR_S_PER_RPM = 1e-6
MAX_T_NFR_S_PER_RPM = 0.1
#: fixed-point passes of :func:`field_turbine_speed` (each a vectorised recursion)
SPEED_PASSES = 4
#: the largest exponent a chunk of :func:`field_turbine_speed` lets its weights reach
_MAX_EXPONENT = 300.0


@dataclass
class FieldIdentification:
    """What identification of eq. 8 found, and how well the identified model fits."""

    #: the prior with the identified engine (gas generator and field unit)
    profile: Profile
    #: every parameter: value, 95 % interval, determined or held
    estimates: list[Estimate]
    steady_points: list[SteadyPoint]
    segments: int = 1
    gaps: int = 0
    #: what the user should know about how the records were used
    notes: list[str] = field(default_factory=list)
    #: Theil's C_T per measured output over all segments (``adequacy``'s theil_u)
    theil: dict[str, float] = field(default_factory=dict)
    #: C_T with its decomposition, per output (what ``hilgw identify`` prints)
    adequacy: dict[str, ChannelAdequacy] = field(default_factory=dict)
    wall_s: float = 0.0
    #: f4's identified points, corrected: (N_E [kW], n_FRZ [rpm]) at each steady node
    f4_points: list[tuple[float, float]] = field(default_factory=list)

    def estimate(self, name: str) -> Estimate:
        """The estimate called ``name`` (KeyError when there is none)."""
        for item in self.estimates:
            if item.name == name:
                return item
        raise KeyError(name)


def check_field_columns(record: Record) -> None:
    """The columns eq. 8 needs: a clear error naming the record and the missing column."""
    if not (record.has(ANGLE) or record.has(POSITION)):
        raise ConfigError(
            f"the field model (eq. 8) needs the column '{ANGLE}' (the command) or "
            f"'{POSITION}' (the measured regulator position)",
            source=record.source,
            field=ANGLE,
        )
    for name in FIELD_REQUIRED[1:]:  # time_s is the record's axis, always there
        if not record.has(name):
            raise ConfigError(
                f"the field model (eq. 8) needs the column '{name}'",
                source=record.source,
                field=name,
            )


def _power_stand_in(record: Record) -> Record:
    """``record`` with its measured N_E (or zeros) as the load column the steady-point
    search tests for drift: at rest eq. 8 has no load power, the measured N_E is the one
    power signal a field record may carry."""
    stand_in = record.columns[POWER] if record.has(POWER) else np.zeros_like(record.time_s)
    return Record(record.time_s, {**record.columns, LOAD: stand_in}, record.source)


def _prior_power(point: SteadyPoint, maps: StaticMaps) -> SteadyPoint:
    """``point`` with N_E = f3(n_T) of ``maps`` (a record without a measured N_E)."""
    return replace(point, n_e_kw=float(maps.n_e_w(np.array([point.n_t_rpm]))[0]) / 1e3)


def _steady_power_kw(point: SteadyPoint, maps: StaticMaps) -> float:
    """The model's N_E at rest at the point's angle, f3(f2(f1(A_DI))), physical: the
    power f4 sees there in the model, whatever the noise of the point's G_F and n_T."""
    chain = maps.n_e_w(maps.n_ts(maps.g_fs(np.array([point.a_di_deg]))))
    return float(chain[0]) / 1000.0


def _slope(time_s: FloatArray, values: FloatArray) -> float:
    """Slope of a least-squares line through the window."""
    t = time_s - time_s.mean()
    return float(np.dot(t, values - values.mean()) / np.dot(t, t))


def _settled_speed_rpm(record: Record, point: SteadyPoint, t_nfr_s_per_rpm: float) -> float:
    """n_FRZ at a steady point: the window's mean n_FR plus the rest of its transient
    through eq. 8, T_NFR' * n_FR * dn_FR/dt."""
    window = (record.time_s >= point.start_s) & (record.time_s <= point.stop_s)
    n_fr = record.columns["n_fr_rpm"][window]
    return point.n_fr_rpm + t_nfr_s_per_rpm * point.n_fr_rpm * _slope(record.time_s[window], n_fr)


def field_turbine_speed(
    step_s: float,
    target_rpm: FloatArray,
    t_nfr_s_per_rpm: float,
    n_fr0_rpm: float,
    *,
    n_floor_rpm: float = 300.0,
    passes: int = SPEED_PASSES,
) -> FloatArray:
    """n_FR of eq. 8 on a grid of ``step_s``, driven by n_FRZ(t) = ``target_rpm``.

    n_FR*dn_FR/dt = (n_FRZ - n_FR)/T_NFR' is a lag whose time constant T_NFR'*n_FR
    follows the output. Given a trajectory for that time constant it is a linear
    recursion, n[k+1] = a_k*n[k] + (1 - a_k)*u_k (exact for u held at the midpoint value
    over the step, a_k = exp(-h/(T_NFR'*n))), solved in closed form by cumulative sums:
    n[k] = e^(-L_k)*(n0 + sum_j e^(L_j+1)*(1 - a_j)*u_j), L_k = sum_j<k h/tau_j. The
    time constant is taken from the previous pass (first from the target): an error of
    the speed trajectory changes the time constant only by its relative size, so each
    pass shrinks the error some twentyfold on a step test (45, 2.3, 0.09, 0.003 rpm after
    one to four passes on steps of +12 % and -15 %, against a fine Runge-Kutta). The
    weights are rebased in chunks so a long record does not overflow them.
    """
    u = 0.5 * (target_rpm[1:] + target_rpm[:-1])  # each step's input at its midpoint
    guess = np.asarray(target_rpm, dtype=np.float64)
    n = guess
    for _ in range(passes):
        mid = np.maximum(0.5 * (guess[1:] + guess[:-1]), n_floor_rpm)
        rate = step_s / (t_nfr_s_per_rpm * mid)  # h/tau per step
        n = np.empty_like(guess)
        n[0] = n_fr0_rpm
        exponent = np.cumsum(rate)
        start, base, value = 0, 0.0, n_fr0_rpm
        while start < rate.size:
            stop = int(np.searchsorted(exponent, base + _MAX_EXPONENT, side="right"))
            stop = max(stop, start + 1)
            local = exponent[start:stop] - base  # L_k+1 within the chunk
            gain = -np.expm1(-rate[start:stop])  # 1 - a_k
            n[start + 1 : stop + 1] = np.exp(-local) * (
                value + np.cumsum(np.exp(local) * gain * u[start:stop])
            )
            value = float(n[stop])
            base = float(exponent[stop - 1])
            start = stop
        guess = n
    return n


@dataclass
class _Segment:
    """One segment's fixed parts for the free turbine's fit."""

    grid: FineGrid
    n_e_corrected_kw: FloatArray  # the model's N_E on the fine grid, corrected
    measured_rpm: FloatArray
    n_fr0_rpm: float


def _fine_grid(record: Record, substeps: int) -> FineGrid:
    """The fine grid of one segment, driven by A_DIZ or (without it) the measured A_DI."""
    position = not record.has(ANGLE)
    return FineGrid.from_record(
        record.time_s,
        record.column(POSITION if position else ANGLE),
        np.zeros_like(record.time_s),  # eq. 8 has no load power
        substeps,
        position=position,
        start=initial_state(record),
    )


def _pchip(table: RisingTableParams, x: FloatArray) -> FloatArray:
    """The table at ``x`` as the plant evaluates it (PCHIP, end values held outside)."""
    from scipy.interpolate import PchipInterpolator

    xs = np.asarray(table.x, dtype=np.float64)
    cubic = PchipInterpolator(xs, np.asarray(table.y, dtype=np.float64))
    return np.asarray(cubic(np.clip(x, xs[0], xs[-1])), dtype=np.float64)


def _with_nodes(table: RisingTableParams, nodes: IntArray, y: FloatArray) -> RisingTableParams:
    """``table`` with new y at ``nodes`` (unvalidated: a trial point of the fit)."""
    values = np.asarray(table.y, dtype=np.float64).copy()
    values[nodes] = y
    return RisingTableParams.model_construct(x=list(table.x), y=values.tolist())


def _steady_f4(
    records: list[Record],
    points_by_record: list[list[SteadyPoint]],
    maps: StaticMaps,
    prior_f4: RisingTableParams,
    t_nfr_s_per_rpm: float,
) -> tuple[RisingTableParams, IntArray]:
    """f4 through the steady points (corrected) and the indices of its steady nodes."""
    sf, ff = maps.speed_factor, maps.flow_factor
    x: list[float] = []
    y: list[float] = []
    for record, points in zip(records, points_by_record, strict=True):
        for point in points:
            x.append(_steady_power_kw(point, maps) / ff)
            y.append(_settled_speed_rpm(record, point, t_nfr_s_per_rpm) / sf)
    xs = np.asarray(x)
    table = characteristic_table(xs, np.asarray(y), prior_f4, name="f4_speed")
    nodes_x = np.asarray(table.x)
    lo, hi = float(xs.min()), float(xs.max())
    nodes = np.flatnonzero((nodes_x >= lo - 1e-9 * abs(lo)) & (nodes_x <= hi + 1e-9 * abs(hi)))
    return table, nodes


def _fit_free_turbine(
    segments: list[_Segment],
    f4: RisingTableParams,
    nodes: IntArray,
    t_nfr_start: float,
    maps: StaticMaps,
    n_floor_rpm: float,
) -> tuple[float, RisingTableParams, list[Estimate]]:
    """T_NFR' and f4's ordinates at ``nodes`` by output-error least squares on n_FR."""
    from scipy.optimize import least_squares

    sf = maps.speed_factor

    def residuals(p: FloatArray) -> FloatArray:
        trial = _with_nodes(f4, nodes, p[1:])
        t_nfr = math.exp(p[0])
        out = []
        for seg in segments:
            target = _pchip(trial, seg.n_e_corrected_kw) * sf
            n = field_turbine_speed(
                seg.grid.step_s, target, t_nfr, seg.n_fr0_rpm, n_floor_rpm=n_floor_rpm
            )
            out.append(seg.grid.sample(n) - seg.measured_rpm)
        return np.concatenate(out)

    y0 = np.asarray(f4.y, dtype=np.float64)[nodes]
    x0 = np.array([math.log(t_nfr_start), *y0])
    lower = np.array([math.log(MIN_T_NFR_S_PER_RPM), *(y0 - np.inf)])
    upper = np.array([math.log(MAX_T_NFR_S_PER_RPM), *(y0 + np.inf)])
    x0[0] = min(max(x0[0], lower[0]), upper[0])
    result = least_squares(residuals, x0, bounds=(lower, upper), x_scale="jac", xtol=1e-10)
    x = np.asarray(result.x, dtype=np.float64)
    names = [("t_nfr_s_per_rpm", "s/rpm")] + [
        (f"f4_speed({f4.x[k]:.6g} kW)", "rpm") for k in nodes.tolist()
    ]
    estimates = estimates_from_fit(
        names,
        x,
        np.asarray(result.jac, dtype=np.float64),
        np.asarray(result.fun, dtype=np.float64),
        log_scale=[True] + [False] * nodes.size,
    )
    fitted = _with_nodes(f4, nodes, x[1:])
    rising = np.maximum.accumulate(np.asarray(fitted.y, dtype=np.float64))
    table = RisingTableParams(x=list(fitted.x), y=[float(v) for v in rising])
    return math.exp(x[0]), table, estimates


def _profile(
    prior: Profile,
    maps: StaticMaps,
    constants: EngineConstants,
    unit: FieldUnitParams,
    f4: RisingTableParams,
    t_nfr_s_per_rpm: float,
) -> Profile:
    """``prior`` with the identified gas generator and field unit."""
    data = prior.model_dump(mode="json")
    engine = data["engine"]
    engine["gas_generator"] = maps.tables.model_dump(mode="json")
    engine["gas_generator"].update(
        t_di_s=constants.t_di_s, t_gf_s=constants.t_gf_s, t_nt_s=constants.t_nt_s
    )
    engine["field_unit"] = unit.model_dump(mode="json")
    engine["field_unit"].update(
        f4_speed=f4.model_dump(mode="json"), t_nfr_s_per_rpm=float(f"{t_nfr_s_per_rpm:.12g}")
    )
    return Profile.model_validate(data)


def identify_field(
    segments: Segments,
    prior: Profile,
    *,
    substeps: int = 10,
    assess: bool = True,
    window_s: float = 5.0,
    drift_tolerance: float = 0.002,
    passes: int = 2,
) -> FieldIdentification:
    """Identify eq. 8 of ``prior``'s field unit from records (the segments of
    :func:`~hilgw.identification.records.read_records`), fitted jointly.

    See the module docstring for what is fitted and what is held.
    """
    started = time.perf_counter()
    if passes < 1:
        raise ValueError("identify_field needs at least one pass")
    unit = prior.engine.field_unit
    if prior.engine.model != "field" or unit is None:
        raise ConfigError(
            "identify_field fits the field model (eq. 8): the prior needs engine.model "
            "'field' with engine.field_unit",
            field="engine.model",
        )
    records = segments.records
    for record in records:
        check_field_columns(record)
    sources = ", ".join(dict.fromkeys(record.source for record in records))
    measured_power = all(record.has(POWER) for record in records)
    gg = prior.engine.gas_generator
    lags_s = (gg.t_di_s, gg.t_gf_s, gg.t_nt_s)
    ambient = Ambient(prior.ambient.temperature_c, prior.ambient.pressure_kpa)
    prior_maps = StaticMaps(gg, ambient.speed_factor, ambient.flow_factor)
    stand_ins = [_power_stand_in(record) for record in records]
    grids = [_fine_grid(record, substeps) for record in records]
    n_fr0 = [initial_state(record)["n_fr_rpm"] for record in records]
    t_nfr = unit.t_nfr_s_per_rpm
    points: list[SteadyPoint] = []
    for _ in range(passes):  # the steady points need the lags, their fits the points
        # the lags correct a steady window's transient rest; eq. 7's free-turbine term
        # (zero here) has no place in eq. 8
        constants = EngineConstants(*lags_s, 0.0, 0.0, 1.0)
        by_record = [
            find_steady_points(
                r, window_s=window_s, drift_tolerance=drift_tolerance, constants=constants
            )
            for r in stand_ins
        ]
        if not measured_power:  # N_E is the prior's f3 at the point's n_T
            by_record = [[_prior_power(p, prior_maps) for p in group] for group in by_record]
        points = [p for group in by_record for p in group]
        if not points:
            raise ConfigError(
                "found no steady points (segments of constant A_DIZ that settle): f4 "
                "needs at least one",
                source=sources,
                field=ANGLE,
            )
        _, maps = static_engine(stand_ins[0], prior, points, source=sources)
        if not measured_power:
            maps = maps.replaced(f3=gg.f3_available_power)
        gas = fit_gas_generator(records, grids, maps, lags_s, points)
        lags_s, maps = (gas.t_di_s, gas.t_gf_s, gas.t_nt_s), gas.maps
        f4, nodes = _steady_f4(records, by_record, maps, unit.f4_speed, t_nfr)
        fixed = [
            _Segment(grid, maps.n_e_w(n_t) / 1000.0 / maps.flow_factor, r.columns["n_fr_rpm"], n0)
            for grid, n_t, r, n0 in zip(grids, gas.n_t_fine, records, n_fr0, strict=True)
        ]
        t_nfr, f4, turbine = _fit_free_turbine(fixed, f4, nodes, t_nfr, maps, unit.n_floor_rpm)
    points = [replace(p, n_e_kw=_steady_power_kw(p, maps)) for p in points]
    profile = _profile(prior, maps, EngineConstants(*lags_s, 0.0, 0.0, 1.0), unit, f4, t_nfr)
    estimates = [*gas.estimates, *turbine]
    notes = list(segments.notes)
    if "t_di_s" in gas.held:
        notes.append(
            f"no commanded angle {ANGLE}: the measured {POSITION} drives the model and "
            f"T_DI is held at the prior's {lags_s[0]:.6g} s"
        )
    if measured_power:
        notes.append(f"f3 goes through the steady points of the measured {POWER}")
    else:
        notes.append(
            f"no {POWER} column: f3 stays the prior's and f4 is identified through "
            "N_E = f3(n_T); the records fix only f4(f3(n_T)), so f4 is as true as that f3"
        )
    if any(record.has(LOAD) for record in records):
        notes.append(f"the field model folds the load into f4: {LOAD} is not used")
    nodes_x = np.asarray(f4.x)[nodes]
    nodes_y = np.asarray(f4.y)[nodes]
    result = FieldIdentification(
        profile=profile,
        estimates=estimates,
        steady_points=points,
        segments=len(records),
        gaps=segments.gaps,
        notes=notes,
        f4_points=[(float(a), float(b)) for a, b in zip(nodes_x, nodes_y, strict=True)],
    )
    if assess:
        result.adequacy = adequacy_over_segments(records, profile, n_fr0)
        result.theil = {name: figures.theil_u for name, figures in result.adequacy.items()}
    result.wall_s = time.perf_counter() - started
    return result
