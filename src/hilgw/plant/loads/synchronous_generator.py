"""Synchronous generator with star-connected load resistors (paper §2.1.3, eq. 5-6).

The reducer brings the free turbine to at most 3,000 rpm at one pole pair. The phase
EMF is ``emf_v_per_rpm`` * flux_rel * n_G; the phase current through the synchronous
reactance X_S = 2*pi*f*L_S and the load R_L = R_section/sections is
I = E/sqrt((R_L + R_S)^2 + X_S^2). Load power is 3*I^2*R_L, i.e. 3*U_ph^2/R_L with U_ph
the phase voltage (eq. 5 prints sqrt(3)*U^2/R_L; we keep the physically consistent factor
for a star of phase resistors). Torque M = 60*N/(2*pi*n) (eq. 6) on the generator shaft,
referred to the free turbine through the reducer.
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


class SynchronousGeneratorParams(StrictModel):
    """A 2-pole synchronous generator of about 15 MW with a switched resistor star."""

    kind: Literal["synchronous_generator"] = "synchronous_generator"
    reducer: ReducerParams = ReducerParams(ratio=6500.0 / 3000.0)
    pole_pairs: int = Field(1, ge=1, le=8)
    generator_inertia_kg_m2: PositiveFloat = 250.0
    emf_v_per_rpm: PositiveFloat = Field(2.2, description="phase EMF per rpm at rated flux")
    stator_resistance_ohm: PositiveFloat = 0.005
    synchronous_inductance_h: NonNegativeFloat = 0.0005
    section_resistance_ohm: PositiveFloat = Field(3.0, description="one resistor section")
    sections_total: int = Field(12, ge=1)
    sections_at_start: int = Field(12, ge=0)
    friction_nm: NonNegativeFloat = 60.0
    friction_smoothing_rpm: PositiveFloat = 5.0
    excitation: ExcitationParams = ExcitationParams()


@dataclass(slots=True)
class SynchronousGeneratorCommands:
    """Excitation control voltage and how many parallel resistor sections are switched in."""

    excitation_control_v: float = 0.0
    sections_connected: int = 0


class SynchronousGenerator(LoadingDevice):
    """States: exciter voltage and relative flux."""

    state_names = Excitation.state_names
    command_names = ("excitation_control_v", "sections_connected")

    def __init__(self, params: SynchronousGeneratorParams) -> None:
        if params.sections_at_start > params.sections_total:
            raise OperatingPointError("sections_at_start exceeds sections_total")
        self.params = params
        self.excitation = Excitation(params.excitation)
        self.commands = SynchronousGeneratorCommands(sections_connected=params.sections_at_start)

    @property
    def inertia_kg_m2(self) -> float:
        return self.params.generator_inertia_kg_m2 / self.params.reducer.ratio**2

    @property
    def min_time_constant_s(self) -> float:
        return self.excitation.min_time_constant_s

    def initial_state(self) -> list[float]:
        return [0.0, 0.0]

    def load_resistance_ohm(self) -> float:
        """Per-phase load resistance (infinite with every section open)."""
        sections = min(max(self.commands.sections_connected, 0), self.params.sections_total)
        return self.params.section_resistance_ohm / sections if sections else math.inf

    def _phase(self, flux_rel: float, n_fr_rpm: float) -> tuple[float, float, float, float]:
        """(generator rpm, frequency Hz, phase EMF V, phase current A)."""
        p = self.params
        n_g = n_fr_rpm / p.reducer.ratio
        freq = n_g * p.pole_pairs / 60.0
        emf = p.emf_v_per_rpm * flux_rel * n_g
        r_load = self.load_resistance_ohm()
        if math.isinf(r_load):
            return n_g, freq, emf, 0.0
        x_s = 2.0 * math.pi * freq * p.synchronous_inductance_h
        current = emf / math.hypot(r_load + p.stator_resistance_ohm, x_s)
        return n_g, freq, emf, current

    def _shaft_torque_nm(self, flux_rel: float, n_fr_rpm: float) -> float:
        p = self.params
        friction = coulomb_friction_nm(p.friction_nm, n_fr_rpm, p.friction_smoothing_rpm)
        if n_fr_rpm <= 0.0:
            return friction
        _, _, _, current = self._phase(flux_rel, n_fr_rpm)
        r_load = self.load_resistance_ohm()
        power_w = (
            0.0 if math.isinf(r_load) else 3.0 * current**2 * (r_load + p.stator_resistance_ohm)
        )
        return power_w / (n_fr_rpm * RPM_TO_RAD_S * p.reducer.efficiency) + friction

    def evaluate(self, x: list[float], i: int, n_fr_rpm: float, dx: list[float]) -> float:
        self.excitation.evaluate(x, i, self.commands.excitation_control_v, dx)
        return self._shaft_torque_nm(x[i + 1], n_fr_rpm)

    def clamp(self, x: list[float], i: int) -> None:
        self.excitation.clamp(x, i)

    def measurements(self, x: list[float], i: int, n_fr_rpm: float) -> dict[str, float]:
        n_g, freq, _, current = self._phase(x[i + 1], n_fr_rpm)
        r_load = self.load_resistance_ohm()
        u_ph = 0.0 if math.isinf(r_load) else current * r_load
        return {
            "generator_speed_rpm": n_g,
            "frequency_hz": freq,
            "excitation_voltage_v": x[i],
            "flux_rel": x[i + 1],
            "phase_voltage_v": u_ph,
            "phase_current_a": current,
            "electrical_power_kw": 3.0 * u_ph * current / 1000.0,
            "sections_connected": float(self.commands.sections_connected),
        }

    def steady_state(self, n_fr_rpm: float, torque_nm: float) -> list[float]:
        p = self.params
        if n_fr_rpm <= 0.0:
            if torque_nm > 0.0:
                raise OperatingPointError("a generator absorbs no torque at standstill")
            self.commands.excitation_control_v = 0.0
            return self.initial_state()
        if math.isinf(self.load_resistance_ohm()):
            self.commands.sections_connected = p.sections_total
        # torque is proportional to flux^2 at a fixed speed and load: solve on a unit flux
        unit = self._shaft_torque_nm(1.0, n_fr_rpm)
        friction = coulomb_friction_nm(p.friction_nm, n_fr_rpm, p.friction_smoothing_rpm)
        if torque_nm < friction:
            raise OperatingPointError("torque below the generator's friction")
        flux = math.sqrt((torque_nm - friction) / (unit - friction))
        control_v, exciter_v, flux = self.excitation.steady_for_flux(flux)
        self.commands.excitation_control_v = control_v
        return [exciter_v, flux]
