"""The bus-fault pipeline on its own and through the endpoint base class.

Golden-style: each test sends a fixed sequence of messages through a
:class:`FaultPipeline` (or a minimal endpoint kind built on :class:`Endpoint`) and
compares what went out, in order, and the counters with literal expectations.
"""

from __future__ import annotations

from collections import Counter
from typing import Any

import pytest

from hilgw.endpoints.base import CommandUpdate, Endpoint
from hilgw.endpoints.fault_pipeline import FRAME_FAULT_KINDS, BusMessage, FaultPipeline
from hilgw.endpoints.faults import BusFault, BusFaultKind
from hilgw.errors import CommandRejectedError

STEP_S = 0.001


class Wire:
    """A send hook that records (target, payload) of every message it puts."""

    def __init__(self) -> None:
        self.sent: list[tuple[str | None, bytes | str]] = []

    def __call__(self, message: BusMessage[Any]) -> int:
        self.sent.append((message.target, message.payload))
        return 1


def _pipeline(*faults: BusFault, max_delayed: int = 100, on_clear: bool = False) -> FaultPipeline:
    pipeline = FaultPipeline(
        Counter(), FRAME_FAULT_KINDS, max_delayed=max_delayed, release_on_clear=on_clear
    )
    pipeline.update(faults)
    return pipeline


def _cycle(pipeline: FaultPipeline, wire: Wire, k: int, targets: tuple[str, ...]) -> int:
    """One publish at step ``k``: due messages, then one message per target (payload: k)."""
    t_s = k * STEP_S
    sent = pipeline.release(t_s, wire)
    for target in targets:
        sent += pipeline.transmit(BusMessage(target, bytes([k])), t_s, wire)
    return sent


@pytest.mark.parametrize(
    ("kind", "counter"), [("drop", "fault_dropped"), ("stop", "fault_stopped")]
)
def test_drop_and_stop_remove_the_targets_messages_only(kind: BusFaultKind, counter: str) -> None:
    pipeline, wire = _pipeline(BusFault(kind, targets=frozenset({"a"}))), Wire()
    sent = sum(_cycle(pipeline, wire, k, ("a", "b")) for k in range(3))
    assert wire.sent == [("b", b"\x00"), ("b", b"\x01"), ("b", b"\x02")]
    assert sent == 3
    assert pipeline.counters == {counter: 3}


def test_stop_draws_nothing_from_the_faults_generator() -> None:
    fault = BusFault("stop", probability=0.5, seed=1)
    state = fault.rng.getstate()
    _cycle(_pipeline(fault), Wire(), 0, ("a", "b"))
    assert fault.rng.getstate() == state


def test_drop_at_a_probability_drops_exactly_the_seeds_draws() -> None:
    pipeline, wire = _pipeline(BusFault("drop", probability=0.5, seed=7)), Wire()
    for k in range(12):
        _cycle(pipeline, wire, k, ("a",))
    # random.Random(7).random() < 0.5, twelve times: T T F T F T T F T T T T
    assert [payload[0] for _, payload in wire.sent if isinstance(payload, bytes)] == [2, 4, 7]
    assert pipeline.counters["fault_dropped"] == 9


@pytest.mark.parametrize(
    ("payload", "seed", "golden"),
    [(bytes(8), 3, "0000004000000000"), (b"hilgw", 5, "68696c67f7"), ("hilgw", 5, "68696c67f7")],
    ids=["zeros", "bytes", "str-encoded-first"],
)
def test_corrupt_flips_one_bit_drawn_from_the_seed(
    payload: bytes | str, seed: int, golden: str
) -> None:
    pipeline, wire = _pipeline(BusFault("corrupt", seed=seed)), Wire()
    record: BusMessage[Any] = BusMessage("a", payload)
    pipeline.transmit(record, 0.0, wire)
    ((_, out),) = wire.sent
    assert isinstance(out, bytes) and out.hex() == golden
    assert record.payload == payload  # the kind's record is not altered
    assert pipeline.counters == {"fault_corrupted": 1}


def test_duplicate_sends_the_same_payload_twice() -> None:
    pipeline, wire = _pipeline(BusFault("duplicate", targets=frozenset({"a"}))), Wire()
    assert _cycle(pipeline, wire, 5, ("a", "b")) == 3
    assert wire.sent == [("a", b"\x05"), ("a", b"\x05"), ("b", b"\x05")]
    assert pipeline.counters == {"fault_duplicated": 1}


def test_a_delay_releases_in_due_order_at_the_first_publish_at_or_after_it() -> None:
    pipeline = _pipeline(
        BusFault("delay", targets=frozenset({"slow"}), delay_s=0.003),
        BusFault("delay", targets=frozenset({"fast"}), delay_s=0.001),
    )
    wire = Wire()
    released: list[list[tuple[str | None, bytes | str]]] = []
    for k in range(6):
        before = len(wire.sent)
        _cycle(pipeline, wire, k, ("slow", "fast", "plain") if k < 2 else ("plain",))
        released.append([m for m in wire.sent[before:] if m[0] != "plain"])
    assert released == [
        [],
        [("fast", b"\x00")],
        [("fast", b"\x01")],
        [("slow", b"\x00")],
        [("slow", b"\x01")],
        [],
    ]
    assert pipeline.counters == {"fault_delayed": 4, "fault_delayed_released": 4}
    assert pipeline.queue == []


def test_one_queue_for_both_directions_first_held_first_out_on_a_tie() -> None:
    pipeline = _pipeline(
        BusFault("delay", delay_s=0.002),
        BusFault("delay", delay_s=0.002, direction="rx"),
    )
    wire = Wire()
    pipeline.transmit(BusMessage("a", b"tx1"), 0.0, wire)
    assert pipeline.receive(BusMessage("c", b"rx1"), 0.0) == []
    pipeline.transmit(BusMessage("b", b"tx2"), 0.0, wire)
    assert [held[3].payload for held in sorted(pipeline.queue)] == [b"tx1", b"rx1", b"tx2"]
    assert pipeline.release(0.001, wire) == 0
    assert pipeline.release(0.002, wire) == 2
    assert wire.sent == [("a", b"tx1"), ("b", b"tx2")]
    assert [m.payload for m in pipeline.take_received()] == [b"rx1"]
    assert pipeline.counters == {
        "fault_delayed": 2,
        "fault_rx_delayed": 1,
        "fault_delayed_released": 2,
    }


def test_the_delay_queue_is_bounded_and_its_overflow_counted() -> None:
    pipeline, wire = _pipeline(BusFault("delay", delay_s=1.0), max_delayed=3), Wire()
    for k in range(5):
        _cycle(pipeline, wire, k, ("a",))
    assert len(pipeline.queue) == 3
    assert pipeline.counters == {"fault_delayed": 3, "fault_delay_overflow": 2}
    assert pipeline.release(2.0, wire) == 3
    assert wire.sent == [("a", b"\x00"), ("a", b"\x01"), ("a", b"\x02")]


def test_faults_act_in_order_and_a_lost_message_draws_no_further() -> None:
    corrupt = BusFault("corrupt", seed=5)
    pipeline = _pipeline(corrupt, BusFault("drop", targets=frozenset({"a"})))
    state = corrupt.rng.getstate()
    wire = Wire()
    _cycle(pipeline, wire, 0, ("a",))
    assert wire.sent == [] and corrupt.rng.getstate() == state
    _cycle(pipeline, wire, 0, ("b",))
    assert len(wire.sent) == 1 and wire.sent[0][1] != b"\x00"


def test_the_longest_of_several_delays_holds_every_copy() -> None:
    pipeline = _pipeline(
        BusFault("delay", delay_s=0.001),
        BusFault("duplicate"),
        BusFault("delay", delay_s=0.004),
    )
    wire = Wire()
    _cycle(pipeline, wire, 0, ("a",))
    assert sorted(held[0] for held in pipeline.queue) == [0.004, 0.004]
    assert pipeline.counters["fault_delayed"] == 2


def test_target_none_is_never_faulted() -> None:
    pipeline, wire = _pipeline(BusFault("drop"), BusFault("drop", direction="rx")), Wire()
    assert pipeline.transmit(BusMessage(None, b"event"), 0.0, wire) == 1
    assert pipeline.receive(BusMessage(None, b"sync"), 0.0) == [BusMessage(None, b"sync")]
    assert pipeline.counters == {}


@pytest.mark.parametrize(("on_clear", "released_at"), [(True, 1), (False, 5)])
def test_what_is_held_when_the_delay_ends(on_clear: bool, released_at: int) -> None:
    """release_on_clear (Zenoh): at the next publish; else (CAN): still in flight."""
    delay = BusFault("delay", delay_s=0.005)
    pipeline, wire = _pipeline(delay, on_clear=on_clear), Wire()
    _cycle(pipeline, wire, 0, ("a", "b"))
    pipeline.update([])
    for k in range(1, 7):
        if pipeline.release(k * STEP_S, wire):
            assert k == released_at
    assert wire.sent == [("a", b"\x00"), ("b", b"\x00")]


# -- through the base class --


class Kind(Endpoint):
    """A minimal endpoint kind on the pipeline: one message per target each publish."""

    kind = "test"
    fault_kinds: frozenset[BusFaultKind] = FRAME_FAULT_KINDS
    pipeline_fault_kinds = FRAME_FAULT_KINDS
    max_delayed_messages = 4

    def __init__(self, targets: tuple[str, ...]) -> None:
        super().__init__()
        self.records = [BusMessage(t, b"") for t in targets]
        self.wire = Wire()
        self.inbox: list[BusMessage[bytes]] = []
        self.decoded: list[bytes] = []

    def _start(self) -> None:
        pass

    def _stop(self) -> None:
        pass

    def _publish_internal(self, t_s: float) -> int:
        sent = 0
        for record in self.records:
            record.payload = round(t_s / STEP_S).to_bytes(2, "little")
            sent += self._emit(record)
        return sent

    def _send(self, message: BusMessage[Any]) -> int:
        return self.wire(message)

    def _poll_internal(self, timeout_s: float) -> list[CommandUpdate | CommandRejectedError]:
        out: list[CommandUpdate | CommandRejectedError] = []
        for message in self.inbox:
            out.extend(self._receive(message))
        self.inbox.clear()
        return out

    def _decode(self, message: BusMessage[bytes]) -> list[CommandUpdate | CommandRejectedError]:
        self.decoded.append(message.payload)
        return [CommandUpdate("test", {"x": float(message.payload[0])})]


def test_without_faults_emit_is_the_send_hook_itself() -> None:
    endpoint = Kind(("a",))
    assert endpoint._emit == endpoint._send
    endpoint.inject_fault("d", BusFault("delay", delay_s=0.002))
    assert endpoint._emit != endpoint._send
    endpoint.publish(0.0)
    endpoint.clear_fault("d")
    assert endpoint._emit != endpoint._send  # a message is still held
    for k in range(1, 3):
        endpoint.publish(k * STEP_S)
    assert endpoint._emit == endpoint._send and endpoint._delayed == []
    assert [p for _, p in endpoint.wire.sent] == [b"\x01\x00", b"\x00\x00", b"\x02\x00"]
    assert endpoint.counters["sent"] == 3


def test_the_endpoints_counters_count_the_overflow_and_the_loss_at_stop() -> None:
    endpoint = Kind(("a", "b", "c"))
    endpoint.start()
    endpoint.inject_fault("d", BusFault("delay", delay_s=1.0))
    endpoint.publish(0.0)
    endpoint.publish(STEP_S)
    assert endpoint.counters["fault_delayed"] == 4
    assert endpoint.counters["fault_delay_overflow"] == 2
    endpoint.stop()
    assert endpoint.counters["fault_delayed_lost"] == 4 and endpoint._delayed == []


def test_a_zero_delay_leaves_in_the_same_publish_after_the_rest() -> None:
    endpoint = Kind(("a", "b"))
    endpoint.inject_fault("d", BusFault("delay", targets=frozenset({"a"})))
    assert endpoint.publish(0.0) == 2
    assert [t for t, _ in endpoint.wire.sent] == ["b", "a"]


def test_received_faults_act_before_the_kind_decodes() -> None:
    endpoint = Kind(())
    endpoint.inject_fault("x", BusFault("drop", targets=frozenset({"cmd"}), direction="rx"))
    endpoint.inject_fault("y", BusFault("delay", targets=frozenset({"late"}), direction="rx",
                                        delay_s=0.002))  # fmt: skip
    endpoint.publish(0.0)
    endpoint.inbox += [BusMessage("cmd", b"\x01"), BusMessage("late", b"\x02")]
    endpoint.inbox.append(BusMessage("other", b"\x03"))
    assert [u.values for u in endpoint.poll()] == [{"x": 3.0}]
    endpoint.publish(STEP_S)
    assert endpoint.poll() == []
    endpoint.publish(2 * STEP_S)
    assert [u.values for u in endpoint.poll()] == [{"x": 2.0}]
    counters = endpoint.counters
    assert (counters["fault_rx_dropped"], counters["fault_rx_delayed"]) == (1, 1)
    assert (counters["fault_rx_delayed_released"], counters["accepted"]) == (1, 2)


def test_kinds_without_pipeline_kinds_never_take_the_faulted_path() -> None:
    class Modbusish(Kind):
        fault_kinds: frozenset[BusFaultKind] = frozenset({"stale"})
        pipeline_fault_kinds: frozenset[BusFaultKind] = frozenset()

    endpoint = Modbusish(("a",))
    endpoint.inject_fault("s", BusFault("stale"))
    assert endpoint._emit == endpoint._send
    assert endpoint.publish(0.0) == 1
