"""Steady points of a step-load record and the static characteristics f1, f2, f3.

A record is cut where the commanded angle A_DIZ changes; the last ``window_s`` of every
segment long enough is a candidate, accepted as steady when no measured signal drifts
over it (the slope of a straight-line fit times the window is within ``drift_tolerance``
of the signal's mean). In a steady state the free turbine is in balance, so the load
power is the available power: N_E = N_G, and the regulator is at its command:
A_DI = A_DIZ (the command, not the noisy measured angle, is used: the model's chain then
reproduces the recorded steady power exactly, where the noise of a measured angle,
multiplied by the steep slope of N_E over A_DI, would leave a steady imbalance that the
free turbine integrates). Each steady point gives one point of
f1 (A_DI -> G_F), f2 (G_F -> n_T) and f3 (n_T -> N_E).

The tables: the steady points over the range the record covers (points closer than
``merge_fraction`` of that range merged, values made non-decreasing), and outside it the
prior (profile) table scaled to meet the measured end points, so a characteristic keeps
its shape where the record has no data.
"""

from __future__ import annotations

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


def _drift(time_s: FloatArray, values: FloatArray) -> float:
    """|slope| of a least-squares line times the span, relative to the mean."""
    scale = max(abs(float(values.mean())), 1e-12)
    return abs(_slope(time_s, values)) * float(time_s[-1] - time_s[0]) / scale


def _noise(values: FloatArray) -> float:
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
        angle_tolerance_deg = max(angle_tolerance_deg, 8.0 * _noise(a_diz))
    load = record.column(LOAD)
    measured = {name: record.column(name) for name in ("g_f_kg_s", "n_t_rpm", "n_fr_rpm")}
    cuts = np.flatnonzero(np.abs(np.diff(a_diz)) > angle_tolerance_deg) + 1
    bounds = [0, *cuts.tolist(), time_s.size]
    points: list[SteadyPoint] = []
    for start, stop in pairwise(bounds):
        first = int(np.searchsorted(time_s, time_s[stop - 1] - window_s))
        if first <= start or stop - first < 5:
            continue  # segment shorter than the window: no settled part to trust
        window = slice(first, stop)
        t = time_s[window]
        signals = [load[window], *(v[window] for v in measured.values())]
        if any(_drift(t, s) > drift_tolerance for s in signals):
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


def characteristic_table(
    xs: FloatArray,
    ys: FloatArray,
    prior: RisingTableParams,
    *,
    merge_fraction: float = 0.01,
    name: str = "characteristic",
) -> RisingTableParams:
    """A rising table through the steady points, the scaled prior outside their range."""
    order = np.argsort(xs)
    xs, ys = np.asarray(xs)[order], np.asarray(ys)[order]
    span = float(xs[-1] - xs[0])
    if xs.size < 2 or span <= 0.0:
        raise ConfigError(
            "needs steady points at two or more different operating points", field=name
        )
    merged_x: list[float] = []
    merged_y: list[float] = []
    group_x, group_y = [float(xs[0])], [float(ys[0])]
    for x, y in zip(xs[1:], ys[1:], strict=True):
        if x - group_x[0] < merge_fraction * span:
            group_x.append(float(x))
            group_y.append(float(y))
            continue
        merged_x.append(float(np.mean(group_x)))
        merged_y.append(float(np.mean(group_y)))
        group_x, group_y = [float(x)], [float(y)]
    merged_x.append(float(np.mean(group_x)))
    merged_y.append(float(np.mean(group_y)))
    mx = np.asarray(merged_x)
    my = np.maximum.accumulate(np.asarray(merged_y))  # a rising table (noise may not be)
    prior_x, prior_y = np.asarray(prior.x), np.asarray(prior.y)
    margin = merge_fraction * span
    below = prior_x < mx[0] - margin
    above = prior_x > mx[-1] + margin
    prior_at = np.interp([mx[0], mx[-1]], prior_x, prior_y)
    low_scale = my[0] / prior_at[0] if prior_at[0] > 0.0 else 1.0
    high_scale = my[-1] / prior_at[1] if prior_at[1] > 0.0 else 1.0
    x = np.concatenate((prior_x[below], mx, prior_x[above]))
    y = np.concatenate((prior_y[below] * low_scale, my, prior_y[above] * high_scale))
    y = np.maximum.accumulate(y)
    return RisingTableParams(x=[float(v) for v in x], y=[float(v) for v in y])
