"""The scenario file: a test program with waits, assertions and fault injection.

A scenario is a list of steps run in order. A step may, when it starts, hand setpoints to
the governor and the loading-system controller (``governor``, ``dynamometer``, ``ramp``),
start or stop the engine through the bench's start sequence (``sequence``), inject and
clear faults and mark an event; it then lasts ``duration_s``, or until a condition holds
(``until``, with a timeout), or no time at all. While it runs its assertions are
checked: ``expect`` (a value stays inside a band, or its mean does) and ``check`` (the
settled-mean bands of the Table-2 program). Every assertion becomes one test case in the
JUnit report. Faults listed under ``faults`` at the top are armed from the start of the
run. See :mod:`hilgw.scenarios.loader` for parameters and step groups.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, model_validator

from hilgw.limits import MAX_ANGLE_DEG, MAX_POWER_KW, MAX_SCENARIO_S, MAX_SPEED_RPM, MAX_TORQUE_KNM
from hilgw.plant.ambient import Ambient
from hilgw.scenarios.conditions import Condition, band_text
from hilgw.scenarios.fault_specs import FaultSpec
from hilgw.scenarios.setpoints import (
    AngleDeg,
    Check,
    DynamometerStep,
    GovernorStep,
    PowerKw,
    SpeedRpm,
)
from hilgw.schema import StrictModel

SETPOINTS = {
    "governor.angle_deg": "angle",
    "governor.n_t_rpm": "n_t",
    "governor.power_kw": "power",
    "dynamometer.speed_rpm": "speed",
    "dynamometer.torque_knm": "torque",
    "dynamometer.power_kw": "power",
}
#: times within the scenario's longest plan (:data:`hilgw.limits.MAX_SCENARIO_S`)
Seconds = Annotated[float, Field(gt=0.0, le=MAX_SCENARIO_S)]
SecondsFrom0 = Annotated[float, Field(ge=0.0, le=MAX_SCENARIO_S)]
#: the ceiling of each ramp target, by the unit its setpoint is in
RAMP_MAXIMA = {
    "angle_deg": MAX_ANGLE_DEG,
    "rpm": MAX_SPEED_RPM,
    "power_kw": MAX_POWER_KW,
    "torque_knm": MAX_TORQUE_KNM,
}


class Expect(StrictModel):
    """An assertion: ``value`` stays inside a band (or its mean does) over a window."""

    value: str
    above: float | None = None
    below: float | None = None
    within: tuple[float, float] | None = None
    after_s: SecondsFrom0 = Field(0.0, description="from the step's start (settling)")
    for_s: Seconds | None = Field(None, description="window length (default: the rest)")
    how: Literal["always", "mean"] = "always"
    name: str | None = None

    @model_validator(mode="after")
    def _check_band(self) -> Expect:
        if self.above is None and self.below is None and self.within is None:
            raise ValueError(f"the expectation on '{self.value}' needs above, below or within")
        if self.within is not None and self.within[0] > self.within[1]:
            raise ValueError(f"within: lower limit {self.within[0]} above {self.within[1]}")
        return self

    def band_text(self) -> str:
        return band_text(self.above, self.below, self.within)


class Until(Condition):
    """Wait for a condition; a step whose wait times out fails (and may end the run)."""

    timeout_s: Seconds
    on_timeout: Literal["fail", "abort"] = "fail"


class Ramp(StrictModel):
    """Move one setpoint linearly to ``to`` over ``over_s`` from its value at step start."""

    setpoint: Literal[
        "governor.angle_deg",
        "governor.n_t_rpm",
        "governor.power_kw",
        "dynamometer.speed_rpm",
        "dynamometer.torque_knm",
        "dynamometer.power_kw",
    ]
    to: float = Field(ge=0.0)
    over_s: Seconds

    @model_validator(mode="after")
    def _check_target(self) -> Ramp:
        unit = next(suffix for suffix in RAMP_MAXIMA if self.setpoint.endswith(suffix))
        if self.to > RAMP_MAXIMA[unit]:
            raise ValueError(f"to: {self.to:g} is past {RAMP_MAXIMA[unit]:g} for {self.setpoint}")
        return self


class Step(StrictModel):
    """One step of a scenario."""

    name: str
    duration_s: Seconds | None = None
    until: Until | None = None
    governor: GovernorStep | None = None
    dynamometer: DynamometerStep | None = None
    sequence: Literal["start", "stop"] | None = Field(
        None,
        description="start or stop the engine through the bench's start sequence (after "
        "the step's setpoints: the governor takes them over at idle)",
    )
    ramp: list[Ramp] = Field(default_factory=list)
    inject: list[FaultSpec] = Field(default_factory=list)
    clear: list[str] = Field(default_factory=list)
    mark: str | None = None
    check: Check | None = None
    expect: list[Expect] = Field(default_factory=list)

    @model_validator(mode="after")
    def _check_timing(self) -> Step:
        if self.duration_s is not None and self.until is not None:
            raise ValueError("give duration_s or until, not both (until has its own timeout_s)")
        length = self.duration_s
        if self.check is not None:
            if length is None:
                raise ValueError("a step with a settled-band check needs duration_s")
            if self.check.settle_s >= length:
                raise ValueError(
                    f"check.settle_s {self.check.settle_s} s leaves nothing of the "
                    f"{length} s step to check"
                )
        for k, expect in enumerate(self.expect):
            if length is None and self.until is None:
                raise ValueError(f"expect.{k}: an instant step has no time to check anything")
            if length is not None and expect.after_s >= length:
                raise ValueError(f"expect.{k}: after_s {expect.after_s} s is past the step")
        for ramp in self.ramp:
            if length is not None and ramp.over_s > length + 1e-9:
                raise ValueError(f"ramp of {ramp.setpoint} lasts longer than the step")
        return self

    @property
    def planned_s(self) -> float:
        """How long the step lasts at most (its duration, or its wait's timeout)."""
        if self.duration_s is not None:
            return self.duration_s
        return self.until.timeout_s if self.until is not None else 0.0


class StartPoint(StrictModel):
    """Start from a steady operating point (static mode) instead of standstill."""

    speed_rpm: SpeedRpm | None = Field(None, gt=0.0)
    power_kw: PowerKw | None = Field(None, gt=0.0)
    a_diz_deg: AngleDeg | None = None


class Scenario(StrictModel):
    """A whole scenario (a test program is one without faults)."""

    name: str
    description: str = ""
    reference: Literal["iso", "physical"] = "iso"
    ambient_c: float | None = Field(None, ge=-90.0, le=70.0)
    ambient_kpa: float | None = Field(None, ge=50.0, le=120.0)
    start: StartPoint | None = None
    faults: list[FaultSpec] = Field(default_factory=list)
    steps: list[Step] = Field(min_length=1)

    @model_validator(mode="after")
    def _check_fault_ids(self) -> Scenario:
        seen: set[str] = set()
        specs = [*self.faults, *(spec for step in self.steps for spec in step.inject)]
        for spec in specs:
            if spec.id in seen:
                raise ValueError(f"fault id '{spec.id}' is used twice")
            seen.add(spec.id)
        for k, step in enumerate(self.steps):
            unknown = [fault_id for fault_id in step.clear if fault_id not in seen]
            if unknown:
                raise ValueError(f"steps.{k}.clear: no fault with id {', '.join(unknown)}")
        return self

    @model_validator(mode="after")
    def _check_length(self) -> Scenario:
        if self.duration_s > MAX_SCENARIO_S:
            raise ValueError(
                f"the steps plan {self.duration_s:g} s (waits at their timeouts), more than "
                f"the {MAX_SCENARIO_S:g} s a scenario may last"
            )
        return self

    @property
    def duration_s(self) -> float:
        """The longest the scenario can run (waits at their timeouts)."""
        return sum(step.planned_s for step in self.steps)

    def ambient(self, default: Ambient) -> Ambient:
        """The run's ambient: the scenario's where it sets one, else ``default``."""
        return Ambient(
            default.temperature_c if self.ambient_c is None else self.ambient_c,
            default.pressure_kpa if self.ambient_kpa is None else self.ambient_kpa,
        )
