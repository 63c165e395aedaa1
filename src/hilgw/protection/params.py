"""The protection section of a profile: trips as k-out-of-n votes on measured channels.

The schema sits below the profile (which composes it) and the runtime's protection system
(:mod:`hilgw.runtime.protection`, which enforces it), so neither imports the other to read
it. :func:`channel_problems` checks a profile's trips against its channel registry, for
``hilgw profile check``.

``faulted_channels`` says how a channel whose own diagnostics report it failed (the NE43
fault bits of a 4-20 mA loop: below 3.6 mA or above 21 mA; a thermocouple's burnout)
votes. Its value then says nothing about the process, so it must not vote by accident:

``trip``     it votes toward the trip (de-energise to trip, the fail-safe default of a
             safety function on a detected fault, IEC 61511-1 11.3; API 670 treats a
             failed overspeed sensor as a trip vote). A 2-out-of-3 with one channel in
             fault trips when one of the two healthy ones does (it degrades to 1oo2,
             IEC 61508-6's 2oo3 with diagnostics); two in fault trip at once.
``exclude``  it leaves the vote, which becomes k out of the healthy channels (k capped
             at their number): a 2oo3 degrades to 2oo2, a 2oo2 to 1oo1, keeping the
             bench running on a broken wire (API 670's "transducer not OK" bypass of
             vibration monitors). With no healthy channel left the trip fires: nothing
             measures the quantity any more.

Either way the protection emits an event when a trip's channel enters or leaves fault.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from hilgw.channels.registry import ChannelRegistry
from hilgw.schema import NonNegativeFloat, PositiveFloat, StrictModel

TRIP_NAME = r"^[a-z][a-z0-9_]*$"

#: how a channel in NE43 fault votes (see the module docstring)
FaultedChannels = Literal["trip", "exclude"]


class ArmingParams(StrictModel):
    """A trip is armed only while ``channel`` reads above ``above``."""

    channel: str
    above: float


class TripParams(StrictModel):
    """One trip: ``vote`` out of ``channels`` beyond the threshold for ``delay_s``."""

    name: str = Field(pattern=TRIP_NAME)
    description: str = ""
    enabled: bool = True
    channels: list[str] = Field(min_length=1, description="SCP channels of the registry")
    vote: int = Field(1, ge=1, description="k of a k-out-of-n vote")
    above: float | None = Field(None, description="trip when a reading is above this")
    below: float | None = Field(None, description="trip when a reading is below this")
    delay_s: NonNegativeFloat = Field(0.0, description="persistence before the trip fires")
    armed_when: ArmingParams | None = None
    limit_rpm: PositiveFloat | None = Field(
        None, description="never-exceed speed this (overspeed) trip protects"
    )
    faulted_channels: FaultedChannels | None = Field(
        None,
        description="a channel in NE43 fault votes to trip or is excluded "
        "(none: the protection's faulted_channels)",
    )
    while_tripped: bool = Field(
        True,
        description="evaluated while the protection is tripped; false for a condition the "
        "shutdown itself causes (the shut-off valve puts the flame out before the regulator "
        "has closed), which must not hold the reset off",
    )

    @model_validator(mode="after")
    def _check_trip(self) -> TripParams:
        if (self.above is None) == (self.below is None):
            raise ValueError("give exactly one of above and below")
        if self.vote > len(self.channels):
            raise ValueError(f"vote {self.vote} exceeds the {len(self.channels)} channels")
        if len(set(self.channels)) != len(self.channels):
            raise ValueError("a channel is listed twice")
        if self.limit_rpm is not None and (self.above is None or self.above >= self.limit_rpm):
            raise ValueError("limit_rpm needs an 'above' threshold below it")
        return self


class ProtectionParams(StrictModel):
    """The protection system of a bench (no trips: nothing is protected)."""

    enabled: bool = True
    stop_rate_rpm_s: PositiveFloat = Field(
        500.0, description="speed ramp of the shutdown (the brake loads as hard as it can)"
    )
    standstill_rpm: dict[str, PositiveFloat] = Field(
        default_factory=dict,
        description="speed channels and the reading below which the shutdown is complete",
    )
    faulted_channels: FaultedChannels = Field(
        "trip",
        description="how a channel in NE43 fault votes unless a trip says otherwise: "
        "toward the trip (fail-safe) or excluded from the vote",
    )
    flame_scanners: list[str] = Field(
        default_factory=list,
        description="discrete flame-detector channels the start sequence reads light-off "
        "and flame loss from (one seeing flame: lit; empty: the plant's own flame)",
    )
    trips: list[TripParams] = Field(default_factory=list)

    @model_validator(mode="after")
    def _check_protection(self) -> ProtectionParams:
        names = [trip.name for trip in self.trips]
        duplicates = sorted({name for name in names if names.count(name) > 1})
        if duplicates:
            raise ValueError(f"duplicate trip names {duplicates}")
        if self.trips and not self.standstill_rpm:
            raise ValueError("standstill_rpm must name the speed channels of a shutdown")
        return self


def channel_problems(params: ProtectionParams, registry: ChannelRegistry) -> list[tuple[str, str]]:
    """Every protection channel that is no SCP channel of ``registry``, as (field, reason):
    ``hilgw profile check`` lists them all, the gateway refuses to start on the first."""
    if not params.enabled:
        return []
    names = {spec.name for spec in registry.group("scp", "discrete")}
    wanted = [(f"protection.standstill_rpm.{name}", name) for name in params.standstill_rpm]
    wanted += [(f"protection.flame_scanners.{j}", n) for j, n in enumerate(params.flame_scanners)]
    for k, trip in enumerate(params.trips):
        field = f"protection.trips.{k}"
        wanted += [(f"{field}.channels.{j}", name) for j, name in enumerate(trip.channels)]
        if trip.armed_when is not None:
            wanted.append((f"{field}.armed_when.channel", trip.armed_when.channel))
    problems = []
    for field, name in wanted:
        if name in names:
            continue
        if name in registry:
            problems.append(
                (field, f"'{name}' is a {registry[name].group} channel, not an SCP channel")
            )
        else:
            problems.append((field, f"'{name}' is no SCP channel of the registry"))
    return problems
