"""A lumped thermal mass: the temperature of a resistor bank, a winding, a gearbox's oil.

One state per node, its temperature in degC, with the heat balance
C * dT/dt = P_loss - G * (T - T_coolant): a heat capacity C (J/K) warmed by the losses
P_loss and cooled through a conductance G (W/K) to a coolant (air, cooling water, oil
cooler) at T_coolant. The steady temperature is T_coolant + P_loss/G, reached with the
time constant C/G. A bench's over-temperature trips read these nodes through their
sensors (RTD, thermocouple), so the trip comes after the node's lag as on a real bench,
not at the moment the losses exceed the rating.

The loading devices share it so that every device states its thermal parameters the
same way (``heat_capacity_j_per_k``, ``conductance_w_per_k``, ``coolant_c``).
"""

from __future__ import annotations

from hilgw.plant.loads.thermal_params import ThermalNodeParams


class ThermalNode:
    """:meth:`ThermalNodeParams.rate_c_per_s` with the parameters in plain slots: the
    same arithmetic in the same order, at about half the cost per call (a pydantic
    field costs about three plain attribute reads, and a device's evaluate() runs this
    for each of its nodes on every solver step)."""

    __slots__ = ("_conductance_w_per_k", "_coolant_c", "_heat_capacity_j_per_k")

    def __init__(self, params: ThermalNodeParams) -> None:
        self._heat_capacity_j_per_k = params.heat_capacity_j_per_k
        self._conductance_w_per_k = params.conductance_w_per_k
        self._coolant_c = params.coolant_c

    def rate_c_per_s(self, temperature_c: float, loss_w: float) -> float:
        """dT/dt of the node at ``temperature_c`` with ``loss_w`` of heat going in."""
        cooling_w = self._conductance_w_per_k * (temperature_c - self._coolant_c)
        return (loss_w - cooling_w) / self._heat_capacity_j_per_k

    def rate_cooled_c_per_s(
        self, temperature_c: float, loss_w: float, cooling_share: float
    ) -> float:
        """dT/dt with the conductance scaled by ``cooling_share`` (below 1: a failed fan or
        oil cooler leaves natural convection, a device's fault switch)."""
        conductance = self._conductance_w_per_k * cooling_share
        cooling_w = conductance * (temperature_c - self._coolant_c)
        return (loss_w - cooling_w) / self._heat_capacity_j_per_k
