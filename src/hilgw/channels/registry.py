"""The channel registry: every channel and command of a bench, expanded and numbered.

It is built from the profile's acquisition section once and never changes; the CAN,
Modbus and Zenoh endpoints, the exporters and the runtime all read it, so no endpoint
keeps its own channel list. Problems (duplicate names, bad quantities, encodings that
cannot hold a range) are collected and raised together as one ConfigError.
"""

from __future__ import annotations

import re
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Literal

from hilgw.channels.conversion import LinearConversion
from hilgw.channels.schema import (
    AcquisitionParams,
    AnalogChannelParams,
    CanPlacement,
    ChannelBase,
    CommandParams,
    DiscreteChannelParams,
    EncodingParams,
    ModbusPlacement,
    RcpChannelParams,
)
from hilgw.errors import ConfigError

Group = Literal["scp", "discrete", "rcp", "command"]
NAME = re.compile(r"^[a-z][a-z0-9_]*$")


@dataclass(frozen=True, slots=True)
class ChannelSpec:
    """One channel or command, as every endpoint sees it."""

    index: int
    name: str
    group: Group
    unit: str
    low: float
    high: float
    rate_hz: float
    conversion: LinearConversion
    description: str
    sensor: str
    quantity: str | None
    instance: int
    field: str  # where it is defined in the profile, for error messages
    params: AnalogChannelParams | DiscreteChannelParams | RcpChannelParams | CommandParams
    can: CanPlacement | None
    modbus: ModbusPlacement | None
    zenoh_key: str | None
    fieldbuses: frozenset[str] = frozenset(("can", "modbus", "zenoh"))

    @property
    def is_input(self) -> bool:
        """Measurements flow to the controller; commands flow from it."""
        return self.group != "command"


def _conversion(encoding: EncodingParams, low: float, high: float) -> LinearConversion:
    return LinearConversion.for_range(
        low, high, encoding.bits, encoding.signed, encoding.resolution
    )


class ChannelRegistry:
    """All channels in a fixed order: SCP analog, discrete, RCP, then commands."""

    def __init__(self, channels: Sequence[ChannelSpec]) -> None:
        self.channels = tuple(channels)
        self._by_name = {channel.name: channel for channel in self.channels}

    def __iter__(self) -> Iterator[ChannelSpec]:
        return iter(self.channels)

    def __len__(self) -> int:
        return len(self.channels)

    def __getitem__(self, name: str) -> ChannelSpec:
        try:
            return self._by_name[name]
        except KeyError:
            raise KeyError(f"no channel named '{name}'") from None

    def __contains__(self, name: object) -> bool:
        return name in self._by_name

    def group(self, *groups: Group) -> list[ChannelSpec]:
        """The channels of the given groups, in registry order."""
        return [channel for channel in self.channels if channel.group in groups]

    def on(self, fieldbus: str, *groups: Group) -> list[ChannelSpec]:
        """The channels of the given groups (all if none) that ``fieldbus`` carries."""
        return [
            channel
            for channel in self.channels
            if fieldbus in channel.fieldbuses and (not groups or channel.group in groups)
        ]

    @classmethod
    def build(
        cls, acquisition: AcquisitionParams, quantities: set[str], source: str = ""
    ) -> ChannelRegistry:
        """Expand and check every entry; ``quantities`` are the names a channel may read."""
        problems: list[tuple[str, str]] = []
        specs: list[ChannelSpec] = []
        sections: list[tuple[str, Group, Sequence[ChannelBase]]] = [
            ("scp", "scp", acquisition.scp),
            ("discrete", "discrete", acquisition.discrete),
            ("rcp", "rcp", acquisition.rcp),
            ("commands", "command", acquisition.commands),
        ]
        known = quantities | set(acquisition.quantities)
        for section, group, entries in sections:
            for k, entry in enumerate(entries):
                field = f"acquisition.{section}.{k}"
                for spec in _expand(entry, group, field, len(specs), acquisition):
                    specs.append(spec)
                    if spec.quantity is not None and spec.quantity not in known:
                        problems.append(
                            (f"{field}.quantity", f"unknown quantity '{spec.quantity}'")
                        )
        seen: dict[str, str] = {}
        for spec in specs:
            if not NAME.match(spec.name):
                problems.append((spec.field, f"channel name '{spec.name}' is not snake_case"))
            if spec.name in seen:
                problems.append(
                    (spec.field, f"duplicate channel name '{spec.name}' (also {seen[spec.name]})")
                )
            seen.setdefault(spec.name, spec.field)
            if spec.group != "rcp" and not spec.conversion.holds(spec.low, spec.high):
                c = spec.conversion
                problems.append(
                    (
                        f"{spec.field}.encoding",
                        f"{spec.name}: a {c.bits}-bit code at {c.scale:g} per count holds "
                        f"{c.value_min:g}..{c.value_max:g} {spec.unit}, not the range "
                        f"{spec.low:g}..{spec.high:g}",
                    )
                )
        if problems:
            raise ConfigError(
                problems[0][1], source=source, field=problems[0][0], problems=problems
            )
        return cls(specs)


def _instance(template: str, count: int, instance: int) -> str:
    """``template`` with ``{i}`` filled in (1-based) for a counted entry."""
    return template.format(i=instance + 1) if count > 1 else template


def _expand(
    entry: ChannelBase, group: Group, field: str, first_index: int, acquisition: AcquisitionParams
) -> Iterator[ChannelSpec]:
    for instance in range(entry.count):
        name = _instance(entry.name, entry.count, instance)
        sensor: str
        if isinstance(entry, AnalogChannelParams):
            low, high = entry.range
            unit, rate, sensor = entry.unit, entry.rate_hz, entry.sensor.kind
            conversion = _conversion(entry.encoding, low, high)
            quantity: str | None = _instance(entry.quantity, entry.count, instance)
        elif isinstance(entry, DiscreteChannelParams):
            low, high, unit, rate, sensor = 0.0, 1.0, "", entry.rate_hz, "contact"
            conversion = LinearConversion(1.0, 0.0, 1)
            quantity = _instance(entry.quantity, entry.count, instance)
        elif isinstance(entry, RcpChannelParams):
            low, high = entry.range
            unit, rate, sensor = entry.unit, acquisition.rcp_sample_rate_hz, entry.kind
            conversion = LinearConversion.for_range(low, high, 16, signed=True)
            quantity = None
        elif isinstance(entry, CommandParams):
            low, high = entry.range
            unit, rate, sensor = entry.unit, 0.0, entry.kind
            encoding = entry.encoding
            if entry.kind == "discrete":
                encoding = encoding.model_copy(update={"bits": 1, "resolution": 1.0})
            elif entry.kind in ("enum", "counter") and encoding.resolution is None:
                encoding = encoding.model_copy(update={"resolution": 1.0})  # integers
            conversion = _conversion(encoding, low, high)
            quantity = None
        else:  # pragma: no cover - the schema admits no other kind
            raise TypeError(type(entry).__name__)
        yield ChannelSpec(
            index=first_index + instance,
            name=name,
            group=group,
            unit=unit,
            low=low,
            high=high,
            rate_hz=rate,
            conversion=conversion,
            description=entry.description,
            sensor=sensor,
            quantity=quantity,
            instance=instance,
            field=field,
            params=entry,
            can=entry.can,
            modbus=entry.modbus,
            zenoh_key=entry.zenoh.key if entry.zenoh else None,
            fieldbuses=frozenset(entry.fieldbuses),
        )
