"""The identifiability report: what the records determined, and how well the model fits.

A fit always returns numbers; whether the data determined them is a separate question a
user must see answered. For each parameter the report gives the estimate, an approximate
95 % confidence interval from the Jacobian of the residuals at the optimum (the linearised
covariance s^2 (J^T J)^-1, s^2 the residuals' variance), and a verdict: *determined* when
the interval is narrow against the value, *held* when the records could not excite the
parameter and it kept the prior's value (with the reason).

The interval allows for correlated residuals (a model error or a drift makes them so:
the variance is inflated by the AR(1) factor of :func:`correlation_inflation`), and
where the records hold three or more transients the standard deviation is at least that
of a delete-one-transient jackknife (a model error that differs from step to step, such
as a characteristic interpolated between its settled points, shows there and not in the
Jacobian). Each fitting stage's inputs are still taken as exact (the stages before it
are not propagated), so the interval is rather a lower bound on the uncertainty. It
still tells a determined parameter (an interval of a few percent) from one the data
leave free (an interval as wide as the value, or a singular Jacobian).

For each output the report adds Theil's C_T (eq. 9) with its decomposition
(:mod:`hilgw.analysis.adequacy`) beside the paper's Table 3.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from hilgw.analysis.adequacy import ChannelAdequacy
from hilgw.identification.records import FloatArray

#: the paper's Table 3 (C_T in %, step increase / step decrease of the field unit model)
TABLE3_PERCENT: dict[str, tuple[float, float]] = {
    "n_t_rpm": (0.05, 0.04),
    "n_fr_rpm": (0.3, 0.5),
    "g_f_kg_s": (0.4, 0.4),
}
#: a parameter whose 95 % interval is narrower than this share of its value is determined
DETERMINED_SHARE = 0.2
#: the two-sided 95 % point of the normal distribution
Z95 = 1.959963984540054


@dataclass(frozen=True)
class Estimate:
    """One identified parameter: value, 95 % interval and whether the data determined it."""

    name: str
    value: float
    unit: str
    low: float = math.nan
    high: float = math.nan
    determined: bool = False
    held: bool = False
    #: why a parameter is held or undetermined, for the user
    note: str = ""

    @property
    def half_width_share(self) -> float:
        """Half the interval's width relative to the value (inf when unknown)."""
        if not (math.isfinite(self.low) and math.isfinite(self.high)) or self.value == 0.0:
            return math.inf
        return 0.5 * (self.high - self.low) / abs(self.value)


def correlation_inflation(residuals: FloatArray) -> float:
    """(1 + rho)/(1 - rho), rho the residuals' lag-1 autocorrelation (0 when negative).

    Correlated residuals (a model error, a slow drift) carry less information than as
    many independent samples: with AR(1) residuals the variance of an estimate grows by
    this factor (the effective sample size shrinks by it).
    """
    r = residuals - residuals.mean()
    denominator = float(np.dot(r, r))
    if r.size < 3 or denominator <= 0.0:
        return 1.0
    rho = min(max(float(np.dot(r[1:], r[:-1])) / denominator, 0.0), 0.99)
    return (1.0 + rho) / (1.0 - rho)


def covariance(jacobian: FloatArray, residuals: FloatArray) -> FloatArray | None:
    """s^2 (J^T J)^-1 of a least-squares optimum, None when J^T J is singular.

    s^2 is the residuals' variance times :func:`correlation_inflation`, so a fit whose
    residuals are not white noise does not claim an interval it has not earned.
    """
    m, p = jacobian.shape
    if m <= p:
        return None
    s2 = float(np.dot(residuals, residuals)) / (m - p) * correlation_inflation(residuals)
    _, singular, vt = np.linalg.svd(jacobian, full_matrices=False)
    if singular.size == 0 or singular[-1] <= singular[0] * 1e-10:
        return None
    inverse = (vt.T / singular**2) @ vt
    return np.asarray(s2 * inverse, dtype=np.float64)


def estimates_from_fit(
    names: Sequence[tuple[str, str]],
    x: FloatArray,
    jacobian: FloatArray,
    residuals: FloatArray,
    *,
    log_scale: Sequence[bool],
    spread: FloatArray | None = None,
    bounds: tuple[Sequence[float], Sequence[float]] | None = None,
) -> list[Estimate]:
    """An :class:`Estimate` for each of ``names`` (name, unit), the first ``len(names)``
    parameters of a fit at ``x``; a log-scale parameter's interval is taken in the log and
    mapped back (positive, asymmetric). ``spread``: another standard deviation of those
    parameters (a jackknife over the records' transients); the larger one is used. A
    parameter the fit left at one of its ``bounds`` is not determined, whatever its
    interval (the optimum is the bound, not the data's)."""
    cov = covariance(jacobian, residuals)
    out: list[Estimate] = []
    for k, (name, unit) in enumerate(names):
        value = math.exp(x[k]) if log_scale[k] else float(x[k])
        if cov is None or not math.isfinite(cov[k, k]):
            out.append(
                Estimate(name, value, unit, note="the records do not determine it (singular)")
            )
            continue
        sd = math.sqrt(max(float(cov[k, k]), 0.0))
        if spread is not None and k < spread.size and math.isfinite(float(spread[k])):
            sd = max(sd, float(spread[k]))
        half = Z95 * sd
        if log_scale[k]:
            half = min(half, 50.0)  # e^50: an interval that wide says "undetermined" already
            low, high = math.exp(x[k] - half), math.exp(x[k] + half)
        else:
            low, high = value - half, value + half
        estimate = Estimate(name, value, unit, low, high)
        determined = estimate.half_width_share <= DETERMINED_SHARE
        note = "" if determined else "the records leave it loose (wide interval)"
        if bounds is not None and _at_bound(float(x[k]), bounds[0][k], bounds[1][k]):
            determined, note = False, "at the bound of its range: the data do not place it"
        out.append(Estimate(name, value, unit, low, high, determined, note=note))
    return out


def _at_bound(x: float, low: float, high: float) -> bool:
    scale = max(abs(x), 1.0)
    return abs(x - low) <= 1e-6 * scale or abs(x - high) <= 1e-6 * scale


def held(name: str, value: float, unit: str, reason: str) -> Estimate:
    """A parameter kept at the prior's value: not identifiable from these records."""
    return Estimate(name, value, unit, held=True, note=reason)


def _verdict(e: Estimate) -> str:
    if e.held:
        return "held (not identifiable)"
    return "determined" if e.determined else "not determined"


def report_lines(
    estimates: Sequence[Estimate], adequacy: Mapping[str, ChannelAdequacy]
) -> list[str]:
    """The report as the terminal shows it: a parameter table, then the adequacy table."""
    lines = [f"  {'parameter':20s} {'estimate':>12s}  {'95 % interval':>27s}  verdict"]
    for e in estimates:
        interval = (
            f"[{e.low:.4g}, {e.high:.4g}]"
            if math.isfinite(e.low) and math.isfinite(e.high)
            else "-"
        )
        note = f" ({e.note})" if e.note else ""
        lines.append(f"  {e.name:20s} {e.value:12.6g}  {interval:>27s}  {_verdict(e)}{note}")
    if adequacy:
        lines.append(
            f"  {'output':10s} {'C_T %':>8s} {'Table 3 %':>10s}  U_M    U_S    U_C    RMSE"
        )
    for name, a in adequacy.items():
        table3 = TABLE3_PERCENT.get(name)
        paper = f"{min(table3):.2f}-{max(table3):.2f}" if table3 else "-"
        lines.append(
            f"  {name:10s} {100.0 * a.theil_u:8.4f} {paper:>10s}  "
            f"{a.bias_proportion:.3f}  {a.variance_proportion:.3f}  "
            f"{a.covariance_proportion:.3f}  {a.rmse:.4g}"
        )
    return lines


def report_data(
    estimates: Sequence[Estimate],
    adequacy: Mapping[str, ChannelAdequacy],
    notes: Sequence[str],
) -> dict[str, Any]:
    """The report as plain data (for ``--report FILE.yaml``)."""

    def number(v: float) -> float | None:
        return float(v) if math.isfinite(v) else None

    return {
        "parameters": {
            e.name: {
                "estimate": e.value,
                "unit": e.unit,
                "ci95": [number(e.low), number(e.high)],
                "verdict": _verdict(e),
                "note": e.note,
            }
            for e in estimates
        },
        "adequacy": {
            name: {
                "theil_percent": 100.0 * a.theil_u,
                "table3_percent": list(TABLE3_PERCENT[name]) if name in TABLE3_PERCENT else None,
                "bias_proportion": number(a.bias_proportion),
                "variance_proportion": number(a.variance_proportion),
                "covariance_proportion": number(a.covariance_proportion),
                "rmse": a.rmse,
                "samples": a.n_samples,
            }
            for name, a in adequacy.items()
        },
        "notes": list(notes),
    }
