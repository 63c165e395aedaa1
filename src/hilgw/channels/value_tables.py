"""What a channel's raw values mean, for every fieldbus's documentation: the names of an
enumerated channel's values and how a counter wraps.

The DBC's ``VAL_`` tables and comments, the Modbus map's value column and the Zenoh key
document all say the same, because they all read it here (the channel registry's
neutral middle), not from one another.
"""

from __future__ import annotations

from collections.abc import Sequence

from hilgw.channels.registry import ChannelSpec
from hilgw.channels.schema import AcquisitionParams, AnalogChannelParams, CommandParams
from hilgw.control.start_sequence import SEQUENCE_STATES

#: the gateway status channel ``gateway_time_mode``'s codes
TIME_MODE_CODES: dict[str, int] = {"fast": 0, "realtime": 1, "lockstep": 2}
#: the bench's states, in the order of their codes on ``gateway_bench_state``: the ICD's
#: state machine (:data:`hilgw.profile.icd.STATES` says what each one means)
BENCH_STATES: tuple[str, ...] = ("waiting", "controlled", "running", "tripped")
#: ``gateway_sequence_state``'s codes: the start sequence's states in the sequence's order
SEQUENCE_CODES: dict[str, int] = {state: code for code, state in enumerate(SEQUENCE_STATES)}
#: ``gateway_trip_cause`` 0: no trip latched (the profile's trips follow from 1)
NO_TRIP = "none"
WRAPPING_COUNTERS = {
    "gateway_cycle": "+1 per runtime cycle",
    "gateway_overruns": "+1 per runtime deadline missed",
    "gateway_rejected_commands": "+1 per command rejected on any endpoint",
}
DISCRETE_CHOICES = {0: "inactive", 1: "active"}
DISCRETE_COMMAND_CHOICES = {0: "idle", 1: "request"}


def trip_cause_codes(trips: Sequence[str]) -> dict[str, int]:
    """``gateway_trip_cause``'s codes: 0 none, then each of the profile's trips from 1 in
    the protection section's order (what the first-out trip's name maps to)."""
    return {name: code for code, name in enumerate((NO_TRIP, *trips))}


def name_trip_causes(acquisition: AcquisitionParams, trips: Sequence[str]) -> None:
    """Give every channel reading ``gateway_trip_cause`` the value table of the profile's
    ``trips`` (called by the profile once it is read: the trips are the protection
    section's, which the channel's own entry cannot see). A trip named like code 0
    would make the cause ambiguous: refused."""
    if NO_TRIP in trips:
        raise ValueError(f"a trip may not be named '{NO_TRIP}' (trip_cause 0: no trip)")
    table = {code: name for name, code in trip_cause_codes(trips).items()}
    for entry in acquisition.scp:
        if entry.quantity == "gateway_trip_cause":
            entry.set_choices(table)


def value_table(spec: ChannelSpec) -> dict[int, str]:
    """The names of an enumerated channel's raw values ({} when it is not enumerated):
    a command's choices, the gateway's time mode, bench state, start-sequence state and
    trip cause, 0/1 of a discrete channel or command."""
    if isinstance(spec.params, CommandParams):
        if spec.params.choices:
            return dict(sorted(spec.params.choices.items()))
        if spec.params.kind == "discrete":
            return dict(DISCRETE_COMMAND_CHOICES)
        return {}
    if spec.group == "discrete":
        return dict(DISCRETE_CHOICES)
    if spec.quantity == "gateway_time_mode":
        return {code: mode for mode, code in sorted(TIME_MODE_CODES.items(), key=lambda m: m[1])}
    if spec.quantity == "gateway_bench_state":
        return dict(enumerate(BENCH_STATES))
    if spec.quantity == "gateway_sequence_state":
        return dict(enumerate(SEQUENCE_STATES))
    if isinstance(spec.params, AnalogChannelParams):
        return dict(spec.params.choices)
    return {}


def wrap_note(spec: ChannelSpec) -> str:
    """How a counter channel counts and wraps ("" for other channels)."""
    conv = spec.conversion
    if spec.quantity in WRAPPING_COUNTERS:
        how = WRAPPING_COUNTERS[spec.quantity]
    elif isinstance(spec.params, CommandParams) and spec.params.kind == "counter":
        how = "the controller counts +1 per frame"
    else:
        return ""
    return (
        f"Wrapping counter, {conv.bits}-bit {'signed' if conv.signed else 'unsigned'}: "
        f"{how}, {spec.high:.0f} + 1 wraps to {spec.low:.0f} (take differences modulo "
        f"{spec.high - spec.low + 1:.0f})."
    )
