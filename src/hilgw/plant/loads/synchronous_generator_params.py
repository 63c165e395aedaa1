"""Parameters and commands of the synchronous generator bench (Fig. 3).

Kept apart from the equations,
:mod:`hilgw.plant.loads.synchronous_generator`, which the optional compiled build
(``HILGW_MYPYC=1 pip install .``) compiles with mypyc: pydantic models and dataclasses on
interpreted bases do not compile, so this module stays Python in every build.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

from pydantic import Field, model_validator

from hilgw.plant.loads.electric_params import (
    ElectricMachineParams,
    ExcitationCommands,
    ReducerParams,
)
from hilgw.plant.loads.thermal_params import ThermalNodeParams
from hilgw.schema import NonNegativeFloat, PositiveFloat

#: the stator winding of a ~16 MVA air-cooled generator: ~5 t of copper and insulation
#: (C ~ 2 MJ/K) cooled to 40 degC air, a 60 K rise at its 1,500 A rated current
#: (34 kW, G = 560 W/K): an hour's time constant
DEFAULT_STATOR_WINDING = ThermalNodeParams(
    heat_capacity_j_per_k=2.0e6, conductance_w_per_k=560.0, coolant_c=40.0
)

#: a 16 MW forced-air grid resistor bank: ~10 t of stainless grids (C ~ 5 MJ/K), a 375 K
#: element rise at 16 MW (G = 42.7 kW/K) above 25 degC air: a two-minute time constant
DEFAULT_RESISTOR_BANK = ThermalNodeParams(
    heat_capacity_j_per_k=5.0e6, conductance_w_per_k=42700.0, coolant_c=25.0
)

if TYPE_CHECKING:  # the equations' module imports this one
    from hilgw.plant.loads.synchronous_generator import SynchronousGenerator


class SynchronousGeneratorParams(ElectricMachineParams):
    """A 2-pole synchronous generator of about 15 MW with a switched resistor star."""

    kind: Literal["synchronous_generator"] = "synchronous_generator"
    reducer: ReducerParams = ReducerParams(ratio=6500.0 / 3000.0)
    generator_inertia_kg_m2: PositiveFloat = 250.0
    emf_v_per_rpm: PositiveFloat = Field(2.2, description="phase EMF per rpm at rated flux")
    pole_pairs: int = Field(1, ge=1, le=8)
    stator_resistance_ohm: PositiveFloat = 0.005
    synchronous_inductance_h: NonNegativeFloat = 0.0005
    section_resistance_ohm: PositiveFloat = Field(30.0, description="one resistor section")
    sections_total: int = Field(12, ge=1)
    sections_at_start: int = Field(12, ge=0)
    breaker_closed_at_start: bool = Field(True, description="generator breaker closed")
    stator_winding: ThermalNodeParams = Field(
        DEFAULT_STATOR_WINDING, description="stator winding, heated by 3*I^2*R_S"
    )
    resistor_bank: ThermalNodeParams = Field(
        DEFAULT_RESISTOR_BANK, description="load resistors, heated by 3*I^2*R_L"
    )

    @model_validator(mode="after")
    def _check_sections(self) -> SynchronousGeneratorParams:
        if self.sections_at_start > self.sections_total:
            raise ValueError("sections_at_start exceeds sections_total")
        return self

    def build(self) -> SynchronousGenerator:
        from hilgw.plant.loads.synchronous_generator import SynchronousGenerator

        return SynchronousGenerator(self)


@dataclass(slots=True)
class SynchronousGeneratorCommands(ExcitationCommands):
    """Excitation control voltage, the resistor sections switched in and the breaker."""

    sections_connected: int = 0
    breaker_closed: bool = True
