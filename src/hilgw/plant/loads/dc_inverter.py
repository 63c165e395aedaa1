"""DC generator feeding the supply network through an inverter (paper §2.1.2, Fig. 2).

The regenerative version of Fig. 1: the armature feeds a controlled converter that
returns the power to the three-phase industrial network instead of burning it in a
resistor. What a controller sees is a current-controlled converter:

* The exciter holds the rated flux (its command is the one that gives flux 1.0, set
  when the device is built; the field's lag of eq. 4 and §2.1.1 stays), so the machine's
  torque constant is fixed and the torque follows the armature current,
  M_G = k*Phi*I_a*30/pi (eq. 3's E_G*I_a/w_G), referred to the free turbine through the
  reducer as for the load-resistor bench.
* The converter's current loop and the armature circuit make the armature current follow
  the converter's current reference with a first-order lag T_I (tens of ms; the paper
  gives no figure: we lump the loop's bandwidth and the armature's L/R into one lag).
  The converter can only take current out of the armature (a regenerating bridge), at
  most ``max_current_a`` (its short-time rating), and no more than the EMF drives
  through the armature resistance (U_DC >= 0: at standstill there is no current).
  Disabled (``inverter_enabled`` false: the converter blocked, its network breaker
  open), the reference is zero and the current decays with the same lag.
* Power and losses (the paper names the armature winding's mainly): the DC link gets
  U_DC*I_a with U_DC = E - R_a*I_a; the armature's I^2*R_a heats a winding thermal node;
  the converter (switches, filter, network transformer) loses (1 - eta_c) of the DC
  power; the network gets eta_c*U_DC*I_a, at the network voltage U_N a line current
  P_N/(sqrt(3)*U_N*cos(phi)); the reducer's (1 - eta_r) and the friction go to its oil
  and bearing (:mod:`hilgw.plant.loads.electric`). So the shaft power
  P_shaft = P_N + converter + armature + reducer + friction losses exactly, and the
  regenerated share P_N/P_shaft is eta_r*eta_c*(1 - R_a*I_a/E) less the friction share.

Faults (:class:`DcInverterFaults`): the winding's ventilation or the reducer's oil
cooler lost, each leaving its node the natural-convection share of its conductance.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, ClassVar

from hilgw.errors import OperatingPointError
from hilgw.plant.loads.base import RPM_TO_RAD_S
from hilgw.plant.loads.dc_generator import DcMachine
from hilgw.plant.loads.dc_inverter_params import (
    DcInverterCommands,
    DcInverterFaults,
    DcInverterParams,
)
from hilgw.plant.loads.electric import MACHINE_STATE_COUNT, MACHINE_STATE_NAMES

if TYPE_CHECKING:
    from hilgw.control.torque_loops import TorqueLoop
    from hilgw.control.torque_loops_params import TorqueLoopParams

SQRT3 = math.sqrt(3.0)

#: the armature current's and the winding temperature's states after the machine's
CURRENT = MACHINE_STATE_COUNT
WINDING = MACHINE_STATE_COUNT + 1


class DcInverter(DcMachine[DcInverterParams, DcInverterCommands, DcInverterFaults]):
    """States: exciter voltage, relative flux, reducer oil and bearing degC, armature
    current A, winding degC."""

    state_names: ClassVar[tuple[str, ...]] = (
        *MACHINE_STATE_NAMES,
        "armature_current_a",
        "winding_c",
    )
    command_names: ClassVar[tuple[str, ...]] = (
        "excitation_control_v",
        "current_reference_a",
        "inverter_enabled",
    )
    #: loading mode ``valves``: the controller sets the converter's current reference
    direct_commands: ClassVar[tuple[tuple[str, str], ...]] = (
        ("inverter_current_cmd_a", "current_reference_a"),
    )
    #: every loading mode: the converter released and its network breaker closed
    setting_commands: ClassVar[tuple[tuple[str, str], ...]] = (
        ("inverter_enable", "inverter_enabled"),
    )

    def __init__(self, params: DcInverterParams) -> None:
        super().__init__(params)
        rated_control_v, _, _ = self.excitation.steady_for_flux(1.0)
        self.commands = DcInverterCommands(excitation_control_v=rated_control_v)
        self.faults = DcInverterFaults()
        self.winding = params.winding
        # evaluate() runs on every solver step: its constants, folded once
        self._i_max = params.max_current_a
        self._t_i = params.current_time_constant_s
        self._winding_node = params.winding.node()

    @property
    def min_time_constant_s(self) -> float:
        return min(self.excitation.min_time_constant_s, self.params.current_time_constant_s)

    def initial_state(self) -> list[float]:
        return [*super().initial_state(), 0.0, self.winding.coolant_c]

    def electromagnetic_torque_nm(self, flux_rel: float, n_fr_rpm: float) -> float:
        """The torque of the rated armature current (the static mode's scale: the torque
        here follows the current, not flux and speed)."""
        return self.torque_per_flux_a * flux_rel * self.params.rated_current_a

    def current_target_a(self, reference_a: float, emf_v: float) -> float:
        """What the current loop settles to: the reference within the converter's limit
        and what the EMF can drive through R_a (U_DC >= 0); zero while disabled."""
        if not self.commands.inverter_enabled or emf_v <= 0.0:
            return 0.0
        limit = emf_v / self._r_a
        limit = limit if limit < self._i_max else self._i_max
        return 0.0 if reference_a < 0.0 else (reference_a if reference_a < limit else limit)

    def evaluate(self, x: list[float], i: int, n_fr_rpm: float, dx: list[float]) -> float:
        """The machine's rates, the current loop, the winding's heating and the torque."""
        cmd = self.commands
        self.excitation.evaluate(x, i, cmd.excitation_control_v, dx)
        flux = x[i + 1]
        current = x[i + CURRENT]
        emf = self._k_emf * flux * n_fr_rpm
        # current_target_a(), written out: this runs on every solver step
        target = 0.0
        if cmd.inverter_enabled and not emf <= 0.0:  # (its test, the same for a NaN)
            reference = cmd.current_reference_a
            limit = emf / self._r_a
            limit = limit if limit < self._i_max else self._i_max
            if not reference < 0.0:
                target = reference if reference < limit else limit
        dx[i + CURRENT] = (target - current) / self._t_i
        electromagnetic = self.torque_per_flux_a * flux * current
        faults = self.faults
        oil_cooling = self._natural if faults.oil_cooler_lost else 1.0
        friction = self.reducer_rates(x, i, electromagnetic, n_fr_rpm, dx, oil_cooling)
        cooling = self._natural if faults.winding_cooling_lost else 1.0
        heat_w = current * current * self._r_a
        dx[i + WINDING] = self._winding_node.rate_cooled_c_per_s(x[i + WINDING], heat_w, cooling)
        return electromagnetic + friction

    def clamp(self, x: list[float], i: int) -> None:
        super().clamp(x, i)
        if x[i + CURRENT] < 0.0:
            x[i + CURRENT] = 0.0

    def torque_loop(self, params: TorqueLoopParams) -> TorqueLoop:
        # imported here: the loop imports this module
        from hilgw.control.inverter_loop import InverterTorqueLoop

        return InverterTorqueLoop(params, self)

    def steady_state(self, n_fr_rpm: float, torque_nm: float) -> list[float]:
        """Rated flux, the armature current of the torque, the converter enabled."""
        p = self.params
        if n_fr_rpm <= 0.0:
            if torque_nm > 0.0:
                raise OperatingPointError("a generator absorbs no torque at standstill")
            self.commands.current_reference_a = 0.0
            return self.initial_state()
        friction = self.friction_nm(n_fr_rpm)
        if torque_nm < friction:
            raise OperatingPointError("torque below the generator's friction")
        _, exciter_v, flux = self.excitation.steady_for_flux(1.0)
        current = (torque_nm - friction) / (self.torque_per_flux_a * flux)
        emf = self._k_emf * flux * n_fr_rpm
        limit = min(p.max_current_a, emf / p.armature_resistance_ohm)
        if current > limit:
            raise OperatingPointError(
                f"{torque_nm / 1000:.2f} kN*m at {n_fr_rpm:.0f} rpm needs {current:.0f} A, "
                f"above the converter's {limit:.0f} A there"
            )
        self.commands.inverter_enabled = True
        self.commands.current_reference_a = current
        winding_c = self.winding.steady_c(current * current * p.armature_resistance_ohm)
        thermal = self.steady_thermal(n_fr_rpm, torque_nm)
        return [exciter_v, flux, *thermal, current, winding_c]

    def measurements(self, x: list[float], i: int, n_fr_rpm: float) -> dict[str, float]:
        p = self.params
        flux = x[i + 1]
        current = x[i + CURRENT]
        emf = self._k_emf * flux * n_fr_rpm
        u_dc = emf - self._r_a * current
        dc_w = u_dc * current
        network_w = p.converter_efficiency * dc_w
        electromagnetic = self.torque_per_flux_a * flux * current
        shaft_w = (electromagnetic + self.friction_nm(n_fr_rpm)) * n_fr_rpm * RPM_TO_RAD_S
        line_v_a = SQRT3 * p.network_voltage_v * p.network_power_factor
        return {
            **self.machine_measurements(x, i, n_fr_rpm, electromagnetic),
            "armature_voltage_v": u_dc,
            "armature_current_a": current,
            "current_reference_a": self.commands.current_reference_a,
            "electrical_power_kw": dc_w / 1000.0,
            "network_power_kw": network_w / 1000.0,
            "network_current_a": network_w / line_v_a,
            "converter_loss_kw": (dc_w - network_w) / 1000.0,
            "armature_loss_kw": current * current * self._r_a / 1000.0,
            "winding_c": x[i + WINDING],
            "regenerated_share": network_w / shaft_w if shaft_w > 1000.0 else 0.0,
            "inverter_enabled": float(self.commands.inverter_enabled),
        }
