"""Steady points of a step-load record and the static characteristics f1, f2, f3.

A record is cut where the commanded angle A_DIZ changes; the last third of every segment
long enough (at least ``window_s``, at most three times it: longer windows average the
noise down) is a candidate, accepted as steady when no measured signal drifts over it
(the slope of a straight-line fit times the window is within ``drift_tolerance`` of the
signal's mean, plus what the signal's own noise explains: see :func:`_settled`).

In a steady state the free turbine is in balance, so the load power is the available
power: N_E = N_G, and the regulator is at its command: A_DI = A_DIZ (the command, not
the noisy measured angle, is used: the model's chain then reproduces the recorded steady
power exactly, where the noise of a measured angle, multiplied by the steep slope of N_E
over A_DI, would leave a steady imbalance that the free turbine integrates). Each steady
point gives one point of f1 (A_DI -> G_F), f2 (G_F -> n_T) and f3 (n_T -> N_E).

The tables: the steady points over the range the record covers (points closer than
``merge_fraction`` of that range merged, values made non-decreasing), and outside it the
prior (profile) table scaled to meet the measured end points, so a characteristic keeps
its shape where the record has no data.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from itertools import pairwise

import numpy as np

from hilgw.errors import ConfigError
from hilgw.identification.dynamics import EngineConstants
from hilgw.identification.records import ANGLE, LOAD, POSITION, FloatArray, Record
from hilgw.plant.params import RisingTableParams


@dataclass(frozen=True)
class SteadyPoint:
    """Means over one settled window (physical units)."""

    start_s: float
    stop_s: float
    a_di_deg: float
    g_f_kg_s: float
    g_fs_kg_s: float  # G_F's static value for this A_DI (transient rest corrected)
    n_t_rpm: float
    n_ts_rpm: float  # n_T's static value for this G_F
    n_e_kw: float  # available power: the load plus the rotor's acceleration power
    n_fr_rpm: float


def _slope(time_s: FloatArray, values: FloatArray) -> float:
    """Slope of a least-squares line (the mean rate over the window)."""
    t = time_s - time_s.mean()
    return float(np.dot(t, values - values.mean()) / np.dot(t, t))


def _settled(time_s: FloatArray, values: FloatArray, tolerance: float) -> bool:
    """No drift over the window beyond ``tolerance`` of the mean or what noise explains.

    The drift is the slope of a least-squares line times the span. Measurement noise
    alone gives it a standard error sigma*span/sqrt(sum (t - t_mean)^2); a window is
    settled when its drift is within ``tolerance`` of the mean plus three such errors, so
    a noisy but settled level (40 kW on the load, 2 g/s on the fuel flow) is not refused.
    """
    t = time_s - time_s.mean()
    span = float(time_s[-1] - time_s[0])
    sigma_slope = noise_sigma(values) / math.sqrt(float(np.dot(t, t)))
    allowed = tolerance * max(abs(float(values.mean())), 1e-12) + 3.0 * sigma_slope * span
    return abs(_slope(time_s, values)) * span <= allowed


def noise_sigma(values: FloatArray) -> float:
    """A robust estimate of a signal's white noise (sigma) from its sample differences."""
    diff = np.diff(values)
    return float(1.4826 * np.median(np.abs(diff - np.median(diff))) / np.sqrt(2.0))


def find_steady_points(
    record: Record,
    *,
    window_s: float = 5.0,
    drift_tolerance: float = 0.002,
    angle_tolerance_deg: float = 1e-3,
    constants: EngineConstants | None = None,
) -> list[SteadyPoint]:
    """The settled window at the end of every constant-A_DIZ segment.

    A record with only the measured position A_DI is cut where A_DI moves by more than
    eight times its noise (a settled A_DI is the held command).

    With ``constants`` (an estimate of the time constants), the small rest of each
    transient still in the window is corrected for through the model's own equations,
    so each point pairs an input with the *static* output for it:
    G_FS = G_F + T_GF*dG_F/dt, n_TS = n_T + T_NT*dn_T/dt and
    N_E = N_G + T_NFR*n_FR*dn_FR/dt (the energy balance). Identification runs twice,
    the second time with the constants of the first.
    """
    time_s = record.time_s
    if record.has(ANGLE):
        a_diz = record.columns[ANGLE]
    else:  # the measured position: cut where it moves by more than its noise
        a_diz = record.column(POSITION)
        angle_tolerance_deg = max(angle_tolerance_deg, 8.0 * noise_sigma(a_diz))
    load = record.column(LOAD)
    measured = {name: record.column(name) for name in ("g_f_kg_s", "n_t_rpm", "n_fr_rpm")}
    cuts = np.flatnonzero(np.abs(np.diff(a_diz)) > angle_tolerance_deg) + 1
    bounds = [0, *cuts.tolist(), time_s.size]
    points: list[SteadyPoint] = []
    for start, stop in pairwise(bounds):
        length_s = float(time_s[stop - 1] - time_s[start])
        span_s = min(max(length_s / 3.0, window_s), 3.0 * window_s)
        first = int(np.searchsorted(time_s, time_s[stop - 1] - span_s))
        if first <= start or stop - first < 5:
            continue  # segment shorter than the window: no settled part to trust
        window = slice(first, stop)
        t = time_s[window]
        signals = [load[window], *(v[window] for v in measured.values())]
        if not all(_settled(t, s, drift_tolerance) for s in signals):
            continue
        g_f = measured["g_f_kg_s"][window]
        n_t = measured["n_t_rpm"][window]
        n_fr = measured["n_fr_rpm"][window]
        g_fs, n_ts, n_e_kw = float(g_f.mean()), float(n_t.mean()), float(load[window].mean())
        if constants is not None:
            g_fs += constants.t_gf_s * _slope(t, g_f)
            n_ts += constants.t_nt_s * _slope(t, n_t)
            n_e_kw += constants.t_nfr_w_s_per_rpm2 * float(n_fr.mean()) * _slope(t, n_fr) / 1e3
        points.append(
            SteadyPoint(
                start_s=float(t[0]),
                stop_s=float(t[-1]),
                a_di_deg=float(a_diz[window].mean()),
                g_f_kg_s=float(g_f.mean()),
                g_fs_kg_s=g_fs,
                n_t_rpm=float(n_t.mean()),
                n_ts_rpm=n_ts,
                n_e_kw=n_e_kw,
                n_fr_rpm=float(n_fr.mean()),
            )
        )
    return points


def _merged(xs: FloatArray, ys: FloatArray, min_gap: float) -> tuple[FloatArray, FloatArray]:
    """Points closer than ``min_gap`` in x averaged into one, sorted by x."""
    order = np.argsort(xs)
    xs, ys = np.asarray(xs)[order], np.asarray(ys)[order]
    merged_x: list[float] = []
    merged_y: list[float] = []
    group_x, group_y = [float(xs[0])], [float(ys[0])]
    for x, y in zip(xs[1:], ys[1:], strict=True):
        if x - group_x[0] <= min_gap:
            group_x.append(float(x))
            group_y.append(float(y))
            continue
        merged_x.append(float(np.mean(group_x)))
        merged_y.append(float(np.mean(group_y)))
        group_x, group_y = [float(x)], [float(y)]
    merged_x.append(float(np.mean(group_x)))
    merged_y.append(float(np.mean(group_y)))
    return np.asarray(merged_x), np.asarray(merged_y)


def characteristic_table(
    xs: FloatArray,
    ys: FloatArray,
    prior: RisingTableParams,
    *,
    merge_fraction: float = 0.01,
    name: str = "characteristic",
) -> RisingTableParams:
    """A rising table through the steady points, the prior's curve where they are few.

    From three distinct points: the points over their range, outside it the prior scaled
    to meet the end points (a characteristic keeps its shape where there is no data).
    Two points: the prior's curve with a gain and an offset through both (its shape
    between them kept, not a straight line), scaled outside as above. One point: the
    prior scaled by a gain through it. The points themselves are nodes of the table, so
    identification can refine their ordinates with the dynamics.
    """
    xs, ys = np.asarray(xs, dtype=np.float64), np.asarray(ys, dtype=np.float64)
    if xs.size == 0:
        raise ConfigError("needs at least one steady point", field=name)
    prior_x, prior_y = np.asarray(prior.x), np.asarray(prior.y)
    span = float(np.ptp(xs))
    scale = span if span > 0.0 else float(prior_x[-1] - prior_x[0])
    mx, my = _merged(xs, ys, merge_fraction * scale)
    my = np.maximum.accumulate(my)  # a rising table (noise may not be)
    margin = merge_fraction * scale
    prior_at = np.interp(mx, prior_x, prior_y)
    if mx.size == 1:
        gain = my[0] / prior_at[0] if prior_at[0] > 0.0 else 1.0
        keep = np.abs(prior_x - mx[0]) > margin
        x = np.concatenate((prior_x[keep], mx))
        y = np.concatenate((prior_y[keep] * gain, my))
    else:
        below = prior_x < mx[0] - margin
        above = prior_x > mx[-1] + margin
        low_scale = my[0] / prior_at[0] if prior_at[0] > 0.0 else 1.0
        high_scale = my[-1] / prior_at[-1] if prior_at[-1] > 0.0 else 1.0
        x = np.concatenate((prior_x[below], mx, prior_x[above]))
        y = np.concatenate((prior_y[below] * low_scale, my, prior_y[above] * high_scale))
        if mx.size == 2 and prior_at[1] > prior_at[0]:
            inside = (prior_x > mx[0] + margin) & (prior_x < mx[1] - margin)
            gain = (my[1] - my[0]) / (prior_at[1] - prior_at[0])
            x = np.concatenate((x, prior_x[inside]))
            y = np.concatenate((y, my[0] + gain * (prior_y[inside] - prior_at[0])))
    order = np.argsort(x)
    x, y = x[order], np.maximum.accumulate(y[order])
    return RisingTableParams(x=[float(v) for v in x], y=[float(v) for v in y])
