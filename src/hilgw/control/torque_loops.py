"""Device-specific inner torque loops: a torque demand becomes actuator commands.

Hydraulic brake: a PI on the relative torque error moves the outlet valve (closing it
raises the fill and the torque), while the inlet valve is scheduled from the absorbed
power so the water heats by the brake's design temperature rise (inlet sets throughflow,
valve ratio sets fill, see :mod:`hilgw.plant.loads.hydraulic_brake`).
Electric machines: a PI on the relative torque error sets the excitation control voltage.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

from pydantic import Field

from hilgw.control.pi import PiController
from hilgw.plant.loads.base import RPM_TO_RAD_S, LoadingDevice
from hilgw.plant.loads.electric import ElectricMachine
from hilgw.plant.loads.hydraulic_brake import (
    WATER_CP_J_KG_K,
    WATER_DENSITY_KG_M3,
    HydraulicBrake,
)
from hilgw.plant.params import PositiveFloat, StrictModel


class TorqueLoopParams(StrictModel):
    """Tuning of the inner torque loop (gain per unit of relative torque error)."""

    kp: PositiveFloat = Field(0.6, description="actuator units per relative torque error")
    ti_s: PositiveFloat = 4.0
    torque_floor_knm: PositiveFloat = Field(1.0, description="normalises small demands")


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
    """Outlet valve from a torque PI, inlet valve scheduled on power.

    The outlet never closes below the opening that passes the design throughflow at the
    absorbed power (the water must carry the heat away): a full brake at its torque
    limit with the outlet shut would boil its water and trip the bench on outlet
    temperature. The PI's lower limit follows that opening, so it cannot wind up below it.
    """

    def __init__(self, params: TorqueLoopParams, brake: HydraulicBrake) -> None:
        super().__init__(params)
        self.brake = brake
        self.pi = PiController(params.kp, params.ti_s, 0.0, 1.0)
        self.pi.preset(1.0)
        bp = brake.params
        heat_w_per_m3_s = WATER_DENSITY_KG_M3 * WATER_CP_J_KG_K * bp.design_temperature_rise_c
        self._opening_per_w = 1.0 / (heat_w_per_m3_s * bp.inlet_flow_max_m3_s)
        # outlet opening per W at the reference speed for the design throughflow (full brake)
        self._outlet_per_w_rpm = bp.reference_speed_rpm / (
            heat_w_per_m3_s * bp.outlet_flow_max_m3_s
        )

    def update(self, dt_s: float, demand_nm: float, torque_nm: float, n_fr_rpm: float) -> None:
        bp = self.brake.params
        cmd = self.brake.commands
        power_w = torque_nm * n_fr_rpm * RPM_TO_RAD_S if torque_nm > 0.0 else 0.0
        cooling = power_w * self._outlet_per_w_rpm / n_fr_rpm if n_fr_rpm > 1.0 else 0.0
        self.pi.out_min = cooling if cooling < 1.0 else 1.0
        # too much torque -> open the outlet valve
        cmd.outlet_valve = self.pi.update(-self.relative_error(demand_nm, torque_nm), dt_s)
        opening = power_w * self._opening_per_w
        cmd.inlet_valve = min(max(opening, bp.min_inlet_opening), 1.0)

    def preset(self) -> None:
        self.pi.preset(self.brake.commands.outlet_valve)


class ExcitationTorqueLoop(TorqueLoop):
    """Excitation control voltage from a torque PI (DC or synchronous generator)."""

    def __init__(self, params: TorqueLoopParams, machine: ElectricMachine) -> None:
        super().__init__(params)
        self.machine = machine
        limit = machine.params.excitation.control_max_v
        self.pi = PiController(params.kp, params.ti_s, 0.0, limit)

    def update(self, dt_s: float, demand_nm: float, torque_nm: float, n_fr_rpm: float) -> None:
        self.machine.commands.excitation_control_v = self.pi.update(
            self.relative_error(demand_nm, torque_nm), dt_s
        )

    def preset(self) -> None:
        self.pi.preset(self.machine.commands.excitation_control_v)


def torque_loop_for(device: LoadingDevice, params: TorqueLoopParams) -> TorqueLoop:
    """The inner loop that fits ``device``."""
    if isinstance(device, HydraulicBrake):
        return BrakeTorqueLoop(params, device)
    if isinstance(device, ElectricMachine):
        return ExcitationTorqueLoop(params, device)
    raise TypeError(f"no torque loop for {type(device).__name__}")
