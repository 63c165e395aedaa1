"""The interface control document (``hilgw profile export-icd``) checked against the
running bench: every claim the document makes is a typed value of
:mod:`hilgw.profile.icd`, and each test here measures it through the bench's real
interface (a live gateway on a python-can ``virtual`` bus, an external controller written
here with python-can and the exported DBC), so the document cannot drift from the bench.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from dataclasses import dataclass

import can
import cantools
import pytest

from hilgw.endpoints.can.dbc import dbc_text
from hilgw.endpoints.can.layout import SYNC_DONE_DLC
from hilgw.runtime.gateway import Gateway
from hilgw.runtime.launch import build_gateway
from livegateway import Running

CHANNELS = iter(range(10_000))
RECV_TIMEOUT_S = 10.0


def _gateway(**kwargs: object) -> tuple[Gateway, str]:
    """A gateway with an external controller on a virtual CAN bus of its own."""
    channel = f"hilgw-icd-{os.getpid()}-{next(CHANNELS)}"
    gateway = build_gateway(
        None,
        controller="external",
        can_interface="virtual",
        can_channel=channel,
        socketcand_port=0,
        modbus_port=-1,
        zenoh_listen="off",
        **kwargs,  # type: ignore[arg-type]
    )
    return gateway, channel


@dataclass
class Peer:
    """The controller's side of the bus: the exported DBC and one python-can Bus."""

    gateway: Gateway
    bus: can.BusABC
    db: cantools.database.can.Database

    @property
    def sync_id(self) -> int:
        return int(self.db.get_message_by_name("SYNC").frame_id)

    @property
    def done_id(self) -> int:
        return int(self.db.get_message_by_name("SYNC_DONE").frame_id)

    def send(self, frame_id: int, data: bytes) -> None:
        self.bus.send(can.Message(arbitration_id=frame_id, data=data, is_extended_id=False))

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

    def done_values(self, message: can.Message) -> dict[str, int]:
        decoded = self.db.decode_message(message.arbitration_id, message.data)
        return {k: int(v) for k, v in decoded.items()}  # type: ignore[arg-type]


@pytest.fixture()
def lockstep_peer() -> Iterator[Peer]:
    gateway, channel = _gateway(time_mode="lockstep", start_speed_rpm=6500, start_power_kw=12000)
    db = cantools.database.load_string(dbc_text(gateway.artifacts.can), "dbc")
    assert isinstance(db, cantools.database.can.Database)
    with Running(gateway), can.Bus(interface="virtual", channel=channel) as bus:
        yield Peer(gateway, bus, db)


def _expected_frames(gateway: Gateway, first: int, last: int) -> list[int]:
    """The measurement frame IDs the schedule sends in cycles ``first .. last`` (bench
    time = cycle x cycle_s; frame k at its stagger offset + j x its period), in order."""
    endpoint = gateway.endpoints[0]
    cycle_ms = round(gateway.profile.runtime.cycle_s * 1e3)
    out: list[int] = []
    for c in range(first, last + 1):
        for (frame_id, _, _, period_s), offset_s in zip(
            endpoint._tx,  # type: ignore[attr-defined]
            endpoint._offsets,  # type: ignore[attr-defined]
            strict=True,
        ):
            period, offset = round(period_s * 1e3), round(offset_s * 1e3)
            t = c * cycle_ms
            if t >= offset and (t - offset) % period == 0:
                out.append(frame_id)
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
    assert measured == _expected_frames(gateway, start + 1, start + cycles)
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
