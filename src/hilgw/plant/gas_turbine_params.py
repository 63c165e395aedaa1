"""The gas turbine's parameters: gas generator, large-signal physics, free turbine, field unit.

Kept apart from the equations,
:mod:`hilgw.plant.gas_turbine`, which the optional compiled build
(``HILGW_MYPYC=1 pip install .``) compiles with mypyc: pydantic models and dataclasses on
interpreted bases do not compile, so this module stays Python in every build.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from hilgw.plant.params import RisingTableParams
from hilgw.schema import NonNegativeFloat, PositiveFloat, StrictModel


class LargeSignalParams(StrictModel):
    """Combustion, run-down and start-up of the gas generator, beyond eq. 7 (see the module
    docstring). Speeds are corrected (ISO) gas-generator speeds unless named otherwise;
    the defaults are plausible values for a ~12 MW aero-derivative gas generator."""

    combustion_full_ratio: PositiveFloat = Field(
        0.75, description="fuel ratio G_F/G_ss at and above which phi = 1 (eq. 7 as printed)"
    )
    combustion_zero_ratio: PositiveFloat = Field(
        0.45, description="fuel ratio at which the free turbine gets no power (phi = 0)"
    )
    lean_blowout_ratio: PositiveFloat = Field(0.3, description="the flame goes out below it")
    flame_min_rpm: PositiveFloat = Field(800.0, description="no flame below it (no airflow)")
    min_steady_fuel_kg_s: PositiveFloat = Field(
        0.02, description="floor of G_ss in the fuel ratio (f2 says nothing near standstill)"
    )
    drag_decel_rpm_s: PositiveFloat = Field(
        2000.0, description="unfired deceleration at drag_reference_rpm (compressor drag)"
    )
    drag_reference_rpm: PositiveFloat = Field(10650.0)
    friction_decel_rpm_s: PositiveFloat = Field(
        60.0, description="bearing and accessory-gearbox friction (ends the run-down)"
    )
    idle_rpm: PositiveFloat = Field(6000.0, description="eq. 7 holds from here up (eta = 1)")
    efficiency_zero_rpm: PositiveFloat = Field(
        1000.0, description="below it the fired turbine adds nothing to the spool (eta = 0)"
    )
    starter_accel_rpm_s: PositiveFloat = Field(
        300.0, description="starter torque at standstill, as acceleration of the spool"
    )
    starter_max_rpm: PositiveFloat = Field(
        6000.0, description="physical speed at which the starter's torque has fallen to 0"
    )
    light_off_min_rpm: PositiveFloat = Field(1500.0, description="light-off window, lower")
    light_off_max_rpm: PositiveFloat = Field(4000.0, description="light-off window, upper")
    light_off_fuel_kg_s: PositiveFloat = Field(
        0.03, description="least fuel flow the igniter lights (corrected)"
    )
    egt_rise_c: RisingTableParams = Field(
        RisingTableParams(x=[0, 5000, 8000, 9500, 10650, 11100], y=[0, 100, 260, 350, 440, 475]),
        description="steady exhaust-gas temperature rise over ambient: corrected n_T -> K",
    )
    egt_start_rise_c: NonNegativeFloat = Field(
        330.0, description="extra exhaust heat at eta = 0 (the off-design turbine's loss)"
    )
    egt_ratio_max: PositiveFloat = Field(3.0, description="cap of the fuel ratio in T4")

    @model_validator(mode="after")
    def _check_large_signal(self) -> LargeSignalParams:
        if not self.lean_blowout_ratio <= self.combustion_zero_ratio < self.combustion_full_ratio:
            raise ValueError(
                "need lean_blowout_ratio <= combustion_zero_ratio < combustion_full_ratio"
            )
        if self.efficiency_zero_rpm >= self.idle_rpm:
            raise ValueError("efficiency_zero_rpm must be below idle_rpm")
        if self.light_off_min_rpm >= self.light_off_max_rpm:
            raise ValueError("light_off_min_rpm must be below light_off_max_rpm")
        return self


class GasGeneratorParams(StrictModel):
    """Gas regulator, fuel line and gas-generator rotor, with their static characteristics."""

    t_di_s: PositiveFloat = Field(description="gas regulator time constant T_DI")
    t_gf_s: PositiveFloat = Field(description="fuel flow time constant T_GF")
    t_nt_s: PositiveFloat = Field(description="gas-generator rotor time constant T_NT")
    a_di_max_deg: PositiveFloat = Field(description="full stroke of the gas regulator")
    f1_fuel_flow: RisingTableParams = Field(description="f1: A_DI [deg] -> G_FS [kg/s]")
    f2_gas_generator_speed: RisingTableParams = Field(
        description="f2: corrected G_F [kg/s] -> corrected n_TS [rpm]"
    )
    f3_available_power: RisingTableParams = Field(
        description="f3: corrected n_T [rpm] -> corrected N_E [kW]"
    )
    large_signal: LargeSignalParams = Field(
        LargeSignalParams(), description="combustion, run-down and start-up (beyond eq. 7)"
    )


class FreeTurbineParams(StrictModel):
    """Free power turbine rotor of eq. 7."""

    inertia_kg_m2: PositiveFloat = Field(description="free turbine rotor inertia (own part)")
    k_n: NonNegativeFloat = Field(0.0, description="K_N, gain of the imbalance-rate term")
    t_n_s: PositiveFloat = Field(0.5, description="T_N, lag of the imbalance-rate term")
    n_floor_rpm: PositiveFloat = Field(
        300.0, description="speed below which the turbine torque stops growing (stall)"
    )
    power_knee_rpm: PositiveFloat = Field(
        7500.0, description="above this speed the turbine's power starts to fall off"
    )
    runaway_rpm: PositiveFloat = Field(13000.0, description="speed at which it delivers none")

    @model_validator(mode="after")
    def _check_overspeed(self) -> FreeTurbineParams:
        if self.runaway_rpm <= self.power_knee_rpm:
            raise ValueError("runaway_rpm must be above power_knee_rpm")
        return self


class FieldUnitParams(StrictModel):
    """Free turbine of eq. 8: compressor load folded into n_FRZ = f4(N_E)."""

    f4_speed: RisingTableParams = Field(description="f4: corrected N_E [kW] -> n_FRZ [rpm]")
    t_nfr_s_per_rpm: PositiveFloat = Field(description="T_NFR of eq. 8 (time constant/rpm)")
    inertia_kg_m2: PositiveFloat = Field(description="rotor inertia, to report implied load")
    n_floor_rpm: PositiveFloat = 300.0


class GasTurbineParams(StrictModel):
    """The engine: ``model: bench`` uses eq. 7, ``model: field`` uses eq. 8."""

    model: Literal["bench", "field"] = "bench"
    gas_generator: GasGeneratorParams
    free_turbine: FreeTurbineParams | None = None
    field_unit: FieldUnitParams | None = None
