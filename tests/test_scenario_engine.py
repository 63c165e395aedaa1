"""The scenario engine: conditions, assertions, fault triggers and durations, and verdicts,
run offline through the gateway's measuring chain."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from hilgw.errors import ScenarioError
from hilgw.profile.loader import load_profile
from hilgw.results.junit import junit_xml
from hilgw.results.report import markdown, report_dict
from hilgw.scenarios.assertions import BandAssertion
from hilgw.scenarios.conditions import CompiledCondition, Condition
from hilgw.scenarios.loader import load_scenario
from hilgw.scenarios.runner import ScenarioResult, run_offline


class Value:
    """A value a test sets, read like a bench channel."""

    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


@pytest.mark.parametrize(
    ("spec", "series", "expected"),
    [
        ({"value": "v", "above": 5}, [4, 6, 7], [False, True, True]),
        ({"value": "v", "below": 5}, [4, 6, math.nan], [True, False, False]),
        ({"value": "v", "within": [1, 2]}, [0, 1, 2, 3], [False, True, True, False]),
        # for_s: must hold 0.2 s without a break (samples every 0.1 s)
        (
            {"value": "v", "above": 5, "for_s": 0.2},
            [6, 6, 6, 4, 6],
            [False, False, True, False, False],
        ),
        (
            {"any": [{"value": "v", "above": 9}, {"value": "v", "below": 1}]},
            [0, 5, 10],
            [True, False, True],
        ),
        (
            {"all": [{"value": "v", "above": 1}, {"value": "v", "below": 9}]},
            [0, 5, 10],
            [False, True, False],
        ),
    ],
)
def test_conditions(spec: dict[str, object], series: list[float], expected: list[bool]) -> None:
    value = Value()
    compiled = CompiledCondition(Condition.model_validate(spec), lambda _name: value)
    seen = []
    for k, v in enumerate(series):
        value.now = v
        seen.append(compiled.holds(k * 0.1))
    assert seen == expected


@pytest.mark.parametrize(
    ("how", "band", "series", "passed", "words"),
    [
        ("always", {"within": (0.0, 10.0)}, [1, 2, 3], True, "stayed"),
        ("always", {"within": (0.0, 10.0)}, [1, 12, 3], False, "left in [0, 10] at t=0.100 s: 12"),
        ("always", {"above": 0.0}, [1, math.nan], False, "nan"),
        ("mean", {"within": (1.5, 2.5)}, [1, 2, 3], True, "mean of v 2"),
        ("mean", {"within": (2.5, 3.5)}, [1, 2, 3], False, "is not"),
        ("at_most", {"below": 3.0}, [1, 3, 2], True, "maximum of v 3 keeps"),
        ("at_most", {"below": 2.5}, [1, 3, 2], False, "exceeds"),
    ],
)
def test_band_assertions(
    how: str, band: dict[str, object], series: list[float], passed: bool, words: str
) -> None:
    value = Value()
    assertion = BandAssertion("a", "s", "v", value, how=how, band_text="in [0, 10]", **band)  # type: ignore[arg-type]
    assertion.open(0.0, 1.0)
    for k, v in enumerate(series):
        value.now = v
        assertion.sample(k * 0.1)
    value.now = 1e9
    assertion.sample(1.0)  # outside the window: not taken
    result = assertion.result()
    assert result.passed is passed
    assert words in result.message
    assert result.details["samples"] == len(series)


def test_assertion_without_samples_fails() -> None:
    assertion = BandAssertion("a", "s", "v", Value(), above=0.0)
    assertion.open(5.0, 6.0)
    result = assertion.result(end_s=4.0)
    assert not result.passed and "no samples" in result.message


NOMINAL = """
name: stuck pickup
reference: physical
start: {speed_rpm: 6500, power_kw: 12000}
steps:
  - name: hold
    duration_s: 3
    governor: {mode: power, power_kw: 12000}
    dynamometer: {mode: speed, speed_rpm: 6500}
    expect:
      - {value: n_fr_pickup_1_rpm, within: [6400, 6600], after_s: 0.5}
  - name: pickup stuck
    inject:
      - {id: stuck, kind: stuck_at, channels: [n_fr_pickup_1_rpm], value: 100, duration_s: 1.5}
    duration_s: 3
    expect:
      - {value: n_fr_pickup_1_rpm, within: [6400, 6600]}
      - {value: plant.n_fr_rpm, within: [6400, 6600]}
  - name: recovered
    until: {value: n_fr_pickup_1_rpm, above: 6400, for_s: 0.3, timeout_s: 2}
"""


def _run(tmp_path: Path, text: str, **kwargs: object) -> ScenarioResult:
    path = tmp_path / "s.yaml"
    path.write_text(text)
    return run_offline(load_profile(), load_scenario(path), **kwargs)  # type: ignore[arg-type]


def test_stuck_sensor_fails_its_assertion_with_the_reason(tmp_path: Path) -> None:
    result = _run(tmp_path, NOMINAL)
    verdicts = {a.name: a for a in result.assertions}
    assert not result.passed
    stuck = verdicts["pickup stuck: n_fr_pickup_1_rpm always in [6400, 6600]"]
    assert not stuck.passed
    assert "left in [6400, 6600] at t=3.0" in stuck.message and ": 100 " in stuck.message
    assert verdicts["pickup stuck: plant.n_fr_rpm always in [6400, 6600]"].passed  # only the sensor
    assert verdicts["hold: n_fr_pickup_1_rpm always in [6400, 6600]"].passed
    assert verdicts["recovered: until n_fr_pickup_1_rpm > 6400 for 0.3 s"].passed
    (window,) = result.fault_windows
    assert (window.start_s, window.end_s) == pytest.approx((3.0, 4.5))
    # JUnit: one case per assertion, the failure carries the reason
    suite = ET.fromstring(junit_xml(result))
    assert suite.get("tests") == str(len(result.assertions)) and suite.get("failures") == "1"
    failures = [case for case in suite.iter("testcase") if case.find("failure") is not None]
    assert [case.get("name") for case in failures] == [stuck.name]
    assert "left in" in (failures[0].find("failure").get("message") or "")  # type: ignore[union-attr]
    assert "stuck: stuck_at on n_fr_pickup_1_rpm started" in (suite.findtext("system-out") or "")
    # the recorded rows carry the named channel beside the true speed
    record = result.record
    measured = record.column("scp.n_fr_pickup_1_rpm")
    times = record.column("time_s")
    during = [m for t, m in zip(times, measured, strict=True) if 3.2 <= t <= 4.4]
    assert during and all(m == pytest.approx(100.0, abs=1.0) for m in during)
    report = report_dict(result)
    assert report["faults"][0]["id"] == "stuck" and report["passed"] is False
    assert "**FAIL**" in markdown(result)


def test_wait_that_times_out_can_abort(tmp_path: Path) -> None:
    text = """
name: abort
start: {speed_rpm: 6500, power_kw: 12000}
reference: physical
steps:
  - name: wait forever
    until: {value: plant.n_fr_rpm, above: 9000, timeout_s: 1, on_timeout: abort}
  - {name: never, duration_s: 5, mark: unreachable}
"""
    result = _run(tmp_path, text)
    assert result.aborted is not None and "timed out" in result.aborted
    assert [a.passed for a in result.assertions] == [False]
    assert "not reached within 1 s" in result.assertions[0].message
    assert result.record.rows[-1][0] == pytest.approx(1.0, abs=0.02)
    suite = ET.fromstring(junit_xml(result))
    assert suite.get("errors") == "1"


@pytest.mark.parametrize(
    ("start", "expected_start_s"),
    [
        ("{after_s: 1.5}", 2.5),
        ("{when: {value: plant.n_fr_rpm, above: 6400, for_s: 0.5}}", 1.5),
    ],
)
def test_fault_triggers(tmp_path: Path, start: str, expected_start_s: float) -> None:
    text = f"""
name: triggers
start: {{speed_rpm: 6500, power_kw: 12000}}
reference: physical
steps:
  - {{name: idle, duration_s: 1}}
  - name: armed
    duration_s: 4
    inject:
      - {{id: f, kind: offset, channels: ["n_fr_pickup_*"], delta: 500, start: {start},
         duration_s: 1}}
"""
    result = _run(tmp_path, text)
    (window,) = result.fault_windows
    assert window.start_s == pytest.approx(expected_start_s, abs=0.02)
    assert window.end_s == pytest.approx(expected_start_s + 1.0, abs=0.02)
    assert window.target == "n_fr_pickup_1_rpm, n_fr_pickup_2_rpm, n_fr_pickup_3_rpm"


def test_random_onset_is_seeded(tmp_path: Path) -> None:
    text = """
name: random
start: {speed_rpm: 6500, power_kw: 12000}
reference: physical
faults:
  - {id: f, kind: noise, channels: [n_fr_pickup_2_rpm], sigma: 50,
     start: {probability_per_s: 1.0}, seed: 7}
steps:
  - {name: wait, duration_s: 8}
"""
    first = _run(tmp_path, text).fault_windows
    second = _run(tmp_path, text).fault_windows
    assert len(first) == 1 and 0.0 < first[0].start_s < 8.0
    assert first[0].start_s == second[0].start_s
    assert first[0].end_s is None  # never cleared: active until the end of the run


def test_clear_ends_a_fault_and_ramps_move_setpoints(tmp_path: Path) -> None:
    text = """
name: ramp and clear
start: {speed_rpm: 6500, power_kw: 12000}
reference: physical
steps:
  - name: ramp down
    governor: {mode: power, power_kw: 12000}
    dynamometer: {mode: speed, speed_rpm: 6500}
    ramp: [{setpoint: dynamometer.speed_rpm, to: 6400, over_s: 5}]
    inject: [{id: f, kind: dropout, channels: [p_brake_inlet_1_kpa]}]
    duration_s: 6
  - name: cleared
    clear: [f]
    duration_s: 2
    expect: [{value: plant.n_fr_rpm, within: [6350, 6450], after_s: 1}]
"""
    result = _run(tmp_path, text)
    assert result.passed, [a.message for a in result.failures]
    (window,) = result.fault_windows
    assert window.end_s == pytest.approx(6.0, abs=0.02)
    setpoints = result.record.column("n_fr_set_rpm")
    times = result.record.column("time_s")
    halfway = setpoints[min(range(len(times)), key=lambda k: abs(times[k] - 2.5))]
    assert halfway == pytest.approx(6450.0, abs=15.0)


@pytest.mark.parametrize(
    ("fault", "message"),
    [
        ("{id: f, kind: offset, channels: [no_such_channel], delta: 1}", "no channel matches"),
        ("{id: f, kind: open_circuit, channels: [n_fr_pickup_1_rpm]}", "n_fr_pickup_1_rpm"),
        ("{id: f, kind: drop, endpoint: can}", "needs the can endpoint"),
    ],
)
def test_faults_that_cannot_act_are_errors_before_the_run(
    tmp_path: Path, fault: str, message: str
) -> None:
    text = f"name: x\nsteps:\n  - {{name: a, duration_s: 1, inject: [{fault}]}}\n"
    with pytest.raises(ScenarioError, match=message) as caught:
        _run(tmp_path, text)
    assert caught.value.field.startswith("steps.0.inject.0")


def test_unknown_value_names_are_errors_before_the_run(tmp_path: Path) -> None:
    text = (
        "name: x\nsteps:\n  - {name: a, duration_s: 1, expect: [{value: n_fr_pikup, above: 1}]}\n"
    )
    with pytest.raises(ScenarioError, match="no channel or quantity 'n_fr_pikup'") as caught:
        _run(tmp_path, text)
    assert caught.value.field.startswith("steps.0")
