"""Loading devices behind one interface (:class:`~hilgw.plant.loads.base.LoadingDevice`)."""

from __future__ import annotations

from hilgw.plant.loads.base import LoadingDevice
from hilgw.plant.loads.dc_generator import DcGenerator, DcGeneratorParams
from hilgw.plant.loads.hydraulic_brake import HydraulicBrake, HydraulicBrakeParams
from hilgw.plant.loads.synchronous_generator import (
    SynchronousGenerator,
    SynchronousGeneratorParams,
)


def build_device(
    params: HydraulicBrakeParams | DcGeneratorParams | SynchronousGeneratorParams,
) -> LoadingDevice:
    """A fresh device for the profile's ``loading_device`` section."""
    if isinstance(params, HydraulicBrakeParams):
        return HydraulicBrake(params)
    if isinstance(params, DcGeneratorParams):
        return DcGenerator(params)
    return SynchronousGenerator(params)
