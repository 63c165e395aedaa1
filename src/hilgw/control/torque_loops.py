"""Device-specific inner torque loops: a torque demand becomes actuator commands.

Hydraulic brake: the inlet valve is scheduled from the demanded power so the water heats
by the brake's design temperature rise (inlet sets throughflow, valve ratio sets fill,
see :mod:`hilgw.plant.loads.hydraulic_brake`); the outlet valve is the brake's static
inverse for the demanded torque (the opening that holds the fill Froude's law needs at
the current speed) plus a PI trim on the relative torque error (closing the outlet
raises the fill and the torque).
Electric machines: a PI on the relative torque error sets the excitation control voltage.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from typing import Any

from mypy_extensions import mypyc_attr

from hilgw.control.pi import PiController
from hilgw.control.torque_loops_params import TorqueLoopParams
from hilgw.plant.loads.base import RPM_TO_RAD_S, LoadingDevice
from hilgw.plant.loads.electric import ElectricMachine
from hilgw.plant.loads.hydraulic_brake import (
    LINEAR_FILL_BELOW,
    SQRT_LINEAR_FILL_BELOW,
    WATER_CP_J_KG_K,
    WATER_DENSITY_KG_M3,
    HydraulicBrake,
)


@mypyc_attr(allow_interpreted_subclasses=True)  # a bench's own device's loop, when compiled
class TorqueLoop(ABC):
    """Turns a torque demand into the device's commands."""

    def __init__(self, params: TorqueLoopParams) -> None:
        self.params = params
        self._floor_nm = params.torque_floor_knm * 1000.0

    def relative_error(self, demand_nm: float, torque_nm: float) -> float:
        """(demand - measured) / max(demand, floor)."""
        return (demand_nm - torque_nm) / max(demand_nm, self._floor_nm)

    @abstractmethod
    def update(self, dt_s: float, demand_nm: float, torque_nm: float, n_fr_rpm: float) -> None:
        """One loop step from the measured torque and speed."""

    @abstractmethod
    def preset(self) -> None:
        """Initialise the loop's integral from the device's current commands (bumpless)."""


class BrakeTorqueLoop(TorqueLoop):
    """Inlet valve scheduled on the demanded power, outlet valve = static inverse + PI.

    Why the demanded power: the steady fill is set by the valve ratio, fill ~
    (u_in/u_out)^2, so scheduling the inlet on the *measured* power closes a positive
    feedback loop (more torque -> more inflow -> more fill -> more torque, loop gain ~2)
    that the outlet PI had to overpower: at a fixed speed a 1 kN*m demand step overshot
    by ~100 % and rang for 20 s. Scheduled on the demand, the inlet is a feedforward.

    The outlet's feedforward is the brake's static inverse (the same relations as
    :meth:`HydraulicBrake.steady_state`): the fill Froude's law needs for the demanded
    torque at this speed, M = k*n^2*(e + (1 - e)*fill), and the opening that passes the
    scheduled throughflow at that fill, Q_out = Q_out,max*u_out*sqrt(fill)*n/n_ref. The
    PI then trims what the static model misses (friction, the transient of the fill,
    whose time constant 2*fill*V/Q is 2.6 s at nominal), with a long integral time so it
    does not wind up while the fill follows its own lag. At standstill or for an empty
    brake the inverse is "outlet open".

    The outlet never closes below the opening that passes the design throughflow at the
    absorbed power (the water must carry the heat away): a full brake at its torque
    limit with the outlet shut would boil its water and trip the bench on outlet
    temperature. The PI's lower limit follows that opening, so it cannot wind up below it.
    """

    def __init__(self, params: TorqueLoopParams, brake: HydraulicBrake) -> None:
        super().__init__(params)
        self.brake = brake
        self.pi = PiController(params.kp, params.ti_s, 0.0, 1.0)  # a trim: starts at 0
        bp = brake.params
        heat_w_per_m3_s = WATER_DENSITY_KG_M3 * WATER_CP_J_KG_K * bp.design_temperature_rise_c
        self._opening_per_w = 1.0 / (heat_w_per_m3_s * bp.inlet_flow_max_m3_s)
        # outlet opening per W at the reference speed for the design throughflow (full brake)
        self._outlet_per_w_rpm = bp.reference_speed_rpm / (
            heat_w_per_m3_s * bp.outlet_flow_max_m3_s
        )
        # the static inverse's constants (at the regulated inlet pressure)
        acc_p = bp.accumulator.pressure_set_kpa
        root = (acc_p / bp.nominal_inlet_pressure_kpa) ** 0.5
        self._inlet_flow_m3_s = bp.inlet_flow_max_m3_s * root
        self._opening_per_w /= root
        self._outlet_per_rpm = bp.outlet_flow_max_m3_s / bp.reference_speed_rpm
        self._full_per_rpm2 = bp.torque_coefficient_nm_per_rpm2
        self._empty_share = bp.empty_torque_share
        self._min_inlet = bp.min_inlet_opening
        self._friction_nm = bp.friction_nm

    def outlet_feedforward(self, demand_nm: float, inlet_valve: float, n_fr_rpm: float) -> float:
        """The outlet opening that holds the fill for ``demand_nm`` at ``n_fr_rpm`` with the
        inlet at ``inlet_valve`` in steady state (1.0: open, when no fill would do)."""
        full_nm = self._full_per_rpm2 * n_fr_rpm * n_fr_rpm
        if full_nm <= 0.0:
            return 1.0
        e = self._empty_share
        fill = ((demand_nm - self._friction_nm) / full_nm - e) / (1.0 - e)
        if fill <= 0.0:
            return 1.0
        fill = fill if fill < 1.0 else 1.0
        # sqrt_fill (fill > 0 here), written out: this runs on every solver step
        small = fill < LINEAR_FILL_BELOW
        root_fill = fill / SQRT_LINEAR_FILL_BELOW if small else math.sqrt(fill)
        q_out = self._outlet_per_rpm * root_fill * n_fr_rpm
        u_out = inlet_valve * self._inlet_flow_m3_s / q_out
        return u_out if u_out < 1.0 else 1.0

    def update(self, dt_s: float, demand_nm: float, torque_nm: float, n_fr_rpm: float) -> None:
        cmd = self.brake.commands
        omega = n_fr_rpm * RPM_TO_RAD_S
        power_w = torque_nm * omega if torque_nm > 0.0 else 0.0
        water_w = (demand_nm - self._friction_nm) * omega  # the heat the water carries
        opening = water_w * self._opening_per_w
        low = self._min_inlet
        inlet = opening if opening > low else low
        inlet = inlet if inlet < 1.0 else 1.0
        cmd.inlet_valve = inlet
        cooling = power_w * self._outlet_per_w_rpm / n_fr_rpm if n_fr_rpm > 1.0 else 0.0
        self.pi.out_min = cooling if cooling < 1.0 else 1.0
        feedforward = self.outlet_feedforward(demand_nm, inlet, n_fr_rpm)
        # too much torque -> open the outlet valve
        floor = self._floor_nm  # relative_error(), written out (every solver step)
        relative_error = (demand_nm - torque_nm) / (floor if floor > demand_nm else demand_nm)
        cmd.outlet_valve = self.pi.update(-relative_error, dt_s, feedforward)

    def preset(self) -> None:
        """At a steady state the static inverse is exact: the trim starts at zero."""
        self.pi.integral = 0.0


class ExcitationTorqueLoop(TorqueLoop):
    """Excitation control voltage from a torque PI (DC or synchronous generator).

    With no load connected (every resistor stage open, a breaker open:
    :meth:`~hilgw.plant.loads.electric.ElectricMachine.load_connected`) the excitation
    has no torque to make: the loop de-excites and holds its integral at zero instead of
    driving the exciter to its ceiling, so reconnecting the load brings the flux (and
    the armature current) up from zero with the field's lag rather than a surge of the
    full-flux current into the load (which trips the armature overcurrent).
    """

    def __init__(self, params: TorqueLoopParams, machine: ElectricMachine[Any, Any, Any]) -> None:
        super().__init__(params)
        self.machine = machine
        limit = machine.params.excitation.control_max_v
        self.pi = PiController(params.kp, params.ti_s, 0.0, limit)

    def update(self, dt_s: float, demand_nm: float, torque_nm: float, n_fr_rpm: float) -> None:
        if not self.machine.load_connected():
            self.pi.integral = 0.0
            self.machine.commands.excitation_control_v = 0.0
            return
        floor = self._floor_nm  # relative_error(), written out (every solver step)
        relative_error = (demand_nm - torque_nm) / (floor if floor > demand_nm else demand_nm)
        self.machine.commands.excitation_control_v = self.pi.update(relative_error, dt_s)

    def preset(self) -> None:
        self.pi.preset(self.machine.commands.excitation_control_v)


def torque_loop_for(device: LoadingDevice[Any, Any], params: TorqueLoopParams) -> TorqueLoop:
    """The inner loop that fits ``device`` (each device declares its own:
    :meth:`~hilgw.plant.loads.base.LoadingDevice.torque_loop`)."""
    return device.torque_loop(params)
