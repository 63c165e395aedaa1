"""Parameters and commands of the synchronous machine + electric power drive (Fig. 4).

Kept apart from the equations,
:mod:`hilgw.plant.loads.synchronous_drive`, which the optional compiled build
(``HILGW_MYPYC=1 pip install .``) compiles with mypyc: pydantic models and dataclasses on
interpreted bases do not compile, so this module stays Python in every build.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

from pydantic import Field

from hilgw.plant.loads.base_params import DeviceParams
from hilgw.plant.loads.electric_params import ReducerParams
from hilgw.plant.loads.thermal_params import ThermalNodeParams
from hilgw.schema import NonNegativeFloat, PositiveFloat

#: the stator winding of a ~16 MW air-water cooled machine: ~6 t of copper and insulation
#: (C ~ 2.4 MJ/K) cooled to 40 degC air; rated copper loss ~60 kW at a 60 K rise (G = 1 kW/K):
#: time constant 40 min
DEFAULT_WINDING = ThermalNodeParams(
    heat_capacity_j_per_k=2.4e6, conductance_w_per_k=1000.0, coolant_c=40.0
)

#: the converter's water-cooled heat sinks: ~400 kW of losses at rated power over a 30 K
#: rise above 35 degC cooling water (G = 13.3 kW/K), a few minutes' lag
DEFAULT_CONVERTER = ThermalNodeParams(
    heat_capacity_j_per_k=2.0e6, conductance_w_per_k=13300.0, coolant_c=35.0
)

if TYPE_CHECKING:  # the equations' module imports this one
    from hilgw.plant.loads.synchronous_drive import SynchronousDrive


class SynchronousDriveParams(DeviceParams):
    """A 16 MW, 2-pole synchronous machine with a 16 MW converter on a 10 kV network."""

    kind: Literal["synchronous_drive"] = "synchronous_drive"
    reducer: ReducerParams = ReducerParams(ratio=6500.0 / 3000.0)
    generator_inertia_kg_m2: PositiveFloat = 250.0
    pole_pairs: int = Field(1, ge=1, le=8)
    rated_speed_rpm: PositiveFloat = Field(3000.0, description="n_G at rated frequency")
    emf_v_per_rpm: PositiveFloat = Field(
        1.1547, description="k_E: phase EMF per rpm (6,000 V line at 3,000 rpm)"
    )
    stator_resistance_ohm: PositiveFloat = Field(0.008, description="R_S per phase")
    synchronous_inductance_h: NonNegativeFloat = Field(0.004, description="L_S per phase")
    core_loss_kw: NonNegativeFloat = Field(
        120.0, description="iron and excitation losses at rated speed (scale with n_G^2)"
    )
    max_torque_knm: PositiveFloat = Field(
        60.0, description="the drive's torque limit on the machine shaft"
    )
    max_power_kw: PositiveFloat = Field(16000.0, description="the drive's power limit")
    torque_time_constant_s: PositiveFloat = Field(
        0.03, description="T_d: the drive's current-loop lag of the air-gap torque"
    )
    converter_efficiency: float = Field(0.975, gt=0.0, le=1.0, description="eta_C")
    network_voltage_v: PositiveFloat = Field(10000.0, description="U_net, line (6 or 10 kV)")
    network_reactive_kvar: NonNegativeFloat = Field(
        250.0, description="Q_0: transformer magnetising and line filter, not compensated"
    )
    friction_nm: NonNegativeFloat = Field(60.0, description="on the free-turbine shaft")
    friction_smoothing_rpm: PositiveFloat = 5.0
    winding: ThermalNodeParams = Field(DEFAULT_WINDING, description="stator winding node")
    converter: ThermalNodeParams = Field(DEFAULT_CONVERTER, description="converter heat sinks")

    def build(self) -> SynchronousDrive:
        from hilgw.plant.loads.synchronous_drive import SynchronousDrive

        return SynchronousDrive(self)


@dataclass(slots=True)
class SynchronousDriveCommands:
    """The drive's torque reference (machine shaft) and its enable / network breaker."""

    torque_reference_knm: float = 0.0
    drive_enabled: bool = True
