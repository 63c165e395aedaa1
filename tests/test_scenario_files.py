"""Scenario files: validation errors name the file, the field and the line; parameters,
step groups and inheritance expand as documented."""

from __future__ import annotations

from pathlib import Path

import pytest

from hilgw.errors import ConfigError, ScenarioError
from hilgw.scenarios.loader import load_scenario

HEAD = "name: x\nsteps:\n"


@pytest.mark.parametrize(
    ("text", "field", "line", "message"),
    [
        (
            HEAD + "  - name: a\n    duration_s: 5\n    inject:\n      - {id: f, kind: melt}\n",
            "steps.0.inject.0.kind",
            6,
            "Input should be",
        ),
        (
            HEAD + "  - name: a\n    duration_s: 5\n    inject:\n      - {id: f, kind: stuck_at}\n",
            "steps.0.inject.0",
            6,
            "needs channels",
        ),
        (
            HEAD + "  - name: a\n    duration_s: 5\n    inject:\n      - {id: f, kind: drop}\n",
            "steps.0.inject.0",
            6,
            "needs endpoint",
        ),
        (
            HEAD + "  - name: a\n    duration_s: 5\n    inject:\n"
            "      - {id: f, kind: offset, channels: [x]}\n",
            "steps.0.inject.0",
            6,
            "needs delta",
        ),
        (
            HEAD + "  - name: a\n    duration_s: 5\n    inject:\n"
            "      - {id: f, kind: offset, channels: [x], delta: 1, delay_s: 2}\n",
            "steps.0.inject.0",
            6,
            "takes no delay_s",
        ),
        (
            HEAD + "  - name: a\n    duration_s: 5\n    inject:\n"
            "      - {id: f, kind: flame_out, channels: [x]}\n",
            "steps.0.inject.0",
            6,
            "takes no channels",
        ),
        (
            HEAD + "  - name: a\n    duration_s: 5\n    expect:\n      - {value: n_fr_rpm}\n",
            "steps.0.expect.0",
            6,
            "needs above, below or within",
        ),
        (
            HEAD + "  - name: a\n    until: {value: n_fr_rpm, above: 5}\n",
            "steps.0.until.timeout_s",
            4,
            "Field required",
        ),
        (
            HEAD
            + "  - name: a\n    duration_s: 5\n    until: {value: n, above: 5, timeout_s: 1}\n",
            "steps.0",
            3,
            "not both",
        ),
        (
            HEAD + "  - name: a\n    duration_s: 5\n    expect:\n"
            "      - {value: n, within: [2, 1]}\n",
            "steps.0.expect.0",
            6,
            "lower limit 2.0 above 1.0",
        ),
        (
            HEAD + "  - name: a\n    duration_s: 5\n    expect:\n"
            "      - {value: n, above: 1, after_s: 9}\n",
            "steps.0",
            3,
            "past the step",
        ),
        (
            HEAD + "  - name: a\n    duration_s: 5\n    ramp:\n"
            "      - {setpoint: governor.power_kw, to: 5, over_s: 9}\n",
            "steps.0",
            3,
            "longer than the step",
        ),
        (
            HEAD + "  - {name: a, duration_s: 5, clear: [nope]}\n",
            "<root>",
            None,
            "no fault with id nope",
        ),
        (
            "name: x\nfaults:\n  - {id: f, kind: flame_out}\n  - {id: f, kind: flame_out}\n"
            "steps:\n  - {name: a, duration_s: 1}\n",
            "<root>",
            None,
            "used twice",
        ),
        (
            "name: x\nfaults:\n  - {id: f, kind: flame_out, start: {when: {value: n}}}\n"
            "steps:\n  - {name: a, duration_s: 1}\n",
            "faults.0.start.when",
            3,
            "needs above, below or within",
        ),
    ],
)
def test_errors_name_file_field_and_line(
    tmp_path: Path, text: str, field: str, line: int | None, message: str
) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(ScenarioError) as caught:
        load_scenario(path)
    error = caught.value
    assert isinstance(error, ConfigError) and isinstance(error, ValueError)
    assert error.source == str(path)
    where = [f for f, m in error.problems if message in m]
    assert where, error.problems
    if field != "<root>":
        assert where[0].startswith(field), where
    if line is not None:
        assert f"(line {line})" in where[0], where


def test_yaml_syntax_error_names_line(tmp_path: Path) -> None:
    path = tmp_path / "broken.yaml"
    path.write_text("name: x\nsteps:\n  - {name: a, duration_s: [1\n")
    with pytest.raises(ScenarioError, match=r"line \d+, column \d+"):
        load_scenario(path)


GROUPS = """
name: grouped
parameters: {power: 12000, speed: 6500, hold: 10}
groups:
  settle:
    - name: "go to ${speed} rpm"
      duration_s: ${hold}
      governor: {mode: power, power_kw: "${power}"}
      dynamometer: {mode: speed, speed_rpm: "${speed}"}
      expect: [{value: n_fr_rpm, within: [0, 8000]}]
    - {name: marker, mark: "settled at ${speed}"}
steps:
  - use: settle
  - use: settle
    with: {speed: 4500, power: 3790}
  - {name: end, duration_s: 1}
"""


def test_groups_and_parameters_expand(tmp_path: Path) -> None:
    path = tmp_path / "g.yaml"
    path.write_text(GROUPS)
    scenario = load_scenario(path, parameters={"hold": 20})
    names = [step.name for step in scenario.steps]
    assert names == ["go to 6500 rpm", "marker", "go to 4500 rpm", "marker", "end"]
    first, _, third, fourth, _ = scenario.steps
    assert first.governor is not None and first.governor.power_kw == 12000
    assert third.dynamometer is not None and third.dynamometer.speed_rpm == 4500
    assert first.duration_s == 20  # the command line's value wins over the file's
    assert fourth.mark == "settled at 4500"
    assert scenario.duration_s == pytest.approx(20 + 20 + 1)


@pytest.mark.parametrize(
    ("steps", "message"),
    [
        ("  - use: nowhere\n", "no step group 'nowhere'"),
        ("  - {use: settle, duration_s: 3}\n", "takes only use and with"),
        ("  - {name: a, duration_s: '${missing}'}\n", "no parameter missing"),
    ],
)
def test_group_and_parameter_errors(tmp_path: Path, steps: str, message: str) -> None:
    path = tmp_path / "g.yaml"
    path.write_text("name: x\ngroups: {settle: [{name: s, duration_s: 1}]}\nsteps:\n" + steps)
    with pytest.raises(ScenarioError, match=message):
        load_scenario(path)


def test_error_inside_a_group_points_at_the_group(tmp_path: Path) -> None:
    path = tmp_path / "g.yaml"
    path.write_text(
        "name: x\ngroups:\n  bad:\n    - {name: s, duration_s: 1}\n"
        "    - {name: t, duration_s: -1}\nsteps:\n  - use: bad\n"
    )
    with pytest.raises(ScenarioError) as caught:
        load_scenario(path)
    field = caught.value.problems[0][0]
    assert field.startswith("groups.bad.1.duration_s (line 5)"), field


def test_group_using_itself_is_an_error(tmp_path: Path) -> None:
    path = tmp_path / "g.yaml"
    path.write_text("name: x\ngroups: {loop: [{use: loop}]}\nsteps:\n  - use: loop\n")
    with pytest.raises(ScenarioError, match="nest too deep"):
        load_scenario(path)


def test_bundled_table2_variants_are_scenarios() -> None:
    base = load_scenario("table2-acceptance")
    hot = load_scenario("table2-acceptance-plus45")
    assert hot.ambient_c == 45 and base.ambient_c is None
    assert sum(step.check is not None for step in base.steps) == 9
    assert load_scenario("table2-acceptance", ambient_c=-60).ambient_c == -60
