"""Parameters, commands and fault switches of the DC generator + inverter bench (Fig. 2).

Kept apart from the equations,
:mod:`hilgw.plant.loads.dc_inverter`, which the optional compiled build
(``HILGW_MYPYC=1 pip install .``) compiles with mypyc: pydantic models and dataclasses on
interpreted bases do not compile, so this module stays Python in every build.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

from pydantic import Field

from hilgw.plant.loads.dc_generator_params import DcMachineFaults, DcMachineParams
from hilgw.plant.loads.electric_params import ExcitationCommands
from hilgw.plant.loads.thermal_params import ThermalNodeParams
from hilgw.schema import PositiveFloat

#: the armature winding and its core of a 15 MW machine (C = 3 MJ/K) with forced air
#: (G = 5 kW/K): its 500 kW at the 5,000 A rating rise 100 K, inside class F (105 K
#: over 40 degC air); time constant 10 min
DEFAULT_WINDING = ThermalNodeParams(
    heat_capacity_j_per_k=3.0e6, conductance_w_per_k=5000.0, coolant_c=40.0
)

if TYPE_CHECKING:  # the equations' module imports this one
    from hilgw.plant.loads.dc_inverter import DcInverter


class DcInverterParams(DcMachineParams):
    """The DC generator and its regenerating converter (Fig. 2)."""

    kind: Literal["dc_generator_inverter"] = "dc_generator_inverter"
    rated_current_a: PositiveFloat = Field(5000.0, description="the machine's rated I_a")
    max_current_a: PositiveFloat = Field(
        7500.0, description="the converter's short-time current limit"
    )
    current_time_constant_s: PositiveFloat = Field(
        0.03, description="T_I: the current loop and the armature circuit, lumped"
    )
    converter_efficiency: float = Field(
        0.975, gt=0.0, le=1.0, description="eta_c: switches, filter, network transformer"
    )
    network_voltage_v: PositiveFloat = Field(6000.0, description="U_N, line to line")
    network_power_factor: float = Field(
        0.98, gt=0.0, le=1.0, description="cos(phi) of the converter's network side"
    )
    winding: ThermalNodeParams = Field(
        DEFAULT_WINDING, description="the armature winding, heated by I^2*R_a"
    )

    def build(self) -> DcInverter:
        from hilgw.plant.loads.dc_inverter import DcInverter

        return DcInverter(self)


@dataclass(slots=True)
class DcInverterCommands(ExcitationCommands):
    """The exciter's control voltage (held at rated flux), the converter's current
    reference and its enable (with the network breaker)."""

    current_reference_a: float = 0.0
    inverter_enabled: bool = True


@dataclass(slots=True)
class DcInverterFaults(DcMachineFaults):
    """... and the armature winding's ventilation."""

    winding_cooling_lost: bool = False
