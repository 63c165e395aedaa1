"""The interface control document (``hilgw profile export-icd``) checked against the
running bench: every claim the document makes is a typed value of
:mod:`hilgw.profile.icd`, and each test here measures it through the bench's real
interface (a live gateway on a python-can ``virtual`` bus, an external controller written
here with python-can and the exported DBC), so the document cannot drift from the bench.
"""

from __future__ import annotations

import csv
import io
import os
import time
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass, field
from itertools import pairwise
from pathlib import Path

import can
import cantools
import pytest
from cantools.database.namedsignalvalue import NamedSignalValue

from hilgw.cli import main
from hilgw.control.start_sequence import SEQUENCE_STATES
from hilgw.endpoints.base import OperatorRequest
from hilgw.endpoints.can.codec import crc8_sae_j1850
from hilgw.endpoints.can.dbc import dbc_text
from hilgw.endpoints.can.layout import SYNC_DONE_DLC
from hilgw.errors import ConfigError
from hilgw.launch import build_gateway
from hilgw.profile.artifacts import build_artifacts
from hilgw.profile.icd import Icd, build_icd
from hilgw.profile.icd_render import render_html, render_markdown
from hilgw.profile.loader import DEFAULT_PROFILE, load_profile, resolve
from hilgw.runtime.gateway import Gateway
from livegateway import Running, wait_for

CHANNELS = iter(range(10_000))
RECV_TIMEOUT_S = 10.0
PROFILE = str(resolve(None, "device_profiles", DEFAULT_PROFILE))


def crc8_bitwise(data: bytes, poly: int, init: int, xorout: int) -> int:
    """An independent CRC-8 (MSB first, not reflected), bit by bit: no table, no codec."""
    crc = init
    for byte in data:
        crc ^= byte
        for _ in range(8):
            crc = ((crc << 1) ^ poly) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
    return crc ^ xorout


def _gateway(profile: str | None = None, **kwargs: object) -> tuple[Gateway, str]:
    """A gateway (an external controller unless told) on a virtual CAN bus of its own."""
    channel = f"hilgw-icd-{os.getpid()}-{next(CHANNELS)}"
    kwargs.setdefault("controller", "external")
    kwargs.setdefault("opcua_port", -1)
    gateway = build_gateway(
        profile,
        can_interface="virtual",
        can_channel=channel,
        socketcand_port=0,
        modbus_port=-1,
        zenoh_listen="off",
        **kwargs,  # type: ignore[arg-type]
    )
    return gateway, channel


def _icd(gateway: Gateway) -> Icd:
    return build_icd(gateway.profile, gateway.artifacts)


@dataclass
class Peer:
    """The controller's side of the bus, written from the ICD and the exported DBC only:
    python-can, cantools, and the CRC of the ICD (computed bitwise here)."""

    gateway: Gateway
    bus: can.BusABC
    db: cantools.database.can.Database
    icd: Icd
    counters: dict[int, int] = field(default_factory=dict)
    latest: dict[str, float] = field(default_factory=dict)
    #: the newest value of each enumerated signal, named by the DBC's value table
    named: dict[str, str] = field(default_factory=dict)
    beat: int = 0
    #: command frames sent (each is accepted or rejected by the gateway)
    sent: int = 0

    @property
    def sync_id(self) -> int:
        return int(self.db.get_message_by_name("SYNC").frame_id)

    @property
    def done_id(self) -> int:
        return int(self.db.get_message_by_name("SYNC_DONE").frame_id)

    @property
    def endpoint_counters(self) -> Counter[str]:
        return self.gateway.endpoints[0].counters

    def send(self, frame_id: int, data: bytes) -> None:
        self.bus.send(can.Message(arbitration_id=frame_id, data=data, is_extended_id=False))

    def send_command(self, frame_id: int, data: bytes) -> None:
        self.send(frame_id, data)
        self.sent += 1

    def command_frame(self, name: str, values: dict[str, float], counter: int) -> bytes:
        """A command frame as the DBC and the ICD describe it: counter, CRC over bytes
        0-6 in byte 7 (the ICD's parameters)."""
        message = self.db.get_message_by_name(name)
        signals: dict[str, float] = {}
        for signal in message.signals:
            if signal.name.endswith("_Counter"):
                signals[signal.name] = counter
            elif signal.name.endswith("_CRC"):
                signals[signal.name] = 0
            else:
                signals[signal.name] = values.get(signal.name, 0.0)
        data = bytearray(message.encode(signals, strict=False))
        c = self.icd.crc
        first, last = c.bytes_covered
        data[c.crc_byte] = crc8_bitwise(bytes(data[first : last + 1]), c.poly, c.init, c.xorout)
        return bytes(data)

    def command(self, values: dict[str, float], beat: bool = True) -> None:
        """Every command frame, the heartbeat counting on (a beat) unless ``beat`` is off."""
        if beat:
            self.beat = (self.beat + 1) % 256
        values = {"heartbeat": self.beat, **values}
        for message in self.db.messages:
            if message.senders != [self.icd.controller] or message.name == "SYNC":
                continue
            k = self.counters.get(message.frame_id, 0)
            self.send_command(message.frame_id, self.command_frame(message.name, values, k))
            self.counters[message.frame_id] = (k + 1) % 16

    def sync(self, cycles: int) -> list[can.Message]:
        """SYNC ``cycles``; every frame received up to and including its SYNC_DONE."""
        self.send(self.sync_id, cycles.to_bytes(2, "little"))
        return self.until_done()

    def until_done(self) -> list[can.Message]:
        frames: list[can.Message] = []
        while True:
            message = self.bus.recv(timeout=RECV_TIMEOUT_S)
            assert message is not None, "no SYNC_DONE within the timeout"
            frames.append(message)
            if message.arbitration_id == self.done_id:
                return frames
            if message.arbitration_id != self.sync_id:
                decoded = self.db.decode_message(
                    message.arbitration_id, message.data, decode_choices=False
                )
                self.latest.update({k: float(v) for k, v in decoded.items()})  # type: ignore[arg-type]
                names = self.db.decode_message(
                    message.arbitration_id, message.data, decode_choices=True
                )
                self.named.update(
                    {k: str(v) for k, v in names.items() if isinstance(v, NamedSignalValue)}
                )

    def step(self, values: dict[str, float], cycles: int = 10, beat: bool = True) -> None:
        """One command period: the command frames, then SYNC for its cycles."""
        self.command(values, beat)
        self.wait_checked()
        self.sync(cycles)

    def wait_checked(self) -> None:
        """Until the gateway has checked every command frame sent (accepted or rejected):
        received while it waits, they are checked at the bench time of the last cycle."""
        counters = self.endpoint_counters
        target = self.sent
        assert wait_for(lambda: counters["accepted"] + counters["rejected"] >= target, 5.0)

    def done_values(self, message: can.Message) -> dict[str, int]:
        decoded = self.db.decode_message(message.arbitration_id, message.data)
        return {k: int(v) for k, v in decoded.items()}  # type: ignore[arg-type]


@pytest.fixture()
def lockstep_peer() -> Iterator[Peer]:
    yield from _peer()


def _peer(profile: str | None = None, **kwargs: object) -> Iterator[Peer]:
    options: dict[str, object] = {"start_speed_rpm": 6500, "start_power_kw": 12000}
    options.update(kwargs)
    gateway, channel = _gateway(profile, time_mode="lockstep", **options)
    db = cantools.database.load_string(dbc_text(gateway.artifacts.can), "dbc")
    assert isinstance(db, cantools.database.can.Database)
    with Running(gateway), can.Bus(interface="virtual", channel=channel) as bus:
        yield Peer(gateway, bus, db, _icd(gateway))


def _expected_frames(icd: Icd, first: int, last: int) -> list[int]:
    """The gateway's frame IDs the ICD's timing claims for cycles ``first .. last`` (bench
    time = cycle x cycle; frame k at its stagger + j x its period), in order."""
    cycle_ms = round(icd.timing.cycle_s * 1e3)
    out: list[int] = []
    for c in range(first, last + 1):
        t = c * cycle_ms
        for frame in icd.timing.frames:
            if frame.direction != "tx":
                continue
            period, offset = round(frame.period_s * 1e3), round(frame.stagger_s * 1e3)
            if t >= offset and (t - offset) % period == 0:
                out.append(frame.frame_id)
    return out


@pytest.mark.parametrize("cycles", [1, 7, 10, 25])
def test_sync_done_after_the_granted_cycles_frames(lockstep_peer: Peer, cycles: int) -> None:
    """SYNC n: exactly one SYNC_DONE, after the frames of the n cycles (the last cycle's
    included), carrying n and the bench cycle it stopped at."""
    peer = lockstep_peer
    gateway = peer.gateway
    warmup = peer.sync(20)  # the first cycles (every frame's first send) out of the way
    assert sum(m.arbitration_id == peer.done_id for m in warmup) == 1
    start = gateway.clock.cycle
    assert start == 20
    frames = peer.sync(cycles)
    done = frames[-1]
    assert len(done.data) == SYNC_DONE_DLC
    values = peer.done_values(done)
    assert values == {"sync_done_cycles": cycles, "sync_done_cycle": start + cycles}
    assert gateway.clock.cycle == start + cycles  # the bench stands at the grant's end
    measured = [m.arbitration_id for m in frames[:-1]]
    assert measured == _expected_frames(peer.icd, start + 1, start + cycles)
    assert peer.done_id not in measured  # exactly one SYNC_DONE ...
    assert peer.bus.recv(timeout=0.3) is None  # ... and nothing after it until the next SYNC
    assert gateway.endpoints[0].counters["sync_done_sent"] == 2


def test_sync_zero_answers_with_the_cycle_and_syncs_queue(lockstep_peer: Peer) -> None:
    """SYNC 0 is answered at once with the bench cycle; SYNCs sent back to back are
    acknowledged one by one, in order, each when its own cycles have run."""
    peer = lockstep_peer
    peer.sync(10)
    frames = peer.sync(0)
    assert [m.arbitration_id for m in frames] == [peer.done_id]
    assert peer.done_values(frames[0]) == {"sync_done_cycles": 0, "sync_done_cycle": 10}
    for n in (3, 5, 2):
        peer.send(peer.sync_id, n.to_bytes(2, "little"))
    acks = [peer.done_values(peer.until_done()[-1]) for _ in range(3)]
    assert acks == [
        {"sync_done_cycles": 3, "sync_done_cycle": 13},
        {"sync_done_cycles": 5, "sync_done_cycle": 18},
        {"sync_done_cycles": 2, "sync_done_cycle": 20},
    ]


# -- the lockstep claim --


def test_lockstep_claim_matches_the_dbc_and_the_frames(lockstep_peer: Peer) -> None:
    claim = lockstep_peer.icd.lockstep
    db = lockstep_peer.db
    sync, done = db.get_message_by_name("SYNC"), db.get_message_by_name("SYNC_DONE")
    assert (sync.frame_id, sync.length) == (claim.sync_id, claim.sync_dlc)
    assert (done.frame_id, done.length) == (claim.done_id, claim.done_dlc)
    sizes = {s.name: (s.start, s.length) for s in done.signals}
    assert sizes == {
        "sync_done_cycles": (0, claim.done_cycles_bits),
        "sync_done_cycle": (claim.done_cycles_bits, claim.done_cycle_bits),
    }
    assert claim.cycle_modulus == 2**32
    frames = lockstep_peer.sync(3)
    assert lockstep_peer.done_values(frames[-1])["sync_done_cycles"] == 3


# -- E2E: CRC and rolling counter --


def test_crc_claim_check_value_is_the_codecs_and_an_independent_one(default_profile) -> None:  # type: ignore[no-untyped-def]
    icd = build_icd(default_profile, build_artifacts(default_profile))
    c = icd.crc
    assert (c.name, c.width_bits, c.poly, c.init, c.xorout) == (
        "CRC-8/SAE-J1850",
        8,
        0x1D,
        0xFF,
        0xFF,
    )
    assert c.check_value == crc8_bitwise(b"123456789", c.poly, c.init, c.xorout) == 0x4B
    assert c.check_value == crc8_sae_j1850(b"123456789")
    assert c.bytes_covered == (0, 6) and c.crc_byte == 7 and not c.can_id_included
    for data in (bytes(7), bytes(range(7)), b"\xff" * 7, b"hilgw16"):
        assert crc8_bitwise(data, c.poly, c.init, c.xorout) == crc8_sae_j1850(data)


def _outcome(peer: Peer, frame_id: int, data: bytes) -> str:
    """What the gateway did with one frame: "accepted" or the rejected_<reason> counter."""
    before = Counter(peer.endpoint_counters)
    peer.send_command(frame_id, data)
    peer.wait_checked()
    after = peer.endpoint_counters
    changed = [k for k in after if after[k] != before[k]]
    return next(k for k in changed if k.startswith("rejected_") or k == "accepted")


def test_a_wrong_crc_is_refused_and_the_can_id_is_not_covered(lockstep_peer: Peer) -> None:
    peer = lockstep_peer
    icd = peer.icd
    name = icd.crc.frames[0]
    frame_id = int(peer.db.get_message_by_name(name).frame_id)
    good = peer.command_frame(name, {"heartbeat": 1, "governor_mode": 3}, counter=1)
    bad = good[: icd.crc.crc_byte] + bytes([good[icd.crc.crc_byte] ^ 0x01])
    assert _outcome(peer, frame_id, bad) == "rejected_checksum"
    assert _outcome(peer, frame_id, good) == "accepted"  # the CRC of bytes 0-6 only


def _counter_cases(max_step: int) -> list[tuple[int, str]]:
    """Counters to send in turn and the claimed outcome, from the ICD's counter rule."""
    return [
        (1, "accepted"),  # the first frame synchronises
        (1, "rejected_counter_repeat"),  # an exact repeat
        ((1 + max_step) % 16, "accepted"),  # the largest step accepted
        ((1 + 2 * max_step + 1) % 16, "rejected_counter_jump"),  # one beyond it
        ((1 + 2 * max_step) % 16, "accepted"),  # max_step again, from the last accepted
    ]


def test_counter_claim_repeat_and_steps(lockstep_peer: Peer) -> None:
    """In lockstep the bench clock stands still while frames come back to back, so the
    bound does not widen: exactly the claimed max_step."""
    peer = lockstep_peer
    claim = peer.icd.counter
    assert (claim.width_bits, claim.modulus, claim.silence_resync_cycles) == (4, 16, 16)
    name = peer.icd.crc.frames[0]
    frame_id = int(peer.db.get_message_by_name(name).frame_id)
    outcomes = []
    for beat, (counter, _) in enumerate(_counter_cases(claim.max_step)):
        data = peer.command_frame(name, {"heartbeat": beat, "governor_mode": 3}, counter)
        outcomes.append((counter, _outcome(peer, frame_id, data)))
    assert outcomes == _counter_cases(claim.max_step)


def test_counter_claim_silence_resynchronises(lockstep_peer: Peer) -> None:
    peer = lockstep_peer
    claim = peer.icd.counter
    name = peer.icd.crc.frames[0]
    frame_id = int(peer.db.get_message_by_name(name).frame_id)
    send = lambda counter: _outcome(  # noqa: E731
        peer, frame_id, peer.command_frame(name, {"heartbeat": counter}, counter)
    )
    assert send(3) == "accepted"
    silence = round(claim.silence_resync_s / peer.icd.timing.cycle_s)
    peer.sync(silence - 1)
    assert send(3) == "rejected_counter_repeat"  # one cycle short of the silence
    peer.sync(silence)
    assert send(3) == "accepted"  # after the silence any counter resynchronises


# -- the watchdog --


def test_watchdog_claim_in_bench_time(lockstep_peer: Peer) -> None:
    """Heartbeats, then none: the watchdog fires in the first cycle more than the claimed
    timeout (bench time) after the last beat, with the claimed reaction, sets the claimed
    channel and not protection_tripped; a paused bench never times out; the clear rule."""
    peer = lockstep_peer
    gateway = peer.gateway
    claim = peer.icd.watchdog
    assert claim is not None
    assert (claim.heartbeat, claim.timeout_s, claim.reaction) == ("heartbeat", 0.5, "trip")
    assert claim.sets_channel == "gateway_watchdog_fired" and not claim.sets_protection_tripped
    hold = {
        "governor_mode": 3,
        "power_setpoint_kw": 12000,
        "loading_mode": 1,
        "speed_setpoint_rpm": 6500,
    }
    for _ in range(20):
        peer.step(hold)
    peer.command(hold)  # the last beat ...
    peer.wait_checked()
    last_beat_s = gateway.clock.bench_time_s  # ... checked at the bench time of the wait
    peer.command(hold, beat=False)  # a frozen heartbeat value is no beat
    peer.wait_checked()
    time.sleep(1.2 * claim.timeout_s)  # wall time passes, bench time does not
    assert not gateway.commands.watchdog.fired
    cycle_s = peer.icd.timing.cycle_s
    timeout_cycles = round(claim.timeout_s / cycle_s)
    peer.sync(timeout_cycles)
    assert not gateway.commands.watchdog.fired  # exactly the timeout: not more than it
    peer.sync(1)
    watchdog = gateway.commands.watchdog
    assert watchdog.fired and watchdog.fired_at_s is not None
    assert watchdog.fired_at_s - last_beat_s == pytest.approx(claim.timeout_s + cycle_s, abs=1e-9)
    peer.sync(200)  # the discrete frames come every 100 ms
    assert peer.latest[claim.sets_channel] == 1.0
    assert peer.latest["protection_tripped"] == float(claim.sets_protection_tripped)
    assert not gateway.protection.tripped
    assert gateway.bench.governor.mode == "off"  # trip: fuel off ...
    assert gateway.bench.dyno.mode == "speed" and gateway.bench.dyno.speed_rpm == 0.0  # ... brake
    # the clear rule: a reset while the heartbeat is missing is refused ...
    peer.step({**hold, "trip_reset": 1}, beat=False)
    peer.step({**hold, "trip_reset": 0}, beat=False)
    assert watchdog.fired
    # ... and accepted once it is back
    peer.step({**hold, "trip_reset": 0})
    peer.step({**hold, "trip_reset": 1})
    assert not watchdog.fired
    peer.sync(200)
    assert peer.latest[claim.sets_channel] == 0.0


# -- timing --


def test_timing_claim_periods_and_stagger_in_bench_time(lockstep_peer: Peer) -> None:
    """One bench second, one cycle per SYNC: every gateway frame goes out in exactly the
    cycles of its claimed grid (stagger + k x period), and every value it carries is at
    most its row's latency minus one cycle old when sent."""
    peer = lockstep_peer
    gateway = peer.gateway
    icd = peer.icd
    endpoint = gateway.endpoints[0]
    scp = gateway.acquisition.scp
    layout = gateway.artifacts.can
    rows = {r.name: r for r in icd.channels}
    ages: list[tuple[str, float, float]] = []

    def tap(message: can.Message) -> None:  # on the cycle thread, as the frame goes out
        if message.arbitration_id in (peer.sync_id, peer.done_id):
            return
        try:
            frame = layout.frame(message.arbitration_id)
        except KeyError:
            return
        if frame.direction != "tx":
            return
        t_s = endpoint._bench_time_s  # type: ignore[attr-defined]
        for s in frame.signals:
            ages.append((s.channel.name, t_s - scp.sample_time_s[s.channel.index], t_s))

    peer.sync(20)
    endpoint.taps.append(tap)  # type: ignore[attr-defined]
    seen: dict[int, list[int]] = {}
    cycles = round(1.0 / icd.timing.cycle_s)
    start = gateway.clock.cycle
    for _ in range(cycles):
        frames = peer.sync(1)
        cycle = peer.done_values(frames[-1])["sync_done_cycle"]
        for m in frames[:-1]:
            seen.setdefault(m.arbitration_id, []).append(cycle)
    endpoint.taps.remove(tap)  # type: ignore[attr-defined]
    cycle_ms = round(icd.timing.cycle_s * 1e3)
    for frame in icd.timing.frames:
        if frame.direction != "tx":
            continue
        period, offset = round(frame.period_s * 1e3), round(frame.stagger_s * 1e3)
        expected = [
            c for c in range(start + 1, start + cycles + 1) if (c * cycle_ms - offset) % period == 0
        ]
        assert seen.get(frame.frame_id, []) == expected, frame.name
    assert ages
    for name, age, _ in ages:
        latency = rows[name].latency_s
        assert latency is not None
        assert -1e-9 <= age <= latency - icd.timing.cycle_s + 1e-9, name


def test_timing_claim_periods_on_the_bus_in_real_time() -> None:
    """Real time, one second of wall time on the bus: each frame's median interval (wall
    clock, the receive timestamps) is its claimed period. The median, because the machine
    is shared: a stall skips frames (the claimed deadline-miss rule), it does not move the
    grid."""
    gateway, channel = _gateway(time_mode="realtime", start_speed_rpm=6500, start_power_kw=12000)
    icd = _icd(gateway)
    stamps: dict[int, list[float]] = {}
    with Running(gateway), can.Bus(interface="virtual", channel=channel) as bus:
        while bus.recv(timeout=0.0) is not None:
            pass
        t0 = time.monotonic()
        while time.monotonic() - t0 < 1.2:
            message = bus.recv(timeout=0.05)
            if message is not None:
                stamps.setdefault(message.arbitration_id, []).append(time.monotonic())
    for frame in icd.timing.frames:
        if frame.direction != "tx":
            continue
        times = stamps.get(frame.frame_id, [])
        if frame.period_s >= 0.5:  # two or three in the window: at least two, spaced
            assert len(times) >= 2, frame.name
        intervals = sorted(b - a for a, b in pairwise(times))
        assert intervals, frame.name
        median = intervals[len(intervals) // 2]
        assert median == pytest.approx(frame.period_s, abs=max(0.0015, 0.2 * frame.period_s)), (
            frame.name
        )
    assert not any(stamps.get(f.frame_id) for f in icd.timing.frames if f.direction == "rx")


# -- protection trips --


#: the default bench in one file (tests/test_profile_inheritance.py keeps it equal)
FLAT_DEFAULT = Path(__file__).parent / "fixtures" / "gpu12-hydrobrake-flat.yaml"


def _overspeed_profile(
    tmp_path: Path, threshold_rpm: float, trip: str = "ft_overspeed", channel: str = "n_fr_fast_rpm"
) -> str:
    """The default profile with the overspeed trip ``trip`` (on ``channel``) lowered to
    ``threshold`` (edited in the default bench written out in one file: the bundled one
    inherits the trip from its base)."""
    text = FLAT_DEFAULT.read_text(encoding="utf-8")
    head = f"{{name: {trip}, channels: [{channel}], above: "
    start = text.index(head) + len(head)
    end = text.index(",", start)
    path = tmp_path / f"{trip}.yaml"
    path.write_text(text[:start] + f"{threshold_rpm}" + text[end:], encoding="utf-8")
    return str(path)


def test_trip_claims_cover_the_profile(default_profile) -> None:  # type: ignore[no-untyped-def]
    icd = build_icd(default_profile, build_artifacts(default_profile))
    names = [t.name for t in icd.trips]
    assert names == [t.name for t in default_profile.protection.trips if t.enabled]
    overspeed = next(t for t in icd.trips if t.name == "ft_overspeed")
    assert (overspeed.channels, overspeed.sense, overspeed.threshold) == (
        ("n_fr_fast_rpm",),
        "above",
        7250.0,
    )
    assert "protection_tripped = 1" in overspeed.reaction
    assert "refused while it holds" in overspeed.clear_rule


def test_overspeed_trip_is_cleared_by_trip_reset_only_once_its_condition_clears(
    tmp_path: Path,
) -> None:
    """The overspeed trip, lowered below the running speed: it trips with the claimed
    reaction; trip_reset is refused while the speed reads above the threshold and clears
    the latch once the brake has pulled it below."""
    threshold = 6300.0
    for peer in _peer(_overspeed_profile(tmp_path, threshold)):
        claim = next(t for t in peer.icd.trips if t.name == "ft_overspeed")
        assert claim.threshold == threshold
        protection = peer.gateway.protection
        hold = {
            "governor_mode": 3,
            "power_setpoint_kw": 12000,
            "loading_mode": 1,
            "speed_setpoint_rpm": 6500,
        }
        peer.step(hold)
        assert protection.tripped and protection.cause == claim.name
        peer.step({**hold, "trip_reset": 1})  # at once, the speed still over: refused
        assert peer.latest[claim.channels[0]] > threshold
        assert protection.tripped
        assert any("trip reset rejected" in text for _, text in protection.events)
        peer.step({**hold, "trip_reset": 0}, cycles=200)  # two discrete-frame periods
        assert peer.latest["protection_tripped"] == 1.0
        assert peer.gateway.bench.governor.mode == "off"
        peer.step({**hold, "start": 1})  # tripped: no start is accepted
        peer.step({**hold, "start": 0})
        sequence = peer.gateway.bench.sequence
        assert any("start refused" in text for _, text in sequence.events)
        assert sequence.state in ("off", "rundown")
        while peer.latest[claim.channels[0]] >= threshold:  # the brake pulls it down
            peer.step({**hold, "stop": 1})
            assert peer.gateway.clock.bench_time_s < 10.0, "the rotor did not slow down"
        assert protection.tripped  # a trip stays latched when its condition clears ...
        peer.step({**hold, "stop": 1, "trip_reset": 1})  # ... until trip_reset
        assert not protection.tripped
        peer.step({**hold, "stop": 1}, cycles=200)
        assert peer.latest["protection_tripped"] == 0.0


# -- the channel rows --


def _exports(
    tmp_path: Path,
) -> tuple[cantools.database.can.Database, dict[str, dict[str, str]], dict[str, str]]:
    """The DBC, the Modbus map and the Zenoh keys as ``hilgw profile export-*`` writes them."""
    paths = {kind: tmp_path / f"bench.{kind}" for kind in ("dbc", "csv", "txt")}
    assert main(["profile", "export-dbc", "-o", str(paths["dbc"])]) == 0
    assert main(["profile", "export-modbus-map", "-o", str(paths["csv"])]) == 0
    assert main(["profile", "export-zenoh-keys", "-o", str(paths["txt"])]) == 0
    db = cantools.database.load_file(str(paths["dbc"]))
    assert isinstance(db, cantools.database.can.Database)
    modbus = {
        row["name"]: row
        for row in csv.DictReader(io.StringIO(paths["csv"].read_text(encoding="utf-8")))
    }
    zenoh = {}
    for line in paths["txt"].read_text(encoding="utf-8").splitlines():
        key = line.split("\t")[0]
        zenoh[key.rsplit("/", 1)[-1]] = key
    return db, modbus, zenoh


def test_every_channel_once_with_the_fieldbuses_that_carry_it(
    default_profile,
    tmp_path: Path,  # type: ignore[no-untyped-def]
) -> None:
    artifacts = build_artifacts(default_profile)
    icd = build_icd(default_profile, artifacts)
    names = [r.name for r in icd.channels]
    assert names == [spec.name for spec in artifacts.registry]  # every one, once
    db, modbus, zenoh = _exports(tmp_path)
    carried_by = {s.name: m for m in db.messages for s in m.signals}
    for row in icd.channels:
        message = carried_by.get(row.name)
        if message is None:
            assert row.can_frame is None, row.name
        else:
            assert (row.can_frame, row.can_id) == (message.name, message.frame_id), row.name
            assert row.can_period_s == pytest.approx(message.cycle_time / 1e3), row.name
            signal = message.get_signal_by_name(row.name)
            assert row.can_resolution == pytest.approx(signal.scale), row.name
        entry = modbus.get(row.name)
        if entry is None:
            assert row.modbus is None, row.name
        else:
            assert (row.modbus_table, row.modbus_address) == (
                entry["table"],
                int(entry["address"]),
            ), row.name
            resolution = 0.0 if entry["type"] in ("float32", "bool") else float(entry["scale"])
            if entry["type"] != "bool":
                assert row.modbus_resolution == pytest.approx(resolution), row.name
        key = row.zenoh_key
        if key is None:
            assert row.name not in zenoh, row.name
        else:
            assert zenoh[row.name] == key, row.name
        assert row.fieldbuses == tuple(
            bus
            for bus, there in (("can", message), ("modbus", entry), ("zenoh", zenoh.get(row.name)))
            if there is not None
        ), row.name
        spec = artifacts.registry[row.name]
        assert (row.unit, row.low, row.high) == (spec.unit, spec.low, spec.high)


# -- the rendered document --


def _numbers(icd: Icd) -> list[str]:
    """Every claim's numbers as the document writes them."""
    w = icd.watchdog
    assert w is not None
    c, k, s = icd.crc, icd.counter, icd.lockstep
    out = [
        f"{w.timeout_s:g} s",
        w.reaction,
        w.sets_channel,
        f"0x{c.poly:02X}",
        f"0x{c.init:02X}",
        f"0x{c.xorout:02X}",
        f"0x{c.check_value:02X}",
        f"bytes {c.bytes_covered[0]}-{c.bytes_covered[1]}",
        f"byte {c.crc_byte}",
        f"after {k.silence_resync_cycles} command cycles",
        f"0 .. {k.modulus - 1}",
        f"0x{s.sync_id:03X}",
        f"0x{s.done_id:03X}",
        f"uint{s.done_cycles_bits}",
        f"uint{s.done_cycle_bits}",
        f"{icd.timing.cycle_s * 1e3:g} ms",
        *s.rules,
    ]
    out += [str(k.max_step)]
    for f in icd.timing.frames:
        out += [f.name, f"0x{f.frame_id:03X}", f"{f.period_s * 1e3:g} ms"]
    for t in icd.trips:
        out += [t.name, t.condition, t.clear_rule]
    for r in icd.channels:
        out += [r.name, f"{r.low:g} .. {r.high:g}", f"{r.rate_hz:g} Hz"]
        out += [r.opcua_node_id or "", r.opcua_browse_path or ""]
    assert icd.state_channels and icd.opcua_methods
    for r in icd.state_channels:
        out += [", ".join(f"{code} {name}" for code, name in r.values)]
    for method in icd.opcua_methods:
        out += list(method)
    out += [icd.opcua_url, icd.opcua_namespace]
    for state, meaning in icd.states:
        out += [state, meaning]
    for tr in icd.transitions:
        out += [tr.event, tr.rule]
    return out


@pytest.mark.parametrize("render", [render_markdown, render_html], ids=["md", "html"])
def test_the_document_states_every_claim(default_profile, render) -> None:  # type: ignore[no-untyped-def]
    import html as html_module

    icd = build_icd(default_profile, build_artifacts(default_profile))
    text = render(icd)
    if render is render_html:
        text = html_module.unescape(text)
        assert (
            "<style>" in text and "@media print" in text and "http" not in text.split("<body>")[0]
        )
    missing = [n for n in _numbers(icd) if n not in text]
    assert not missing


@pytest.mark.parametrize("suffix", [".md", ".html", ".pdf"])
def test_export_icd_writes_each_format(tmp_path: Path, suffix: str) -> None:
    out = tmp_path / f"bench-icd{suffix}"
    assert main(["profile", "export-icd", "-o", str(out)]) == 0
    data = out.read_bytes()
    start = {".md": b"# ", ".html": b"<!DOCTYPE html>", ".pdf": b"%PDF"}[suffix]
    assert data.startswith(start)
    if suffix != ".pdf":
        assert b"SYNC_DONE" in data and b"0x4B" in data


def test_export_icd_refuses_other_suffixes(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["profile", "export-icd", "-o", str(tmp_path / "bench-icd.txt")]) != 0
    assert "export-icd writes .md, .html or .pdf" in capsys.readouterr().err


# -- the state machine --


def _transition(icd: Icd, source: str, target: str) -> None:
    """The claim names the transition (so the test below checks a stated rule)."""
    assert any(t.source.startswith(source) and t.target == target for t in icd.transitions)


def test_state_machine_waiting_controlled_start_stop() -> None:
    """From standstill: waiting until the first heartbeat, then controlled; a start edge
    (stop 0) starts the sequence, a held start does not restart it, a stop edge runs the
    engine down (the governor off)."""
    for peer in _peer(None, start_speed_rpm=None, start_power_kw=None):
        gateway, icd = peer.gateway, peer.icd
        assert [state for state, _ in icd.states] == ["waiting", "controlled", "running", "tripped"]
        peer.sync(200)
        assert gateway.status().waiting_for_controller  # waiting
        assert peer.named["bench_state"] == "waiting"
        _transition(icd, "waiting", "controlled")
        base = {"governor_mode": 2, "n_t_setpoint_rpm": 0, "loading_mode": 1}
        peer.step(base)
        assert not gateway.status().waiting_for_controller  # controlled
        assert gateway.bench.sequence.state == "off"
        peer.step(base, cycles=200)  # the status frames come every 100 ms
        assert (peer.named["bench_state"], peer.named["sequence_state"]) == ("controlled", "off")
        _transition(icd, "controlled", "running")
        peer.step({**base, "start": 1})
        assert gateway.bench.sequence.state == "crank"  # the start sequence began
        peer.step({**base, "start": 1}, cycles=200)
        assert (peer.named["bench_state"], peer.named["sequence_state"]) == ("controlled", "crank")
        started = gateway.bench.sequence.started_at_s
        peer.step({**base, "start": 0})
        peer.step({**base, "start": 0, "stop": 1})
        _transition(icd, "running", "controlled")
        assert gateway.bench.sequence.state == "rundown"
        assert gateway.bench.governor.mode == "off"
        assert gateway.bench.sequence.started_at_s == started  # one start, no restart


def test_state_machine_operator_takes_over_the_internal_controllers() -> None:
    """An operator's command (the op queryable's request, handed to the gateway as the
    Zenoh endpoint hands it) takes manual control: fieldbus commands stop reaching the
    bench."""
    gateway, channel = _gateway(
        time_mode="lockstep", start_speed_rpm=6500, start_power_kw=12000, controller="internal"
    )
    db = cantools.database.load_string(dbc_text(gateway.artifacts.can), "dbc")
    assert isinstance(db, cantools.database.can.Database)
    icd = _icd(gateway)
    _transition(icd, "any", "(take-over)")
    with Running(gateway), can.Bus(interface="virtual", channel=channel) as bus:
        peer = Peer(gateway, bus, db, icd)
        peer.sync(10)
        replies = []
        request = OperatorRequest("desk", "command", {"speed_setpoint_rpm": 6400.0})
        gateway.call_soon(lambda: replies.append(gateway.operators.request(request)))
        peer.sync(1)
        assert replies and replies[0].accepted
        assert gateway.operators.manual == "desk"
        peer.step({"governor_mode": 3, "loading_mode": 1, "speed_setpoint_rpm": 7000})
        assert gateway.commands.values["speed_setpoint_rpm"] == 6400.0  # the fieldbus is ignored
        assert not gateway.commands.supervised  # and no heartbeat is supervised


def test_timing_claim_a_deadline_miss_skips_and_counts() -> None:
    """Real time, a 100 ms stall of the cycle thread: the missed deadlines are counted as
    overruns, no frame is replayed (each frame once per cycle, then on its grid), and bench
    time is back within one cycle of wall time."""
    gateway, _ = _gateway(time_mode="realtime", start_speed_rpm=6500, start_power_kw=12000)
    icd = _icd(gateway)
    fastest = min((f for f in icd.timing.frames if f.direction == "tx"), key=lambda f: f.period_s)
    endpoint = gateway.endpoints[0]
    sent: list[float] = []

    def tap(message: can.Message) -> None:
        if message.arbitration_id == fastest.frame_id:
            sent.append(endpoint._bench_time_s)  # type: ignore[attr-defined]

    with Running(gateway):
        time.sleep(0.2)
        endpoint.taps.append(tap)  # type: ignore[attr-defined]
        before = gateway.clock.stats.overruns
        gateway.call_soon(lambda: time.sleep(0.1))
        time.sleep(0.4)
        endpoint.taps.remove(tap)  # type: ignore[attr-defined]
        overruns = gateway.clock.stats.overruns - before
        now_drift = gateway.drift_s()
    assert overruns >= round(0.09 / icd.timing.cycle_s)  # the ~100 missed deadlines counted
    assert len(sent) == len(set(sent))  # never twice in one cycle: no burst, no replay
    gaps = [b - a for a, b in pairwise(sent)]
    assert max(gaps) >= 0.09  # the stall's frames were skipped, not sent late
    assert abs(now_drift) <= 2 * icd.timing.cycle_s


# -- the state channels --


HOLD = {
    "governor_mode": 3,
    "power_setpoint_kw": 12000,
    "loading_mode": 1,
    "speed_setpoint_rpm": 6500,
}


def _state_claims(icd: Icd) -> dict[str, dict[int, str]]:
    return {r.name: dict(r.values) for r in icd.state_channels}


def test_state_channels_claim_the_code_enumerations_and_the_trips(default_profile) -> None:  # type: ignore[no-untyped-def]
    """The ICD lists the three state channels with the values the DBC's VAL_ tables name:
    the bench states in the state machine's order, the start sequence's states, and 0 none
    then every trip of the protection section in profile order (each trip's code)."""
    artifacts = build_artifacts(default_profile)
    icd = build_icd(default_profile, artifacts)
    claims = _state_claims(icd)
    assert list(claims) == ["bench_state", "sequence_state", "trip_cause"]
    assert list(claims["bench_state"].values()) == [state for state, _ in icd.states]
    assert list(claims["sequence_state"].values()) == list(SEQUENCE_STATES)
    trips = [t.name for t in default_profile.protection.trips]
    assert claims["trip_cause"] == dict(enumerate(["none", *trips]))
    assert all(t.cause_code == trips.index(t.name) + 1 for t in icd.trips)
    db = cantools.database.load_string(dbc_text(artifacts.can), "dbc")
    assert isinstance(db, cantools.database.can.Database)
    for name, values in claims.items():
        signal = next(s for m in db.messages for s in m.signals if s.name == name)
        assert {k: str(v) for k, v in signal.choices.items()} == values, name
        assert signal.length == 8 and signal.scale == 1


def test_bench_state_over_can_waiting_running_tripped_by_the_watchdog() -> None:
    """Read through the DBC's value tables: waiting before the first heartbeat, running
    after it (the bench starts at a steady point: the sequence in 'running'), tripped once
    the watchdog fires (reaction trip), with no protection trip as the cause."""
    for peer in _peer():
        peer.sync(200)  # two periods of the 100 ms status frames, no command yet
        assert peer.named["bench_state"] == "waiting"
        assert peer.named["trip_cause"] == "none"
        for _ in range(20):
            peer.step(HOLD)
        assert peer.named["bench_state"] == "running"
        assert peer.named["sequence_state"] == "running"
        peer.command(HOLD, beat=False)
        peer.wait_checked()
        peer.sync(800)  # past the 0.5 s timeout, then the next status frames
        assert peer.gateway.commands.watchdog.fired
        assert peer.named["bench_state"] == "tripped"
        assert peer.named["trip_cause"] == "none"  # the watchdog is no protection trip
        assert peer.latest["protection_tripped"] == 0.0


@pytest.mark.parametrize(
    ("trip", "channel", "threshold_rpm"),
    [("ft_overspeed", "n_fr_fast_rpm", 6300.0), ("gg_overspeed", "n_t_fast_rpm", 10000.0)],
)
def test_trip_cause_over_can_names_the_first_out_trip(
    tmp_path: Path, trip: str, channel: str, threshold_rpm: float
) -> None:
    """An overspeed trip lowered below the running speed: trip_cause names it (the DBC's
    value table, decoded by cantools) with the ICD's code, the bench state is tripped and
    the sequence runs down; protection_tripped agrees."""
    for peer in _peer(_overspeed_profile(tmp_path, threshold_rpm, trip, channel)):
        claim = next(t for t in peer.icd.trips if t.name == trip)
        peer.step(HOLD, cycles=200)
        assert peer.gateway.protection.cause == trip
        assert peer.named["trip_cause"] == trip
        assert peer.latest["trip_cause"] == claim.cause_code
        assert peer.named["bench_state"] == "tripped"
        assert peer.named["sequence_state"] in ("rundown", "off")
        assert peer.latest["protection_tripped"] == 1.0


def test_opcua_claims_are_the_live_servers_node_ids_and_browse_paths() -> None:
    """A live OPC UA server (the bench's, on a free port): every state channel, a command
    and TripReset sit at the ICD's node id and browse path, and the state channels read
    the codes of the bench's state (waiting: no heartbeat yet; no trip)."""
    import asyncio

    from asyncua import Client

    gateway, _ = _gateway(
        time_mode="realtime", start_speed_rpm=6500, start_power_kw=12000, opcua_port=0
    )
    icd = _icd(gateway)
    command = next(r for r in icd.channels if r.name == "trip_reset")
    rows = [*icd.state_channels, command]
    methods = [(path, node_id) for path, node_id, _ in icd.opcua_methods]
    paths = [(r.opcua_browse_path or "", r.opcua_node_id or "") for r in rows] + methods
    index = icd.opcua_namespace_index

    async def read(url: str) -> tuple[list[str], dict[str, float]]:
        async with Client(url) as client:
            found = []
            for path, _ in paths:
                parts = path.split("/")
                assert parts[0] == "Objects"
                node = await client.nodes.objects.get_child([f"{index}:{p}" for p in parts[1:]])
                found.append(node.nodeid.to_string())
            values = {}
            for row in icd.state_channels:
                values[row.name] = await client.get_node(row.opcua_node_id).read_value()
            return found, values

    with Running(gateway, start_timeout_s=60.0):
        endpoint = next(e for e in gateway.endpoints if e.kind == "opcua")
        time.sleep(0.5)  # a few status samples
        found, values = asyncio.run(asyncio.wait_for(read(endpoint.url), 50.0))  # type: ignore[attr-defined]
    assert found == [node_id for _, node_id in paths]
    assert values == {"bench_state": 0.0, "sequence_state": 5.0, "trip_cause": 0.0}
    claims = _state_claims(icd)
    assert (claims["bench_state"][0], claims["sequence_state"][5]) == ("waiting", "running")


def test_a_trip_named_like_no_trip_is_refused(tmp_path: Path) -> None:
    """trip_cause 0 is 'none': a trip of that name would read as no trip, so the profile
    is refused."""
    text = FLAT_DEFAULT.read_text(encoding="utf-8")
    path = tmp_path / "none-trip.yaml"
    path.write_text(text.replace("{name: gg_overspeed,", "{name: none,"), encoding="utf-8")
    with pytest.raises(ConfigError, match="may not be named 'none'"):
        load_profile(str(path))
