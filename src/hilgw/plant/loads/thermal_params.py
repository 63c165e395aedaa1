"""The parameters of one lumped thermal node (a winding, a resistor, an oil sump).

Kept apart from the equations,
:mod:`hilgw.plant.loads.thermal`, which the optional compiled build
(``HILGW_MYPYC=1 pip install .``) compiles with mypyc: pydantic models and dataclasses on
interpreted bases do not compile, so this module stays Python in every build.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from pydantic import Field

from hilgw.schema import PositiveFloat, StrictModel

if TYPE_CHECKING:  # the equations' module imports this one
    from hilgw.plant.loads.thermal import ThermalNode


class ThermalNodeParams(StrictModel):
    """One lumped node: heat capacity, conductance to the coolant, coolant temperature."""

    heat_capacity_j_per_k: PositiveFloat = Field(description="C: stored heat per kelvin")
    conductance_w_per_k: PositiveFloat = Field(description="G: heat flow to the coolant per K")
    coolant_c: float = Field(25.0, ge=-60.0, le=100.0, description="T_coolant at standstill")

    @property
    def time_constant_s(self) -> float:
        """C/G: how fast the node follows its losses."""
        return self.heat_capacity_j_per_k / self.conductance_w_per_k

    def rate_c_per_s(self, temperature_c: float, loss_w: float) -> float:
        """dT/dt of the node at ``temperature_c`` with ``loss_w`` of heat going in."""
        cooling_w = self.conductance_w_per_k * (temperature_c - self.coolant_c)
        return (loss_w - cooling_w) / self.heat_capacity_j_per_k

    def steady_c(self, loss_w: float) -> float:
        """The temperature at which the coolant carries ``loss_w`` away."""
        return self.coolant_c + loss_w / self.conductance_w_per_k

    def node(self) -> ThermalNode:
        """The node's heat balance with these parameters folded, for a device's
        ``evaluate()`` (which runs on every solver step)."""
        from hilgw.plant.loads.thermal import ThermalNode

        return ThermalNode(self)
