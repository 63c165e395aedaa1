"""The DBC file generated from the CAN layout (cantools builds and writes it).

Written as Vector tools write it and cantools reads it by default: cp1252 bytes
(:func:`dbc_bytes`; characters cp1252 lacks become ASCII, see :func:`cp1252_text`), units
as engineers write them where cp1252 has the characters (``°C``, ``kN·m``, ``m³``, ``°``;
the profile keeps ASCII ``degC``, ``kN*m``, ``m3``, ``deg``).

Attributes (``BA_DEF_`` / ``BA_DEF_DEF_`` / ``BA_``) under the names Vector tools use:
``DBName``, ``BusType`` ("CAN"), ``Baudrate`` (the profile's bit rate), per frame
``GenMsgCycleTime`` (ms) and ``GenMsgSendType`` ("Cyclic"; the lockstep SYNC frame and its
acknowledgement SYNC_DONE are "Spontaneous": sent on demand), per signal
``GenSigStartValue`` (raw: the code of a command's default, of a measurement's 0 or the
range end nearest it).

Value tables (``VAL_``) for every enumerated signal: the governor and loading modes, the
gateway's time mode, the discrete channels and discrete commands (0/1). Every frame and
every signal has a comment (``CM_``): description, range and unit, rate, direction; the
counters state their width and wrap. Command frames add ``<FRAME>_Counter`` (the 4-bit
rolling counter; the rule the gateway checks is in its comment, see
:class:`hilgw.endpoints.can.codec.RollingCounter`) and, where the profile asks,
``<FRAME>_CRC``: CRC-8/SAE-J1850 (poly 0x1D, init 0xFF, xor-out 0xFF) over bytes 0-6.
"""

from __future__ import annotations

import re
import unicodedata
from collections import OrderedDict

from cantools.database.can import Bus, Database, Message, Node, Signal
from cantools.database.can.formats.dbc import (
    DbcAttribute,
    DbcAttributeDefinition,
    DbcSpecifics,
)
from cantools.database.conversion import BaseConversion
from cantools.database.namedsignalvalue import NamedSignalValue

from hilgw.channels.registry import ChannelSpec
from hilgw.channels.schema import CommandParams, DiscreteChannelParams
from hilgw.channels.value_tables import value_table, wrap_note
from hilgw.endpoints.can.layout import (
    CHECKSUM_BITS,
    CHECKSUM_START_BIT,
    COUNTER_BITS,
    COUNTER_START_BIT,
    SYNC_DONE_CYCLE_BITS,
    SYNC_DONE_CYCLES_BITS,
    SYNC_DONE_DLC,
    CanLayout,
    FrameLayout,
    SignalPlacement,
)

DBC_ENCODING = "cp1252"
#: the profile's ASCII units as engineers write them (kept ASCII where cp1252 lacks one)
UNIT_SYMBOLS = {
    "degC": "°C",
    "degF": "°F",
    "deg": "°",
    "kN*m": "kN·m",
    "N*m": "N·m",
    "m3": "m³",
    "m3/s": "m³/s",
    "m2": "m²",
    "ue": "µε",  # not in cp1252: stays "ue"
    "um": "µm",
    "us": "µs",
    "ohm": "Ω",  # not in cp1252: stays "ohm"
}
#: characters cp1252 lacks, as ASCII (the rest: their compatibility decomposition, or "?")
ASCII_FOR = {
    "≤": "<=",
    "≥": ">=",
    "≠": "!=",
    "≈": "~",
    "→": "->",
    "←": "<-",
    "−": "-",
    "Ω": "Ohm",
    "ε": "e",
    "Δ": "d",
    "√": "sqrt",
    "∞": "inf",
}
#: Vector's send types (the IL's GenMsgSendType enumeration, index = value in BA_)
SEND_TYPES = [
    "Cyclic",
    "Spontaneous",
    "CyclicIfActive",
    "SpontaneousWithDelay",
    "CyclicAndSpontaneous",
    "CyclicAndSpontaneousWithDelay",
    "SpontaneousWithRepetition",
    "CyclicIfActiveAndSpontaneousWD",
    "IfActive",
    "NoMsgSendType",
]


#: the gateway's status quantities that count up and wrap at their channel's width
def cp1252_text(text: str) -> str:
    """``text`` with every character cp1252 lacks replaced (ASCII, or ``?``)."""
    out = []
    for char in text:
        try:
            char.encode(DBC_ENCODING)
        except UnicodeEncodeError:
            ascii_form = ASCII_FOR.get(char)
            if ascii_form is None:
                decomposed = unicodedata.normalize("NFKD", char)
                ascii_form = decomposed.encode(DBC_ENCODING, "ignore").decode(DBC_ENCODING)
            char = ascii_form or "?"
        out.append(char)
    return "".join(out)


def dbc_unit(unit: str) -> str:
    """The unit as the DBC writes it: the engineer's symbol when cp1252 has it."""
    symbol = UNIT_SYMBOLS.get(unit, unit)
    try:
        symbol.encode(DBC_ENCODING)
    except UnicodeEncodeError:
        return cp1252_text(unit)
    return symbol


def _rate(spec: ChannelSpec) -> str:
    return f"{spec.rate_hz:g} Hz"


def _range(spec: ChannelSpec) -> str:
    unit = dbc_unit(spec.unit)
    return f"{spec.low:g} .. {spec.high:g}{' ' + unit if unit else ''}"


def _comment(spec: ChannelSpec, frame: FrameLayout, layout: CanLayout) -> str:
    p = layout.params
    text = spec.description or spec.name.replace("_", " ")
    if spec.sensor not in ("computed", "analog", "enum", "discrete", "counter", "contact"):
        text = f"{text} [{spec.sensor}]"
    parts = [text.rstrip(".") + "."]
    params = spec.params
    if isinstance(params, DiscreteChannelParams):
        side, threshold = (
            ("above", params.above)
            if params.above is not None
            else (
                "below",
                params.below,
            )
        )
        parts.append(
            f"1 (active) while {params.quantity} is {side} {threshold:g}"
            + (f", hysteresis {params.hysteresis:g}." if params.hysteresis else ".")
        )
    else:
        parts.append(f"Range {_range(spec)}.")
    choices = value_table(spec)
    if choices and not isinstance(params, DiscreteChannelParams):
        parts.append("Values: " + ", ".join(f"{k} {v}" for k, v in choices.items()) + ".")
    if spec.group == "command":
        default = params.default if isinstance(params, CommandParams) else 0.0
        parts.append(
            f"Command, {p.controller_node} -> {p.gateway_node}, every {frame.cycle_ms:g} ms; "
            f"default {default:g} until the first accepted frame."
        )
        if isinstance(params, CommandParams) and params.timeout_s is not None:
            parts.append(
                f"Any change of value is a beat; the heartbeat watchdog fires after "
                f"{params.timeout_s:g} s without one."
            )
    else:
        parts.append(
            f"Measurement, {p.gateway_node} -> {p.controller_node}, sampled at {_rate(spec)}, "
            f"sent every {frame.cycle_ms:g} ms."
        )
    note = wrap_note(spec)
    if note:
        parts.append(note)
    return cp1252_text(" ".join(parts))


def _start_raw(spec: ChannelSpec) -> int:
    """The raw code a signal starts at: a command's default, else 0 (or the nearest end)."""
    if isinstance(spec.params, CommandParams):
        start = spec.params.default
    else:
        start = min(max(0.0, spec.low), spec.high)
    return spec.conversion.to_raw(start)


def _signal(placement: SignalPlacement, frame: FrameLayout, layout: CanLayout) -> Signal:
    spec = placement.channel
    conv = spec.conversion
    receiver = (
        layout.params.controller_node if frame.direction == "tx" else layout.params.gateway_node
    )
    table = value_table(spec)
    choices: OrderedDict[int, str | NamedSignalValue] | None = (
        OrderedDict((k, cp1252_text(v)) for k, v in table.items()) if table else None
    )
    return Signal(
        name=spec.name,
        start=placement.start_bit,
        length=placement.length,
        byte_order="little_endian",
        is_signed=conv.signed,
        conversion=BaseConversion.factory(scale=conv.scale, offset=conv.offset, choices=choices),
        raw_initial=_start_raw(spec),
        minimum=spec.low,
        maximum=spec.high,
        unit=dbc_unit(spec.unit) or None,
        comment=_comment(spec, frame, layout),
        receivers=[receiver],
    )


def counter_rule(layout: CanLayout) -> str:
    """The rolling counter's rule as the gateway checks it (RollingCounter), in words."""
    p = layout.params
    modulus = 1 << COUNTER_BITS
    step = p.max_counter_step
    accepted = (
        "1 .. 15 is accepted: only an exact repeat is refused"
        if step >= modulus - 1
        else f"1 .. {step} is accepted ("
        + (f"up to {step - 1} frames lost in between" if step > 1 else "no frame may be lost")
        + "), larger is refused (counter_jump: a frame from "
        "the past or too many lost); the bound grows by one per command cycle in which no "
        "frame came, at most 15"
    )
    return (
        f"Rolling counter, {COUNTER_BITS}-bit unsigned (0 .. {modulus - 1}, {modulus - 1} + 1 "
        f"wraps to 0): the controller counts +1 per frame. The gateway checks it per frame "
        f"ID (AUTOSAR E2E profile 1): the first frame, and the first after a silence of "
        f"{modulus} command cycles ({modulus * p.command_cycle_ms:g} ms) or more, is accepted "
        f"whatever its counter; otherwise step = (counter - last accepted counter) mod "
        f"{modulus}: 0 is a repeat and refused (counter_repeat), {accepted}. A refused frame "
        f"is dropped whole and leaves the last accepted counter as it was."
    )


def _message(frame: FrameLayout, layout: CanLayout) -> Message:
    p = layout.params
    sender, receiver = (
        (p.gateway_node, p.controller_node)
        if frame.direction == "tx"
        else (p.controller_node, p.gateway_node)
    )
    signals = [_signal(s, frame, layout) for s in frame.signals]
    if frame.has_counter:
        signals.append(
            Signal(
                f"{frame.name}_Counter",
                COUNTER_START_BIT,
                COUNTER_BITS,
                minimum=0,
                maximum=(1 << COUNTER_BITS) - 1,
                raw_initial=0,
                receivers=[receiver],
                comment=counter_rule(layout),
            )
        )
    if frame.has_checksum:
        signals.append(
            Signal(
                f"{frame.name}_CRC",
                CHECKSUM_START_BIT,
                CHECKSUM_BITS,
                minimum=0,
                maximum=255,
                raw_initial=0,
                receivers=[receiver],
                comment="CRC-8/SAE-J1850 (poly 0x1D, init 0xFF, xor-out 0xFF) over bytes 0-6; "
                "a mismatch rejects the frame (checksum), before the counter is checked.",
            )
        )
    if frame.direction == "tx":
        comment = (
            f"Measurements, {sender} -> {receiver}, cyclic every {frame.cycle_ms:g} ms: "
            f"{len(frame.signals)} signals."
        )
    else:
        comment = (
            f"Commands, {sender} -> {receiver}, cyclic every {frame.cycle_ms:g} ms. Checked in "
            "this order, and rejected whole on the first failure: DLC, CRC, rolling counter, "
            "every value inside its range (and one of its values where enumerated)."
        )
    return Message(
        frame_id=frame.frame_id,
        name=frame.name,
        length=frame.dlc,
        signals=signals,
        senders=[sender],
        cycle_time=max(1, round(frame.cycle_ms)),
        comment=comment,
        is_extended_frame=p.extended_ids,
        dbc_specifics=_send_type("Cyclic"),
    )


def _definition(
    name: str, kind: str | None, type_name: str, default: str | int | float, **kw: object
) -> DbcAttributeDefinition:  # type: ignore[type-arg]
    return DbcAttributeDefinition(
        name,
        default_value=default,
        kind=kind,
        type_name=type_name,
        **kw,  # type: ignore[arg-type]
    )


DEFINITIONS = {
    "DBName": _definition("DBName", None, "STRING", ""),
    "BusType": _definition("BusType", None, "STRING", "CAN"),
    "GenMsgCycleTime": _definition("GenMsgCycleTime", "BO_", "INT", 0, minimum=0, maximum=65535),
    "GenMsgSendType": _definition(
        "GenMsgSendType", "BO_", "ENUM", SEND_TYPES[0], choices=list(SEND_TYPES)
    ),
    "GenSigStartValue": _definition(
        "GenSigStartValue", "SG_", "FLOAT", 0.0, minimum=-2147483648, maximum=4294967295
    ),
}


def _send_type(name: str) -> DbcSpecifics:
    attribute = DbcAttribute(str(SEND_TYPES.index(name)), DEFINITIONS["GenMsgSendType"])
    return DbcSpecifics(attributes=OrderedDict(GenMsgSendType=attribute))


def db_name(name: str) -> str:
    """A DBName value: letters, digits and underscores, not starting with a digit."""
    cleaned = re.sub(r"\W", "_", name, flags=re.ASCII) or "hilgw"
    return f"_{cleaned}" if cleaned[0].isdigit() else cleaned


def build_database(layout: CanLayout, name: str = "hilgw") -> Database:
    """A cantools database of every frame; ``name`` is its DBName (the bench id)."""
    p = layout.params
    sync = Message(
        frame_id=p.sync_id,
        name="SYNC",
        length=2,
        signals=[
            Signal(
                "sync_cycles",
                0,
                16,
                minimum=0,
                maximum=65535,
                raw_initial=0,
                receivers=[p.gateway_node],
                comment="Lockstep time mode: the gateway runs this many runtime cycles, then "
                "waits for the next SYNC. 16-bit unsigned, 0 .. 65535 cycles.",
            )
        ],
        senders=[p.controller_node],
        comment=f"Lockstep time mode only, {p.controller_node} -> {p.gateway_node}, sent on "
        "demand (Spontaneous): the controller advances bench time.",
        is_extended_frame=p.extended_ids,
        dbc_specifics=_send_type("Spontaneous"),
    )
    sync_done = Message(
        frame_id=p.sync_done_id,
        name="SYNC_DONE",
        length=SYNC_DONE_DLC,
        signals=[
            Signal(
                "sync_done_cycles",
                0,
                SYNC_DONE_CYCLES_BITS,
                minimum=0,
                maximum=(1 << SYNC_DONE_CYCLES_BITS) - 1,
                raw_initial=0,
                receivers=[p.controller_node],
                comment="The cycles the completed SYNC granted (its sync_cycles). 16-bit "
                "unsigned, 0 .. 65535 cycles.",
            ),
            Signal(
                "sync_done_cycle",
                SYNC_DONE_CYCLES_BITS,
                SYNC_DONE_CYCLE_BITS,
                minimum=0,
                maximum=(1 << SYNC_DONE_CYCLE_BITS) - 1,
                raw_initial=0,
                receivers=[p.controller_node],
                comment="The bench cycle now: the number of the grant's last cycle, the "
                "gateway_cycle its frames carry. Wrapping counter, 32-bit unsigned: "
                "4294967295 + 1 wraps to 0 (take differences modulo 4294967296).",
            ),
        ],
        senders=[p.gateway_node],
        comment=f"Lockstep time mode only, {p.gateway_node} -> {p.controller_node}, sent on "
        "demand (Spontaneous): one per SYNC, once the cycles it granted (and those of the "
        "SYNCs before it) have all run, after the measurement frames of its last cycle. A "
        "SYNC of 0 cycles is answered at once with the bench cycle.",
        is_extended_frame=p.extended_ids,
        dbc_specifics=_send_type("Spontaneous"),
    )
    definitions = OrderedDict((key, definition) for key, definition in DEFINITIONS.items())
    attributes = OrderedDict(
        DBName=DbcAttribute(db_name(name), DEFINITIONS["DBName"]),
        BusType=DbcAttribute("CAN", DEFINITIONS["BusType"]),
    )
    db = Database(
        messages=[_message(frame, layout) for frame in layout.frames] + [sync, sync_done],
        nodes=[
            Node(p.gateway_node, comment="hilgw gateway (the bench)"),
            Node(p.controller_node, comment="controller under test"),
        ],
        buses=[Bus(db_name(name), baudrate=p.bitrate)],
        dbc_specifics=DbcSpecifics(attributes=attributes, attribute_definitions=definitions),
    )
    db.refresh()
    return db


def dbc_text(layout: CanLayout, name: str = "hilgw") -> str:
    """The DBC file's text; every character is in cp1252 (:func:`dbc_bytes` encodes it)."""
    return str(build_database(layout, name).as_dbc_string())


def dbc_bytes(layout: CanLayout, name: str = "hilgw") -> bytes:
    """The DBC file as Vector tools write it: cp1252 bytes."""
    return cp1252_text(dbc_text(layout, name)).encode(DBC_ENCODING)
