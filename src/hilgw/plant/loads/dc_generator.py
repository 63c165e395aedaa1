"""DC generator with a load resistor behind a speed reducer (paper §2.1.1, eq. 1-4).

I_G = U_G/R_L (1), E_G = 2*pi*n_G*C*Phi/60 (3), U_GE = K_TE*U_EC (4). For eq. 2 we use
the generator convention U_G = E_G - R_S*I_G, so I_G = E_G/(R_L + R_S); the printed
"+ R_S*I_G" would give I_G = E_G/(R_L - R_S), which diverges as R_S approaches R_L.
E_G is parameterised as ``emf_v_per_rpm`` * flux_rel * n_G (C*Phi folded into one constant).
The torque on the free-turbine shaft is E_G*I_G/(w_FR*eta) plus friction.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from pydantic import Field

from hilgw.plant.loads.base import RPM_TO_RAD_S
from hilgw.plant.loads.electric import (
    ElectricMachine,
    ElectricMachineParams,
    ExcitationCommands,
    ReducerParams,
)
from hilgw.schema import PositiveFloat


class DcGeneratorParams(ElectricMachineParams):
    """A DC generator of about 15 MW at 1,000 rpm with its load resistor."""

    kind: Literal["dc_generator"] = "dc_generator"
    reducer: ReducerParams = ReducerParams(ratio=6.5)
    generator_inertia_kg_m2: PositiveFloat = 800.0
    emf_v_per_rpm: PositiveFloat = Field(3.0, description="E_G per generator rpm at rated flux")
    armature_resistance_ohm: PositiveFloat = 0.02
    load_resistance_ohm: PositiveFloat = Field(0.6, description="R_L at start")

    def build(self) -> DcGenerator:
        return DcGenerator(self)


@dataclass(slots=True)
class DcGeneratorCommands(ExcitationCommands):
    """Excitation control voltage and the load resistance (switched resistor bank)."""

    load_resistance_ohm: float = 0.6


class DcGenerator(ElectricMachine):
    """States: exciter voltage and relative flux."""

    command_names = ("excitation_control_v", "load_resistance_ohm")
    params: DcGeneratorParams
    commands: DcGeneratorCommands

    def __init__(self, params: DcGeneratorParams) -> None:
        super().__init__(params)
        self.commands = DcGeneratorCommands(load_resistance_ohm=params.load_resistance_ohm)

    def _armature(self, flux_rel: float, n_fr_rpm: float) -> tuple[float, float, float]:
        """(generator rpm, EMF V, armature current A)."""
        p = self.params
        n_g = self.generator_speed_rpm(n_fr_rpm)
        emf = p.emf_v_per_rpm * flux_rel * n_g
        current = emf / (self.commands.load_resistance_ohm + p.armature_resistance_ohm)
        return n_g, emf, current

    def electromagnetic_torque_nm(self, flux_rel: float, n_fr_rpm: float) -> float:
        p = self.params
        _, _, current = self._armature(flux_rel, n_fr_rpm)
        # E*I/w_G with E = k*flux*n_G: the generator torque is k*flux*I*30/pi
        generator_torque = p.emf_v_per_rpm * flux_rel * current / RPM_TO_RAD_S
        return generator_torque / (p.reducer.ratio * p.reducer.efficiency)

    def measurements(self, x: list[float], i: int, n_fr_rpm: float) -> dict[str, float]:
        _, emf, current = self._armature(x[i + 1], n_fr_rpm)
        u_g = emf - self.params.armature_resistance_ohm * current
        return {
            **self.machine_measurements(x, i, n_fr_rpm),
            "armature_voltage_v": u_g,
            "armature_current_a": current,
            "electrical_power_kw": u_g * current / 1000.0,
            "load_resistance_ohm": self.commands.load_resistance_ohm,
        }
