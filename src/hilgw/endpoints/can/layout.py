"""The CAN frame layout, generated from the channel registry (pure: no bus, no I/O).

Rules, in this order:
* channels with an explicit ``can`` placement go where they say;
* the other measurement channels are packed in registry order into 8-byte frames per
  (kind, rate): analog signals side by side at their encoding width, discrete channels one
  bit each; frame IDs count up from ``measurement_base_id``, skipping IDs in use;
* command channels are packed the same way into frames from ``command_base_id``, whose
  last two bytes carry a 4-bit rolling counter (bits 48-51) and, when the profile asks,
  a CRC-8 (bits 56-63), so stale or corrupted commands are detected;
* the two counted ranges must not run into each other: where the measurement frames
  from one base ID would need an ID the command frames from the other took (or the
  other way round), that is a problem naming both base IDs, not a silent shift of the
  commands to IDs a controller's DBC does not expect.
Signals are little-endian (Intel). Bus load uses the worst-case bit-stuffed frame length.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from itertools import pairwise

from hilgw.channels.registry import ChannelRegistry, ChannelSpec
from hilgw.endpoints.can.params import CanParams

COUNTER_START_BIT = 48
COUNTER_BITS = 4
CHECKSUM_START_BIT = 56
CHECKSUM_BITS = 8
COMMAND_PAYLOAD_BITS = 48
#: lockstep: SYNC carries the cycles to run (uint16, little-endian)
SYNC_DLC = 2
#: lockstep: SYNC_DONE carries the cycles granted (uint16) and the bench cycle (uint32)
SYNC_DONE_DLC = 6
SYNC_DONE_CYCLES_BITS = 16
SYNC_DONE_CYCLE_BITS = 32


def sync_done_payload(cycles: int, cycle: int) -> bytes:
    """SYNC_DONE's data: bytes 0-1 the cycles granted (uint16 LE, saturated at 65,535),
    bytes 2-5 the bench cycle now (uint32 LE, modulo 2**32)."""
    granted = min(max(cycles, 0), (1 << SYNC_DONE_CYCLES_BITS) - 1)
    bench_cycle = cycle % (1 << SYNC_DONE_CYCLE_BITS)
    return granted.to_bytes(2, "little") + bench_cycle.to_bytes(4, "little")


@dataclass(frozen=True, slots=True)
class SignalPlacement:
    """One channel inside a frame."""

    channel: ChannelSpec
    start_bit: int
    length: int


@dataclass(slots=True)
class FrameLayout:
    """One CAN frame: its ID, its cycle, its signals."""

    frame_id: int
    name: str
    direction: str  # "tx" (gateway -> controller) or "rx" (controller -> gateway)
    cycle_ms: float
    signals: list[SignalPlacement] = field(default_factory=list)
    has_counter: bool = False
    has_checksum: bool = False
    field_path: str = ""

    @property
    def used_bits(self) -> int:
        return max((s.start_bit + s.length for s in self.signals), default=0)

    @property
    def dlc(self) -> int:
        end = self.used_bits
        if self.has_checksum:
            end = CHECKSUM_START_BIT + CHECKSUM_BITS
        elif self.has_counter:
            end = COUNTER_START_BIT + COUNTER_BITS
        return max(1, (end + 7) // 8)


def frame_bits(dlc: int, extended: bool) -> int:
    """Worst-case length of a classical data frame with bit stuffing (incl. 3-bit IFS)."""
    overhead, stuffable = (67, 54) if extended else (47, 34)
    return overhead + 8 * dlc + (stuffable + 8 * dlc - 1) // 4


@dataclass(slots=True)
class CanLayout:
    """Every frame of the bench, with the problems found while laying them out."""

    params: CanParams
    frames: list[FrameLayout]
    problems: list[tuple[str, str]]

    def bus_load(self) -> float:
        """Share of the bit rate the cyclic frames use."""
        bits_per_s = sum(
            frame_bits(f.dlc, self.params.extended_ids) * 1000.0 / f.cycle_ms for f in self.frames
        )
        return bits_per_s / self.params.bitrate

    def frame(self, frame_id: int) -> FrameLayout:
        for f in self.frames:
            if f.frame_id == frame_id:
                return f
        raise KeyError(f"no frame 0x{frame_id:X}")


def build_layout(registry: ChannelRegistry, params: CanParams) -> CanLayout:
    """Lay out every measurement and command channel; collect every problem."""
    problems: list[tuple[str, str]] = []
    max_id = 0x1FFFFFFF if params.extended_ids else 0x7FF
    explicit: dict[int, FrameLayout] = {}
    channels = registry.on("can", "scp", "discrete", "command")
    for spec in channels:
        if spec.can is None:
            continue
        direction = "rx" if spec.group == "command" else "tx"
        frame = explicit.get(spec.can.frame_id)
        if frame is None:
            frame = FrameLayout(
                spec.can.frame_id,
                f"{direction.upper()}_{spec.can.frame_id:03X}",
                direction,
                _cycle_ms(spec, params),
                has_counter=direction == "rx",
                has_checksum=direction == "rx" and params.command_checksum,
                field_path=f"{spec.field}.can",
            )
            explicit[spec.can.frame_id] = frame
        elif frame.direction != direction:
            problems.append(
                (
                    f"{spec.field}.can",
                    f"frame 0x{spec.can.frame_id:X} mixes measurements and commands",
                )
            )
        frame.signals.append(SignalPlacement(spec, spec.can.start_bit, spec.conversion.bits))
    frames = list(explicit.values())
    used = set(explicit) | {params.sync_id, params.sync_done_id}
    if params.sync_id in explicit:
        problems.append(
            (
                "endpoints.can.sync_id",
                f"0x{params.sync_id:X} is the lockstep sync frame and also a channel's frame",
            )
        )
    if params.sync_done_id in explicit:
        problems.append(
            (
                "endpoints.can.sync_done_id",
                f"0x{params.sync_done_id:X} is the lockstep grant-complete frame and also a "
                "channel's frame",
            )
        )
    if params.sync_done_id == params.sync_id:
        problems.append(
            (
                "endpoints.can.sync_done_id",
                f"0x{params.sync_done_id:X} is also the sync_id: the grant-complete frame "
                "needs its own ID",
            )
        )
    next_id = {"tx": params.measurement_base_id, "rx": params.command_base_id}
    counted: dict[int, str] = {}  # frame ID -> direction, for the frames counted up
    collided: list[int] = []

    def allocate(direction: str) -> int:
        while next_id[direction] in used:
            if counted.get(next_id[direction], direction) != direction:
                collided.append(next_id[direction])
            next_id[direction] += 1
        frame_id = next_id[direction]
        used.add(frame_id)
        counted[frame_id] = direction
        return frame_id

    groups: dict[tuple[str, float], list[ChannelSpec]] = {}
    for spec in channels:
        if spec.can is None:
            groups.setdefault((spec.group, _cycle_ms(spec, params)), []).append(spec)
    for (group, cycle_ms), members in groups.items():
        direction = "rx" if group == "command" else "tx"
        capacity = COMMAND_PAYLOAD_BITS if direction == "rx" else 64
        packing: FrameLayout | None = None
        for spec in members:
            length = spec.conversion.bits
            if packing is None or packing.used_bits + length > capacity:
                frame_id = allocate(direction)
                tag = {"scp": "SCP", "discrete": "DI", "command": "CMD"}[group]
                packing = FrameLayout(
                    frame_id,
                    f"{tag}_{frame_id:03X}",
                    direction,
                    cycle_ms,
                    has_counter=direction == "rx",
                    has_checksum=direction == "rx" and params.command_checksum,
                    field_path=spec.field,
                )
                frames.append(packing)
            packing.signals.append(SignalPlacement(spec, packing.used_bits, length))
    if collided:
        problems.append(("endpoints.can.command_base_id", _collision(counted, params)))
    frames.sort(key=lambda f: f.frame_id)
    for f in frames:
        if f.frame_id > max_id:
            problems.append(
                (
                    f.field_path,
                    f"frame ID 0x{f.frame_id:X} exceeds 0x{max_id:X} "
                    f"({'extended' if params.extended_ids else 'standard'} IDs)",
                )
            )
        problems.extend(_overlaps(f))
    layout = CanLayout(params, frames, problems)
    load = layout.bus_load()
    if load > params.max_bus_load:
        problems.append(
            (
                "endpoints.can.bitrate",
                f"bus load {load:.0%} of {params.bitrate} bit/s "
                f"exceeds max_bus_load {params.max_bus_load:.0%}",
            )
        )
    return layout


def _collision(counted: dict[int, str], params: CanParams) -> str:
    """Which base IDs collide and the span each range needs, so the fix is clear."""
    base = {"rx": params.command_base_id, "tx": params.measurement_base_id}
    count = {d: sum(v == d for v in counted.values()) for d in base}
    need = {d: f"{count[d]} frames (0x{base[d]:X}-0x{base[d] + count[d] - 1:X})" for d in base}
    return (
        f"command_base_id 0x{base['rx']:X} collides with measurement_base_id "
        f"0x{base['tx']:X}: the commands need {need['rx']}, the measurements {need['tx']}, "
        "counting up; move one base ID"
    )


def _cycle_ms(spec: ChannelSpec, params: CanParams) -> float:
    if spec.group == "command":
        return params.command_cycle_ms
    return 1000.0 / spec.rate_hz


def _overlaps(frame: FrameLayout) -> list[tuple[str, str]]:
    problems = []
    reserved: list[tuple[int, int, str]] = []
    if frame.has_counter:
        reserved.append((COUNTER_START_BIT, COUNTER_BITS, "rolling counter"))
    if frame.has_checksum:
        reserved.append((CHECKSUM_START_BIT, CHECKSUM_BITS, "checksum"))
    spans = [(s.start_bit, s.length, s.channel.name) for s in frame.signals] + reserved
    spans.sort()
    for (a_start, a_len, a_name), (b_start, _, b_name) in pairwise(spans):
        if a_start + a_len > b_start:
            problems.append(
                (frame.field_path, f"frame 0x{frame.frame_id:X}: {a_name} overlaps {b_name}")
            )
    for start, length, name in spans:
        if start + length > 64:
            problems.append(
                (frame.field_path, f"frame 0x{frame.frame_id:X}: {name} runs past the 8th byte")
            )
    return problems
