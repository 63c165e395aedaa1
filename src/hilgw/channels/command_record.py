"""The commands the runtime reads, declared once, as a typed record.

A controller's commands arrive by channel name (a fieldbus frame decodes into checked
values per command channel). The runtime does not read them back by string: at each
cycle boundary the accepted values land in :class:`ControllerCommands`, whose fields
*are* the declaration of what the runtime needs. ``hilgw profile check`` compares a
profile's command channels with it (:func:`command_problems`): a profile that offers an
external controller commands must offer all of these, and a command channel that neither
the runtime nor the loading device reads is a typo, not a silent no-op.

Device-specific commands (the brake's valve positions in loading mode ``valves``) are the
loading device's own declaration (``LoadingDevice.direct_commands``).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, fields

#: a level command (start, stop, trip_reset) is on from this value
ON_LEVEL = 0.5


@dataclass(slots=True)
class ControllerCommands:
    """The newest accepted value of every command the runtime reads.

    Modes are enum codes of the profile's command channels: ``governor_mode`` 0..3 (off,
    angle, n_t, power), ``loading_mode`` 0..5 (off, speed, torque, power, cubic, valves).
    ``start``/``stop`` act on their rising edges, ``trip_reset`` while on, ``heartbeat``
    on every change."""

    governor_mode: float = 0.0
    loading_mode: float = 0.0
    a_diz_deg: float = 0.0
    n_t_setpoint_rpm: float = 0.0
    power_setpoint_kw: float = 0.0
    speed_setpoint_rpm: float = 0.0
    torque_setpoint_knm: float = 0.0
    load_power_setpoint_kw: float = 0.0
    heartbeat: float = 0.0
    start: float = 0.0
    stop: float = 0.0
    trip_reset: float = 0.0

    def update(self, values: Mapping[str, float]) -> None:
        """Take the values of the commands this record holds (others are ignored)."""
        for name, value in values.items():
            if name in RUNTIME_COMMANDS:
                setattr(self, name, value)

    @property
    def start_on(self) -> bool:
        return self.start >= ON_LEVEL

    @property
    def stop_on(self) -> bool:
        return self.stop >= ON_LEVEL

    @property
    def trip_reset_on(self) -> bool:
        return self.trip_reset >= ON_LEVEL


#: the names of the commands the runtime reads (a profile's command channels' names)
RUNTIME_COMMANDS: frozenset[str] = frozenset(f.name for f in fields(ControllerCommands))


def command_problems(
    command_channels: Iterable[str], device_commands: Iterable[str] = ()
) -> list[tuple[str, str]]:
    """(field, reason) for every runtime command a profile with commands lacks, and for
    every command channel nothing reads. A profile without command channels (internal
    controllers only, offline runs) has none."""
    names = list(command_channels)
    if not names:
        return []
    known = RUNTIME_COMMANDS | set(device_commands)
    problems = [
        (
            "acquisition.commands",
            f"no command channel '{name}': an external controller could not set it "
            f"(the runtime reads {', '.join(sorted(RUNTIME_COMMANDS))})",
        )
        for name in sorted(RUNTIME_COMMANDS - set(names))
    ]
    problems += [
        (
            "acquisition.commands",
            f"command channel '{name}' is read by neither the runtime nor the loading "
            f"device (known: {', '.join(sorted(known))})",
        )
        for name in names
        if name not in known
    ]
    return problems
