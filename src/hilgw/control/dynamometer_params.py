"""The loading-system controller's parameters (the profile's ``dynamometer``).

Kept apart from the equations,
:mod:`hilgw.control.dynamometer`, which the optional compiled build
(``HILGW_MYPYC=1 pip install .``) compiles with mypyc: pydantic models and dataclasses on
interpreted bases do not compile, so this module stays Python in every build.
"""

from __future__ import annotations

from pydantic import Field

from hilgw.schema import NonNegativeFloat, PositiveFloat, StrictModel


class DynamometerParams(StrictModel):
    """Tuning of the loading-system controller."""

    speed_kp_nm_per_rpm: PositiveFloat = 15.0
    speed_ti_s: PositiveFloat = 8.0
    speed_rate_rpm_s: PositiveFloat = Field(25.0, description="speed setpoint ramp")
    torque_rate_knm_s: PositiveFloat = Field(2.0, description="torque demand ramp")
    max_torque_knm: PositiveFloat = 28.0
    min_speed_for_power_rpm: PositiveFloat = Field(
        500.0, description="power modes and the load law take this speed below it"
    )
    load_law_exponent: NonNegativeFloat = Field(
        2.0, description="k: the speed loop's integral follows M ~ n_ref^k along a ramp"
    )
