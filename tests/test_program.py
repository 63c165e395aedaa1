"""The Table 2 test program: every mode inside its bands, at every ambient, from standstill
to standstill."""

from __future__ import annotations

import math
from itertools import pairwise
from typing import Any

import pytest

from hilgw.profile.loader import bundled_dir, load_profile
from hilgw.results.summary import summarise
from hilgw.scenarios.loader import load_scenario
from hilgw.scenarios.record import RunRecord
from hilgw.scenarios.runner import run_offline

# Table 2's speed columns (+15, -60, +45 °C) per checked mode
TABLE_2_SPEEDS = {
    "1st minimum mode": (4500, 3870, 4728),
    "2nd minimum mode": (4500, 3870, 4728),
    "mode 10,000": (5100, 4386, 5359),
    "mode 10,250": (5700, 4902, 5989),
    "mode 10,500": (6200, 5332, 6515),
    "nominal mode 12 MW": (6500, 5590, 6830),
    "maximum mode 13 MW": (6730, 5788, 7072),
    "3rd minimum mode": (4500, 3870, 4728),
}
VARIANTS = {"table2-acceptance": 0, "table2-acceptance-minus60": 1, "table2-acceptance-plus45": 2}
#: every bundled bench with a loading device (the field unit's eq. 8 has none: below)
BENCHES = sorted(
    p.stem
    for p in bundled_dir("device_profiles").glob("*.yaml")
    if load_profile(p).loading_device is not None
)
RUNS = [(name, "gpu12-hydrobrake") for name in VARIANTS] + [
    ("table2-acceptance", bench) for bench in BENCHES if bench != "gpu12-hydrobrake"
]
# the field unit (eq. 8): no brake holds the speed, f4 (the compressor's line) gives it
FIELD_RUNS = [(name, "gpu12-field") for name in VARIANTS]
# the modes the T4 limiter holds at +45 °C (their scenario states it instead of the bands)
LIMITED_AT_PLUS45 = ("mode 10,500", "nominal mode 12 MW", "maximum mode 13 MW")
_cache: dict[tuple[str, str], tuple[RunRecord, dict[str, Any]]] = {}


def _run(scenario: str, profile: str) -> tuple[RunRecord, dict[str, Any]]:
    key = (scenario, profile)
    if key not in _cache:
        result = run_offline(load_profile(profile), load_scenario(scenario))
        assert result.passed == all(a.passed for a in result.assertions)
        _cache[key] = (result.record, summarise(result.record))
    return _cache[key]


@pytest.mark.parametrize(("scenario", "profile"), RUNS)
def test_every_mode_keeps_its_bands(scenario: str, profile: str) -> None:
    _, summary = _run(scenario, profile)
    failed = [mode["name"] for mode in summary["modes"] if mode["checked"] and not mode["passed"]]
    assert failed == []
    assert summary["passed"] is True
    checked = [mode["name"] for mode in summary["modes"] if mode["checked"]]
    assert checked == [*TABLE_2_SPEEDS, "stop"]


@pytest.mark.parametrize("scenario", VARIANTS)
def test_variants_hold_table2_speeds(scenario: str) -> None:
    _, summary = _run(scenario, "gpu12-hydrobrake")
    column = VARIANTS[scenario]
    for mode in summary["modes"]:
        if mode["name"] in TABLE_2_SPEEDS:
            expected = TABLE_2_SPEEDS[mode["name"]][column]
            assert mode["speed_rpm"]["mean"] == pytest.approx(expected, abs=5.0), mode["name"]
            assert mode["speed_rpm"]["min"] > expected - 100
            assert mode["speed_rpm"]["max"] < expected + 100


@pytest.mark.parametrize("scenario", ["table2-acceptance", "table2-acceptance-minus60"])
def test_nominal_torque_is_the_same_at_every_ambient_the_limits_allow(scenario: str) -> None:
    # Table 2 gives one torque band for every ambient; similarity keeps M = N/w constant
    # where no limiter holds the engine (at +45 °C the T4 limiter does, see below)
    _, summary = _run(scenario, "gpu12-hydrobrake")
    nominal = next(m for m in summary["modes"] if m["name"] == "nominal mode 12 MW")
    assert nominal["torque_knm"]["mean"] == pytest.approx(12000 / (6500 * math.pi / 30), rel=5e-3)


def test_hot_day_nominal_and_maximum_are_held_by_the_t4_limiter() -> None:
    # +45 °C: the exhaust-gas temperature limit caps the power below ISO-corrected 12 MW
    record, summary = _run("table2-acceptance-plus45", "gpu12-hydrobrake")
    for name in LIMITED_AT_PLUS45:
        mode = next(m for m in summary["modes"] if m["name"] == name)
        assert mode["torque_knm"]["mean"] < 15.5  # below Table 2's nominal band
        start = mode["checked_from_s"]
        times = record.column("time_s")
        rows = [k for k, t in enumerate(times) if start <= t <= mode["end_s"]]
        assert {record.column("governor_limiter")[k] for k in rows} == {3.0}, name


@pytest.mark.parametrize(("scenario", "profile"), RUNS)
def test_starts_from_and_stops_to_standstill(scenario: str, profile: str) -> None:
    record, _ = _run(scenario, profile)
    first = dict(zip(record.columns, record.rows[0], strict=True))
    last = dict(zip(record.columns, record.rows[-1], strict=True))
    for key in ("n_fr_rpm", "n_t_rpm", "g_f_kg_s", "a_di_deg", "torque_knm"):
        assert first[key] == 0.0
        assert 0.0 <= last[key] < 1.0, key
    for row in record.rows:
        assert all(math.isfinite(v) for v in row)
    speeds = record.column("n_fr_rpm")
    assert min(speeds) >= 0.0
    assert max(speeds) < 7500.0  # never beyond the brake's envelope speed


def test_rows_are_saved_every_save_step() -> None:
    record, _ = _run("table2-acceptance", "gpu12-hydrobrake")
    times = record.column("time_s")
    steps = [b - a for a, b in pairwise(times)]
    assert steps[:-1] == pytest.approx([0.1] * (len(steps) - 1))
    assert times[-1] == pytest.approx(2820.0)


@pytest.mark.parametrize(("scenario", "profile"), FIELD_RUNS)
def test_the_field_unit_passes_the_program_on_its_compressor_line(
    scenario: str, profile: str
) -> None:
    """Eq. 8: the speed of each mode follows from the engine's power through f4. The cube
    law through the nominal point put mode 10,000 (6.2 MW) at 5,216 rpm, outside
    5,000-5,200; f4 through Table 1 and the Table-2 modes holds every band."""
    _, summary = _run(scenario, profile)
    failed = [mode["name"] for mode in summary["modes"] if mode["checked"] and not mode["passed"]]
    assert failed == []
    assert summary["passed"] is True
    column = VARIANTS[scenario]
    for mode in summary["modes"]:
        if mode["name"] in TABLE_2_SPEEDS:
            expected = TABLE_2_SPEEDS[mode["name"]][column]
            if column == 2 and mode["name"] in LIMITED_AT_PLUS45:
                # T4-limited: less power, so a lower speed on the compressor's line
                assert mode["speed_rpm"]["mean"] < expected - 100.0, mode["name"]
                continue
            assert mode["speed_rpm"]["mean"] == pytest.approx(expected, abs=20.0), mode["name"]
