"""Parameters, commands and fault switches of the DC generator benches (Figs. 1 and 2).

Kept apart from the equations,
:mod:`hilgw.plant.loads.dc_generator`, which the optional compiled build
(``HILGW_MYPYC=1 pip install .``) compiles with mypyc: pydantic models and dataclasses on
interpreted bases do not compile, so this module stays Python in every build.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

from pydantic import Field, model_validator

from hilgw.plant.faults import FaultSwitches
from hilgw.plant.loads.electric_params import (
    ElectricMachineParams,
    ExcitationCommands,
    ReducerParams,
)
from hilgw.plant.loads.thermal_params import ThermalNodeParams
from hilgw.schema import Fraction, PositiveFloat

#: a 15 MW bank of steel-grid stages with forced air: about 18 t of steel (C = 9 MJ/K)
#: and fans sized for 300 K rise at 15 MW (G = 50 kW/K): time constant 3 min
DEFAULT_RESISTOR = ThermalNodeParams(
    heat_capacity_j_per_k=9.0e6, conductance_w_per_k=50000.0, coolant_c=25.0
)

if TYPE_CHECKING:  # the equations' module imports this one
    from hilgw.plant.loads.dc_generator import DcGenerator


class DcMachineParams(ElectricMachineParams):
    """What both DC benches (Figs. 1 and 2) have: a DC generator of about 15 MW at
    1,000 rpm behind a 6.5:1 reducer, its armature, what a failed cooling leaves."""

    reducer: ReducerParams = ReducerParams(ratio=6.5)
    generator_inertia_kg_m2: PositiveFloat = 800.0
    emf_v_per_rpm: PositiveFloat = Field(3.0, description="E_G per generator rpm at rated flux")
    armature_resistance_ohm: PositiveFloat = Field(0.02, description="R_S of eq. 2 (R_a)")
    natural_cooling_share: Fraction = Field(
        0.15, description="the share of a node's conductance left when its cooling fails"
    )


class DcGeneratorParams(DcMachineParams):
    """The DC generator with its staged load resistor (Fig. 1)."""

    kind: Literal["dc_generator"] = "dc_generator"
    resistor_stage_ohm: PositiveFloat = Field(7.2, description="one stage of the bank")
    resistor_stages_total: int = Field(16, ge=1, description="stages the bank has")
    resistor_stages_at_start: int = Field(
        12, ge=0, description="stages in circuit until a controller sets them"
    )
    resistor: ThermalNodeParams = Field(
        DEFAULT_RESISTOR, description="the bank, heated by I^2*R_L, cooled by its fans"
    )

    @model_validator(mode="after")
    def _check_stages(self) -> DcGeneratorParams:
        if self.resistor_stages_at_start > self.resistor_stages_total:
            raise ValueError("resistor_stages_at_start exceeds resistor_stages_total")
        return self

    def build(self) -> DcGenerator:
        from hilgw.plant.loads.dc_generator import DcGenerator

        return DcGenerator(self)


@dataclass(slots=True)
class DcGeneratorCommands(ExcitationCommands):
    """Excitation control voltage and the resistor stages in circuit."""

    load_resistor_stages: int = 0


@dataclass(slots=True)
class DcMachineFaults(FaultSwitches):
    """Cooling failures of a DC bench (healthy by default): the reducer's oil cooler,
    which leaves the oil the natural-convection share of its conductance."""

    oil_cooler_lost: bool = False


@dataclass(slots=True)
class DcGeneratorFaults(DcMachineFaults):
    """... and the load resistor's fans."""

    resistor_fans_lost: bool = False
