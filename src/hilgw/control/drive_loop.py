"""The torque loop of the synchronous machine on its electric power drive (paper §2.1.4).

A torque-controlled drive sets the load torque directly: the loop's feedforward is the
demand on the free-turbine shaft referred through the reducer to the machine's air gap,
the drive's static inverse (:meth:`SynchronousDrive.airgap_for_shaft_nm`: friction off,
divided by the reducer's ratio and efficiency, the iron losses' torque off). A small PI on
the relative torque error (the measured shaft torque) trims what the inverse misses
(the drive's current-loop lag in a ramp, a parameter the inverse does not know), in kN*m
of torque reference per unit error. At a steady state the inverse is exact, so the trim
starts at zero. Unlike the excitation loop of the generators this needs no large gain:
the actuator is the torque itself, its lag tens of ms.
"""

from __future__ import annotations

from hilgw.control.pi import PiController
from hilgw.control.torque_loops import TorqueLoop
from hilgw.control.torque_loops_params import TorqueLoopParams
from hilgw.plant.loads.synchronous_drive import SynchronousDrive


class DriveTorqueLoop(TorqueLoop):
    """Torque reference = the demand referred to the air gap + a PI trim (kN*m)."""

    def __init__(self, params: TorqueLoopParams, drive: SynchronousDrive) -> None:
        super().__init__(params)
        self.drive = drive
        self.pi = PiController(params.kp, params.ti_s, 0.0, drive.params.max_torque_knm)

    def update(self, dt_s: float, demand_nm: float, torque_nm: float, n_fr_rpm: float) -> None:
        feedforward_knm = self.drive.airgap_for_shaft_nm(demand_nm, n_fr_rpm) / 1000.0
        floor = self._floor_nm  # relative_error(), written out (every solver step)
        relative_error = (demand_nm - torque_nm) / (floor if floor > demand_nm else demand_nm)
        self.drive.commands.torque_reference_knm = self.pi.update(
            relative_error, dt_s, feedforward_knm
        )

    def preset(self) -> None:
        """At a steady state the static inverse is exact: the trim starts at zero."""
        self.pi.integral = 0.0
