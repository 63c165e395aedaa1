"""The recycled water supply system (RWSS) of the pump scheme, paper §2.2.1 and Fig. 5.

The paper's pump scheme "assumes the presence of a recycled water supply system (RWSS),
which means that it takes some time to cool the water that has absorbed heat when
overcoming the hydraulic resistance of the line".
Read here as a cooling-tower loop: the pumps draw from the tower's cold-water basin,
throttle the water through the control valve (all of the pump shaft power, the useful
head and the pump's own losses, ends up as heat in the water) and return it over the
tower's fill, which drops it back into the basin.

* Basin: one lumped thermal node (:class:`~hilgw.plant.loads.thermal_params.ThermalNodeParams`),
  C = V_basin * rho * c_p, heated by the absorbed power P and cooled by the tower,
  C * dT_basin/dt = P - G * (T_basin - T_coolant). The tower's conductance G lumps its
  heat rejection per kelvin above the coolant temperature, which for a wet tower is the
  air's wet-bulb temperature plus the tower's approach (the profile's ``coolant_c``);
  the tower's own water holds little next to the basin, so it has no state of its own.
  So the suction temperature follows the load with the time constant C/G (minutes: the
  thermal lag of Fig. 5), and with the tower lost (G = 0) it rises without limit at
  P/C. The water's transit through the pipe is seconds, so the return temperature is
  algebraic: T_return = T_basin + P/(rho * c_p * Q); the water the tower drops into the
  basin is T_return - G * (T_basin - T_coolant)/(rho * c_p * Q).
* Suction head (flooded suction from the basin, heads in metres of water):
  NPSH_available = p_atm/(rho*g) + z_basin - K_suction * Q_pump^2 - p_v(T)/(rho*g), the
  standard definition (e.g. Gülich, *Centrifugal Pumps*, §6.2; ANSI/HI 9.6.1), with z the
  basin level above the impeller eye, K_suction the loss of one pump's suction line and
  p_v the vapour pressure at the suction temperature.
* Vapour pressure: Antoine's equation for water (1-100 °C),
  log10(p_v / mmHg) = 8.07131 - 1730.63/(233.426 + T/°C). It rises from 3.2 kPa at 25 °C
  to 12.3 kPa at 50 °C and 47 kPa at 80 °C, so hot water eats the cavitation margin.

This module holds the supply's parameters and relations; the pump device
(:mod:`hilgw.plant.loads.water_pump`) owns the basin's state and its hot path.
"""

from __future__ import annotations

import math

from pydantic import Field

from hilgw.plant.loads.thermal_params import ThermalNodeParams
from hilgw.schema import NonNegativeFloat, PositiveFloat, StrictModel

WATER_DENSITY_KG_M3 = 998.0
WATER_CP_J_KG_K = 4186.0
GRAVITY_M_S2 = 9.81
#: rho*g: pascal per metre of water column
PA_PER_M = WATER_DENSITY_KG_M3 * GRAVITY_M_S2
ANTOINE_A = 8.07131
ANTOINE_B_C = 1730.63
ANTOINE_C_C = 233.426
PA_PER_MMHG = 133.322
BOILING_C = 100.0  # steam is not modelled: the basin never exceeds this

#: the default basin: 120 m^3 of water (C = 120 * 998 * 4186 = 5.01e8 J/K) over a tower
#: that rejects 16 MW at 20 K above its coolant (G = 800 kW/K): C/G = 627 s
DEFAULT_BASIN = ThermalNodeParams(
    heat_capacity_j_per_k=120.0 * WATER_DENSITY_KG_M3 * WATER_CP_J_KG_K,
    conductance_w_per_k=8.0e5,
    coolant_c=20.0,
)


def vapour_pressure_pa(temperature_c: float) -> float:
    """Water's saturation pressure at ``temperature_c`` (Antoine, 1-100 °C)."""
    exponent = ANTOINE_A - ANTOINE_B_C / (ANTOINE_C_C + temperature_c)
    return PA_PER_MMHG * math.pow(10.0, exponent)


class RecycledWaterParams(StrictModel):
    """The basin, the tower and the pumps' suction side."""

    basin: ThermalNodeParams = Field(
        DEFAULT_BASIN,
        description="basin water (C = V*rho*c_p) cooled by the tower (G) toward coolant_c "
        "(the wet-bulb temperature plus the tower's approach)",
    )
    basin_level_m: PositiveFloat = Field(
        4.0, description="z: the full basin's water level above the impeller eyes"
    )
    basin_depth_m: PositiveFloat = Field(
        8.0, description="water depth of the full basin (the most a falling level can lose)"
    )
    suction_resistance_s2_per_m5: NonNegativeFloat = Field(
        0.8, description="K_suction: head lost in one pump's suction line per (m^3/s)^2"
    )
    atmosphere_kpa: PositiveFloat = Field(101.325, description="pressure on the basin")

    def npsh_available_m(
        self, flow_per_pump_m3_s: float, temperature_c: float, level_loss_m: float = 0.0
    ) -> float:
        """NPSH_a at one pump's suction (see the module docstring)."""
        static_m = self.atmosphere_kpa * 1000.0 / PA_PER_M + self.basin_level_m - level_loss_m
        loss_m = self.suction_resistance_s2_per_m5 * flow_per_pump_m3_s * flow_per_pump_m3_s
        return static_m - loss_m - vapour_pressure_pa(temperature_c) / PA_PER_M

    def suction_pressure_kpa(self, flow_per_pump_m3_s: float, level_loss_m: float = 0.0) -> float:
        """Gauge pressure at a pump's suction flange (the basin's head less the line's loss)."""
        loss_m = self.suction_resistance_s2_per_m5 * flow_per_pump_m3_s * flow_per_pump_m3_s
        return (self.basin_level_m - level_loss_m - loss_m) * PA_PER_M / 1000.0

    def return_c(self, basin_c: float, power_w: float, flow_m3_s: float) -> float:
        """The water behind the valve, back to the tower: heated by the absorbed power."""
        rise = power_w / (WATER_DENSITY_KG_M3 * WATER_CP_J_KG_K * flow_m3_s)
        return min(basin_c + rise, BOILING_C)
