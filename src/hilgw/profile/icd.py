"""The interface control document (ICD) of a bench, built from the profile and the views
generated from it (the registry, the CAN layout, the Modbus map, the Zenoh keys): pure,
no I/O (``hilgw profile export-icd`` writes it; :mod:`hilgw.profile.icd_render` renders).

The document is a typed list of claims first (:class:`Icd`), each a dataclass of numbers
and names that a test measures on the running bench (``tests/test_icd.py``), then text:
nothing the renderer writes is not in a claim, so the document cannot drift.

Where a number comes from:

* channel rows: unit and range from the registry; resolution from the encoding (the CAN
  signal's scale, the Modbus register's scale or ``float32``); rate from the channel
  (commands: the CAN command cycle); the CAN frame and its period from the layout, the
  Modbus table and address from the map, the Zenoh key from the keys. Latency (of a
  measurement, CAN): the frame period. A channel is sampled on its own grid at its rate,
  at the start of a cycle from the plant state that cycle's step produced; its frame goes
  out on the frame's grid of the same period, carrying the newest sample, which is at
  most one period minus one cycle old when sent, plus the cycle of the plant step: one
  frame period in all (the brief's "one cycle + frame period" less the cycle the sample
  and the frame share). Commands act at the next cycle boundary after the frame arrives.
* watchdog: the heartbeat command's ``timeout_s``, the runtime's ``watchdog_reaction``;
  the beat is a change of the heartbeat's value (:class:`hilgw.runtime.commands.CommandState`).
* CRC: the codec's own function on ``b"123456789"``; counter: the layout's constants and
  the profile's ``max_counter_step`` (:class:`hilgw.endpoints.can.codec.RollingCounter`).
* lockstep: the CAN parameters' ``sync_id`` / ``sync_done_id`` and the layout's frame sizes.
* timing: the runtime cycle, every frame's period and stagger offset as the CAN endpoint
  computes them (:func:`hilgw.endpoints.can.endpoint.stagger`).
* trips: the profile's ``protection`` section (:mod:`hilgw.runtime.protection`); each
  trip's code on the trip-cause channel and the state channels' value tables from
  :mod:`hilgw.channels.value_tables` (the DBC's ``VAL_`` tables say the same).
* OPC UA: each channel's node id and browse path from the address space the OPC UA
  server serves (:func:`hilgw.endpoints.opcua.space.build_address_space`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from hilgw.channels.registry import ChannelSpec
from hilgw.channels.schema import CommandParams, DiscreteChannelParams
from hilgw.channels.value_tables import BENCH_STATES, value_table
from hilgw.endpoints.can.codec import COUNTER_MODULUS, crc8_sae_j1850
from hilgw.endpoints.can.endpoint import stagger
from hilgw.endpoints.can.layout import (
    CHECKSUM_START_BIT,
    COUNTER_BITS,
    COUNTER_START_BIT,
    SYNC_DLC,
    SYNC_DONE_CYCLE_BITS,
    SYNC_DONE_CYCLES_BITS,
    SYNC_DONE_DLC,
    CanLayout,
)
from hilgw.endpoints.modbus.register_map import RegisterMap
from hilgw.endpoints.opcua.space import (
    FOLDERS,
    NAMESPACE_INDEX,
    TRIP_RESET,
    AddressSpace,
    Folder,
)
from hilgw.endpoints.zenoh.kind import ZenohKeys
from hilgw.profile.artifacts import ProfileArtifacts
from hilgw.profile.schema import Profile

CRC_CHECK_INPUT = b"123456789"


@dataclass(frozen=True, slots=True)
class ChannelRow:
    """One channel or command and every fieldbus that carries it."""

    name: str
    group: str  # scp, discrete, rcp, command
    direction: str  # "to controller" or "from controller"
    unit: str
    low: float
    high: float
    #: the value of one CAN code (the signal's scale)
    can_resolution: float
    rate_hz: float
    #: CAN frame name and ID, None where CAN does not carry it
    can_frame: str | None
    can_id: int | None
    can_period_s: float | None
    #: "table address data_type" (0-based protocol address), None where Modbus does not
    modbus: str | None
    modbus_table: str | None
    modbus_address: int | None
    #: the Modbus resolution: the register's scale, or 0.0 for float32 (the reading as is)
    modbus_resolution: float | None
    zenoh_key: str | None
    #: measurements: the largest age of the value in a CAN frame (one frame period);
    #: commands: None (applied at the next cycle boundary)
    latency_s: float | None
    description: str
    #: the OPC UA variable's node id and browse path under Objects (every channel has one)
    opcua_node_id: str | None = None
    opcua_browse_path: str | None = None
    #: an enumerated channel's codes and their names (the DBC's VAL_ table)
    values: tuple[tuple[int, str], ...] = ()

    @property
    def fieldbuses(self) -> tuple[str, ...]:
        """The fieldbuses that carry it, in the order CAN, Modbus, Zenoh."""
        carried = (
            ("can", self.can_frame),
            ("modbus", self.modbus),
            ("zenoh", self.zenoh_key),
        )
        return tuple(name for name, where in carried if where is not None)


@dataclass(frozen=True, slots=True)
class WatchdogClaim:
    """The controller heartbeat watchdog."""

    heartbeat: str  # the command channel
    can_frame: str
    timeout_s: float
    #: what counts as a beat
    beat_rule: str
    reaction: str  # hold, idle or trip
    reaction_text: str
    #: the discrete channel the watchdog sets (latched until a reset)
    sets_channel: str
    sets_protection_tripped: bool
    time_base: str
    clear_rule: str


@dataclass(frozen=True, slots=True)
class CrcClaim:
    """The E2E checksum of the command frames."""

    name: str
    width_bits: int
    poly: int
    init: int
    xorout: int
    reflected: bool
    bytes_covered: tuple[int, int]  # first and last byte, inclusive
    crc_byte: int
    can_id_included: bool
    check_value: int  # of b"123456789"
    frames: tuple[str, ...]
    enabled: bool


@dataclass(frozen=True, slots=True)
class CounterClaim:
    """The 4-bit rolling counter of the command frames (E2E profile 1's rule)."""

    width_bits: int
    start_bit: int
    modulus: int
    max_step: int
    #: a silence of this many command cycles or more resynchronises (any counter accepted)
    silence_resync_cycles: int
    silence_resync_s: float
    command_cycle_s: float
    rule: str


@dataclass(frozen=True, slots=True)
class LockstepClaim:
    """The lockstep protocol: SYNC grants cycles, SYNC_DONE says they have run."""

    sync_id: int
    sync_dlc: int
    sync_field: str
    done_id: int
    done_dlc: int
    done_cycles_bits: int
    done_cycle_bits: int
    cycle_modulus: int
    rules: tuple[str, ...]


@dataclass(frozen=True, slots=True)
class FrameTiming:
    """One CAN frame's period and, for the gateway's frames, its stagger offset."""

    name: str
    frame_id: int
    direction: str  # tx: gateway -> controller, rx: controller -> gateway
    period_s: float
    stagger_s: float


@dataclass(frozen=True, slots=True)
class TimingClaim:
    """The runtime cycle, the frames' periods and stagger, and what a deadline miss does."""

    cycle_s: float
    frames: tuple[FrameTiming, ...]
    bus_load: float
    deadline_miss: str
    time_modes: tuple[tuple[str, str], ...]


@dataclass(frozen=True, slots=True)
class TripClaim:
    """One protection trip a controller can cause, and how it is cleared."""

    name: str
    description: str
    channels: tuple[str, ...]
    vote: int
    sense: str  # above or below
    threshold: float
    unit: str
    delay_s: float
    armed_when: tuple[str, float] | None
    condition: str
    reaction: str
    clear_rule: str
    #: the trip's code on the trip-cause channel (None: the profile has no such channel)
    cause_code: int | None = None


@dataclass(frozen=True, slots=True)
class Transition:
    """One edge of the state machine a controller drives."""

    source: str
    event: str
    target: str
    rule: str


@dataclass(frozen=True, slots=True)
class Icd:
    """Every claim of the document."""

    bench_id: str
    bench_name: str
    controller: str  # the DBC's controller node
    gateway: str
    channels: tuple[ChannelRow, ...]
    states: tuple[tuple[str, str], ...]  # (state, meaning)
    transitions: tuple[Transition, ...]
    watchdog: WatchdogClaim | None
    crc: CrcClaim
    counter: CounterClaim
    lockstep: LockstepClaim
    timing: TimingClaim
    trips: tuple[TripClaim, ...]
    rejections: tuple[tuple[str, str], ...] = field(default=())
    #: the status channels that show the state machine and the trips to every fieldbus:
    #: bench state, start-sequence state, trip cause (those the profile has)
    state_channels: tuple[ChannelRow, ...] = ()
    #: the OPC UA server's endpoint, namespace and methods (name, node id, what it does)
    opcua_url: str = ""
    opcua_namespace: str = ""
    opcua_namespace_index: int = 0
    opcua_methods: tuple[tuple[str, str, str], ...] = ()


REACTIONS = {
    "trip": "fuel off (governor off), the brake holds speed 0: the rotor is braked to standstill",
    "idle": "the engine ramps to idle power, the brake holds its speed",
    "hold": "the last accepted commands stay in force",
}


def build_icd(profile: Profile, artifacts: ProfileArtifacts) -> Icd:
    """The document's claims for ``profile`` and its generated views."""
    can = artifacts.view("can", CanLayout)
    p = can.params
    cycle_s = profile.runtime.cycle_s
    command_cycle_s = p.command_cycle_ms / 1e3
    tx = [f for f in can.frames if f.direction == "tx"]
    offsets = stagger([f.cycle_ms / 1e3 for f in tx], cycle_s)
    frames = [
        FrameTiming(f.name, f.frame_id, "tx", f.cycle_ms / 1e3, offset)
        for f, offset in zip(tx, offsets, strict=True)
    ] + [
        FrameTiming(f.name, f.frame_id, "rx", f.cycle_ms / 1e3, 0.0)
        for f in can.frames
        if f.direction == "rx"
    ]
    space = artifacts.view("opcua", AddressSpace)
    nodes = _opcua_nodes(space)
    rows = tuple(_row(spec, artifacts, command_cycle_s, nodes) for spec in artifacts.registry)
    state_channels = tuple(r for r in rows if r.name in _state_channel_names(artifacts))
    commands = [f for f in can.frames if f.direction == "rx"]
    crc = CrcClaim(
        name="CRC-8/SAE-J1850",
        width_bits=8,
        poly=0x1D,
        init=0xFF,
        xorout=0xFF,
        reflected=False,
        bytes_covered=(0, CHECKSUM_START_BIT // 8 - 1),
        crc_byte=CHECKSUM_START_BIT // 8,
        can_id_included=False,
        check_value=crc8_sae_j1850(CRC_CHECK_INPUT),
        frames=tuple(f.name for f in commands if f.has_checksum),
        enabled=p.command_checksum,
    )
    counter = CounterClaim(
        width_bits=COUNTER_BITS,
        start_bit=COUNTER_START_BIT,
        modulus=COUNTER_MODULUS,
        max_step=p.max_counter_step,
        silence_resync_cycles=COUNTER_MODULUS,
        silence_resync_s=COUNTER_MODULUS * command_cycle_s,
        command_cycle_s=command_cycle_s,
        rule=(
            f"per frame ID, step = (counter - last accepted counter) mod {COUNTER_MODULUS}: "
            f"0 is refused (counter_repeat), 1 .. {p.max_counter_step} accepted, larger "
            f"refused (counter_jump); the bound grows by one per command cycle without a "
            f"frame (at most {COUNTER_MODULUS - 1}); the first frame, and the first after "
            f"{COUNTER_MODULUS} command cycles of silence, is accepted whatever its counter; "
            "a refused frame leaves the last accepted counter as it was"
        ),
    )
    lockstep = LockstepClaim(
        sync_id=p.sync_id,
        sync_dlc=SYNC_DLC,
        sync_field="sync_cycles: uint16 little-endian, bytes 0-1: cycles to run",
        done_id=p.sync_done_id,
        done_dlc=SYNC_DONE_DLC,
        done_cycles_bits=SYNC_DONE_CYCLES_BITS,
        done_cycle_bits=SYNC_DONE_CYCLE_BITS,
        cycle_modulus=1 << SYNC_DONE_CYCLE_BITS,
        rules=(
            "the bench runs only granted cycles: SYNC n grants n more; bench time is cycles "
            f"x {cycle_s:g} s, whatever the wall clock does",
            "exactly one SYNC_DONE per SYNC, in the order the SYNCs came, sent when the "
            "cycles it granted (and those of every SYNC before it) have all run, after the "
            "measurement frames of its last cycle and before the next cycle starts",
            "SYNC_DONE bytes 0-1: sync_done_cycles, the cycles that SYNC granted (uint16 "
            "LE); bytes 2-5: sync_done_cycle, the bench cycle now (uint32 LE, modulo 2**32)",
            "SYNC 0 is answered at once (after the grants before it) with the bench cycle",
            "command frames received while the bench waits are checked at the bench time of "
            "the last cycle and applied at the next cycle boundary",
            "a measurement frame goes out only in the cycles of its own grid (see Timing), "
            "with the newest sample of each of its values: after a grant a value can be up "
            f"to its latency old{_cycle_lag(rows, cycle_s)}; the bench cycle a grant ended "
            "at is SYNC_DONE's",
        ),
    )
    timing = TimingClaim(
        cycle_s=cycle_s,
        frames=tuple(frames),
        bus_load=can.bus_load(),
        deadline_miss=(
            "realtime: a cycle that starts late by a cycle or more skips the missed deadlines "
            "(physics only catches up; no frames are replayed, each frame goes out once, then "
            "on its grid), counts them in gateway_overruns, and bench time stays within one "
            "cycle of wall time; lockstep and fast: no deadlines"
        ),
        time_modes=(
            ("realtime", "absolute wall-clock deadlines start + k x cycle"),
            ("lockstep", "cycles run only when granted by SYNC (bench time only)"),
            ("fast", "as fast as possible (offline)"),
        ),
    )
    return Icd(
        bench_id=profile.bench.id,
        bench_name=profile.bench.name,
        controller=p.controller_node,
        gateway=p.gateway_node,
        channels=rows,
        states=STATES,
        transitions=_transitions(profile),
        watchdog=_watchdog(profile, artifacts),
        crc=crc,
        counter=counter,
        lockstep=lockstep,
        timing=timing,
        trips=_trips(profile, artifacts),
        state_channels=state_channels,
        opcua_url=space.url,
        opcua_namespace=space.namespace_uri,
        opcua_namespace_index=NAMESPACE_INDEX,
        opcua_methods=(
            (
                f"Objects/{space.bench_id}/{_folder('command').browse_name}/{TRIP_RESET}",
                f"ns={NAMESPACE_INDEX};s=method.{TRIP_RESET}",
                "one reset pulse, by the same rule as trip_reset (no arguments)",
            ),
        ),
        rejections=(
            ("wrong_dlc", "the frame is not the command frame's length"),
            ("checksum", "byte 7 is not the CRC of bytes 0-6"),
            ("counter_repeat / counter_jump", "the rolling counter's rule"),
            ("out_of_range", "a value outside its channel's range (or not one of its values)"),
            ("unknown_id", "not a command frame of this bench"),
        ),
    )


#: the gateway quantities of the status channels that carry the state machine and trips
STATE_QUANTITIES = ("gateway_bench_state", "gateway_sequence_state", "gateway_trip_cause")


def _state_channel_names(artifacts: ProfileArtifacts) -> set[str]:
    return {spec.name for spec in artifacts.registry if spec.quantity in STATE_QUANTITIES}


def _folder(identifier: str) -> Folder:
    return next(f for f in FOLDERS if f.identifier == identifier)


def _opcua_nodes(space: AddressSpace) -> dict[tuple[str, str], tuple[str, str]]:
    """(role, channel) -> (node id, browse path under Objects) of every channel's variable,
    as the address space the server builds names them."""
    return {
        (v.role, v.browse_name): (
            v.node_id,
            f"Objects/{space.bench_id}/{_folder(v.folder).browse_name}/{v.browse_name}",
        )
        for v in space.variables
        if v.role != "status"
    }


def _row(
    spec: ChannelSpec,
    artifacts: ProfileArtifacts,
    command_cycle_s: float,
    nodes: dict[tuple[str, str], tuple[str, str]],
) -> ChannelRow:
    frame = next(
        (
            f
            for f in artifacts.view("can", CanLayout).frames
            if any(s.channel.name == spec.name for s in f.signals)
        ),
        None,
    )
    entry = next(
        (e for e in artifacts.view("modbus", RegisterMap).entries if e.channel.name == spec.name),
        None,
    )
    key = next(
        (
            k.key
            for k in artifacts.view("zenoh", ZenohKeys)
            if k.channel and k.channel.name == spec.name
        ),
        None,
    )
    command = spec.group == "command"
    node = nodes.get((spec.group, spec.name))
    modbus_resolution = None
    if entry is not None:
        scaled = entry.data_type in ("int16", "uint16", "int32", "uint32")
        modbus_resolution = spec.conversion.scale if scaled else 0.0
    period_s = frame.cycle_ms / 1e3 if frame is not None else None
    return ChannelRow(
        name=spec.name,
        group=spec.group,
        direction="from controller" if command else "to controller",
        unit=spec.unit,
        low=spec.low,
        high=spec.high,
        can_resolution=spec.conversion.scale,
        rate_hz=1.0 / command_cycle_s if command else spec.rate_hz,
        can_frame=frame.name if frame is not None else None,
        can_id=frame.frame_id if frame is not None else None,
        can_period_s=period_s,
        modbus=f"{entry.table} {entry.address} {entry.data_type}" if entry else None,
        modbus_table=entry.table if entry else None,
        modbus_address=entry.address if entry else None,
        modbus_resolution=modbus_resolution,
        zenoh_key=key,
        latency_s=None if command else (period_s if period_s is not None else 1.0 / spec.rate_hz),
        description=spec.description,
        opcua_node_id=node[0] if node else None,
        opcua_browse_path=node[1] if node else None,
        values=tuple(value_table(spec).items()),
    )


#: what each bench state means (the codes and their order: BENCH_STATES, the state
#: channel's value table)
STATE_MEANINGS: dict[str, str] = {
    "waiting": "an external controller is expected and none has beaten yet: the bench holds "
    "its start point, commands are kept but not applied (status waiting_for_controller)",
    "controlled": "a controller's heartbeat arrived: its latest accepted commands drive the "
    "bench at every cycle boundary (gateway_controller_seen); the engine is off, starting "
    "or running down",
    "running": "controlled with the engine lit: the start sequence reached 'running' (or the "
    "bench started at a steady point), the governor in the commanded mode",
    "tripped": "the protection latched a trip (protection_tripped = 1, trip_cause), or the "
    "watchdog fired with reaction 'trip' (gateway_watchdog_fired = 1): fuel off, brake "
    "to standstill, no start accepted",
}
STATES: tuple[tuple[str, str], ...] = tuple(
    (state, STATE_MEANINGS[state]) for state in BENCH_STATES
)


def _transitions(profile: Profile) -> tuple[Transition, ...]:
    timeout = _heartbeat_timeout(profile)
    beat = f"{timeout:g} s" if timeout is not None else "(no timeout)"
    return (
        Transition(
            "waiting",
            "first command frame with a heartbeat",
            "controlled",
            "the first accepted frame that carries the heartbeat counts as a beat; its "
            "commands apply from the next cycle boundary",
        ),
        Transition(
            "controlled",
            "start 0 -> 1 (stop 0)",
            "running",
            "a rising edge of start with stop at 0 runs the start sequence (crank, purge, "
            "ignition, accelerate, running); refused while tripped; the governor takes the "
            "commanded mode at handover",
        ),
        Transition(
            "running",
            "stop 0 -> 1",
            "controlled",
            "a rising edge of stop shuts the engine down normally (fuel off, run-down); "
            "while stop is held the governor stays off; a restart needs a new start edge",
        ),
        Transition(
            "controlled / running",
            "a protection trip",
            "tripped",
            "any trip of the protection section (see the trips) latches: protection_tripped",
        ),
        Transition(
            "controlled / running",
            f"no heartbeat change for {beat}",
            "tripped",
            "the watchdog fires with the profile's reaction (trip: the shutdown; idle / "
            "hold: the bench stays controlled): gateway_watchdog_fired, never "
            "protection_tripped",
        ),
        Transition(
            "tripped",
            "trip_reset 0 -> 1",
            "controlled",
            "clears the protection latch only if no trip condition holds any more, and a "
            "fired watchdog only if the heartbeat is back (a beat within the timeout); "
            "otherwise refused (an event says why); after a reset the controller's latest "
            "commands apply afresh, a start needs a new start edge (no relight)",
        ),
        Transition(
            "any",
            "operator 'command' on the Zenoh op queryable",
            "(take-over)",
            "with the internal controllers the operator takes manual control: fieldbus "
            "commands stop reaching the bench, no heartbeat is supervised, a running "
            "scenario stops; with an external controller the operator's values go into the "
            "command state like a fieldbus command's (the controller's next frame wins)",
        ),
        Transition(
            "tripped",
            "operator 'trip_reset' on the Zenoh op queryable",
            "controlled",
            "one reset pulse, by the same rule as trip_reset; refused with the reason",
        ),
    )


def _heartbeat_timeout(profile: Profile) -> float | None:
    for command in profile.acquisition.commands:
        if command.name == "heartbeat":
            return command.timeout_s
    return None


def _watchdog(profile: Profile, artifacts: ProfileArtifacts) -> WatchdogClaim | None:
    if "heartbeat" not in artifacts.registry:
        return None
    spec = artifacts.registry["heartbeat"]
    params = spec.params
    timeout = params.timeout_s if isinstance(params, CommandParams) else None
    if timeout is None:
        return None
    frame = next(
        f
        for f in artifacts.view("can", CanLayout).frames
        if any(s.channel is spec for s in f.signals)
    )
    fired = next(
        (
            s.name
            for s in artifacts.registry.group("discrete")
            if isinstance(s.params, DiscreteChannelParams)
            and s.params.quantity == "gateway_watchdog_fired"
        ),
        "",
    )
    reaction = profile.runtime.watchdog_reaction
    return WatchdogClaim(
        heartbeat=spec.name,
        can_frame=frame.name,
        timeout_s=timeout,
        beat_rule=(
            "a beat is an accepted command carrying a heartbeat value different from the "
            "previous one (a frozen value is no beat; a frame refused by its checks is none)"
        ),
        reaction=reaction,
        reaction_text=REACTIONS[reaction],
        sets_channel=fired,
        sets_protection_tripped=False,
        time_base=(
            "bench time: in lockstep the granted cycles (a paused bench never times out), "
            "in real time within one cycle of wall time, the cycles skipped after a stall "
            "(deadline misses) not counted as silence; fires in the first cycle more than "
            "the timeout after the last beat"
        ),
        clear_rule=(
            "trip_reset 0 -> 1 (or the operator's trip_reset) once the heartbeat is back; a "
            "reset while it is still missing is refused"
        ),
    )


def _trips(profile: Profile, artifacts: ProfileArtifacts) -> tuple[TripClaim, ...]:
    params = profile.protection
    if not params.enabled:
        return ()
    standstill = ", ".join(f"{k} < {v:g} rpm" for k, v in params.standstill_rpm.items())
    reaction = (
        "latched (protection_tripped = 1, trip_cause = the first trip's code): fuel shut-off valve "
        f"closed, governor off, the brake holds speed 0 at {params.stop_rate_rpm_s:g} rpm/s "
        f"until standstill ({standstill}); starts refused"
    )
    cause = next((s for s in artifacts.registry if s.quantity == "gateway_trip_cause"), None)
    codes = {name: code for code, name in value_table(cause).items()} if cause else {}
    out = []
    for trip in params.trips:
        if not trip.enabled:
            continue
        sense = "above" if trip.above is not None else "below"
        threshold = float(trip.above if trip.above is not None else trip.below or 0.0)
        unit = artifacts.registry[trip.channels[0]].unit
        armed = (trip.armed_when.channel, trip.armed_when.above) if trip.armed_when else None
        n = len(trip.channels)
        names = ", ".join(trip.channels)
        if n == 1:
            who = trip.channels[0]
        elif trip.vote == 1:
            who = f"any of {names}"
        elif trip.vote == n:
            who = f"all of {names}"
        else:
            who = f"{trip.vote} of {n} ({names})"
        condition = f"{who} {sense} {threshold:g}{' ' + unit if unit else ''}"
        if trip.delay_s:
            condition += f" for {trip.delay_s:g} s"
        if armed:
            condition += f", armed while {armed[0]} > {armed[1]:g}"
        out.append(
            TripClaim(
                name=trip.name,
                description=trip.description,
                channels=tuple(trip.channels),
                vote=trip.vote,
                sense=sense,
                threshold=threshold,
                unit=unit,
                delay_s=trip.delay_s,
                armed_when=armed,
                condition=condition,
                reaction=reaction,
                clear_rule=(
                    "trip_reset 0 -> 1 (or the operator's trip_reset) once the condition no "
                    f"longer holds ({_negation(trip.channels, trip.vote, sense, threshold)}"
                    f"{', or disarmed' if armed else ''}); refused while it holds"
                ),
                cause_code=codes.get(trip.name),
            )
        )
    return tuple(out)


def _negation(channels: list[str], vote: int, sense: str, threshold: float) -> str:
    if len(channels) == 1:
        return f"{channels[0]} no longer {sense} {threshold:g}"
    if vote == 1:
        return f"none {sense} {threshold:g}"
    return f"fewer than {vote} of them {sense} {threshold:g}"


def _cycle_lag(rows: tuple[ChannelRow, ...], cycle_s: float) -> str:
    """How far the gateway's cycle counter channel lags the bench ("" without one)."""
    row = next((r for r in rows if r.name == "gateway_cycle"), None)
    if row is None or row.latency_s is None or row.can_period_s is None:
        return ""
    lag = round(row.latency_s / cycle_s) - 1
    return (
        f" (gateway_cycle, sampled at {row.rate_hz:g} Hz in a {row.can_period_s * 1e3:g} ms "
        f"frame, lags the bench by up to {lag} cycles)"
    )
