"""Parameters, commands and fault switches of the pump scheme (Fig. 5).

Kept apart from the equations,
:mod:`hilgw.plant.loads.water_pump`, which the optional compiled build
(``HILGW_MYPYC=1 pip install .``) compiles with mypyc: pydantic models and dataclasses on
interpreted bases do not compile, so this module stays Python in every build.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar, Literal

from pydantic import Field, model_validator

from hilgw.plant.faults import FaultSwitches
from hilgw.plant.loads.base_params import DeviceParams
from hilgw.plant.loads.electric_params import ReducerParams
from hilgw.plant.loads.recycled_water import RecycledWaterParams
from hilgw.schema import Fraction, NonNegativeFloat, PositiveFloat, StrictModel

if TYPE_CHECKING:  # the equations' module imports this one
    from hilgw.plant.loads.water_pump import WaterPumpSet


class PumpParams(StrictModel):
    """One centrifugal pump of the parallel set, at its rated speed."""

    rated_speed_rpm: PositiveFloat = Field(1480.0, description="n0 of the curve")
    shutoff_head_m: PositiveFloat = Field(320.0, description="H0: head at zero flow and n0")
    head_coefficient_s2_per_m5: PositiveFloat = Field(
        50.0, description="k in H = H0*r^2 - k*Q_pump^2"
    )
    bep_flow_m3_s: PositiveFloat = Field(1.0, description="Q_bep: flow of best efficiency at n0")
    best_efficiency: float = Field(0.85, gt=0.0, le=1.0, description="eta_max at the best point")
    npsh_required_bep_m: PositiveFloat = Field(7.0, description="NPSH_r at the best point and n0")
    npsh_required_shutoff_share: Fraction = Field(
        0.4, description="s: NPSH_r at zero flow as a share of the best point's"
    )
    runout_flow_share: float = Field(
        1.5, gt=1.0, lt=2.0, description="q at the curve's end (runout): eta stops falling"
    )
    rotor_inertia_kg_m2: PositiveFloat = Field(40.0, description="one pump rotor with coupling")

    @model_validator(mode="after")
    def _check_monotone(self) -> PumpParams:
        if self.shutoff_head_m <= 4.0 * self.head_coefficient_s2_per_m5 * self.bep_flow_m3_s**2:
            raise ValueError(
                "shutoff_head_m must exceed 4*head_coefficient*bep_flow^2 "
                "(else the torque would fall as the valve opens)"
            )
        return self


class ControlValveParams(StrictModel):
    """The equal-percentage control valve and its electric actuator."""

    flow_coefficient_open: PositiveFloat = Field(
        0.38, description="C_open: m^3/s per sqrt(m of head) at full opening"
    )
    rangeability: float = Field(30.0, gt=1.0, description="R of C = C_open*(R^u - 1)/(R - 1)")
    time_constant_s: PositiveFloat = Field(0.5, description="actuator lag")
    rate_per_s: PositiveFloat = Field(0.1, description="stroke rate (a 10 s full stroke)")


class LineParams(StrictModel):
    """The system curve and the water column of the discharge line."""

    static_head_m: NonNegativeFloat = Field(10.0, description="H_st: tower inlet above basin")
    pipe_resistance_s2_per_m5: NonNegativeFloat = Field(
        1.0, description="K_pipe: pipe, fittings and tower nozzles per (m^3/s)^2 of Q"
    )
    bypass_flow_coefficient: NonNegativeFloat = Field(
        0.045, description="C_bypass: the minimum-flow line, m^3/s per sqrt(m)"
    )
    length_m: PositiveFloat = Field(250.0, description="L of the water column")
    area_m2: PositiveFloat = Field(1.13, description="A: bore of the line (1.2 m)")


class WaterPumpParams(DeviceParams):
    """Four double-suction pumps of ~3 MW behind a 4.4:1 reducer (see the profile)."""

    kind: Literal["water_pump"] = "water_pump"
    pump_count: int = Field(4, ge=1, le=8, description="pumps installed in parallel")
    pumps_in_service: int = Field(4, ge=0, le=8, description="the setting at start")
    reducer: ReducerParams = ReducerParams(ratio=4.4, efficiency=0.98)
    reducer_inertia_kg_m2: PositiveFloat = Field(6.0, description="referred to the free turbine")
    max_pump_speed_rpm: PositiveFloat = Field(1650.0, description="the pumps' overspeed limit")
    changeover_time_s: PositiveFloat = Field(
        20.0, description="one pump's switch in or out: its discharge valve's stroke"
    )
    friction_nm: NonNegativeFloat = 60.0
    friction_smoothing_rpm: PositiveFloat = 5.0
    cavitation_collapse_m: PositiveFloat = Field(
        3.0, description="margin below zero at which the head has broken down completely"
    )
    pump: PumpParams = PumpParams()
    valve: ControlValveParams = ControlValveParams()
    line: LineParams = LineParams()
    water: RecycledWaterParams = RecycledWaterParams()

    @model_validator(mode="after")
    def _check_service(self) -> WaterPumpParams:
        if self.pumps_in_service > self.pump_count:
            raise ValueError("pumps_in_service must not exceed pump_count")
        return self

    def build(self) -> WaterPumpSet:
        from hilgw.plant.loads.water_pump import WaterPumpSet

        return WaterPumpSet(self)


@dataclass(slots=True)
class PumpCommands:
    """The valve position (0 closed, 1 open) and how many pumps are in service."""

    valve: float = 0.0
    pumps_in_service: int = 4


@dataclass(slots=True)
class PumpFaults(FaultSwitches):
    """Fault switches of the pump scheme (healthy by default).

    * ``cooling_tower_lost`` - the tower's fans and spray fail (or its water bypasses the
      fill): G = 0, the basin heats at P/C without limit, the vapour pressure rises and
      the return water reaches its over-temperature trip.
    * ``basin_level_loss_m`` - the basin's level falls (make-up water lost, a drain left
      open): the suction head, NPSH_available and the cavitation margin fall by this
      many metres. Severity s in 0..1 maps to s * basin_depth_m: at s = 1 the basin is
      empty (the pumps' eyes are above its floor: they would lift the water).
    * ``valve_stuck`` - the control valve's actuator freezes where it is.
    """

    non_negative: ClassVar[tuple[str, ...]] = ("basin_level_loss_m",)

    cooling_tower_lost: bool = False
    basin_level_loss_m: float = 0.0
    valve_stuck: bool = False
