"""The bench governor's parameters (the profile's ``governor``).

Kept apart from the equations,
:mod:`hilgw.control.governor`, which the optional compiled build
(``HILGW_MYPYC=1 pip install .``) compiles with mypyc: pydantic models and dataclasses on
interpreted bases do not compile, so this module stays Python in every build.
"""

from __future__ import annotations

from pydantic import Field, model_validator

from hilgw.schema import PositiveFloat, StrictModel


class GovernorParams(StrictModel):
    """Tuning and limits of the fuel governor."""

    crossover_rad_s: PositiveFloat = Field(1.0, description="n_T loop crossover frequency")
    ti_s: PositiveFloat = Field(1.5, description="integral time (about T_NT)")
    n_t_rate_rpm_s: PositiveFloat = Field(
        40.0, description="corrected n_T setpoint rate (acceleration/deceleration schedule)"
    )
    n_t_max_rpm: PositiveFloat = Field(10900.0, description="corrected n_T limit")
    n_t_physical_max_rpm: PositiveFloat = Field(
        10900.0, description="physical n_T limit (the rotor's mechanical speed limit)"
    )
    egt_max_c: PositiveFloat = Field(500.0, description="exhaust-gas temperature limit T4")
    egt_kp_rpm_per_k: PositiveFloat = Field(3.0, description="T4 loop: rpm of n_T per K")
    egt_ki_rpm_per_k_s: PositiveFloat = Field(
        3.0, description="T4 loop integral gain (crossover ~0.25 rad/s at ~0.08 K/rpm)"
    )
    egt_headroom_rpm: PositiveFloat = Field(
        30.0, description="how far above the reference the idle T4 loop's demand waits"
    )
    decel_fuel_ratio: PositiveFloat = Field(
        0.5, description="fuel floor / steady fuel (lean blow-out is at 0.3)"
    )
    accel_fuel_ratio: PositiveFloat = Field(
        1.6, description="fuel ceiling / steady fuel (surge and over-temperature margin)"
    )
    egt_sample_s: PositiveFloat = Field(
        0.05,
        description="T4 sampling period (20 Hz; the thermocouples lag ~2 s, faster adds nothing)",
    )
    min_slope_rpm_per_deg: PositiveFloat = 5.0

    @model_validator(mode="after")
    def _check_schedules(self) -> GovernorParams:
        if self.decel_fuel_ratio >= 1.0 or self.accel_fuel_ratio <= 1.0:
            raise ValueError("need decel_fuel_ratio < 1 < accel_fuel_ratio")
        return self
