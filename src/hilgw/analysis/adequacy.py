"""Model adequacy against measurements: Theil's uncertainty coefficient (paper eq. 9).

Pure numpy, no I/O. The paper (Petrochenkov et al. 2021, §5, eq. 9, after Theil via its
ref. [31]) judges its model by

    C_T = sqrt(mean((x_exp - x_sim)^2)) / (sqrt(mean(x_exp^2)) + sqrt(mean(x_sim^2)))

over the n samples both series share; 0 is a perfect match, 1 the worst (x_sim = -x_exp,
or x_sim = 0 with x_exp != 0). Table 3 quotes it in percent.

Two additions the paper does not print, both standard with Theil's statistic:

* **Theil's decomposition** of the mean squared error into the bias, variance and
  covariance proportions (population moments, they sum to 1)::

      MSE = (mean_s - mean_m)^2 + (sd_s - sd_m)^2 + 2 (1 - r) sd_s sd_m
      U^M = (mean_s - mean_m)^2 / MSE          systematic offset
      U^S = (sd_s - sd_m)^2 / MSE              wrong amplitude of the variation
      U^C = 2 (1 - r) sd_s sd_m / MSE          unsystematic (imperfect correlation)

  (U^C is computed as 2 (sd_s sd_m - cov) / MSE, which needs no r for a constant series.)
  A good model has small U^M and U^S: what is left is noise.

* **The same on the deviations from the operating point.** On raw levels the denominator
  is the size of the level (~10,000 rpm), so a model that misses a 500 rpm transient
  by half still scores C_T < 2 %. Subtracting *one* reference x_0 from *both* series
  leaves the error unchanged (the deviation RMSE equals the raw RMSE, in the channel's
  unit) but scales C_T by the size of the excursion instead of the level. x_0 is the
  measured value at the start of the comparison (the operating point the transient starts
  from; the paper's §5 tests start from a measured steady mode) or one the caller gives.
  The same reference for both keeps a constant model offset visible; subtracting each
  series' own start would hide it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from hilgw.errors import HilgwError

Series = Sequence[float] | NDArray[np.floating]


class AdequacyInputError(HilgwError, ValueError):
    """Measured and simulated series cannot be compared (empty, lengths differ, no overlap)."""


@dataclass(frozen=True)
class TheilDecomposition:
    """The MSE and its bias, variance and covariance proportions (NaN when MSE is 0)."""

    mse: float
    bias: float
    variance: float
    covariance: float


@dataclass(frozen=True)
class ChannelAdequacy:
    """The adequacy figures of one channel, as in the paper's Table 3 and beyond."""

    channel: str
    n_samples: int
    theil_u: float  # eq. 9 on raw levels, fraction
    bias_proportion: float  # U^M
    variance_proportion: float  # U^S
    covariance_proportion: float  # U^C
    rmse: float  # channel unit
    operating_point: float  # x_0, channel unit
    deviation_theil_u: float  # eq. 9 on x - x_0, fraction
    deviation_rmse: float  # RMSE of x - x_0, channel unit (equals rmse: one x_0 for both)
    measured_excursion: float  # max |x_exp - x_0|, channel unit: what the RMSE compares with


def paired(measured: Series, simulated: Series) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Both series as float arrays with every pair where either is NaN dropped.

    Raises :class:`AdequacyInputError` when the lengths differ or no finite pair is left.
    """
    m = np.asarray(measured, dtype=np.float64).ravel()
    s = np.asarray(simulated, dtype=np.float64).ravel()
    if m.shape != s.shape:
        raise AdequacyInputError(
            f"measured has {m.size} samples, simulated {s.size}: they must pair one to one"
        )
    keep = ~(np.isnan(m) | np.isnan(s))
    if not keep.any():
        raise AdequacyInputError("no sample pair without NaN to compare")
    return m[keep], s[keep]


def theil_u(measured: Series, simulated: Series) -> float:
    """Theil's uncertainty coefficient C_T of paper eq. 9, as a fraction (Table 3 is x100).

    NaN pairs are dropped. Two all-zero series match exactly and give 0.
    """
    m, s = paired(measured, simulated)
    return _theil(m, s)


def theil_decomposition(measured: Series, simulated: Series) -> TheilDecomposition:
    """Theil's bias/variance/covariance proportions of the MSE (population moments).

    NaN pairs are dropped. When the series match exactly (MSE 0) the proportions are
    undefined and returned as NaN.
    """
    m, s = paired(measured, simulated)
    return _decompose(m, s)


def assess_channel(
    channel: str,
    measured: Series,
    simulated: Series,
    *,
    operating_point: float | None = None,
) -> ChannelAdequacy:
    """Every adequacy figure of one channel; ``operating_point`` defaults to the first
    measured value of the compared (NaN-free) pairs."""
    m, s = paired(measured, simulated)
    x0 = float(m[0]) if operating_point is None else float(operating_point)
    if not math.isfinite(x0):
        raise AdequacyInputError(f"{channel}: operating point {x0} is not finite")
    parts = _decompose(m, s)
    dm, ds = m - x0, s - x0
    return ChannelAdequacy(
        channel=channel,
        n_samples=int(m.size),
        theil_u=_theil(m, s),
        bias_proportion=parts.bias,
        variance_proportion=parts.variance,
        covariance_proportion=parts.covariance,
        rmse=math.sqrt(parts.mse),
        operating_point=x0,
        deviation_theil_u=_theil(dm, ds),
        deviation_rmse=float(np.sqrt(np.mean((dm - ds) ** 2))),
        measured_excursion=float(np.max(np.abs(dm))),
    )


def resample_onto(
    target_time_s: Series, source_time_s: Series, source_values: Series
) -> NDArray[np.float64]:
    """``source_values`` linearly interpolated at ``target_time_s``; NaN outside the
    source's time span (no extrapolation). The source times must be increasing."""
    t_target = np.asarray(target_time_s, dtype=np.float64)
    t_source = np.asarray(source_time_s, dtype=np.float64)
    values = np.asarray(source_values, dtype=np.float64)
    if t_source.shape != values.shape:
        raise AdequacyInputError(f"{t_source.size} source times for {values.size} source values")
    keep = ~np.isnan(t_source)
    t_source, values = t_source[keep], values[keep]
    if t_source.size == 0:
        raise AdequacyInputError("the source series has no time stamps")
    if np.any(np.diff(t_source) <= 0.0):
        raise AdequacyInputError("the source time stamps are not strictly increasing")
    out = np.interp(t_target, t_source, values)
    out[(t_target < t_source[0]) | (t_target > t_source[-1]) | np.isnan(t_target)] = np.nan
    return out


def overlap_s(first_time_s: Series, second_time_s: Series) -> tuple[float, float] | None:
    """The time span both series cover, or None when they do not overlap."""
    a = np.asarray(first_time_s, dtype=np.float64)
    b = np.asarray(second_time_s, dtype=np.float64)
    if np.isnan(a).all() or np.isnan(b).all():
        return None
    start = max(float(np.nanmin(a)), float(np.nanmin(b)))
    stop = min(float(np.nanmax(a)), float(np.nanmax(b)))
    return (start, stop) if start <= stop else None


def _theil(m: NDArray[np.float64], s: NDArray[np.float64]) -> float:
    rmse = float(np.sqrt(np.mean((m - s) ** 2)))
    scale = float(np.sqrt(np.mean(m**2)) + np.sqrt(np.mean(s**2)))
    return 0.0 if scale == 0.0 else rmse / scale


def _decompose(m: NDArray[np.float64], s: NDArray[np.float64]) -> TheilDecomposition:
    mse = float(np.mean((m - s) ** 2))
    mean_m, mean_s = float(np.mean(m)), float(np.mean(s))
    sd_m, sd_s = float(np.std(m)), float(np.std(s))
    cov = float(np.mean((m - mean_m) * (s - mean_s)))
    if mse == 0.0:
        nan = float("nan")
        return TheilDecomposition(mse=0.0, bias=nan, variance=nan, covariance=nan)
    bias = (mean_s - mean_m) ** 2 / mse
    variance = (sd_s - sd_m) ** 2 / mse
    covariance = 2.0 * (sd_s * sd_m - cov) / mse
    return TheilDecomposition(mse=mse, bias=bias, variance=variance, covariance=covariance)
