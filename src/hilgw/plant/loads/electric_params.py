"""Parameters and commands the electric loading machines share: exciter, reducer, machine.

Kept apart from the equations,
:mod:`hilgw.plant.loads.electric`, which the optional compiled build
(``HILGW_MYPYC=1 pip install .``) compiles with mypyc: pydantic models and dataclasses on
interpreted bases do not compile, so this module stays Python in every build.
"""

from __future__ import annotations

from dataclasses import dataclass

from pydantic import Field

from hilgw.plant.loads.base_params import DeviceParams
from hilgw.plant.loads.thermal_params import ThermalNodeParams
from hilgw.plant.params import RisingTableParams
from hilgw.schema import NonNegativeFloat, PositiveFloat, StrictModel

DEFAULT_MAGNETISATION = RisingTableParams(x=[0.0, 0.5, 1.0, 1.5, 2.0], y=[0.0, 0.55, 1.0, 1.2, 1.3])

#: the gearbox oil of a ~15 MW reducer: ~1.5 t of oil and the casing's steel (C ~ 3.6 MJ/K)
#: on an oil cooler sized for its 2 % loss at rated load (~300 kW at 40 K over the
#: 35 degC cooling water, G = 7.5 kW/K): time constant 8 min
DEFAULT_REDUCER_OIL = ThermalNodeParams(
    heat_capacity_j_per_k=3.6e6, conductance_w_per_k=7500.0, coolant_c=35.0
)

#: the bearing metal (white-metal shells, ~90 s lag as the base's bearing RTDs), cooled by
#: its oil flow: 60 N*m friction at 6,500 rpm (41 kW) lifts it ~45 K over the oil supply
DEFAULT_REDUCER_BEARING = ThermalNodeParams(
    heat_capacity_j_per_k=81000.0, conductance_w_per_k=900.0, coolant_c=35.0
)


class ExcitationParams(StrictModel):
    """Thyristor exciter and field winding."""

    exciter_gain: PositiveFloat = Field(22.0, description="K_TE, exciter volts per control volt")
    exciter_time_constant_s: PositiveFloat = Field(0.02, description="T_TE")
    rated_field_voltage_v: PositiveFloat = Field(220.0, description="U_GE giving rated flux")
    rated_field_current_a: PositiveFloat = Field(
        400.0, description="I_f at rated flux (U_GE,rated / R_f: 0.55 ohm, 88 kW field)"
    )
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
    oil: ThermalNodeParams = Field(
        DEFAULT_REDUCER_OIL, description="gearbox oil, heated by (1 - eta) * P_shaft"
    )
    bearing: ThermalNodeParams = Field(
        DEFAULT_REDUCER_BEARING, description="bearing metal, heated by the friction"
    )


class ElectricMachineParams(DeviceParams):
    """What every generator load has: reducer, rotor, EMF constant, friction, excitation."""

    reducer: ReducerParams
    generator_inertia_kg_m2: PositiveFloat
    emf_v_per_rpm: PositiveFloat = Field(description="EMF per generator rpm at rated flux")
    friction_nm: NonNegativeFloat = 60.0
    friction_smoothing_rpm: PositiveFloat = 5.0
    excitation: ExcitationParams = ExcitationParams()


@dataclass(slots=True)
class ExcitationCommands:
    """The control voltage U_EC the loading-system controller sets."""

    excitation_control_v: float = 0.0
