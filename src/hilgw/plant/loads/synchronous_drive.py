"""Synchronous machine on an electric power drive back to a 6/10 kV network (paper §2.1.4, Fig. 4).

The free turbine drives, through a speed reducer to at most 3,000 rpm at one pole pair
(as §2.1.3 has it), a synchronous machine whose stator feeds a frequency converter "of
comparable power" connected to the plant's 6 or 10 kV supply network: the regenerative
scheme. The paper only names the scheme; the readings below are ours.

* Torque: the drive is torque-controlled (field-oriented). Its current loop makes the
  air-gap torque M_ag follow the torque reference with a first-order lag T_d (tens of
  ms), limited by the drive's maximum torque and, above base speed, its maximum power
  (M <= P_max/w_G). So the controller sets the load torque directly, unlike the
  excitation control of §2.1.1-2.1.3. With the drive disabled (pulses blocked, network
  breaker open) the reference is zero and the machine carries only its friction.
* Flux: the drive holds rated flux up to 3,000 rpm, so the phase EMF is
  E = k_E * n_G and the stator current is in phase with it (the machine's excitation is
  set for unity internal power factor): I = M_ag*w_G/(3*E) = M_ag*(pi/30)/(3*k_E),
  proportional to torque at any speed. The terminal phase voltage is
  |E - (R_S + j*X_S)*I| with X_S = 2*pi*f*L_S, so the stator delivers
  P_st = 3*(E - R_S*I)*I = P_ag - 3*I^2*R_S. With the current in phase with the EMF the
  terminal voltage exceeds it by the reactance drop (6,459 V line at nominal for a
  6,000 V EMF, terminal power factor 0.93): our reading; a drive that held the terminal
  voltage instead would shift the current angle, not the power flow.
* Losses, each with its own path: the reducer (1 - eta_R) of the power it transmits
  (heats the gearbox oil, :class:`~hilgw.plant.loads.electric_params.ReducerParams`' nodes),
  bearing friction on the free-turbine shaft (heats the bearing node), the machine's iron
  and excitation losses (a brushless exciter on the shaft, so both come off the shaft;
  lumped as P_core = P_core,rated*(n_G/n_rated)^2, a braking torque proportional to
  speed that vanishes at rest), the stator copper 3*I^2*R_S (heats the winding node),
  the converter (1 - eta_C) of the power it passes (heats the converter's coolant node).
* Network side: the active front end returns P_net = eta_C * P_st at unity power factor
  of its own; the converter transformer's magnetising and the line filter draw a fixed
  reactive power Q_0 it does not compensate, so the network power factor is
  P_net/hypot(P_net, Q_0), near one at load and falling at light load, and the network
  current is hypot(P_net, Q_0)/(sqrt(3)*U_net).

Shaft power balance (the free-turbine side, steady): P_shaft = P_net + P_conv + P_cu +
P_core + P_reducer + P_friction exactly, and the regenerated share P_net/P_shaft is the
product eta_R * eta_machine * eta_C of the three stages times the share friction leaves.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

from hilgw.errors import OperatingPointError
from hilgw.plant.loads.base import RPM_TO_RAD_S, LoadingDevice, coulomb_friction_nm
from hilgw.plant.loads.synchronous_drive_params import (
    SynchronousDriveCommands,
    SynchronousDriveParams,
)

if TYPE_CHECKING:
    from hilgw.control.torque_loops import TorqueLoop
    from hilgw.control.torque_loops_params import TorqueLoopParams

SQRT3 = math.sqrt(3.0)


@dataclass(slots=True, frozen=True)
class DrivePoint:
    """The electrical quantities at one air-gap torque and speed (measurements and tests)."""

    generator_speed_rpm: float
    frequency_hz: float
    stator_current_a: float
    stator_line_voltage_v: float
    stator_power_factor: float
    airgap_power_w: float
    copper_loss_w: float
    core_loss_w: float
    stator_power_w: float
    converter_loss_w: float
    network_power_w: float
    network_current_a: float
    network_power_factor: float


class SynchronousDrive(LoadingDevice[SynchronousDriveCommands, None]):
    """States ``airgap_torque_nm, winding_c, converter_c, reducer_oil_c, reducer_bearing_c``."""

    state_names: ClassVar[tuple[str, ...]] = (
        "airgap_torque_nm",
        "winding_c",
        "converter_c",
        "reducer_oil_c",
        "reducer_bearing_c",
    )
    command_names: ClassVar[tuple[str, ...]] = ("torque_reference_knm", "drive_enabled")
    #: loading mode ``valves``: the controller sets the drive's torque reference itself
    direct_commands: ClassVar[tuple[tuple[str, str], ...]] = (
        ("drive_torque_ref_knm", "torque_reference_knm"),
    )
    #: held in every loading mode: the drive enable (pulses and network breaker)
    setting_commands: ClassVar[tuple[tuple[str, str], ...]] = (("drive_enable", "drive_enabled"),)

    def __init__(self, params: SynchronousDriveParams) -> None:
        self.params = params
        self.commands = SynchronousDriveCommands()
        self.faults = None
        p = params
        reducer = p.reducer
        self.winding = p.winding
        self.converter = p.converter
        self.oil = reducer.oil
        self.bearing = reducer.bearing
        # evaluate() runs on every solver step: its constants, folded once
        self._inv_ratio = 1.0 / reducer.ratio
        self._to_shaft = 1.0 / (reducer.ratio * reducer.efficiency)  # M_G -> M_FR
        self._reducer_loss_share = 1.0 - reducer.efficiency
        self._max_torque_nm = p.max_torque_knm * 1000.0
        self._max_power_w = p.max_power_kw * 1000.0
        self._inv_lag = 1.0 / p.torque_time_constant_s
        self._amps_per_nm = RPM_TO_RAD_S / (3.0 * p.emf_v_per_rpm)
        # P_core = c*n_G^2 -> its torque c*n_G/(pi/30)
        self._core_w_per_rpm2 = p.core_loss_kw * 1000.0 / p.rated_speed_rpm**2
        self._core_nm_per_rpm = self._core_w_per_rpm2 / RPM_TO_RAD_S
        self._three_r = 3.0 * p.stator_resistance_ohm
        self._conv_loss_share = 1.0 - p.converter_efficiency
        self._friction = p.friction_nm
        self._friction_smoothing_rpm = p.friction_smoothing_rpm
        # the thermal nodes' heat balances with their parameters folded (the same
        # arithmetic as ThermalNodeParams.rate_c_per_s)
        self._winding_node = p.winding.node()
        self._converter_node = p.converter.node()
        self._oil_node = reducer.oil.node()
        self._bearing_node = reducer.bearing.node()

    # -- the device interface --

    @property
    def inertia_kg_m2(self) -> float:
        return self.params.generator_inertia_kg_m2 / self.params.reducer.ratio**2

    @property
    def min_time_constant_s(self) -> float:
        return self.params.torque_time_constant_s

    def initial_state(self) -> list[float]:
        return [
            0.0,
            self.winding.coolant_c,
            self.converter.coolant_c,
            self.oil.coolant_c,
            self.bearing.coolant_c,
        ]

    def friction_nm(self, n_fr_rpm: float) -> float:
        # the parameters folded in __init__: evaluate() and the loop's feedforward call
        # this on every solver step
        return coulomb_friction_nm(self._friction, n_fr_rpm, self._friction_smoothing_rpm)

    def torque_limit_nm(self, n_g_rpm: float) -> float:
        """The drive's torque limit on the machine shaft: its torque, or its power above
        the speed where the two meet."""
        omega = n_g_rpm * RPM_TO_RAD_S
        if omega * self._max_torque_nm > self._max_power_w:
            return self._max_power_w / omega
        return self._max_torque_nm

    def reference_nm(self, n_g_rpm: float) -> float:
        """The torque reference the current loop follows (limits applied; 0 disabled)."""
        cmd = self.commands
        if not cmd.drive_enabled:
            return 0.0
        ref = cmd.torque_reference_knm * 1000.0
        if ref <= 0.0:
            return 0.0
        limit = self.torque_limit_nm(n_g_rpm)
        return ref if ref < limit else limit

    def evaluate(self, x: list[float], i: int, n_fr_rpm: float, dx: list[float]) -> float:
        n_g = n_fr_rpm * self._inv_ratio
        m_ag = x[i]
        cmd = self.commands
        enabled = cmd.drive_enabled
        # reference_nm() and torque_limit_nm(), written out: this runs on every solver step
        reference = 0.0
        if enabled:
            ref = cmd.torque_reference_knm * 1000.0
            if not ref <= 0.0:  # (reference_nm's test, the same for a NaN)
                omega_g = n_g * RPM_TO_RAD_S
                limit = self._max_torque_nm
                if omega_g * limit > self._max_power_w:
                    limit = self._max_power_w / omega_g
                reference = ref if ref < limit else limit
        dx[i] = (reference - m_ag) * self._inv_lag
        core_nm = self._core_nm_per_rpm * n_g if enabled and n_g > 0.0 else 0.0
        electromagnetic = (m_ag + core_nm) * self._to_shaft
        current = m_ag * self._amps_per_nm
        copper_w = self._three_r * current * current
        stator_w = m_ag * n_g * RPM_TO_RAD_S - copper_w
        conv_w = self._conv_loss_share * (stator_w if stator_w > 0.0 else -stator_w)
        dx[i + 1] = self._winding_node.rate_c_per_s(x[i + 1], copper_w)
        dx[i + 2] = self._converter_node.rate_c_per_s(x[i + 2], conv_w)
        omega = n_fr_rpm * RPM_TO_RAD_S
        friction = self.friction_nm(n_fr_rpm)
        transmitted_w = electromagnetic * omega
        oil_w = self._reducer_loss_share * transmitted_w if transmitted_w > 0.0 else 0.0
        dx[i + 3] = self._oil_node.rate_c_per_s(x[i + 3], oil_w)
        dx[i + 4] = self._bearing_node.rate_c_per_s(x[i + 4], friction * omega)
        return electromagnetic + friction

    def clamp(self, x: list[float], i: int) -> None:
        if x[i] < 0.0:  # x[i] = max(x[i], 0.0), written out (every solver step)
            x[i] = 0.0

    def torque_loop(self, params: TorqueLoopParams) -> TorqueLoop:
        # imported here: the torque loops import the devices
        from hilgw.control.drive_loop import DriveTorqueLoop

        return DriveTorqueLoop(params, self)

    # -- the static inverse (the torque loop's feedforward and the static mode) --

    def airgap_for_shaft_nm(self, torque_nm: float, n_fr_rpm: float) -> float:
        """The air-gap torque that makes ``torque_nm`` on the free-turbine shaft at
        ``n_fr_rpm`` (friction, reducer and core losses taken off; may be negative)."""
        n_g = n_fr_rpm * self._inv_ratio
        core_nm = self._core_nm_per_rpm * n_g if n_g > 0.0 else 0.0
        return (torque_nm - self.friction_nm(n_fr_rpm)) / self._to_shaft - core_nm

    def shaft_torque_nm(self, airgap_nm: float, n_fr_rpm: float) -> float:
        """The torque on the free-turbine shaft at an air-gap torque (what evaluate returns)."""
        n_g = n_fr_rpm * self._inv_ratio
        enabled = self.commands.drive_enabled
        core_nm = self._core_nm_per_rpm * n_g if enabled and n_g > 0.0 else 0.0
        return (airgap_nm + core_nm) * self._to_shaft + self.friction_nm(n_fr_rpm)

    def point(self, airgap_nm: float, n_fr_rpm: float) -> DrivePoint:
        """Every electrical quantity at an air-gap torque and speed (drive enabled)."""
        p = self.params
        n_g = n_fr_rpm * self._inv_ratio
        freq = n_g * p.pole_pairs / 60.0
        emf = p.emf_v_per_rpm * n_g
        current = airgap_nm * self._amps_per_nm
        x_s = 2.0 * math.pi * freq * p.synchronous_inductance_h
        resistive_v = emf - p.stator_resistance_ohm * current
        u_ph = math.hypot(resistive_v, x_s * current)
        airgap_w = airgap_nm * n_g * RPM_TO_RAD_S
        copper_w = self._three_r * current * current
        stator_w = airgap_w - copper_w
        conv_w = self._conv_loss_share * abs(stator_w)
        enabled = self.commands.drive_enabled
        core_w = self._core_w_per_rpm2 * n_g * n_g if enabled else 0.0
        net_w = stator_w - conv_w
        q_var = p.network_reactive_kvar * 1000.0 if enabled else 0.0
        apparent = math.hypot(net_w, q_var)
        return DrivePoint(
            generator_speed_rpm=n_g,
            frequency_hz=freq,
            stator_current_a=current,
            stator_line_voltage_v=SQRT3 * u_ph,
            stator_power_factor=resistive_v / u_ph if u_ph > 0.0 else 0.0,
            airgap_power_w=airgap_w,
            copper_loss_w=copper_w,
            core_loss_w=core_w,
            stator_power_w=stator_w,
            converter_loss_w=conv_w,
            network_power_w=net_w,
            network_current_a=apparent / (SQRT3 * p.network_voltage_v),
            network_power_factor=net_w / apparent if apparent > 0.0 else 0.0,
        )

    def steady_state(self, n_fr_rpm: float, torque_nm: float) -> list[float]:
        cmd = self.commands
        if n_fr_rpm <= 0.0:
            if torque_nm > 0.0:
                raise OperatingPointError("the drive absorbs no torque at standstill")
            cmd.torque_reference_knm = 0.0
            return self.initial_state()
        cmd.drive_enabled = True
        airgap = self.airgap_for_shaft_nm(torque_nm, n_fr_rpm)
        if airgap < 0.0:
            raise OperatingPointError(
                "torque below the machine's friction, reducer and iron losses"
            )
        n_g = n_fr_rpm * self._inv_ratio
        limit = self.torque_limit_nm(n_g)
        if airgap > limit * (1.0 + 1e-9):
            raise OperatingPointError(
                f"needs {airgap / 1000:.1f} kN*m air-gap torque, above the drive's "
                f"{limit / 1000:.1f} kN*m at {n_g:.0f} rpm"
            )
        cmd.torque_reference_knm = airgap / 1000.0
        pt = self.point(airgap, n_fr_rpm)
        omega = n_fr_rpm * RPM_TO_RAD_S
        friction = self.friction_nm(n_fr_rpm)
        reducer_w = self._reducer_loss_share * (torque_nm - friction) * omega
        return [
            airgap,
            self.winding.steady_c(pt.copper_loss_w),
            self.converter.steady_c(pt.converter_loss_w),
            self.oil.steady_c(reducer_w),
            self.bearing.steady_c(friction * omega),
        ]

    def measurements(self, x: list[float], i: int, n_fr_rpm: float) -> dict[str, float]:
        pt = self.point(x[i], n_fr_rpm)
        shaft_w = self.shaft_torque_nm(x[i], n_fr_rpm) * n_fr_rpm * RPM_TO_RAD_S
        share = pt.network_power_w / shaft_w if shaft_w > 1000.0 else 0.0
        return {
            "generator_speed_rpm": pt.generator_speed_rpm,
            "frequency_hz": pt.frequency_hz,
            "stator_voltage_v": pt.stator_line_voltage_v,
            "stator_current_a": pt.stator_current_a,
            "stator_power_factor": pt.stator_power_factor,
            "airgap_torque_knm": x[i] / 1000.0,
            "torque_reference_knm": self.reference_nm(pt.generator_speed_rpm) / 1000.0,
            "electrical_power_kw": pt.stator_power_w / 1000.0,
            "network_power_kw": pt.network_power_w / 1000.0,
            "network_current_a": pt.network_current_a,
            "network_power_factor": pt.network_power_factor,
            "converter_loss_kw": pt.converter_loss_w / 1000.0,
            "copper_loss_kw": pt.copper_loss_w / 1000.0,
            "winding_c": x[i + 1],
            "converter_c": x[i + 2],
            "reducer_oil_c": x[i + 3],
            "reducer_bearing_c": x[i + 4],
            "regenerated_share": share,
            "drive_enabled": 1.0 if self.commands.drive_enabled else 0.0,
        }
