"""Theil's uncertainty coefficient (paper eq. 9), its decomposition and the deviation figures."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hilgw.analysis.adequacy import (
    AdequacyInputError,
    assess_channel,
    overlap_s,
    resample_onto,
    theil_decomposition,
    theil_u,
)
from hilgw.errors import HilgwError

SQRT3 = math.sqrt(3.0)


def test_theil_u_by_hand() -> None:
    # m = [1, 2, 3], s = [2, 2, 4]: m - s = [-1, 0, -1], mean((m-s)^2) = 2/3
    # mean(m^2) = 14/3, mean(s^2) = 24/3 = 8
    # C_T = sqrt(2/3) / (sqrt(14/3) + sqrt(8)) = 0.81650 / (2.16025 + 2.82843) = 0.163670
    expected = math.sqrt(2 / 3) / (math.sqrt(14 / 3) + math.sqrt(8))
    assert theil_u([1, 2, 3], [2, 2, 4]) == pytest.approx(expected, rel=1e-12)
    assert theil_u([1, 2, 3], [2, 2, 4]) == pytest.approx(0.163670, abs=1e-6)


def test_decomposition_by_hand() -> None:
    # mean_m = 2, mean_s = 8/3: bias^2 = 4/9, U^M = (4/9)/(2/3) = 2/3
    # var_m = 2/3, var_s = (4/9 + 4/9 + 16/9)/3 = 8/9, cov = (2/3 + 0 + 4/3)/3 = 2/3
    # sd_m sd_s = sqrt(16/27) = 4/(3 sqrt 3)
    # U^S = (sd_s - sd_m)^2 / MSE = (8/9 + 2/3 - 8/(3 sqrt 3)) * 3/2 = 7/3 - 4/sqrt 3
    # U^C = 2 (sd_s sd_m - cov) / MSE = 3 (4/(3 sqrt 3) - 2/3) = 4/sqrt 3 - 2
    parts = theil_decomposition([1, 2, 3], [2, 2, 4])
    assert parts.mse == pytest.approx(2 / 3)
    assert parts.bias == pytest.approx(2 / 3)
    assert parts.variance == pytest.approx(7 / 3 - 4 / SQRT3)
    assert parts.covariance == pytest.approx(4 / SQRT3 - 2)


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_proportions_sum_to_one_and_theil_is_bounded(seed: int) -> None:
    rng = np.random.default_rng(seed)
    m = 1000.0 + 50.0 * rng.standard_normal(200)
    s = 0.9 * m + 120.0 + 10.0 * rng.standard_normal(200)
    parts = theil_decomposition(m, s)
    assert parts.bias + parts.variance + parts.covariance == pytest.approx(1.0, abs=1e-9)
    assert min(parts.bias, parts.variance, parts.covariance) >= 0.0
    assert 0.0 <= theil_u(m, s) <= 1.0
    assert 0.0 <= theil_u(rng.standard_normal(50), rng.standard_normal(50)) <= 1.0


def test_identical_series_give_zero_and_undefined_proportions() -> None:
    m = [3.0, 4.0, 5.0]
    assert theil_u(m, m) == 0.0
    assert theil_u([0.0, 0.0], [0.0, 0.0]) == 0.0  # 0/0: a perfect match
    parts = theil_decomposition(m, m)
    assert parts.mse == 0.0
    assert all(math.isnan(p) for p in (parts.bias, parts.variance, parts.covariance))


@pytest.mark.parametrize(
    ("simulated", "expected"),
    [
        ([-1.0, -2.0, -3.0], 1.0),  # s = -m: rms(2m) / (2 rms(m)) = 1, the worst case
        ([0.0, 0.0, 0.0], 1.0),  # s = 0: rms(m) / rms(m) = 1
        ([2.0, 4.0, 6.0], 1.0 / 3.0),  # s = 2m: rms(m) / (3 rms(m)) = 1/3
    ],
)
def test_theil_u_limits(simulated: list[float], expected: float) -> None:
    assert theil_u([1.0, 2.0, 3.0], simulated) == pytest.approx(expected)


def test_nan_pairs_are_dropped() -> None:
    nan = float("nan")
    m = [1.0, nan, 2.0, 3.0, 7.0]
    s = [2.0, 5.0, 2.0, 4.0, nan]
    assert theil_u(m, s) == pytest.approx(theil_u([1, 2, 3], [2, 2, 4]))
    assert assess_channel("x", m, s).n_samples == 3


@pytest.mark.parametrize(
    ("measured", "simulated", "match"),
    [
        ([], [], "no sample pair"),
        ([1.0, 2.0], [1.0], "must pair one to one"),
        ([float("nan"), 1.0], [1.0, float("nan")], "no sample pair"),
    ],
)
def test_bad_input_raises_a_hilgw_value_error(
    measured: list[float], simulated: list[float], match: str
) -> None:
    with pytest.raises(AdequacyInputError, match=match) as caught:
        theil_u(measured, simulated)
    assert isinstance(caught.value, HilgwError)
    assert isinstance(caught.value, ValueError)


def _step(level: float, height: float, n: int = 100) -> np.ndarray:
    """A step of ``height`` from ``level`` halfway through ``n`` samples."""
    return level + height * (np.arange(n) >= n // 2)


def test_constant_offset_flattered_by_raw_theil_revealed_on_deviations() -> None:
    """Why both are reported: a model 100 rpm off at 10,000 rpm scores C_T 0.5 % on the
    levels, well inside the paper's 2-3 % criterion, although its error is half the size
    of the 200 rpm transient it should reproduce.

    Deviations from x_0 = 10,000: dm = 0 | 200, ds = 100 | 300 (half the samples each):
    rms(dm) = 100 sqrt 2, rms(ds) = 100 sqrt 5, RMSE = 100, C_T = 1 / (sqrt 2 + sqrt 5).
    """
    m = _step(10_000.0, 200.0)
    result = assess_channel("n_t_rpm", m, m + 100.0)
    assert result.theil_u < 0.005
    assert result.deviation_theil_u == pytest.approx(1.0 / (math.sqrt(2) + math.sqrt(5)))
    assert result.deviation_theil_u > 0.25
    assert result.bias_proportion == pytest.approx(1.0)  # the decomposition names it: bias
    assert result.rmse == pytest.approx(100.0)
    assert result.deviation_rmse == pytest.approx(100.0)  # one x_0 for both: RMSE unchanged
    assert result.operating_point == 10_000.0
    assert result.measured_excursion == pytest.approx(200.0)


def test_half_size_transient_flattered_by_raw_theil_revealed_on_deviations() -> None:
    # s reproduces the level but only half the step: ds = 0 | 100, RMSE = 100/sqrt 2
    # deviations: C_T = (100/sqrt 2) / (100 sqrt 2 + 100/sqrt 2) = 1/3
    m = _step(10_000.0, 200.0)
    result = assess_channel("n_t_rpm", m, _step(10_000.0, 100.0))
    assert result.theil_u < 0.004
    assert result.deviation_theil_u == pytest.approx(1.0 / 3.0)


def test_given_operating_point_is_used() -> None:
    m = _step(10_000.0, 200.0)
    result = assess_channel("n_t_rpm", m, m + 100.0, operating_point=9_900.0)
    # dm = 100 | 300, ds = 200 | 400: C_T = 100 / (100 sqrt 5 + 100 sqrt 10)
    assert result.operating_point == 9_900.0
    assert result.deviation_theil_u == pytest.approx(1.0 / (math.sqrt(5) + math.sqrt(10)))
    with pytest.raises(AdequacyInputError, match="not finite"):
        assess_channel("n_t_rpm", m, m, operating_point=float("nan"))


def test_resample_onto_interpolates_inside_and_gives_nan_outside() -> None:
    out = resample_onto([-1.0, 0.0, 0.5, 2.0, 3.5], [0.0, 1.0, 2.0, 3.0], [0.0, 10.0, 20.0, 30.0])
    assert np.isnan(out[0]) and np.isnan(out[-1])
    assert out[1:4].tolist() == pytest.approx([0.0, 5.0, 20.0])
    with pytest.raises(AdequacyInputError, match="strictly increasing"):
        resample_onto([0.0], [0.0, 0.0], [1.0, 2.0])


@pytest.mark.parametrize(
    ("first", "second", "expected"),
    [
        ([0.0, 60.0], [10.0, 100.0], (10.0, 60.0)),
        ([0.0, 60.0], [0.0, 60.0], (0.0, 60.0)),
        ([0.0, 60.0], [61.0, 100.0], None),
    ],
)
def test_overlap_s(
    first: list[float], second: list[float], expected: tuple[float, float] | None
) -> None:
    assert overlap_s(first, second) == expected
