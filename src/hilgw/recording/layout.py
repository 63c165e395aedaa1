"""What is recorded, named once: the SCP, RCP and command channels with their metadata,
read from the neutral channel registry (the same one every fieldbus endpoint reads)."""

from __future__ import annotations

from dataclasses import dataclass

from hilgw.channels.acquisition import Acquisition
from hilgw.channels.registry import ChannelSpec

Properties = dict[str, str | float | int | bool]


def channel_properties(spec: ChannelSpec) -> Properties:
    """The TDMS properties of one channel (unit, range, sensor, description, rate)."""
    return {
        "unit": spec.unit,
        "unit_string": spec.unit,  # the name NI readers (DIAdem, LabVIEW) look for
        "range_low": float(spec.low),
        "range_high": float(spec.high),
        "sensor": spec.sensor,
        "description": spec.description,
        "rate_hz": float(spec.rate_hz),
        "channel_group": spec.group,
    }


@dataclass(frozen=True, slots=True)
class RecordingLayout:
    """The channels of a recording, in the order of the readings they come from."""

    scp: tuple[ChannelSpec, ...]
    rcp: tuple[ChannelSpec, ...]
    commands: tuple[ChannelSpec, ...]
    rcp_rate_hz: float
    rcp_block_samples: int

    @classmethod
    def of(cls, acquisition: Acquisition, command_names: list[str]) -> RecordingLayout:
        """The layout of a bench's lower level; ``command_names`` in the order of the
        command values recorded (``CommandState.values``)."""
        registry = acquisition.registry
        return cls(
            scp=tuple(acquisition.scp.specs),
            rcp=tuple(acquisition.rcp.specs),
            commands=tuple(registry[name] for name in command_names),
            rcp_rate_hz=float(acquisition.params.rcp_sample_rate_hz),
            rcp_block_samples=acquisition.block_samples,
        )

    @property
    def scp_names(self) -> list[str]:
        return [spec.name for spec in self.scp]

    @property
    def command_names(self) -> list[str]:
        return [spec.name for spec in self.commands]
