"""CAN settings of a profile."""

from __future__ import annotations

from pydantic import Field

from hilgw.endpoints.registry import EndpointParams
from hilgw.schema import PositiveFloat


class CanParams(EndpointParams):
    """Bus, identifiers and layout rules of the CAN endpoint."""

    interface: str = "socketcan"
    channel: str = "vcan0"
    bitrate: int = Field(500_000, ge=10_000, le=1_000_000)
    extended_ids: bool = False
    command_base_id: int = Field(0x100, ge=0)
    measurement_base_id: int = Field(0x200, ge=0)
    command_cycle_ms: PositiveFloat = Field(10.0, description="the controller's send period")
    max_bus_load: float = Field(0.7, gt=0.0, le=1.0, description="share of the bit rate")
    gateway_node: str = Field("HILGW", pattern=r"^[A-Za-z_][A-Za-z0-9_]*$")
    controller_node: str = Field("CONTROLLER", pattern=r"^[A-Za-z_][A-Za-z0-9_]*$")
    command_checksum: bool = Field(True, description="CRC-8 in every command frame")
    max_counter_step: int = Field(
        7,
        ge=1,
        le=15,
        description="largest forward step of a command frame's 4-bit rolling counter "
        "accepted from one frame to the next (E2E P01's MaxDeltaCounterInit): 1 = no frame "
        "may be lost, 15 = only a repeat is refused",
    )
    sync_id: int = Field(0x080, ge=0, description="lockstep: uint16 LE = cycles to advance")
    sync_done_id: int = Field(
        0x081,
        ge=0,
        description="lockstep: sent once a SYNC's cycles have all run and their measurement "
        "frames are sent; uint16 LE cycles granted, uint32 LE bench cycle (mod 2**32)",
    )
