"""One validation pass: ``profile check`` refuses what ``run``, ``simulate`` and
``steady`` refuse, and every refusal names the file, the line and the field that applies."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from hilgw.cli import main
from hilgw.errors import ConfigError
from hilgw.profile.loader import bundled_dir, load_profile
from hilgw.runtime.bench import Bench, build_plant, smallest_time_constant
from hilgw.validation import (
    EMBEDDED,
    ProfileError,
    Purpose,
    check_embedded,
    check_profile,
    validate_file,
)

BUNDLED = sorted(p.stem for p in bundled_dir("device_profiles").glob("*.yaml"))
#: the default bench written out in one file (the bundled one extends the engine base)
FLAT_DEFAULT = Path(__file__).parent / "fixtures" / "gpu12-hydrobrake-flat.yaml"
DEFAULT_TEXT = FLAT_DEFAULT.read_text("utf-8")
#: the gas regulator's time constant, shorter than two live plant steps (2 x 0.001 s)
FAST_REGULATOR = "t_di_s: 0.0015"


def _line(text: str, needle: str) -> int:
    """The 1-based line of the first line of ``text`` that contains ``needle``."""
    return next(k for k, line in enumerate(text.splitlines(), 1) if needle in line)


def _profile(tmp_path: Path, *edits: tuple[str, str], name: str = "bench.yaml") -> Path:
    """The default profile's text with exact edits (each must apply once)."""
    text = DEFAULT_TEXT
    for old, new in edits:
        assert text.count(old) == 1, old
        text = text.replace(old, new)
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def _fast_regulator(tmp_path: Path) -> Path:
    return _profile(tmp_path, ("t_di_s: 0.2 ", FAST_REGULATOR + " "))


@pytest.mark.parametrize("name", BUNDLED)
@pytest.mark.parametrize("purpose", ["check", "run", "simulate", "steady"])
def test_bundled_profiles_pass_every_purpose(name: str, purpose: Purpose) -> None:
    assert validate_file(name, purpose).problems == []


def test_the_default_profile_passes_and_profile_check_says_ok(
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert check_profile(None, "check").bench.id
    assert main(["profile", "check"]) == 0
    assert "OK" in capsys.readouterr().out


def test_a_profile_built_in_code_is_embedded() -> None:
    profile = load_profile()
    check_embedded(profile, "check")  # passes
    fast = profile.model_copy(
        update={"runtime": profile.runtime.model_copy(update={"plant_step_s": 0.06})}
    )
    with pytest.raises(ProfileError) as caught:
        check_embedded(fast, "run")
    assert caught.value.source == EMBEDDED
    assert caught.value.field == "runtime.plant_step_s"
    assert str(caught.value).startswith(f"{EMBEDDED}: runtime.plant_step_s: plant step 0.06 s")


@pytest.mark.parametrize(
    ("purpose", "field", "step"),
    [
        ("run", "runtime.plant_step_s", "plant step 0.001 s"),
        ("simulate", "simulation.solver_step_s", "solver step 0.01 s"),
        ("steady", "simulation.solver_step_s", "solver step 0.01 s"),
    ],
)
def test_a_fast_regulator_is_refused_with_the_step_that_applies(
    tmp_path: Path, purpose: Purpose, field: str, step: str
) -> None:
    path = _fast_regulator(tmp_path)
    with pytest.raises(ProfileError) as caught:
        check_profile(path, purpose)
    error = caught.value
    assert isinstance(error, ConfigError)
    assert [f for f, _ in error.problems] == [field]
    assert error.source == str(path)
    text = str(error)
    assert step in text
    assert "engine.gas_generator.t_di_s" in text
    # the step's own line when the file sets it, else the time constant's
    needle = "solver_step_s:" if field.startswith("simulation") else "t_di_s:"
    assert text.startswith(f"{path}:{_line(DEFAULT_TEXT, needle)}: {field}: ")
    if purpose == "run":
        assert "simulation.solver_step_s" not in text


def test_profile_check_reports_the_fast_regulator_for_every_command(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = _fast_regulator(tmp_path)
    assert main(["profile", "check", str(path)]) == 2
    err = capsys.readouterr().err
    t_di_line = _line(DEFAULT_TEXT, "t_di_s:")
    solver_line = _line(DEFAULT_TEXT, "solver_step_s:")
    assert f"{path}:{t_di_line}: runtime.plant_step_s: plant step 0.001 s" in err
    assert f"{path}:{solver_line}: simulation.solver_step_s: solver step 0.01 s" in err
    assert "[hilgw run]" in err
    assert "[hilgw simulate, steady]" in err


@pytest.mark.parametrize(
    ("argv", "field"),
    [
        (["run", "--duration", "1", "--time-mode", "fast", "--quiet"], "runtime.plant_step_s"),
        (["steady", "--speed-rpm", "6500", "--power-kw", "12000"], "simulation.solver_step_s"),
        (["simulate", "--quiet", "--no-plot"], "simulation.solver_step_s"),
    ],
)
def test_commands_refuse_before_building_anything(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], argv: list[str], field: str
) -> None:
    path = _fast_regulator(tmp_path)
    out = tmp_path / "out"
    extra = ["--out", str(out)] if argv[0] != "steady" else []
    assert main([*argv, str(path), *extra]) == 2
    err = capsys.readouterr().err
    assert re.search(rf"{re.escape(str(path))}:\d+: {re.escape(field)}: ", err), err
    assert not (out / "run.csv").exists()


def test_simulate_names_the_solver_step_option_it_was_given(tmp_path: Path) -> None:
    with pytest.raises(ProfileError) as caught:
        check_profile(None, "simulate", solver_step_s=0.06, save_step_s=0.06)
    assert [f for f, _ in caught.value.problems] == ["--solver-step"]
    assert "solver step 0.06 s is too long" in str(caught.value)


def test_several_problems_are_reported_at_once(tmp_path: Path) -> None:
    path = _profile(
        tmp_path,
        ("t_di_s: 0.2 ", FAST_REGULATOR + " "),
        ("command_base_id: 0x100", "command_base_id: 0x200"),  # collides on the CAN bus
        ("save_step_s: 0.1", "save_step_s: 0.015"),  # no whole multiple of 0.01 s
    )
    checked = validate_file(path, "check")
    fields = [p.field for p in checked.problems]
    assert "runtime.plant_step_s" in fields
    assert "simulation.solver_step_s" in fields
    assert "simulation.save_step_s" in fields
    assert any(f.startswith("endpoints.can.") for f in fields), fields
    assert all(p.source == str(path) and p.line is not None for p in checked.problems)
    save = next(p for p in checked.problems if p.field == "simulation.save_step_s")
    assert save.line == _line(DEFAULT_TEXT, "save_step_s:")
    with pytest.raises(ProfileError, match=rf"{len(fields)} problems"):
        check_profile(path, "check")


@pytest.mark.parametrize(
    ("edit", "field", "message"),
    [
        (("t_gf_s: 0.1 ", "t_gf_z: 0.1 "), "engine.gas_generator.t_gf_z", "Extra inputs"),
        (("t_nt_s: 1.5 ", "t_nt_s: slow "), "engine.gas_generator.t_nt_s", "valid number"),
    ],
)
def test_a_schema_typo_reports_its_line(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    edit: tuple[str, str],
    field: str,
    message: str,
) -> None:
    path = _profile(tmp_path, edit)
    line = _line(DEFAULT_TEXT, edit[0])
    checked = validate_file(path, "check")
    assert checked.profile is None
    located = [(p.line, p.field) for p in checked.problems]
    assert (line, field) in located, located
    assert main(["profile", "check", str(path)]) == 2
    err = capsys.readouterr().err
    assert f"{path}:{line}: {field}: " in err
    assert message in err
    with pytest.raises(ConfigError, match=re.escape(f"{path}:{line}: {field}")):
        load_profile(path)  # the loader names the line too


def test_a_union_member_field_gets_its_line(tmp_path: Path) -> None:
    """pydantic puts the union tag (``hydraulic_brake``) into the path; the line is found."""
    path = _profile(tmp_path, ("\n  max_torque_knm: ", "\n  max_torque_knm: -"))
    checked = validate_file(path, "run")
    problem = next(p for p in checked.problems if p.field.endswith("max_torque_knm"))
    assert problem.field == "loading_device.hydraulic_brake.max_torque_knm"
    assert problem.line == _line(DEFAULT_TEXT, "  max_torque_knm: ")


def test_the_bench_raises_the_same_check() -> None:
    profile = load_profile()
    with pytest.raises(ConfigError, match=r"smallest time constant 0\.1 s") as caught:
        Bench(profile, solver_step_s=0.08)
    assert caught.value.field == "solver_step_s"
    live = profile.model_copy(
        update={"runtime": profile.runtime.model_copy(update={"plant_step_s": 0.08})}
    )
    with pytest.raises(ConfigError) as caught:
        Bench(live, solver_step_s=live.runtime.plant_step_s)
    assert caught.value.field == "runtime.plant_step_s"


@pytest.mark.parametrize("name", BUNDLED)
def test_the_named_time_constant_is_the_plants_smallest(name: str) -> None:
    profile = load_profile(name)
    field, value_s = smallest_time_constant(profile)
    assert value_s == build_plant(profile).min_time_constant_s()
    if field == "loading_device":  # derived, not one setting (a pump's water column)
        assert profile.loading_device is not None
        assert value_s == profile.loading_device.build().min_time_constant_s
        return
    node: object = profile
    for part in field.split("."):
        node = getattr(node, part)
    assert node == value_s
