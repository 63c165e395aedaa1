"""Parameters and commands of the hydraulic brake and its hydroaccumulator.

Kept apart from the equations,
:mod:`hilgw.plant.loads.hydraulic_brake`, which the optional compiled build
(``HILGW_MYPYC=1 pip install .``) compiles with mypyc: pydantic models and dataclasses on
interpreted bases do not compile, so this module stays Python in every build.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

from pydantic import Field, model_validator

from hilgw.plant.loads.base_params import DeviceParams
from hilgw.schema import Fraction, NonNegativeFloat, PositiveFloat, StrictModel

if TYPE_CHECKING:  # the equations' module imports this one
    from hilgw.plant.loads.hydraulic_brake import HydraulicBrake


class HydroaccumulatorParams(StrictModel):
    """Air-cushion hydroaccumulator feeding the brake inlet."""

    volume_m3: PositiveFloat = 10.0
    air_volume_set_m3: PositiveFloat = 5.0
    pressure_set_kpa: PositiveFloat = Field(400.0, description="regulated gauge pressure")
    level_gain_m3_s_per_m3: PositiveFloat = 0.5
    supply_flow_max_m3_s: PositiveFloat = 0.4
    air_regulator_time_constant_s: PositiveFloat = 30.0
    air_supply_max_per_s: PositiveFloat = Field(
        0.001, description="the air regulator's capacity: relative air mass per second"
    )
    float_valve_travel_m3: PositiveFloat = Field(
        1.0, description="water volume over which the outlet float valve closes"
    )
    supply_head_kpa: NonNegativeFloat = Field(
        0.0, description="gauge pressure of the supply head at the brake inlet, tank dry"
    )

    @model_validator(mode="after")
    def _check_volumes(self) -> HydroaccumulatorParams:
        if self.air_volume_set_m3 >= self.volume_m3:
            raise ValueError("air_volume_set_m3 must be smaller than volume_m3")
        if self.float_valve_travel_m3 >= self.volume_m3 - self.air_volume_set_m3:
            raise ValueError("float_valve_travel_m3 must be below the regulated water volume")
        if self.supply_head_kpa >= self.pressure_set_kpa:
            raise ValueError("supply_head_kpa must be below pressure_set_kpa")
        return self


class HydraulicBrakeParams(DeviceParams):
    """Parameters of the water brake; defaults describe a 16 MW, 7,500 rpm machine."""

    kind: Literal["hydraulic_brake"] = "hydraulic_brake"
    torque_coefficient_nm_per_rpm2: PositiveFloat = Field(
        8.3e-4, description="k in M = k*fill*n^2 at a full, non-cavitating brake"
    )
    empty_torque_share: Fraction = Field(0.015, description="windage of the empty brake")
    max_torque_knm: PositiveFloat = 28.0
    max_power_kw: PositiveFloat = 16000.0
    max_speed_rpm: PositiveFloat = 7500.0
    rotor_inertia_kg_m2: PositiveFloat = 12.0
    friction_nm: NonNegativeFloat = 60.0
    friction_smoothing_rpm: PositiveFloat = 5.0
    working_volume_m3: PositiveFloat = 0.25
    inlet_flow_max_m3_s: PositiveFloat = 0.2
    outlet_flow_max_m3_s: PositiveFloat = 0.2
    reference_speed_rpm: PositiveFloat = 6500.0
    nominal_inlet_pressure_kpa: PositiveFloat = 400.0
    valve_time_constant_s: PositiveFloat = 0.8
    valve_rate_per_s: PositiveFloat = 0.25
    inlet_water_temperature_c: float = 25.0
    thermal_time_constant_s: PositiveFloat = 5.0
    design_temperature_rise_c: PositiveFloat = Field(30.0, description="throughflow design")
    min_inlet_opening: Fraction = Field(0.1, description="inlet never closes below this")
    cavitation_onset_kpa: PositiveFloat = 150.0
    cavitation_collapse_kpa: NonNegativeFloat = 30.0
    torque_arm_m: PositiveFloat = 1.2
    accumulator: HydroaccumulatorParams = HydroaccumulatorParams()

    @model_validator(mode="after")
    def _check_cavitation(self) -> HydraulicBrakeParams:
        if self.cavitation_collapse_kpa >= self.cavitation_onset_kpa:
            raise ValueError("cavitation_collapse_kpa must be below cavitation_onset_kpa")
        return self

    def build(self) -> HydraulicBrake:
        from hilgw.plant.loads.hydraulic_brake import HydraulicBrake

        return HydraulicBrake(self)


@dataclass(slots=True)
class BrakeCommands:
    """What the loading-system controller sets (valve positions 0 = closed, 1 = open)."""

    inlet_valve: float = 0.0
    outlet_valve: float = 0.0
    water_supply_on: bool = True
