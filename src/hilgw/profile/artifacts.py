"""Everything generated from one profile: the channel registry and each endpoint kind's
view of it (the CAN layout and so the DBC, the Modbus register map, the Zenoh keys, the
OPC UA address space), with every problem found.

``hilgw profile check`` reports these problems; the runtime refuses a profile with any.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, TypeVar

from hilgw.channels.acquisition import GATEWAY_QUANTITIES, rms_quantity
from hilgw.channels.command_record import command_problems
from hilgw.channels.registry import ChannelRegistry
from hilgw.endpoints.registry import Artifact, endpoint_kinds
from hilgw.errors import ConfigError
from hilgw.plant.ambient import Ambient
from hilgw.plant.loads import build_device
from hilgw.plant.plant import Plant
from hilgw.profile.schema import Profile
from hilgw.protection.params import channel_problems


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


T = TypeVar("T")


@dataclass(slots=True)
class ProfileArtifacts:
    """The generated views of one profile: the channel registry and, per enabled or not
    endpoint kind, its artifact (``views["can"]``: the CAN layout; also as attributes,
    ``artifacts.can``), with every problem found."""

    profile: Profile
    registry: ChannelRegistry
    views: dict[str, Artifact]
    problems: list[tuple[str, str]]

    def view(self, name: str, kind: type[T]) -> T:
        """The artifact of endpoint kind ``name``, checked to be a ``kind``."""
        artifact = self.views.get(name)
        if not isinstance(artifact, kind):
            raise ConfigError(f"no {kind.__name__} for endpoint kind '{name}'")
        return artifact

    def __getattr__(self, name: str) -> Any:
        try:
            return self.views[name]
        except KeyError:
            raise AttributeError(name) from None

    def raise_problems(self, source: str = "") -> None:
        """Raise one ConfigError listing every problem, if there are any."""
        if self.problems:
            field, message = self.problems[0]
            raise ConfigError(message, source=source, field=field, problems=self.problems)


def build_artifacts(profile: Profile, source: str = "") -> ProfileArtifacts:
    """Build every kind's view and collect every problem (registry problems raise at
    once). Each kind's artifact is built whether or not the kind is enabled: ``profile
    check`` reports a bad register map even in a profile that runs without Modbus."""
    registry = build_registry(profile, source)
    views: dict[str, Artifact] = {}
    problems: list[tuple[str, str]] = []
    for kind in endpoint_kinds():
        artifact = kind.build_artifact(registry, profile.endpoints.of(kind.name), profile.bench.id)
        views[kind.name] = artifact
        problems += artifact.problems
    problems += channel_problems(profile.protection, registry)
    device = build_device(profile.loading_device) if profile.loading_device else None
    direct = (
        [channel for channel, _ in (*device.direct_commands, *device.setting_commands)]
        if device
        else []
    )
    problems += command_problems((spec.name for spec in registry.group("command")), direct)
    return ProfileArtifacts(profile, registry, views, problems)
