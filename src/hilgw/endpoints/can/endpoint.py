"""The CAN endpoint: cyclic measurement frames out, checked command frames in.

python-can is imported when the endpoint starts, so profiles without CAN never load it.
Any python-can interface works (``socketcan``/``vcan0`` is the reference, ``virtual`` for
one process, ``socketcand`` across machines). Frames are sent on the bench clock: each
frame at absolute deadlines k * cycle; after a stall a late frame goes out once, not once
per missed cycle. Standard 11-bit IDs unless the profile asks for extended ones.
In lockstep, ``SYNC`` (``sync_id``) grants cycles and ``SYNC_DONE`` (``sync_done_id``) says
a grant is complete: sent once per SYNC when its cycles have all run, after the
measurement frames of its last cycle (:meth:`CanEndpoint.grant_done`, called by the
gateway from :class:`~hilgw.runtime.clock.LockstepClock`), counted as ``sync_done_sent``.
Command frames are checked by :class:`~hilgw.endpoints.can.codec.CommandDecoder` at the
bench time of the last publish, the clock of its rolling-counter rule (a silence of 16
command cycles resynchronises; in lockstep a paused bench is not a lost controller).

Bus faults (:mod:`hilgw.endpoints.faults`): the frame faults (drop, stop, corrupt,
duplicate, delay) are the base class's :mod:`~hilgw.endpoints.fault_pipeline`; this
endpoint names each frame by its DBC message name (``direction: tx``: the measurement
frames it sends; ``direction: rx``: the command frames it receives, from the bus or a
socketcand client; ``SYNC``, the lockstep clock of the test harness, and ``SYNC_DONE``,
its acknowledgement, are not bench traffic and are never affected). ``corrupt`` flips a
bit of the data bytes (a command frame then fails its CRC). ``error_frames`` and
``bus_off`` act on the whole node, here (:meth:`CanEndpoint._node_faults`). What a fault
suppresses or alters is also what the taps (the socketcand relay) see, and every action
is counted under a ``fault_*`` counter.

Where a command came from, for the audit log: a frame heard on the bus carries the bus
(``interface/channel``) as its ``peer``; one a socketcand client sent carries the
client's address and, behind TLS, its certificate's name (``identity``), through the
received faults (a delayed frame keeps its origin) into its
:class:`~hilgw.endpoints.base.CommandUpdate` or :class:`CommandRejectedError`.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, NamedTuple

from hilgw.channels.scp import next_slot
from hilgw.endpoints.base import CommandUpdate, Endpoint
from hilgw.endpoints.can.codec import CommandDecoder, FrameCodec
from hilgw.endpoints.can.layout import SYNC_DLC, CanLayout, sync_done_payload
from hilgw.endpoints.fault_pipeline import FRAME_FAULT_KINDS, BusMessage, frame_fault_problem
from hilgw.endpoints.faults import BusFault, BusFaultKind
from hilgw.errors import CommandRejectedError, ConfigError

if TYPE_CHECKING:
    import can

log = logging.getLogger(__name__)
SYNC_SIGNAL_BYTES = SYNC_DLC

#: faults that act on the whole CAN node (no targets, no direction)
NODE_FAULT_KINDS: frozenset[BusFaultKind] = frozenset({"error_frames", "bus_off"})

# SocketCAN error-frame classes (linux/can/error.h), the class in the error frame's ID
CAN_ERR_CRTL = 0x004  # controller problem, details in data[1]
CAN_ERR_PROT = 0x008  # protocol violation, type in data[2]
CAN_ERR_BUSOFF = 0x040
CAN_ERR_BUSERROR = 0x080
CAN_ERR_CNT = 0x200  # TX/RX error counters in data[6]/data[7]
CAN_ERR_CRTL_TX_WARNING = 0x08
CAN_ERR_CRTL_TX_PASSIVE = 0x20
CAN_ERR_PROT_BIT = 0x01
CAN_ERR_PROT_STUFF = 0x04
ERROR_FRAME_DLC = 8
#: the error frame of an ``error_frames`` fault: a bus error (stuff error), as EMI makes
ERROR_FRAME = (
    CAN_ERR_PROT | CAN_ERR_BUSERROR,
    bytes([0, 0, CAN_ERR_PROT_STUFF, 0, 0, 0, 0, 0]),
)
TEC_STEP = 8  # a transmit error adds 8 to the transmit error counter (ISO 11898-1)
TEC_WARNING, TEC_PASSIVE, TEC_BUS_OFF = 96, 128, 256


def bus_off_burst() -> tuple[tuple[int, bytes], ...]:
    """The error frames (class ID, data) of a node going bus-off from transmit errors.

    One bit error per failed transmission, the transmit error counter rising by 8 each
    time: error warning at 96, error passive at 128, bus-off at 256 (32 error frames), as
    a SocketCAN controller reports them.
    """
    frames = []
    for tec in range(TEC_STEP, TEC_BUS_OFF + 1, TEC_STEP):
        class_id = CAN_ERR_PROT | CAN_ERR_BUSERROR | CAN_ERR_CNT
        data = bytearray(ERROR_FRAME_DLC)
        data[2] = CAN_ERR_PROT_BIT
        data[6] = min(tec, 255)
        if tec in (TEC_WARNING, TEC_PASSIVE):
            class_id |= CAN_ERR_CRTL
            data[1] = CAN_ERR_CRTL_TX_WARNING if tec == TEC_WARNING else CAN_ERR_CRTL_TX_PASSIVE
        if tec == TEC_BUS_OFF:
            class_id |= CAN_ERR_BUSOFF
        frames.append((class_id, bytes(data)))
    return tuple(frames)


BUS_OFF_BURST = bus_off_burst()


class Heard(NamedTuple):
    """A received frame with where it came from (the handle of its :class:`BusMessage`)."""

    frame: can.Message
    peer: str
    identity: str


class CanEndpoint(Endpoint):
    """Measurement frames from the SCP readings; command frames to command updates."""

    kind = "can"
    fault_kinds: frozenset[BusFaultKind] = FRAME_FAULT_KINDS | NODE_FAULT_KINDS
    pipeline_fault_kinds = FRAME_FAULT_KINDS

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
        self.sync_done_id = layout.params.sync_done_id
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
        #: per sent frame: (its record, refilled every cycle, the encoder, the period)
        self._sending: list[tuple[BusMessage[bytes], Callable[[list[float]], bytes], float]] = []
        self.bus: can.BusABC | None = None
        #: python-can's send error (python-can is imported at the start)
        self._can_error: type[Exception] = Exception
        #: called with every frame this endpoint sends or receives (the socketcand relay)
        self.taps: list[Callable[[can.Message], None]] = []
        # bus faults: DBC names of the frames sent (in _tx order) and received (by ID)
        self._tx_names = [codec.frame.name for _, codec, _, _ in self._tx]
        self._rx_names = {f.frame_id: f.name for f in layout.frames if f.direction == "rx"}
        #: ids of bus_off faults whose burst of error frames is still to be sent
        self._bus_off_pending: list[str] = []
        #: a bus_off fault is active: the node neither sends nor receives
        self._off_bus = False
        #: the peer of frames heard on the bus (the audit log's source)
        self._bus_peer = f"{interface}/{channel}"

    def _tx_periods(self) -> list[float]:
        return [period for _, _, _, period in self._tx]

    def _start(self) -> None:
        import can

        # one Message object per frame, its data replaced at every send (the bus copies it)
        self._sending = [
            (
                BusMessage(
                    name,
                    b"",
                    can.Message(
                        arbitration_id=frame_id,
                        data=bytes(codec.dlc),
                        is_extended_id=self.extended,
                    ),
                ),
                reader,
                period,
            )
            for name, reader, (frame_id, codec, _, period) in zip(
                self._tx_names, self._readers, self._tx, strict=True
            )
        ]
        kwargs = dict(self.bus_kwargs)
        if self.bitrate and self.interface not in ("virtual", "socketcand"):
            kwargs.setdefault("bitrate", self.bitrate)
        self._can_error = can.CanError
        self.bus = can.Bus(interface=self.interface, channel=self.channel, **kwargs)
        self._bus_peer = f"{self.interface}/{self.channel}"
        log.info("CAN endpoint on %s/%s", self.interface, self.channel)

    def _stop(self) -> None:
        if self.bus is not None:
            self.bus.shutdown()
            self.bus = None

    def grant_done(self, cycles: int, cycle: int) -> None:
        """Lockstep: send ``SYNC_DONE`` (the cycles granted, the bench cycle now) once a
        SYNC's cycles have all run, after their measurement frames. Like SYNC it is the
        harness's clock, not bench traffic: no bus fault acts on it."""
        import can

        message = can.Message(
            arbitration_id=self.sync_done_id,
            data=sync_done_payload(cycles, cycle),
            is_extended_id=self.extended,
        )
        if self._put(message):
            self.counters["sync_done_sent"] += 1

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
            out.extend(self.handle(message, peer=self._bus_peer))
            message = bus.recv(timeout=0.0)
        return out

    def handle(
        self, message: can.Message, peer: str = "", identity: str = ""
    ) -> list[CommandUpdate | CommandRejectedError]:
        """Check one received frame (through the received faults): a command update, a
        rejection, or nothing; ``peer`` and ``identity`` (where it came from, who sent
        it) go into the update or rejection."""
        target = None  # SYNC, error and remote frames, unknown IDs: no frame fault acts
        if not (message.is_error_frame or message.is_remote_frame):
            name = self._rx_names.get(message.arbitration_id)
            if name is not None and message.is_extended_id == self.extended:
                target = name
        heard = Heard(message, peer, identity)
        return self._receive(BusMessage(target, bytes(message.data), heard))

    def _decode(self, message: BusMessage[bytes]) -> list[CommandUpdate | CommandRejectedError]:
        """A frame the received faults let through (its data: the record's payload, which
        a corrupt fault altered); a node gone bus-off ignores every frame but SYNC."""
        heard: Heard = message.handle
        frame = heard.frame
        is_data = not (frame.is_error_frame or frame.is_remote_frame)
        if self._off_bus and not (is_data and frame.arbitration_id == self.sync_id):
            self.counters["fault_bus_off_ignored"] += 1
            return []
        return self._check(heard, message.payload)

    def _check(self, heard: Heard, data: bytes) -> list[CommandUpdate | CommandRejectedError]:
        """The checks of :meth:`handle`: SYNC, or a command frame for the decoder."""
        frame, peer = heard.frame, heard.peer
        if frame.is_error_frame or frame.is_remote_frame:
            self.counters["error_or_remote_frames"] += 1
            return []
        if frame.is_extended_id != self.extended:
            return [
                CommandRejectedError(
                    "unknown_id", f"0x{frame.arbitration_id:X}: wrong ID width", peer
                )
            ]
        if frame.arbitration_id == self.sync_id:
            if len(data) != SYNC_SIGNAL_BYTES:
                return [
                    CommandRejectedError("wrong_dlc", f"sync frame with {len(data)} bytes", peer)
                ]
            self.counters["sync_frames"] += 1
            if self.on_sync is not None:
                self.on_sync(int.from_bytes(data, "little"))
            return []
        try:
            decoded = self.decoder.decode(frame.arbitration_id, data, self._bench_time_s)
        except CommandRejectedError as rejected:
            rejected.peer = peer
            return [rejected]
        return [CommandUpdate("can", decoded.values, peer, heard.identity)]

    def _publish_internal(self, t_s: float) -> int:
        """Every frame due at ``t_s`` to ``_emit`` (a frame the faults suppress still
        takes its slot, so the frames resume on their grids when a fault ends)."""
        if self.bus is None:
            return 0
        sent = 0
        emit = self._emit
        readings = self.readings
        next_due = self._next_due
        offsets = self._offsets
        for k, (record, reader, period) in enumerate(self._sending):
            due = next_due[k]
            if t_s + 1e-9 < due:
                continue
            record.payload = reader(readings)
            sent += emit(record)
            due += period
            if due <= t_s:  # a stall: once, then the next point of its grid (no burst)
                due = next_slot(t_s, period, offsets[k])
            next_due[k] = due
        return sent

    def _send(self, message: BusMessage[bytes]) -> int:
        """Put one frame on the bus (its data: the record's payload) and show it to the
        taps; 1 if it went out."""
        bus = self.bus
        if bus is None:
            return 0
        frame: can.Message = message.handle
        frame.data = bytearray(message.payload)
        sent = 0
        try:
            bus.send(frame, timeout=0.0)
            sent = 1
        except self._can_error:
            self.counters["send_errors"] += 1
        for tap in self.taps:
            tap(frame)
        return sent

    def _put(self, frame: can.Message) -> int:
        """:meth:`_send` of a frame no bus fault acts on (error frames, SYNC_DONE)."""
        return self._send(BusMessage(None, bytes(frame.data), frame))

    # -- bus faults --

    def inject_fault(self, fault_id: str, fault: BusFault) -> None:
        """Start a bus fault; ConfigError for targets this node does not send or receive."""
        super().inject_fault(fault_id, fault)
        if fault.kind == "bus_off" and fault_id not in self._bus_off_pending:
            self._bus_off_pending.append(fault_id)

    def check_fault(self, fault: BusFault) -> None:
        """Raise ConfigError for a fault this endpoint could not apply as written (unknown
        message names, the wrong direction, a bad delay), without starting it: a scenario
        can check its faults before the run, and :meth:`inject_fault` checks again."""
        kind = fault.kind
        if kind not in self.fault_kinds:
            kinds = ", ".join(sorted(self.fault_kinds))
            raise ConfigError(f"the can endpoint cannot apply a '{kind}' fault (it can: {kinds})")
        if kind in NODE_FAULT_KINDS:
            if fault.targets:
                raise ConfigError(
                    f"a '{kind}' fault acts on the whole CAN node: it takes no targets "
                    f"(got {', '.join(sorted(fault.targets))})"
                )
            return
        if (problem := frame_fault_problem(fault)) is not None:
            raise ConfigError(problem)
        tx_names, rx_names = set(self._tx_names), set(self._rx_names.values())
        known, other = (tx_names, rx_names) if fault.direction == "tx" else (rx_names, tx_names)
        unknown = sorted(fault.targets - known)
        if not unknown:
            return
        sends = "sends" if fault.direction == "tx" else "receives"
        hint = ""
        if misplaced := [name for name in unknown if name in other]:
            flip = "rx" if fault.direction == "tx" else "tx"
            hint = f" ({', '.join(misplaced)}: direction {flip})"
        if "SYNC" in unknown:
            hint += " (SYNC is the lockstep clock, not bench traffic)"
        raise ConfigError(
            f"the CAN endpoint {sends} no message named {', '.join(unknown)}{hint}; "
            f"direction {fault.direction} messages: {', '.join(sorted(known))}"
        )

    def _faults_changed(self) -> None:
        """A bus-off cleared before its burst went out has no burst any more."""
        self._bus_off_pending = [
            fault_id
            for fault_id in self._bus_off_pending
            if (fault := self.faults.get(fault_id)) is not None and fault.kind == "bus_off"
        ]
        self._off_bus = any(fault.kind == "bus_off" for fault in self.faults.values())

    def _node_faults(self, t_s: float) -> str | None:
        """Going bus-off: the node's last error frames; ``error_frames``: one per publish
        (suppressed while bus-off). While bus-off nothing else goes out either."""
        if self.bus is None:
            return None
        counters = self.counters
        for _ in self._bus_off_pending:
            self._send_error_frames(BUS_OFF_BURST)
            counters["fault_bus_off"] += 1
        self._bus_off_pending.clear()
        off_bus = self._off_bus
        for fault in self.faults.values():
            if fault.kind == "error_frames" and fault.hits():
                if off_bus:
                    counters["fault_bus_off_suppressed"] += 1
                else:
                    self._send_error_frames((ERROR_FRAME,))
        return "fault_bus_off_suppressed" if off_bus else None

    def _rx_suppressed(self) -> str | None:
        return "fault_bus_off_ignored" if self._off_bus else None

    def _send_error_frames(self, frames: tuple[tuple[int, bytes], ...]) -> None:
        """Put error frames (class ID, data) on the bus (not counted as sent messages)."""
        import can

        for class_id, data in frames:
            error = can.Message(
                arbitration_id=class_id, data=data, is_error_frame=True, is_extended_id=False
            )
            self.counters["fault_error_frames"] += self._put(error)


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
