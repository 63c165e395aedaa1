"""The hot path's specialised forms give exactly the results of the general ones they
replace (the solver step runs them; the general forms stay for everything else)."""

from __future__ import annotations

import itertools

from hilgw.plant.loads.thermal_params import ThermalNodeParams


def test_thermal_node_rate_equals_its_parameters_rate() -> None:
    params = ThermalNodeParams(
        heat_capacity_j_per_k=3.0e6, conductance_w_per_k=5000.0, coolant_c=40.0
    )
    node = params.node()
    temperatures = (-20.0, 0.0, 39.999, 40.0, 41.3, 137.25)
    losses = (-1.0e5, 0.0, 0.1, 4.2e5, 1.7e7)
    for temperature_c, loss_w in itertools.product(temperatures, losses):
        assert node.rate_c_per_s(temperature_c, loss_w) == params.rate_c_per_s(
            temperature_c, loss_w
        )


def test_a_nodes_reduced_cooling_is_the_balance_with_its_conductance_scaled() -> None:
    """``rate_cooled_c_per_s`` (a failed fan or oil cooler): full cooling is the plain
    balance, a share of it the balance of a node whose conductance is that share."""
    params = ThermalNodeParams(
        heat_capacity_j_per_k=9.0e6, conductance_w_per_k=50000.0, coolant_c=25.0
    )
    node = params.node()
    for temperature_c, loss_w in itertools.product((0.0, 25.0, 251.8), (0.0, 1.0e5, 3.8e5)):
        assert node.rate_cooled_c_per_s(temperature_c, loss_w, 1.0) == node.rate_c_per_s(
            temperature_c, loss_w
        )
        weak = params.model_copy(update={"conductance_w_per_k": 50000.0 * 0.15})
        assert node.rate_cooled_c_per_s(temperature_c, loss_w, 0.15) == weak.rate_c_per_s(
            temperature_c, loss_w
        )
