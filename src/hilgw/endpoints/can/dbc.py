"""The DBC file generated from the CAN layout (cantools builds and writes it).

Every signal carries its unit, its range, its scale and offset and a comment naming the
channel's sensor; every frame its ``GenMsgCycleTime``, its sender and its receivers.
Command frames add ``<FRAME>_Counter`` (4-bit rolling counter) and, where the profile asks,
``<FRAME>_CRC``: CRC-8/SAE-J1850 (poly 0x1D, init 0xFF, xor-out 0xFF) over bytes 0-6.
"""

from __future__ import annotations

from collections import OrderedDict

from cantools.database.can import Database, Message, Node, Signal
from cantools.database.conversion import BaseConversion
from cantools.database.namedsignalvalue import NamedSignalValue

from hilgw.channels.schema import CommandParams
from hilgw.endpoints.can.layout import (
    CHECKSUM_BITS,
    CHECKSUM_START_BIT,
    COUNTER_BITS,
    COUNTER_START_BIT,
    CanLayout,
    FrameLayout,
    SignalPlacement,
)


def _signal(placement: SignalPlacement, receiver: str) -> Signal:
    spec = placement.channel
    conv = spec.conversion
    choices: OrderedDict[int, str | NamedSignalValue] | None = None
    if isinstance(spec.params, CommandParams) and spec.params.choices:
        choices = OrderedDict(sorted(spec.params.choices.items()))
    comment = spec.description or spec.name
    if spec.sensor not in ("computed", "analog", "enum", "discrete", "counter", "contact"):
        comment = f"{comment} [{spec.sensor}]"
    return Signal(
        name=spec.name,
        start=placement.start_bit,
        length=placement.length,
        byte_order="little_endian",
        is_signed=conv.signed,
        conversion=BaseConversion.factory(scale=conv.scale, offset=conv.offset, choices=choices),
        minimum=spec.low,
        maximum=spec.high,
        unit=spec.unit or None,
        comment=comment,
        receivers=[receiver],
    )


def _message(frame: FrameLayout, layout: CanLayout) -> Message:
    p = layout.params
    sender, receiver = (
        (p.gateway_node, p.controller_node)
        if frame.direction == "tx"
        else (p.controller_node, p.gateway_node)
    )
    signals = [_signal(s, receiver) for s in frame.signals]
    if frame.has_counter:
        signals.append(
            Signal(
                f"{frame.name}_Counter",
                COUNTER_START_BIT,
                COUNTER_BITS,
                minimum=0,
                maximum=15,
                receivers=[receiver],
                comment="rolling counter, +1 per frame, wraps at 15",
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
                receivers=[receiver],
                comment="CRC-8/SAE-J1850 over bytes 0-6",
            )
        )
    kind = "measurements" if frame.direction == "tx" else "commands"
    return Message(
        frame_id=frame.frame_id,
        name=frame.name,
        length=frame.dlc,
        signals=signals,
        senders=[sender],
        cycle_time=max(1, round(frame.cycle_ms)),
        comment=f"{kind}, every {frame.cycle_ms:g} ms",
        is_extended_frame=p.extended_ids,
    )


def build_database(layout: CanLayout) -> Database:
    """A cantools database of every frame."""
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
                receivers=[p.gateway_node],
                comment="lockstep mode: run this many runtime cycles",
            )
        ],
        senders=[p.controller_node],
        comment="lockstep time mode only: the controller advances bench time",
        is_extended_frame=p.extended_ids,
    )
    db = Database(
        messages=[_message(frame, layout) for frame in layout.frames] + [sync],
        nodes=[
            Node(p.gateway_node, comment="hilgw gateway (the bench)"),
            Node(p.controller_node, comment="controller under test"),
        ],
    )
    db.refresh()
    return db


def dbc_text(layout: CanLayout) -> str:
    """The DBC file's text."""
    return str(build_database(layout).as_dbc_string())
