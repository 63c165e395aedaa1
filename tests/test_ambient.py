"""Similarity relations: the Table 2 extreme-condition columns."""

from __future__ import annotations

import pytest

from hilgw.errors import ConfigError
from hilgw.plant.ambient import Ambient


@pytest.mark.parametrize(
    ("n_15_rpm", "cold_rpm", "hot_rpm"),
    [
        (4500, 3870, 4728),
        (5100, 4386, 5359),
        (5700, 4902, 5989),
        (6200, 5332, 6515),
        (6500, 5590, 6830),
        (6730, 5788, 7072),
    ],
)
def test_table2_extreme_speeds(n_15_rpm: float, cold_rpm: float, hot_rpm: float) -> None:
    assert n_15_rpm * Ambient(-60.0).speed_factor == pytest.approx(cold_rpm, abs=1.0)
    assert n_15_rpm * Ambient(45.0).speed_factor == pytest.approx(hot_rpm, abs=1.0)


def test_iso_is_identity() -> None:
    iso = Ambient()
    assert iso.speed_factor == 1.0
    assert iso.flow_factor == 1.0


@pytest.mark.parametrize(
    ("t_c", "p_kpa", "field"), [(-100.0, 101.3, "temperature_c"), (15.0, 10.0, "pressure_kpa")]
)
def test_out_of_range_ambient(t_c: float, p_kpa: float, field: str) -> None:
    with pytest.raises(ConfigError, match=field):
        Ambient(t_c, p_kpa)
