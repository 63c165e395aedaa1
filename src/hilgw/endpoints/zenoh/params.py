"""Zenoh settings of a profile."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import Field

from hilgw.endpoints.registry import EndpointParams
from hilgw.schema import PositiveFloat


class ZenohParams(EndpointParams):
    """Session mode, endpoints and the key prefix (scouting off unless asked for).

    ``tls``, ``access_control`` and ``config`` are passed to Zenoh as they are (its own
    configuration keys: ``transport/link/tls``, ``access_control``, and any other
    ``path: value``), so a deployment across machines is a profile change.
    """

    prefix: str = Field("hilgw", pattern=r"^[A-Za-z0-9_-]+(/[A-Za-z0-9_-]+)*$")
    mode: Literal["peer", "client", "router"] = "peer"
    listen: list[str] = Field(default_factory=lambda: ["tcp/127.0.0.1:7447"])
    connect: list[str] = Field(default_factory=list)
    multicast_scouting: bool = False
    gossip_scouting: bool = False
    tls: dict[str, Any] | None = Field(None, description="Zenoh's transport/link/tls section")
    access_control: dict[str, Any] | None = Field(None, description="Zenoh's access_control")
    config: dict[str, Any] = Field(
        # Zenoh's default of 2 batches holds ~10 ms of the RCP stream: a stall of its send
        # threads that long dropped blocks
        default_factory=lambda: {"transport/link/tx/queue/size/data": 16},
        description="more Zenoh configuration: {'path/to/key': value}",
    )
    snapshot_period_s: PositiveFloat = Field(0.001, description="the all-SCP snapshot: each cycle")
    overview_period_s: PositiveFloat = Field(
        # what an operator station draws (trends at 50 Hz): a station on the 1 kHz snapshot
        # spent 8 % of a core in Zenoh alone receiving 2 MB/s it then threw away
        0.02,
        description="the all-SCP snapshot for operator stations and dashboards (scp/overview)",
    )
    status_period_s: PositiveFloat = Field(0.1, description="the status record")
    rcp_puts_per_cycle: int = Field(
        4, ge=1, description="RCP channel blocks published per cycle (spreads a block's puts)"
    )
