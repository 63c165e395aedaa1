"""The device profile schema (pydantic): bench identity, plant, controllers, settings.

Each physics or control module owns the schema of its own parameters; this module only
composes them, so a parameter is described once, next to the equation that uses it.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Annotated, Literal

from pydantic import Field, model_validator

from hilgw.channels.schema import AcquisitionParams
from hilgw.channels.value_tables import name_trip_causes
from hilgw.control.dynamometer_params import DynamometerParams
from hilgw.control.governor_params import GovernorParams
from hilgw.control.start_sequence import StartSequenceParams
from hilgw.control.torque_loops_params import TorqueLoopParams
from hilgw.endpoints.registry import EndpointsParamsBase, endpoint_kinds, endpoints_model
from hilgw.limits import BENCH_ID_PATTERN
from hilgw.plant.gas_turbine_params import GasTurbineParams
from hilgw.plant.loads.dc_generator_params import DcGeneratorParams
from hilgw.plant.loads.dc_inverter_params import DcInverterParams
from hilgw.plant.loads.hydraulic_brake_params import HydraulicBrakeParams
from hilgw.plant.loads.synchronous_drive_params import SynchronousDriveParams
from hilgw.plant.loads.synchronous_generator_params import SynchronousGeneratorParams
from hilgw.plant.loads.water_pump_params import WaterPumpParams
from hilgw.profile.runtime_params import RuntimeParams
from hilgw.protection.params import ProtectionParams
from hilgw.schema import PositiveFloat, StrictModel

LoadingDeviceParams = Annotated[
    # the six loading schemes of the paper's §2 (Figs. 1-6), one line each
    HydraulicBrakeParams  # Fig. 6, §2.2.2
    | DcGeneratorParams  # Fig. 1, §2.1.1
    | DcInverterParams  # Fig. 2, §2.1.2
    | SynchronousGeneratorParams  # Fig. 3, §2.1.3
    | SynchronousDriveParams  # Fig. 4, §2.1.4
    | WaterPumpParams,  # Fig. 5, §2.2.1
    Field(discriminator="kind"),
]


class BenchIdentity(StrictModel):
    """Who this bench is; ``id`` becomes part of fieldbus names, so it is restricted."""

    id: str = Field(pattern=BENCH_ID_PATTERN)
    name: str
    description: str = ""


class AmbientParams(StrictModel):
    """Default engine inlet conditions (a scenario may override them)."""

    temperature_c: float = Field(15.0, ge=-90.0, le=70.0)
    pressure_kpa: float = Field(101.325, ge=50.0, le=120.0)


class SimulationParams(StrictModel):
    """Solver and save steps (paper §4.3); the simulation time comes from the scenario."""

    solver_step_s: PositiveFloat = 0.01
    save_step_s: PositiveFloat = 0.1


class ControllersParams(StrictModel):
    """The internal reference controllers."""

    governor: GovernorParams = GovernorParams()
    dynamometer: DynamometerParams = DynamometerParams()
    torque_loop: TorqueLoopParams = TorqueLoopParams()
    start_sequence: StartSequenceParams = StartSequenceParams()


# The fieldbus endpoints, one section per registered kind (hilgw.endpoints.registry):
# a new fieldbus adds its section by registering, not by a line here.
if TYPE_CHECKING:
    EndpointsParams = EndpointsParamsBase
else:
    EndpointsParams = endpoints_model(endpoint_kinds())


class Profile(StrictModel):
    """A whole bench."""

    schema_version: Literal[1] = 1
    bench: BenchIdentity
    ambient: AmbientParams = AmbientParams()
    engine: GasTurbineParams
    loading_device: LoadingDeviceParams | None = None
    controllers: ControllersParams = ControllersParams()
    simulation: SimulationParams = SimulationParams()
    acquisition: AcquisitionParams = AcquisitionParams()
    endpoints: EndpointsParams = Field(default_factory=EndpointsParams)
    runtime: RuntimeParams = RuntimeParams()
    protection: ProtectionParams = ProtectionParams()

    @model_validator(mode="after")
    def _check_model_parts(self) -> Profile:
        if self.engine.model == "bench":
            if self.engine.free_turbine is None:
                raise ValueError("engine.model 'bench' (eq. 7) needs engine.free_turbine")
            if self.loading_device is None:
                raise ValueError("engine.model 'bench' (eq. 7) needs a loading_device")
        elif self.engine.field_unit is None:
            raise ValueError("engine.model 'field' (eq. 8) needs engine.field_unit")
        return self

    @model_validator(mode="after")
    def _name_trip_causes(self) -> Profile:
        """The trip-cause status channel's value table is the protection's trips (0 none,
        then each trip in the section's order), so no profile types it twice."""
        name_trip_causes(self.acquisition, [trip.name for trip in self.protection.trips])
        return self
