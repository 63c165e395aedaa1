"""Synchronous generator with star-connected load resistors (paper §2.1.3, eq. 5-6).

The reducer brings the free turbine to at most 3,000 rpm at one pole pair. The phase
EMF is ``emf_v_per_rpm`` * flux_rel * n_G; the phase current through the synchronous
reactance X_S = 2*pi*f*L_S and the load R_L = R_section/sections is
I = E/sqrt((R_L + R_S)^2 + X_S^2). Load power is 3*I^2*R_L, i.e. 3*U_ph^2/R_L with U_ph
the phase voltage (eq. 5 prints sqrt(3)*U^2/R_L; we keep the physically consistent factor
for a star of phase resistors). Torque M = 60*N/(2*pi*n) (eq. 6) on the generator shaft,
referred to the free turbine through the reducer.

The bench's instrumentation (our reading; the paper names the scheme only):

* Phases: the load is a balanced star, so the three phase voltages and currents are
  equal; the profile gives each phase its own transducer channel reading the same
  quantity (each with its own noise), as a bench's VTs and CTs would.
* Reactive power: a purely resistive star takes no reactive power, so a var transducer
  at the generator terminals reads Q = 0 and the power factor there is 1. The machine's
  own synchronous reactance consumes 3*I^2*X_S inside the machine (the EMF leads the
  terminal voltage by the load angle); that is a computed quantity
  (``machine_reactive_kvar``), not a terminal reading.
* Breaker: a generator circuit breaker between the stator and the resistor star,
  closed or opened by a setting command (``breaker_closed``). Open, no current flows:
  the torque is the friction alone, the field stays excited (open-circuit voltage on
  the stator side of the breaker, which the bench's VTs there read).
* Resistor sections: how many parallel sections are switched in (a setting command).
* Temperatures: the stator winding (its copper loss 3*I^2*R_S) and the resistor bank (the
  whole electrical power 3*I^2*R_L) are :class:`~hilgw.plant.loads.thermal_params.ThermalNodeParams`
  nodes; the reducer's oil and bearing nodes are the electric machines' shared ones.
  The bank is one lumped node for every section (the sections share one cooling-air
  stream): a simplification that reads the bank's hottest-spot thermocouples as one.

Power balance on the free-turbine shaft (steady): P_shaft = 3*I^2*R_L + 3*I^2*R_S +
(1 - eta_R)*P_em + P_friction; nothing goes back to a network.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

from hilgw.plant.loads.base import RPM_TO_RAD_S
from hilgw.plant.loads.electric import MACHINE_STATE_COUNT, MACHINE_STATE_NAMES, ElectricMachine
from hilgw.plant.loads.synchronous_generator_params import (
    SynchronousGeneratorCommands,
    SynchronousGeneratorParams,
)

SQRT3 = math.sqrt(3.0)


@dataclass(slots=True, frozen=True)
class StatorPoint:
    """The stator's electrical quantities at one flux and speed."""

    generator_speed_rpm: float
    frequency_hz: float
    emf_v: float
    current_a: float
    load_resistance_ohm: float
    reactance_ohm: float


class SynchronousGenerator(
    ElectricMachine[SynchronousGeneratorParams, SynchronousGeneratorCommands, None]
):
    """States: exciter voltage, relative flux, reducer oil and bearing, stator winding and
    resistor bank temperatures."""

    state_names: ClassVar[tuple[str, ...]] = (
        *MACHINE_STATE_NAMES,
        "stator_winding_c",
        "resistor_c",
    )
    command_names: ClassVar[tuple[str, ...]] = (
        "excitation_control_v",
        "sections_connected",
        "breaker_closed",
    )
    #: held in every loading mode: the generator breaker and the resistor sections in circuit
    setting_commands: ClassVar[tuple[tuple[str, str], ...]] = (
        ("breaker_close_cmd", "breaker_closed"),
        ("resistor_sections_cmd", "sections_connected"),
    )

    def __init__(self, params: SynchronousGeneratorParams) -> None:
        super().__init__(params)
        self.faults = None
        self.commands = SynchronousGeneratorCommands(
            sections_connected=params.sections_at_start,
            breaker_closed=params.breaker_closed_at_start,
        )
        self.winding = params.stator_winding
        self.resistors = params.resistor_bank
        # evaluate() runs on every solver step: its constants, folded once
        ratio = params.reducer.ratio
        self._emf_per_fr_rpm = params.emf_v_per_rpm / ratio
        self._reactance_per_fr_rpm = (
            2.0 * math.pi * params.pole_pairs / 60.0 * params.synchronous_inductance_h / ratio
        )
        self._r_s = params.stator_resistance_ohm
        self._torque_per_w_rpm = 1.0 / (RPM_TO_RAD_S * params.reducer.efficiency)
        self._sections_total = params.sections_total
        self._section_resistance_ohm = params.section_resistance_ohm
        # the thermal nodes' heat balances with their parameters folded (the same
        # arithmetic as ThermalNodeParams.rate_c_per_s)
        self._winding_node = self.winding.node()
        self._resistors_node = self.resistors.node()

    def initial_state(self) -> list[float]:
        return [*super().initial_state(), self.winding.coolant_c, self.resistors.coolant_c]

    def load_resistance_ohm(self) -> float:
        """Per-phase load resistance (infinite with the breaker or every section open)."""
        # min(max(sections, 0), total) written out with the builtins' results, the
        # parameters folded: evaluate() calls this on every solver step
        cmd = self.commands
        if not cmd.breaker_closed:
            return math.inf
        sections = cmd.sections_connected
        if sections < 0:
            sections = 0
        total = self._sections_total
        if total < sections:
            sections = total
        return self._section_resistance_ohm / sections if sections else math.inf

    def stator(self, flux_rel: float, n_fr_rpm: float) -> StatorPoint:
        """Speed, frequency, EMF and current at ``flux_rel`` and ``n_fr_rpm``."""
        p = self.params
        n_g = self.generator_speed_rpm(n_fr_rpm)
        freq = n_g * p.pole_pairs / 60.0
        emf = p.emf_v_per_rpm * flux_rel * n_g
        x_s = 2.0 * math.pi * freq * p.synchronous_inductance_h
        r_load = self.load_resistance_ohm()
        current = 0.0 if math.isinf(r_load) else emf / math.hypot(r_load + self._r_s, x_s)
        return StatorPoint(n_g, freq, emf, current, r_load, x_s)

    def electromagnetic_torque_nm(self, flux_rel: float, n_fr_rpm: float) -> float:
        r_load = self.load_resistance_ohm()
        if n_fr_rpm <= 0.0 or math.isinf(r_load):
            return 0.0
        current = self.stator(flux_rel, n_fr_rpm).current_a
        power_w = 3.0 * current**2 * (r_load + self._r_s)
        return power_w * self._torque_per_w_rpm / n_fr_rpm

    def evaluate(self, x: list[float], i: int, n_fr_rpm: float, dx: list[float]) -> float:
        self.excitation.evaluate(x, i, self.commands.excitation_control_v, dx)
        r_load = self.load_resistance_ohm()
        copper_w = 0.0
        load_w = 0.0
        electromagnetic = 0.0
        if n_fr_rpm > 0.0 and r_load != math.inf:
            emf = self._emf_per_fr_rpm * x[i + 1] * n_fr_rpm
            x_s = self._reactance_per_fr_rpm * n_fr_rpm
            r_total = r_load + self._r_s
            squared = 3.0 * emf * emf / (r_total * r_total + x_s * x_s)  # 3*I^2
            copper_w = squared * self._r_s
            load_w = squared * r_load
            electromagnetic = (copper_w + load_w) * self._torque_per_w_rpm / n_fr_rpm
        friction = self.reducer_rates(x, i, electromagnetic, n_fr_rpm, dx)
        k = i + MACHINE_STATE_COUNT
        dx[k] = self._winding_node.rate_c_per_s(x[k], copper_w)
        dx[k + 1] = self._resistors_node.rate_c_per_s(x[k + 1], load_w)
        return electromagnetic + friction

    def prepare_steady_load(self) -> None:
        self.commands.breaker_closed = True
        if math.isinf(self.load_resistance_ohm()):
            self.commands.sections_connected = self.params.sections_total

    def steady_state(self, n_fr_rpm: float, torque_nm: float) -> list[float]:
        machine = super().steady_state(n_fr_rpm, torque_nm)
        if n_fr_rpm <= 0.0:
            return [*machine, self.winding.coolant_c, self.resistors.coolant_c]
        pt = self.stator(machine[1], n_fr_rpm)
        squared = 3.0 * pt.current_a**2
        return [
            *machine,
            self.winding.steady_c(squared * self._r_s),
            self.resistors.steady_c(squared * pt.load_resistance_ohm),
        ]

    def measurements(self, x: list[float], i: int, n_fr_rpm: float) -> dict[str, float]:
        pt = self.stator(x[i + 1], n_fr_rpm)
        current = pt.current_a
        closed = not math.isinf(pt.load_resistance_ohm)
        # closed: the terminal voltage across the star; open: the stator's EMF (no current)
        u_ph = current * pt.load_resistance_ohm if closed else pt.emf_v
        power_kw = 3.0 * current * current * pt.load_resistance_ohm / 1000.0 if closed else 0.0
        k = i + MACHINE_STATE_COUNT
        return {
            **self.machine_measurements(x, i, n_fr_rpm),
            "frequency_hz": pt.frequency_hz,
            "phase_voltage_v": u_ph,
            "line_voltage_v": SQRT3 * u_ph,
            "phase_current_a": current,
            "electrical_power_kw": power_kw,
            "reactive_power_kvar": 0.0,  # a resistive star at the terminals (see above)
            "power_factor": 1.0 if current > 0.0 else 0.0,
            "machine_reactive_kvar": 3.0 * current * current * pt.reactance_ohm / 1000.0,
            "stator_copper_loss_kw": 3.0 * current * current * self._r_s / 1000.0,
            "stator_winding_c": x[k],
            "resistor_c": x[k + 1],
            "breaker_closed": 1.0 if self.commands.breaker_closed else 0.0,
            "sections_connected": float(self.commands.sections_connected),
        }
