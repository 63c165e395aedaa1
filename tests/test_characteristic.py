"""The PCHIP characteristic against scipy's reference implementation."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.interpolate import PchipInterpolator

from hilgw.errors import ConfigError
from hilgw.plant.characteristic import Characteristic

TABLES = [
    ([0, 1], [0, 2]),
    ([0, 1, 2], [0, 1, 4]),
    (
        [0, 5000, 6000, 7000, 8000, 9000, 10000, 10650, 11100],
        [0, 0, 60, 250, 596, 2055, 6200, 12000, 18535],
    ),
    ([0, 1, 2, 3, 4], [1, 3, 2, 5, 4]),  # not monotone: PCHIP keeps local extrema flat
    ([-2.0, 0.5, 0.7, 3.0], [4.0, -1.0, -1.0, 6.0]),
]


@pytest.mark.parametrize(("xs", "ys"), TABLES)
def test_values_and_slopes_match_scipy(xs: list[float], ys: list[float]) -> None:
    ours = Characteristic(xs, ys)
    ref = PchipInterpolator(xs, ys)
    points = np.linspace(xs[0], xs[-1], 397)
    got = [ours(float(x)) for x in points]
    np.testing.assert_allclose(got, ref(points), rtol=1e-12, atol=1e-9)
    slopes = [ours.slope(float(x)) for x in points[1:-1]]
    np.testing.assert_allclose(slopes, ref.derivative()(points[1:-1]), rtol=1e-9, atol=1e-9)


def test_holds_end_values_outside_the_table() -> None:
    c = Characteristic([1, 2, 3], [10, 20, 25])
    assert c(-100.0) == 10.0
    assert c(1e9) == 25.0
    assert c.slope(0.0) == 0.0


@pytest.mark.parametrize("y", [0.0, 1.0, 59.9, 60.0, 3000.0, 12000.0, 18535.0])
def test_inverse_round_trips(y: float) -> None:
    c = Characteristic(*TABLES[2])
    x = c.inverse(y)
    assert c(x) == pytest.approx(y, abs=1e-6)


def test_inverse_clamps_and_refuses_falling_tables() -> None:
    c = Characteristic([0, 1, 2], [5, 6, 8])
    assert c.inverse(-1.0) == 0.0
    assert c.inverse(100.0) == 2.0
    with pytest.raises(ConfigError, match="never fall"):
        Characteristic([0, 1, 2], [5, 4, 8]).inverse(6.0)


@pytest.mark.parametrize(
    ("xs", "ys", "message"),
    [
        ([0, 1, 1], [0, 1, 2], "strictly increasing"),
        ([0, 1], [0, 1, 2], "2 x values but 3 y values"),
        ([0], [0], "at least two"),
        ([0, math.nan], [0, 1], "finite"),
    ],
)
def test_bad_tables_are_rejected(xs: list[float], ys: list[float], message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        Characteristic(xs, ys, name="f9")
