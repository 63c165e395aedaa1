"""The simple timeline format of a test program, validated on load.

A timeline is a list of steps, each held for ``duration_s``, that set the governor's and
the loading-system controller's modes, and optionally check bands over the step's
settled part (after ``settle_s``). With ``reference: iso`` (the default) setpoints and
bands are stated at +15 °C, as the paper's Table 2 is, and the bench control system
converts them to the run's ambient with the similarity relations: speeds scale with
sqrt(theta), powers with delta*sqrt(theta), torques stay (Table 2 gives one torque band
for every ambient). A speed band keeps its width around the converted centre.

``extends: other.yaml`` takes every key of that file (resolved beside this one) that this
file does not set itself, so ambient variants are a two-line file.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal

from pydantic import Field, model_validator

from hilgw.errors import ScenarioError
from hilgw.plant.ambient import Ambient
from hilgw.plant.params import NonNegativeFloat, PositiveFloat, StrictModel
from hilgw.profile.loader import read_yaml, resolve, validate

Band = tuple[float, float]


class GovernorStep(StrictModel):
    """What the fuel governor holds during a step."""

    mode: Literal["off", "angle", "n_t", "power"]
    angle_deg: float | None = Field(None, ge=0.0)
    n_t_rpm: float | None = Field(None, ge=0.0)
    power_kw: float | None = Field(None, ge=0.0)
    n_t_rate_rpm_s: PositiveFloat | None = None

    @model_validator(mode="after")
    def _check_setpoint(self) -> GovernorStep:
        needed = {"angle": "angle_deg", "n_t": "n_t_rpm", "power": "power_kw"}.get(self.mode)
        if needed and getattr(self, needed) is None:
            raise ValueError(f"governor mode '{self.mode}' needs {needed}")
        return self


class DynamometerStep(StrictModel):
    """What the loading-system controller holds during a step."""

    mode: Literal["off", "speed", "torque", "power", "cubic"]
    speed_rpm: float | None = Field(None, ge=0.0)
    torque_knm: float | None = Field(None, ge=0.0)
    power_kw: float | None = Field(None, ge=0.0)
    speed_rate_rpm_s: PositiveFloat | None = None

    @model_validator(mode="after")
    def _check_setpoint(self) -> DynamometerStep:
        needed = {
            "speed": ("speed_rpm",),
            "torque": ("torque_knm",),
            "power": ("power_kw",),
            "cubic": ("power_kw", "speed_rpm"),
        }.get(self.mode, ())
        missing = [name for name in needed if getattr(self, name) is None]
        if missing:
            raise ValueError(f"dynamometer mode '{self.mode}' needs {', '.join(missing)}")
        return self


class Check(StrictModel):
    """Bands the step's settled part must keep (means are checked) and upper limits."""

    settle_s: NonNegativeFloat = 60.0
    speed_rpm: Band | None = None
    torque_knm: Band | None = None
    power_kw: Band | None = None
    at_most: dict[str, float] = Field(
        default_factory=dict,
        description="recorded column -> physical upper limit of its maximum (not converted)",
    )

    @model_validator(mode="after")
    def _check_bands(self) -> Check:
        for name in ("speed_rpm", "torque_knm", "power_kw"):
            band = getattr(self, name)
            if band is not None and band[0] > band[1]:
                raise ValueError(f"{name}: lower limit {band[0]} above upper limit {band[1]}")
        return self


class Step(StrictModel):
    """One step of the program."""

    name: str
    duration_s: PositiveFloat
    governor: GovernorStep | None = None
    dynamometer: DynamometerStep | None = None
    check: Check | None = None

    @model_validator(mode="after")
    def _check_settle(self) -> Step:
        if self.check is not None and self.check.settle_s >= self.duration_s:
            raise ValueError(
                f"check.settle_s {self.check.settle_s} s leaves nothing of the "
                f"{self.duration_s} s step to check"
            )
        return self


class Timeline(StrictModel):
    """A test program."""

    name: str
    description: str = ""
    reference: Literal["iso", "physical"] = "iso"
    ambient_c: float | None = Field(None, ge=-90.0, le=70.0)
    ambient_kpa: float | None = Field(None, ge=50.0, le=120.0)
    steps: list[Step] = Field(min_length=1)

    @property
    def duration_s(self) -> float:
        return sum(step.duration_s for step in self.steps)

    def ambient(self, default: Ambient) -> Ambient:
        """The run's ambient: the timeline's where it sets one, else ``default``."""
        return Ambient(
            default.temperature_c if self.ambient_c is None else self.ambient_c,
            default.pressure_kpa if self.ambient_kpa is None else self.ambient_kpa,
        )


class Conversion:
    """Turns a timeline's +15 °C values into physical ones at the run's ambient."""

    def __init__(self, reference: str, ambient: Ambient) -> None:
        iso = reference == "iso"
        self.speed = ambient.speed_factor if iso else 1.0
        self.power = ambient.flow_factor if iso else 1.0

    def speed_band(self, band: Band) -> Band:
        centre = 0.5 * (band[0] + band[1]) * self.speed
        half = 0.5 * (band[1] - band[0])
        return (centre - half, centre + half)

    def power_band(self, band: Band) -> Band:
        return (band[0] * self.power, band[1] * self.power)


def load_timeline(name_or_path: str | Path, ambient_c: float | None = None) -> Timeline:
    """Load a timeline (a path, or the name of a bundled scenario); optionally override the
    ambient temperature."""
    path = resolve(name_or_path, "scenarios", str(name_or_path))
    data = _merged(path, seen=())
    if ambient_c is not None:
        data["ambient_c"] = ambient_c
    return validate(Timeline, data, str(path))


def _merged(path: Path, seen: tuple[Path, ...]) -> dict[str, Any]:
    data = read_yaml(path)
    parent = data.pop("extends", None)
    if parent is None:
        return data
    if not isinstance(parent, str):
        raise ScenarioError("must name a file", source=str(path), field="extends")
    parent_path = (path.parent / parent).resolve()
    if parent_path in seen or parent_path == path.resolve():
        raise ScenarioError("extends itself in a cycle", source=str(path), field="extends")
    if not parent_path.is_file():
        raise ScenarioError(f"no such file {parent_path}", source=str(path), field="extends")
    base = _merged(parent_path, (*seen, path.resolve()))
    base.update(data)
    return base
