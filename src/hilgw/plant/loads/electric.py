"""Parts the electric loading devices share: the thyristor exciter, the field, the reducer.

Exciter (paper eq. 4): U_GE = K_TE * U_EC, realised with a small lag T_TE.
Field: the flux follows the magnetisation curve of U_GE with the field's time constant,
to which the eddy-current time constant adds for large machines (paper §2.1.1).
"""

from __future__ import annotations

from dataclasses import dataclass

from pydantic import Field

from hilgw.errors import OperatingPointError
from hilgw.plant.params import NonNegativeFloat, PositiveFloat, RisingTableParams, StrictModel

DEFAULT_MAGNETISATION = RisingTableParams(x=[0.0, 0.5, 1.0, 1.5, 2.0], y=[0.0, 0.55, 1.0, 1.2, 1.3])


class ExcitationParams(StrictModel):
    """Thyristor exciter and field winding."""

    exciter_gain: PositiveFloat = Field(22.0, description="K_TE, exciter volts per control volt")
    exciter_time_constant_s: PositiveFloat = Field(0.02, description="T_TE")
    rated_field_voltage_v: PositiveFloat = Field(220.0, description="U_GE giving rated flux")
    field_time_constant_s: PositiveFloat = 0.8
    eddy_time_constant_s: NonNegativeFloat = 0.2
    control_max_v: PositiveFloat = Field(10.0, description="range of the control input U_EC")
    magnetisation: RisingTableParams = Field(
        DEFAULT_MAGNETISATION, description="U_GE/rated -> flux/rated"
    )


class ReducerParams(StrictModel):
    """Speed reducer between the free turbine and the generator."""

    ratio: PositiveFloat = Field(description="n_FR / n_G")
    efficiency: float = Field(0.98, gt=0.0, le=1.0)


@dataclass(slots=True)
class ExcitationCommand:
    """The control voltage U_EC the loading-system controller sets."""

    excitation_control_v: float = 0.0


class Excitation:
    """States ``exciter_v, flux_rel`` at ``x[i:i+2]``."""

    state_names = ("exciter_v", "flux_rel")

    def __init__(self, params: ExcitationParams) -> None:
        self.params = params
        self.magnetisation = params.magnetisation.build("magnetisation")

    @property
    def min_time_constant_s(self) -> float:
        return self.params.exciter_time_constant_s

    def evaluate(self, x: list[float], i: int, control_v: float, dx: list[float]) -> None:
        """Write the exciter and flux rates."""
        p = self.params
        u_ec = min(max(control_v, 0.0), p.control_max_v)
        dx[i] = (p.exciter_gain * u_ec - x[i]) / p.exciter_time_constant_s
        target = self.magnetisation(x[i] / p.rated_field_voltage_v)
        dx[i + 1] = (target - x[i + 1]) / (p.field_time_constant_s + p.eddy_time_constant_s)

    def clamp(self, x: list[float], i: int) -> None:
        x[i] = max(x[i], 0.0)
        x[i + 1] = max(x[i + 1], 0.0)

    def steady_for_flux(self, flux_rel: float) -> tuple[float, float, float]:
        """(U_EC, exciter_v, flux_rel) that hold ``flux_rel`` steadily."""
        p = self.params
        if flux_rel > self.magnetisation.ys[-1]:
            raise OperatingPointError(
                f"needs {flux_rel:.2f} of rated flux, above the field's saturation"
            )
        exciter_v = self.magnetisation.inverse(flux_rel) * p.rated_field_voltage_v
        control_v = exciter_v / p.exciter_gain
        if control_v > p.control_max_v:
            raise OperatingPointError(
                f"needs {control_v:.2f} V excitation control, above {p.control_max_v} V"
            )
        return control_v, exciter_v, flux_rel
