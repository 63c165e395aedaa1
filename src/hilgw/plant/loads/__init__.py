"""Loading devices behind one interface (:class:`~hilgw.plant.loads.base.LoadingDevice`)."""

from __future__ import annotations

from typing import Any

from hilgw.plant.loads.base import LoadingDevice
from hilgw.plant.loads.base_params import DeviceParams


def build_device(params: DeviceParams) -> LoadingDevice[Any, Any]:
    """A fresh device for the profile's ``loading_device`` section (each kind's parameters
    build their own device)."""
    return params.build()
