"""Zenoh settings of a profile."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from hilgw.plant.params import StrictModel


class ZenohParams(StrictModel):
    """Session mode, endpoints and the key prefix (scouting off unless asked for)."""

    enabled: bool = True
    prefix: str = Field("hilgw", pattern=r"^[A-Za-z0-9_-]+(/[A-Za-z0-9_-]+)*$")
    mode: Literal["peer", "client", "router"] = "peer"
    listen: list[str] = Field(default_factory=lambda: ["tcp/127.0.0.1:7447"])
    connect: list[str] = Field(default_factory=list)
    multicast_scouting: bool = False
    gossip_scouting: bool = False
