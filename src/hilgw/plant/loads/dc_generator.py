"""DC generator with a load resistor behind a speed reducer (paper §2.1.1, eq. 1-4).

I_G = U_G/R_L (1), E_G = 2*pi*n_G*C*Phi/60 (3), U_GE = K_TE*U_EC (4). For eq. 2 we use
the generator convention U_G = E_G - R_S*I_G, so I_G = E_G/(R_L + R_S); the printed
"+ R_S*I_G" would give I_G = E_G/(R_L - R_S), which diverges as R_S approaches R_L.
E_G is parameterised as ``emf_v_per_rpm`` * flux_rel * n_G (C*Phi folded into one constant).
The torque on the free-turbine shaft is E_G*I_G/(w_FR*eta) plus friction.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from pydantic import Field

from hilgw.errors import OperatingPointError
from hilgw.plant.loads.base import RPM_TO_RAD_S, LoadingDevice, coulomb_friction_nm
from hilgw.plant.loads.electric import Excitation, ExcitationParams, ReducerParams
from hilgw.plant.params import NonNegativeFloat, PositiveFloat, StrictModel


class DcGeneratorParams(StrictModel):
    """A DC generator of about 15 MW at 1,000 rpm with its load resistor."""

    kind: Literal["dc_generator"] = "dc_generator"
    reducer: ReducerParams = ReducerParams(ratio=6.5)
    generator_inertia_kg_m2: PositiveFloat = 800.0
    emf_v_per_rpm: PositiveFloat = Field(3.0, description="E_G per generator rpm at rated flux")
    armature_resistance_ohm: PositiveFloat = 0.02
    load_resistance_ohm: PositiveFloat = Field(0.6, description="R_L at start")
    friction_nm: NonNegativeFloat = 60.0
    friction_smoothing_rpm: PositiveFloat = 5.0
    excitation: ExcitationParams = ExcitationParams()


@dataclass(slots=True)
class DcGeneratorCommands:
    """Excitation control voltage and the load resistance (switched resistor bank)."""

    excitation_control_v: float = 0.0
    load_resistance_ohm: float = 0.6


class DcGenerator(LoadingDevice):
    """States: exciter voltage and relative flux."""

    state_names = Excitation.state_names
    command_names = ("excitation_control_v", "load_resistance_ohm")

    def __init__(self, params: DcGeneratorParams) -> None:
        self.params = params
        self.excitation = Excitation(params.excitation)
        self.commands = DcGeneratorCommands(load_resistance_ohm=params.load_resistance_ohm)

    @property
    def inertia_kg_m2(self) -> float:
        return self.params.generator_inertia_kg_m2 / self.params.reducer.ratio**2

    @property
    def min_time_constant_s(self) -> float:
        return self.excitation.min_time_constant_s

    def initial_state(self) -> list[float]:
        return [0.0, 0.0]

    def _armature(self, flux_rel: float, n_fr_rpm: float) -> tuple[float, float, float]:
        """(generator rpm, EMF V, armature current A)."""
        p = self.params
        n_g = n_fr_rpm / p.reducer.ratio
        emf = p.emf_v_per_rpm * flux_rel * n_g
        current = emf / (self.commands.load_resistance_ohm + p.armature_resistance_ohm)
        return n_g, emf, current

    def _shaft_torque_nm(self, flux_rel: float, n_fr_rpm: float) -> float:
        p = self.params
        _, _, current = self._armature(flux_rel, n_fr_rpm)
        # E*I/w_G with E = k*flux*n_G: the generator torque is k*flux*I*30/pi
        generator_torque = p.emf_v_per_rpm * flux_rel * current / RPM_TO_RAD_S
        shaft = generator_torque / (p.reducer.ratio * p.reducer.efficiency)
        return shaft + coulomb_friction_nm(p.friction_nm, n_fr_rpm, p.friction_smoothing_rpm)

    def evaluate(self, x: list[float], i: int, n_fr_rpm: float, dx: list[float]) -> float:
        self.excitation.evaluate(x, i, self.commands.excitation_control_v, dx)
        return self._shaft_torque_nm(x[i + 1], n_fr_rpm)

    def clamp(self, x: list[float], i: int) -> None:
        self.excitation.clamp(x, i)

    def measurements(self, x: list[float], i: int, n_fr_rpm: float) -> dict[str, float]:
        n_g, emf, current = self._armature(x[i + 1], n_fr_rpm)
        u_g = emf - self.params.armature_resistance_ohm * current
        return {
            "generator_speed_rpm": n_g,
            "excitation_voltage_v": x[i],
            "flux_rel": x[i + 1],
            "armature_voltage_v": u_g,
            "armature_current_a": current,
            "electrical_power_kw": u_g * current / 1000.0,
            "load_resistance_ohm": self.commands.load_resistance_ohm,
        }

    def steady_state(self, n_fr_rpm: float, torque_nm: float) -> list[float]:
        p = self.params
        if n_fr_rpm <= 0.0:
            if torque_nm > 0.0:
                raise OperatingPointError("a generator absorbs no torque at standstill")
            self.commands.excitation_control_v = 0.0
            return self.initial_state()
        friction = coulomb_friction_nm(p.friction_nm, n_fr_rpm, p.friction_smoothing_rpm)
        power_em_w = (torque_nm - friction) * n_fr_rpm * RPM_TO_RAD_S * p.reducer.efficiency
        if power_em_w < 0.0:
            raise OperatingPointError("torque below the generator's friction")
        resistance = self.commands.load_resistance_ohm + p.armature_resistance_ohm
        emf = math.sqrt(power_em_w * resistance)
        flux = emf / (p.emf_v_per_rpm * n_fr_rpm / p.reducer.ratio)
        control_v, exciter_v, flux = self.excitation.steady_for_flux(flux)
        self.commands.excitation_control_v = control_v
        return [exciter_v, flux]
