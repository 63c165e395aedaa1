"""Everything generated from one profile: the channel registry, the CAN layout (and so
the DBC), the Modbus register map and the Zenoh keys, with every problem found.

``hilgw profile check`` reports these problems; the runtime refuses a profile with any.
"""

from __future__ import annotations

from dataclasses import dataclass

from hilgw.channels.acquisition import GATEWAY_QUANTITIES, rms_quantity
from hilgw.channels.registry import ChannelRegistry
from hilgw.endpoints.can.layout import CanLayout, build_layout
from hilgw.endpoints.modbus.register_map import RegisterMap, build_register_map
from hilgw.endpoints.zenoh.keys import KeyEntry, build_keys
from hilgw.errors import ConfigError
from hilgw.plant.ambient import Ambient
from hilgw.plant.loads import build_device
from hilgw.plant.plant import Plant
from hilgw.profile.schema import Profile
from hilgw.runtime.protection import channel_problems


def plant_quantities(profile: Profile) -> set[str]:
    """Every quantity a channel may read: the plant's snapshot keys, RCP RMS values and the
    gateway's status record."""
    device = build_device(profile.loading_device) if profile.loading_device else None
    names = set(Plant(profile.engine, device, Ambient()).snapshot()) | GATEWAY_QUANTITIES
    names |= {
        rms_quantity(spec.name.format(i=k + 1) if spec.count > 1 else spec.name)
        for spec in profile.acquisition.rcp
        for k in range(spec.count)
    }
    return names


def build_registry(profile: Profile, source: str = "") -> ChannelRegistry:
    """The channel registry of a profile (raises ConfigError listing every problem)."""
    return ChannelRegistry.build(profile.acquisition, plant_quantities(profile), source)


@dataclass(slots=True)
class ProfileArtifacts:
    """The generated views of one profile."""

    profile: Profile
    registry: ChannelRegistry
    can: CanLayout
    modbus: RegisterMap
    zenoh: list[KeyEntry]
    problems: list[tuple[str, str]]

    def raise_problems(self, source: str = "") -> None:
        """Raise one ConfigError listing every problem, if there are any."""
        if self.problems:
            field, message = self.problems[0]
            raise ConfigError(message, source=source, field=field, problems=self.problems)


def build_artifacts(profile: Profile, source: str = "") -> ProfileArtifacts:
    """Build every view and collect every problem (registry problems raise at once)."""
    registry = build_registry(profile, source)
    endpoints = profile.endpoints
    can = build_layout(registry, endpoints.can)
    modbus = build_register_map(registry, endpoints.modbus)
    keys, key_problems = build_keys(registry, endpoints.zenoh, profile.bench.id)
    problems = [*can.problems, *modbus.problems, *key_problems]
    problems += channel_problems(profile.protection, registry)
    return ProfileArtifacts(profile, registry, can, modbus, keys, problems)
