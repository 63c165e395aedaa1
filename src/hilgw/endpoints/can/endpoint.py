"""The CAN endpoint: cyclic measurement frames out, checked command frames in.

python-can is imported when the endpoint starts, so profiles without CAN never load it.
Any python-can interface works (``socketcan``/``vcan0`` is the reference, ``virtual`` for
one process, ``socketcand`` across machines). Frames are sent on the bench clock: each
frame at absolute deadlines k * cycle; after a stall a late frame goes out once, not once
per missed cycle. Standard 11-bit IDs unless the profile asks for extended ones.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from hilgw.channels.scp import next_slot
from hilgw.endpoints.base import CommandUpdate, Endpoint
from hilgw.endpoints.can.codec import CommandDecoder, FrameCodec
from hilgw.endpoints.can.layout import CanLayout
from hilgw.errors import CommandRejectedError, ConfigError

if TYPE_CHECKING:
    import can

log = logging.getLogger(__name__)
SYNC_SIGNAL_BYTES = 2


class CanEndpoint(Endpoint):
    """Measurement frames from the SCP readings; command frames to command updates."""

    kind = "can"

    def __init__(
        self,
        layout: CanLayout,
        readings: list[float],
        *,
        interface: str,
        channel: str,
        bitrate: int | None = None,
        bus_kwargs: dict[str, Any] | None = None,
        on_sync: Any = None,
        stagger_s: float = 0.0,
    ) -> None:
        super().__init__()
        self.layout = layout
        self.readings = readings
        self.interface = interface
        self.channel = channel
        self.bitrate = bitrate
        self.bus_kwargs = bus_kwargs or {}
        self.extended = layout.params.extended_ids
        self.sync_id = layout.params.sync_id
        self.on_sync = on_sync
        self.decoder = CommandDecoder(layout)
        self._tx: list[tuple[int, FrameCodec, list[int], float]] = []
        for frame in layout.frames:
            if frame.direction != "tx":
                continue
            positions = [s.channel.index for s in frame.signals]
            if max(positions, default=0) >= len(readings):
                raise ConfigError(f"frame 0x{frame.frame_id:X} reads beyond the SCP readings")
            self._tx.append((frame.frame_id, FrameCodec(frame), positions, frame.cycle_ms / 1e3))
        self._readers = [codec.compile_reader(positions) for _, codec, positions, _ in self._tx]
        self._offsets = stagger(self._tx_periods(), stagger_s)
        self._next_due = list(self._offsets)  # each frame on its own staggered grid
        self._messages: list[can.Message] = []
        self._sending: list[tuple[can.Message, Callable[[list[float]], bytes], float]] = []
        self.bus: can.BusABC | None = None
        #: called with every frame this endpoint sends or receives (the socketcand relay)
        self.taps: list[Callable[[can.Message], None]] = []

    def _tx_periods(self) -> list[float]:
        return [period for _, _, _, period in self._tx]

    def _start(self) -> None:
        import can

        # one Message object per frame, its data replaced at every send (the bus copies it)
        self._messages = [
            can.Message(
                arbitration_id=frame_id, data=bytes(codec.dlc), is_extended_id=self.extended
            )
            for frame_id, codec, _, _ in self._tx
        ]
        self._sending = [
            (message, reader, period)
            for message, reader, (_, _, _, period) in zip(
                self._messages, self._readers, self._tx, strict=True
            )
        ]
        kwargs = dict(self.bus_kwargs)
        if self.bitrate and self.interface not in ("virtual", "socketcand"):
            kwargs.setdefault("bitrate", self.bitrate)
        self.bus = can.Bus(interface=self.interface, channel=self.channel, **kwargs)
        log.info("CAN endpoint on %s/%s", self.interface, self.channel)

    def _stop(self) -> None:
        if self.bus is not None:
            self.bus.shutdown()
            self.bus = None

    def _poll_internal(self, timeout_s: float) -> list[CommandUpdate | CommandRejectedError]:
        out: list[CommandUpdate | CommandRejectedError] = []
        bus = self.bus
        if bus is None:
            return out
        message = bus.recv(timeout=timeout_s)
        while message is not None:
            self.counters["received"] += 1
            for tap in self.taps:
                tap(message)
            out.extend(self.handle(message))
            message = bus.recv(timeout=0.0)
        return out

    def handle(self, message: can.Message) -> list[CommandUpdate | CommandRejectedError]:
        """Check one received frame: a command update, a rejection, or nothing."""
        if message.is_error_frame or message.is_remote_frame:
            self.counters["error_or_remote_frames"] += 1
            return []
        if message.is_extended_id != self.extended:
            return [
                CommandRejectedError("unknown_id", f"0x{message.arbitration_id:X}: wrong ID width")
            ]
        if message.arbitration_id == self.sync_id:
            if len(message.data) != SYNC_SIGNAL_BYTES:
                return [
                    CommandRejectedError("wrong_dlc", f"sync frame with {len(message.data)} bytes")
                ]
            self.counters["sync_frames"] += 1
            if self.on_sync is not None:
                self.on_sync(int.from_bytes(message.data, "little"))
            return []
        try:
            decoded = self.decoder.decode(message.arbitration_id, bytes(message.data))
        except CommandRejectedError as rejected:
            return [rejected]
        return [CommandUpdate("can", decoded.values)]

    def _publish_internal(self, t_s: float) -> int:
        import can

        bus = self.bus
        if bus is None:
            return 0
        sent = 0
        readings = self.readings
        next_due = self._next_due
        offsets = self._offsets
        taps = self.taps
        for k, (message, reader, period) in enumerate(self._sending):
            due = next_due[k]
            if t_s + 1e-9 < due:
                continue
            message.data = bytearray(reader(readings))
            try:
                bus.send(message, timeout=0.0)
                sent += 1
            except can.CanError:
                self.counters["send_errors"] += 1
            for tap in taps:
                tap(message)
            due += period
            if due <= t_s:  # a stall: once, then the next point of its grid (no burst)
                due = next_slot(t_s, period, offsets[k])
            next_due[k] = due
        return sent


def stagger(periods: list[float], slot_s: float) -> list[float]:
    """First deadlines that spread items of one period over its slots (0 when slot_s is 0).

    Items with the same period get offsets 0, slot, 2*slot ... (wrapping at the period), so
    a 1 kHz runtime sends the bench's frames spread over the cycles, not all in one.
    """
    if slot_s <= 0.0:
        return [0.0] * len(periods)
    seen: dict[float, int] = {}
    offsets = []
    for period in periods:
        n = seen.get(period, 0)
        seen[period] = n + 1
        slots = max(1, round(period / slot_s))
        offsets.append((n % slots) * slot_s)
    return offsets
