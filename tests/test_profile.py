"""Profiles and scenario files are validated on load; errors name the file and the field."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from hilgw.errors import ConfigError
from hilgw.profile.loader import bundled_dir, load_profile, resolve_profile
from hilgw.scenarios.loader import load_scenario

BUNDLED = sorted(p.stem for p in bundled_dir("device_profiles").glob("*.yaml"))


def test_every_bundled_profile_loads() -> None:
    assert {"gpu12-hydrobrake", "gpu12-dcgen", "gpu12-syncgen", "gpu12-field"} <= set(BUNDLED)
    for name in BUNDLED:
        assert load_profile(name).bench.id


def test_default_profile_is_the_hydraulic_brake_bench() -> None:
    profile = load_profile()
    assert profile.loading_device is not None
    assert profile.loading_device.kind == "hydraulic_brake"
    assert profile.engine.model == "bench"


def _broken(tmp_path: Path, edit: dict[str, object], drop: str | None = None) -> Path:
    data = resolve_profile(bundled_dir("device_profiles") / "gpu12-hydrobrake.yaml").data
    for dotted, value in edit.items():
        node = data
        *parents, leaf = dotted.split(".")
        for key in parents:
            node = node[key]
        node[leaf] = value
    if drop:
        data.pop(drop)
    path = tmp_path / "broken.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.mark.parametrize(
    ("edit", "drop", "field", "message"),
    [
        (
            {"engine.gas_generator.t_gf_s": -1},
            None,
            "engine.gas_generator.t_gf_s",
            "greater than 0",
        ),
        (
            {"engine.gas_generator.t_nt_s": "slow"},
            None,
            "engine.gas_generator.t_nt_s",
            "valid number",
        ),
        (
            {"engine.gas_generator.f1_fuel_flow": {"x": [0, 10, 5], "y": [0, 1, 2]}},
            None,
            "engine.gas_generator.f1_fuel_flow",
            "strictly increasing",
        ),
        (
            {"engine.gas_generator.f3_available_power": {"x": [0, 1, 2], "y": [5, 3, 8]}},
            None,
            "engine.gas_generator.f3_available_power",
            "never fall",
        ),
        ({"loading_device.kind": "water_wheel"}, None, "loading_device", "does not match"),
        (
            {"loading_device.max_torque_knm": 0},
            None,
            "loading_device.hydraulic_brake.max_torque_knm",
            "greater than 0",
        ),
        (
            {"loading_device.torque_coefficent": 1.0},
            None,
            "loading_device.hydraulic_brake.torque_coefficent",
            "Extra inputs",
        ),
        ({"bench.id": "Bench With Spaces"}, None, "bench.id", "pattern"),
        ({}, "loading_device", "<root>", "needs a loading_device"),
    ],
)
def test_profile_errors_name_file_and_field(
    tmp_path: Path, edit: dict[str, object], drop: str | None, field: str, message: str
) -> None:
    path = _broken(tmp_path, edit, drop)
    with pytest.raises(ConfigError) as caught:
        load_profile(path)
    error = caught.value
    assert error.source == str(path)
    fields = [f or "<root>" for f, _ in error.problems]
    assert any(f.startswith(field) for f in fields), fields
    assert message in str(error)
    assert str(path) in str(error)


def test_every_problem_is_reported_at_once(tmp_path: Path) -> None:
    path = _broken(tmp_path, {"engine.gas_generator.t_gf_s": -1, "simulation.save_step_s": 0})
    with pytest.raises(ConfigError) as caught:
        load_profile(path)
    assert len(caught.value.problems) == 2
    assert "2 problems" in str(caught.value)


def test_yaml_syntax_errors_give_the_line(tmp_path: Path) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text("bench:\n  id: x\n  name: [unclosed\n")
    with pytest.raises(ConfigError, match=r"bad.yaml: line \d+, column \d+: invalid YAML"):
        load_profile(path)


def test_missing_profile_is_named(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="no-such-bench"):
        load_profile("no-such-bench")


def test_bundled_scenarios_load_with_their_variants() -> None:
    base = load_scenario("table2-acceptance")
    cold = load_scenario("table2-acceptance-minus60")
    assert cold.ambient_c == -60 and base.ambient_c is None
    assert [s.name for s in cold.steps] == [s.name for s in base.steps]
    assert base.duration_s == pytest.approx(180 + 8 * 300 + 240)


@pytest.mark.parametrize(
    ("text", "field", "message"),
    [
        ("name: x\nsteps: []\n", "steps", "at least 1"),
        (
            "name: x\nsteps:\n  - {name: a, duration_s: 10, governor: {mode: power}}\n",
            "steps.0.governor",
            "needs power_kw",
        ),
        (
            "name: x\nsteps:\n  - {name: a, duration_s: 10, "
            "dynamometer: {mode: cubic, power_kw: 5}}\n",
            "steps.0.dynamometer",
            "needs speed_rpm",
        ),
        (
            "name: x\nsteps:\n  - {name: a, duration_s: 10, check: {settle_s: 20}}\n",
            "steps.0",
            "leaves nothing",
        ),
        (
            "name: x\nsteps:\n  - {name: a, duration_s: 10, "
            "check: {settle_s: 1, speed_rpm: [9, 1]}}\n",
            "steps.0.check",
            "above upper limit",
        ),
        (
            "name: x\nambient_c: -120\nsteps:\n  - {name: a, duration_s: 10}\n",
            "ambient_c",
            "greater than or equal",
        ),
    ],
)
def test_scenario_errors_name_file_and_field(
    tmp_path: Path, text: str, field: str, message: str
) -> None:
    path = tmp_path / "scenario.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError) as caught:
        load_scenario(path)
    assert caught.value.source == str(path)
    assert any(f.startswith(field) for f, _ in caught.value.problems), caught.value.problems
    assert message in str(caught.value)


def test_scenario_extends_cycle_is_an_error(tmp_path: Path) -> None:
    (tmp_path / "a.yaml").write_text("extends: b.yaml\n")
    (tmp_path / "b.yaml").write_text("extends: a.yaml\n")
    with pytest.raises(ConfigError, match="cycle"):
        load_scenario(tmp_path / "a.yaml")
