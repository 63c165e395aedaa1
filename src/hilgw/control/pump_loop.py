"""The pump scheme's inner torque loop: a torque demand becomes a control-valve position.

The valve is the scheme's control device (paper §2.2.1); the pumps in service are a
setting the loop works with, not one it changes. As the brake's loop
(:class:`~hilgw.control.torque_loops.BrakeTorqueLoop`) does, the command is a static
inverse plus a PI trim on the relative torque error:

* feedforward: :meth:`~hilgw.plant.loads.water_pump.WaterPumpSet.valve_for_torque`, the
  position at which the pumps in service, at the current speed, meet the system curve at
  the flow whose shaft torque is the demand (pump curve with the affinity laws, the
  efficiency parabola, the equal-percentage valve beside its bypass). It linearises the
  valve: the equal-percentage characteristic's torque gain rises several-fold over the
  travel, which a fixed PI alone would either crawl through or ring at.
* trim: a PI on (demand - torque)/max(demand, floor) for what the static model leaves
  out: friction's share at low load, the water column's and the actuator's lags and a
  cavitating pump's head loss (the inverse assumes none). More torque is needed -> open.
  A demand below what the shut valve absorbs (the bypass's minimum flow) leaves the
  valve shut: the pumps cannot absorb less.
"""

from __future__ import annotations

from hilgw.control.pi import PiController
from hilgw.control.torque_loops import TorqueLoop
from hilgw.control.torque_loops_params import TorqueLoopParams
from hilgw.plant.loads.water_pump import WaterPumpSet


class PumpTorqueLoop(TorqueLoop):
    """Control valve = the pump set's static inverse + a PI trim."""

    def __init__(self, params: TorqueLoopParams, pumps: WaterPumpSet) -> None:
        super().__init__(params)
        self.pumps = pumps
        self.pi = PiController(params.kp, params.ti_s, 0.0, 1.0)  # a trim: starts at 0

    def update(self, dt_s: float, demand_nm: float, torque_nm: float, n_fr_rpm: float) -> None:
        feedforward = self.pumps.valve_for_torque(n_fr_rpm, demand_nm)
        floor = self._floor_nm  # relative_error(), written out (every solver step)
        relative_error = (demand_nm - torque_nm) / (floor if floor > demand_nm else demand_nm)
        self.pumps.commands.valve = self.pi.update(relative_error, dt_s, feedforward)

    def preset(self) -> None:
        """At a steady state the static inverse is exact (no cavitation): the trim
        starts at zero."""
        self.pi.integral = 0.0
