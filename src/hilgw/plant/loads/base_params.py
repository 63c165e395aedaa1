"""The base of every loading device's parameters: each kind builds its own device.

Kept apart from the equations,
:mod:`hilgw.plant.loads.base`, which the optional compiled build
(``HILGW_MYPYC=1 pip install .``) compiles with mypyc: pydantic models and dataclasses on
interpreted bases do not compile, so this module stays Python in every build.
"""

from __future__ import annotations

from abc import abstractmethod
from typing import TYPE_CHECKING, Any

from hilgw.schema import StrictModel

if TYPE_CHECKING:  # the equations' module imports this one
    from hilgw.plant.loads.base import LoadingDevice


class DeviceParams(StrictModel):
    """Base of a loading device's parameters: each kind builds its own device, so
    :func:`~hilgw.plant.loads.build_device` needs no list of kinds."""

    kind: str

    @abstractmethod
    def build(self) -> LoadingDevice[Any, Any]:
        """A fresh device with these parameters (standstill, healthy)."""
