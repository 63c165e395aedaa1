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

from pydantic import Field, model_validator

from hilgw.plant.loads.base import RPM_TO_RAD_S
from hilgw.plant.loads.electric import (
    ElectricMachine,
    ElectricMachineParams,
    ExcitationCommands,
    ReducerParams,
)
from hilgw.schema import NonNegativeFloat, PositiveFloat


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

    @model_validator(mode="after")
    def _check_sections(self) -> SynchronousGeneratorParams:
        if self.sections_at_start > self.sections_total:
            raise ValueError("sections_at_start exceeds sections_total")
        return self

    def build(self) -> SynchronousGenerator:
        return SynchronousGenerator(self)


@dataclass(slots=True)
class SynchronousGeneratorCommands(ExcitationCommands):
    """Excitation control voltage and how many parallel resistor sections are switched in."""

    sections_connected: int = 0


class SynchronousGenerator(ElectricMachine):
    """States: exciter voltage and relative flux."""

    command_names = ("excitation_control_v", "sections_connected")
    params: SynchronousGeneratorParams
    commands: SynchronousGeneratorCommands

    def __init__(self, params: SynchronousGeneratorParams) -> None:
        super().__init__(params)
        self.commands = SynchronousGeneratorCommands(sections_connected=params.sections_at_start)

    def load_resistance_ohm(self) -> float:
        """Per-phase load resistance (infinite with every section open)."""
        sections = min(max(self.commands.sections_connected, 0), self.params.sections_total)
        return self.params.section_resistance_ohm / sections if sections else math.inf

    def _phase(self, flux_rel: float, n_fr_rpm: float) -> tuple[float, float, float, float]:
        """(generator rpm, frequency Hz, phase EMF V, phase current A)."""
        p = self.params
        n_g = self.generator_speed_rpm(n_fr_rpm)
        freq = n_g * p.pole_pairs / 60.0
        emf = p.emf_v_per_rpm * flux_rel * n_g
        r_load = self.load_resistance_ohm()
        if math.isinf(r_load):
            return n_g, freq, emf, 0.0
        x_s = 2.0 * math.pi * freq * p.synchronous_inductance_h
        current = emf / math.hypot(r_load + p.stator_resistance_ohm, x_s)
        return n_g, freq, emf, current

    def electromagnetic_torque_nm(self, flux_rel: float, n_fr_rpm: float) -> float:
        p = self.params
        r_load = self.load_resistance_ohm()
        if n_fr_rpm <= 0.0 or math.isinf(r_load):
            return 0.0
        _, _, _, current = self._phase(flux_rel, n_fr_rpm)
        power_w = 3.0 * current**2 * (r_load + p.stator_resistance_ohm)
        return power_w / (n_fr_rpm * RPM_TO_RAD_S * p.reducer.efficiency)

    def prepare_steady_load(self) -> None:
        if math.isinf(self.load_resistance_ohm()):
            self.commands.sections_connected = self.params.sections_total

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
