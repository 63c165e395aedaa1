"""The regenerative DC bench's torque loop: a torque demand becomes a current reference.

With the flux held at rated by the exciter, the DC machine's torque is its torque
constant times the armature current (paper eq. 3, :mod:`hilgw.plant.loads.dc_inverter`),
and the converter's current loop makes the current follow its reference within tens of
ms. So the loop's feedforward is the static inverse: I_ref = (M_demand - M_friction)/K_T,
K_T the free-turbine torque per ampere at rated flux (reducer losses in); a PI on the
relative torque error trims what the inverse misses (a flux not quite at rated while the
field builds, the current loop's lag). The trim's error is relative to the torque of the
rated current, M_rated = K_T*I_rated, and its output is in rated amperes, so its loop gain
is ``kp`` itself at every demand: an error relative to the demand (as the excitation loop
uses, whose actuator's gain rises with the load) would multiply it by M_rated/M_demand,
some 20 at the 1 kN*m floor, and the 30 ms current loop would ring between its limits at
small demands (the start, the run-up).
"""

from __future__ import annotations

from hilgw.control.pi import PiController
from hilgw.control.torque_loops import TorqueLoop
from hilgw.control.torque_loops_params import TorqueLoopParams
from hilgw.plant.loads.dc_inverter import DcInverter


class InverterTorqueLoop(TorqueLoop):
    """Current reference = the torque demand's static inverse plus a PI trim."""

    def __init__(self, params: TorqueLoopParams, machine: DcInverter) -> None:
        super().__init__(params)
        self.machine = machine
        p = machine.params
        rated_a = p.rated_current_a
        self.pi = PiController(params.kp * rated_a, params.ti_s, 0.0, p.max_current_a)
        self._amps_per_nm = 1.0 / machine.torque_per_flux_a  # at rated flux
        self._rated_torque_nm = machine.torque_per_flux_a * rated_a
        self._friction_nm = p.friction_nm
        self._smoothing_rpm = p.friction_smoothing_rpm

    def feedforward_a(self, demand_nm: float, n_fr_rpm: float) -> float:
        """The armature current that absorbs ``demand_nm`` at rated flux."""
        smoothing = self._smoothing_rpm  # coulomb_friction_nm, written out (every step)
        friction = self._friction_nm
        if n_fr_rpm < smoothing:
            friction = friction * n_fr_rpm / smoothing if n_fr_rpm > 0.0 else 0.0
        current = (demand_nm - friction) * self._amps_per_nm
        return current if current > 0.0 else 0.0

    def update(self, dt_s: float, demand_nm: float, torque_nm: float, n_fr_rpm: float) -> None:
        relative_error = (demand_nm - torque_nm) / self._rated_torque_nm
        feedforward = self.feedforward_a(demand_nm, n_fr_rpm)
        self.machine.commands.current_reference_a = self.pi.update(
            relative_error, dt_s, feedforward
        )

    def preset(self) -> None:
        """At a steady state the inverse is exact (rated flux): the trim starts at zero."""
        self.pi.integral = 0.0
