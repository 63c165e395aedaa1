"""Setpoints and settled-band checks of a step, stated at +15 °C or physically.

With ``reference: iso`` (the default) setpoints and bands are stated at +15 °C, as the
paper's Table 2 is, and the bench control system converts them to the run's ambient with
the similarity relations: speeds scale with sqrt(theta), powers with delta*sqrt(theta),
torques stay (Table 2 gives one torque band for every ambient). A speed band keeps its
width around the converted centre.
"""

from __future__ import annotations

from typing import Annotated, Literal, Protocol

from pydantic import Field, model_validator

from hilgw.control.dynamometer import DynamometerController
from hilgw.control.governor import Governor
from hilgw.limits import MAX_ANGLE_DEG, MAX_POWER_KW, MAX_SPEED_RPM, MAX_TORQUE_KNM
from hilgw.plant.ambient import Ambient
from hilgw.schema import NonNegativeFloat, PositiveFloat, StrictModel

Band = tuple[float, float]

#: setpoints within the ceilings of :mod:`hilgw.limits` (typos refused on load)
SpeedRpm = Annotated[float, Field(ge=0.0, le=MAX_SPEED_RPM)]
PowerKw = Annotated[float, Field(ge=0.0, le=MAX_POWER_KW)]
TorqueKnm = Annotated[float, Field(ge=0.0, le=MAX_TORQUE_KNM)]
AngleDeg = Annotated[float, Field(ge=0.0, le=MAX_ANGLE_DEG)]


class GovernorStep(StrictModel):
    """What the fuel governor holds during a step."""

    mode: Literal["off", "angle", "n_t", "power"]
    angle_deg: AngleDeg | None = None
    n_t_rpm: SpeedRpm | None = None
    power_kw: PowerKw | None = None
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
    speed_rpm: SpeedRpm | None = None
    torque_knm: TorqueKnm | None = None
    power_kw: PowerKw | None = None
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


class SetpointTarget(Protocol):
    """The internal controllers a step's setpoints go to (a Bench has both)."""

    governor: Governor
    dyno: DynamometerController


def apply_setpoints(
    bench: SetpointTarget,
    governor: GovernorStep | None,
    dynamometer: DynamometerStep | None,
    conversion: Conversion,
) -> None:
    """Hand a step's setpoints, converted to the run's ambient, to the controllers."""
    if governor is not None:
        value = {
            "off": 0.0,
            "angle": governor.angle_deg or 0.0,
            "n_t": (governor.n_t_rpm or 0.0) * conversion.speed,
            "power": (governor.power_kw or 0.0) * conversion.power,
        }[governor.mode]
        bench.governor.set_mode(governor.mode, value, governor.n_t_rate_rpm_s)
    if dynamometer is not None:
        bench.dyno.set_mode(
            dynamometer.mode,
            speed_rpm=(dynamometer.speed_rpm or 0.0) * conversion.speed,
            torque_nm=(dynamometer.torque_knm or 0.0) * 1000.0,
            power_w=(dynamometer.power_kw or 0.0) * 1000.0 * conversion.power,
            speed_rate_rpm_s=dynamometer.speed_rate_rpm_s,
        )
