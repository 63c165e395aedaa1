"""Bus faults on the Zenoh endpoint, seen by a subscriber session over loopback.

Covered: a drop of one SCP or RCP channel's publications (the others keep arriving, and
for RCP every missing block sequence is one counted drop); a drop at a probability; a
fault without targets that silences every publication but the events; a delay that
shifts a channel's samples by the delay in bench time, in order and without loss; the
faults the endpoint refuses (ConfigError); clearing restores service.

Every Zenoh session here listens on loopback only or not at all, connects to loopback
only, and has multicast and gossip scouting off. Faults start and end on the gateway's
cycle thread (``Gateway.call_soon``), as the scenario injector does.
"""

from __future__ import annotations

import json
import os
import random
import statistics
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any

import pytest
import zenoh

from hilgw.endpoints.faults import BusFault
from hilgw.endpoints.zenoh.codec import RcpBlock, ScpSample, Snapshot, decode
from hilgw.endpoints.zenoh.endpoint import ZenohEndpoint
from hilgw.errors import ConfigError
from hilgw.launch import build_gateway
from hilgw.runtime.gateway import Gateway
from livegateway import Running, free_port, wait_for

FAST = "n_fr_fast_rpm"  # an SCP channel sampled every cycle (1 kHz)
FAST_NEIGHBOUR = "n_t_fast_rpm"
RCP = "acc_gg_1_g"  # an RCP channel: a block every 10 ms
RCP_NEIGHBOUR = "acc_gg_2_g"
CALL_TIMEOUT_S = 2.0


@dataclass(slots=True)
class Arrival:
    """One publication as the subscriber got it."""

    key: str
    payload: bytes
    latest_snapshot_s: float  # bench time of the newest snapshot seen before it


@dataclass
class Link:
    """The shared gateway, its Zenoh endpoint and a subscriber on everything it puts."""

    gateway: Gateway
    endpoint: ZenohEndpoint
    session: Any = None
    arrivals: list[Arrival] = field(default_factory=list)
    lock: threading.Lock = field(default_factory=threading.Lock)
    snapshot_s: float = -1.0

    def key(self, name: str) -> str:
        scp = [spec.name for spec in self.gateway.acquisition.scp.specs]
        if name in scp:
            key = self.endpoint.scp_keys[scp.index(name)]
        else:
            rcp = [spec.name for spec in self.gateway.acquisition.rcp.specs]
            key = self.endpoint.rcp_keys[rcp.index(name)]
        assert key is not None
        return key

    def on_sample(self, sample: Any) -> None:
        key = str(sample.key_expr)
        payload = sample.payload.to_bytes()
        with self.lock:
            if key.endswith("/scp/snapshot"):
                snapshot = decode(payload)
                assert isinstance(snapshot, Snapshot)
                self.snapshot_s = snapshot.time_s
            self.arrivals.append(Arrival(key, payload, self.snapshot_s))

    def mark(self) -> int:
        with self.lock:
            return len(self.arrivals)

    def since(self, mark: int, key: str | None = None) -> list[Arrival]:
        with self.lock:
            got = self.arrivals[mark:]
        return [a for a in got if key is None or a.key == key]

    def on_cycle(self, call: Callable[[], None]) -> float:
        """Run ``call`` on the cycle thread; the bench time it ran at."""
        done = threading.Event()
        when: list[float] = []

        def run() -> None:
            try:
                when.append(self.gateway.clock.bench_time_s)
                call()
            finally:
                done.set()

        self.gateway.call_soon(run)
        assert done.wait(CALL_TIMEOUT_S), "the cycle thread did not run the call"
        return when[0]

    def inject(self, fault_id: str, fault: BusFault) -> float:
        return self.on_cycle(lambda: self.endpoint.inject_fault(fault_id, fault))

    def clear(self, fault_id: str) -> float:
        return self.on_cycle(lambda: self.endpoint.clear_fault(fault_id))

    def settle(self) -> None:
        """Wait until what was put before now has arrived (a fresh snapshot is here)."""
        target = self.gateway.clock.bench_time_s
        assert wait_for(lambda: self.snapshot_s >= target, 2.0), "no snapshot arrives"


def _session(port: int) -> Any:
    """A peer session of this test: connects to the gateway on loopback, no scouting."""
    config = zenoh.Config()
    config.insert_json5("mode", json.dumps("peer"))
    config.insert_json5("listen/endpoints", "[]")
    config.insert_json5("connect/endpoints", json.dumps([f"tcp/127.0.0.1:{port}"]))
    config.insert_json5("scouting/multicast/enabled", "false")
    config.insert_json5("scouting/gossip/enabled", "false")
    return zenoh.open(config)


@pytest.fixture(scope="module")
def link() -> Iterator[Link]:
    port = free_port()
    gateway = build_gateway(
        None,
        controller="external",
        time_mode="realtime",
        can_interface="virtual",
        can_channel=f"zfault-{os.getpid()}",
        socketcand_port=0,
        modbus_port=-1,
        zenoh_listen=f"tcp/127.0.0.1:{port}",
        start_speed_rpm=6500,
        start_power_kw=12000,
        opcua_port=-1,
    )
    endpoint = next(e for e in gateway.endpoints if isinstance(e, ZenohEndpoint))
    with Running(gateway):
        link = Link(gateway, endpoint)
        link.session = _session(port)
        try:
            link.session.declare_subscriber(f"{endpoint.root}/**", link.on_sample)
            assert wait_for(lambda: link.snapshot_s > 0, 10.0), "the subscriber gets nothing"
            yield link
        finally:
            link.session.close()
    assert endpoint.faults == {}, "a test left a fault active"


@pytest.fixture()
def faults(link: Link) -> Iterator[Callable[[str, BusFault], float]]:
    """Inject faults (returns the bench time); each is cleared at the end of the test."""
    injected: list[str] = []

    def inject(fault_id: str, fault: BusFault) -> float:
        injected.append(fault_id)
        return link.inject(fault_id, fault)

    yield inject
    for fault_id in injected:
        link.clear(fault_id)


def _scp_times(arrivals: list[Arrival]) -> list[float]:
    times = []
    for arrival in arrivals:
        sample = decode(arrival.payload)
        assert isinstance(sample, ScpSample)
        times.append(sample.time_s)
    return times


def _sequences(arrivals: list[Arrival]) -> list[int]:
    sequences = []
    for arrival in arrivals:
        block = decode(arrival.payload)
        assert isinstance(block, RcpBlock)
        sequences.append(block.sequence)
    return sequences


# -- drop --


@pytest.mark.parametrize(("target", "neighbour"), [(FAST, FAST_NEIGHBOUR), (RCP, RCP_NEIGHBOUR)])
def test_drop_fault_silences_one_channel_while_the_others_arrive(
    link: Link, target: str, neighbour: str
) -> None:
    counters = link.endpoint.counters
    dropped, skipped = counters["fault_dropped"], counters["rcp_blocks_skipped"]
    key, other = link.key(target), link.key(neighbour)
    start = link.mark()
    assert wait_for(lambda: bool(link.since(start, key)), 2.0), f"{target} does not arrive"
    link.inject("mute", BusFault("drop", frozenset({target})))
    try:
        link.settle()  # what was put before the fault has arrived
        during = link.mark()
        time.sleep(0.3)
        link.settle()
        between = link.since(during)
        after_fault = link.mark()
    finally:
        link.clear("mute")
    assert not [a for a in between if a.key == key], f"{target} arrived while dropped"
    assert len([a for a in between if a.key == other]) > 10, f"{neighbour} stopped too"
    assert any(a.key.endswith("/scp/snapshot") for a in between)
    assert wait_for(lambda: bool(link.since(after_fault, key)), 1.0), "not back after the clear"
    now_dropped = counters["fault_dropped"] - dropped
    assert now_dropped > (50 if target == FAST else 10)
    if target == RCP:  # every block sequence the subscriber misses is one counted drop
        link.settle()
        sequences = _sequences(link.since(start, key))
        assert sequences == sorted(sequences)
        missing = sequences[-1] - sequences[0] + 1 - len(set(sequences))
        assert missing == now_dropped, sequences
        assert counters["rcp_blocks_skipped"] == skipped


def test_drop_at_a_probability_lets_the_rest_through(
    link: Link, faults: Callable[[str, BusFault], float]
) -> None:
    """Every publication of the target draws once, in order, from a generator seeded
    like the fault: the drops are exactly the seed's."""
    seed, probability = 3, 0.5
    counters = link.endpoint.counters
    dropped = counters["fault_dropped"]
    key = link.key(FAST)
    start = link.mark()
    fault = BusFault("drop", frozenset({FAST}), probability=probability, seed=seed)
    started_s = faults("flaky", fault)
    time.sleep(0.5)
    ended_s = link.clear("flaky")
    link.settle()
    times = _scp_times(link.since(start, key))
    through = sum(1 for t in times if started_s <= t < ended_s)
    now_dropped = counters["fault_dropped"] - dropped
    draws = now_dropped + through
    rng = random.Random(seed)
    assert draws > 50
    assert now_dropped == sum(rng.random() < probability for _ in range(draws))
    assert 0.3 < now_dropped / draws < 0.7
    assert any(t >= ended_s for t in times), "not back after the clear"


def test_fault_without_targets_silences_every_publication_but_the_events(link: Link) -> None:
    counters = link.endpoint.counters
    dropped = counters["fault_dropped"]
    start = link.mark()

    def silence() -> None:  # the probe event goes out after this cycle's last put
        link.endpoint.inject_fault("silence", BusFault("drop"))
        link.gateway.emit("fault", "probe: silent from here")

    link.on_cycle(silence)
    try:
        assert wait_for(lambda: any(b"probe" in a.payload for a in link.since(start)), 1.0)
        arrived = link.since(start)
        during = start + next(k for k, a in enumerate(arrived) if b"probe" in a.payload) + 1
        time.sleep(0.3)
        link.on_cycle(lambda: link.gateway.emit("fault", "still publishing events"))
        assert wait_for(lambda: any(b"still" in a.payload for a in link.since(during)), 1.0)
        between = link.since(during)
    finally:
        link.clear("silence")
    keys = {a.key.removeprefix(f"{link.endpoint.root}/") for a in between}
    assert keys == {"events"}, f"published while silenced: {sorted(keys)[:5]}"
    # every kind of publication was there to drop: channels, snapshots, RCP, status
    assert counters["fault_dropped"] - dropped > 100
    after = link.mark()
    assert wait_for(lambda: any(a.key.endswith("/status") for a in link.since(after)), 1.0)


# -- delay --


def test_delay_fault_shifts_a_channel_by_the_delay_in_bench_time(link: Link) -> None:
    delay_s = 0.25
    counters = link.endpoint.counters
    delayed = counters["fault_delayed"]
    key = link.key(FAST)
    start = link.mark()
    started_s = link.inject("late", BusFault("delay", frozenset({FAST}), delay_s=delay_s))
    try:
        time.sleep(0.6)
    finally:
        ended_s = link.clear("late")
    time.sleep(0.1)
    link.settle()
    arrivals = link.since(start, key)
    times = _scp_times(arrivals)
    assert times == sorted(times), "samples overtook each other"
    lags = {t: a.latest_snapshot_s - t for t, a in zip(times, arrivals, strict=True)}
    # released by the first publish at or after time + delay: about delay_s late
    steady = [lag for t, lag in lags.items() if started_s + 0.01 < t < ended_s - delay_s - 0.01]
    assert len(steady) > 100
    # (the newest snapshot at an arrival is the one of the cycle before its release)
    assert abs(statistics.median(steady) - delay_s) < 0.02
    assert min(steady) > delay_s - 0.05
    # none lost: every sample put in the fault arrived (the last ones at the clear)
    now_delayed = counters["fault_delayed"] - delayed
    assert sum(1 for t in times if started_s <= t < ended_s) == now_delayed
    # after the clear: on time again, and the endpoint back on its plain path
    fresh = [lag for t, lag in lags.items() if t > ended_s + 0.01]
    assert fresh and statistics.median(fresh) < 0.02
    assert link.endpoint._plan is None


# -- refused faults --


@pytest.mark.parametrize(
    ("fault", "problem"),
    [
        (BusFault("stale"), "cannot apply a 'stale' fault"),
        (BusFault("exception"), "cannot apply a 'exception' fault"),
        (BusFault("corrupt", frozenset({FAST})), "cannot apply a 'corrupt' fault"),
        (BusFault("drop", frozenset({"no_such_channel"})), "no Zenoh publication of"),
        (BusFault("drop", frozenset({"speed_setpoint_rpm"})), "no Zenoh publication of"),
        (BusFault("drop", direction="rx"), "direction tx"),
        (BusFault("drop", probability=-0.1), "probability -0.1"),
        (BusFault("delay", delay_s=float("inf")), "delay_s inf"),
    ],
    ids=[
        "stale",
        "exception",
        "corrupt",
        "unknown-target",
        "command-target",
        "rx",
        "probability",
        "delay-inf",
    ],
)
def test_faults_the_endpoint_cannot_apply_raise_config_error(
    link: Link, fault: BusFault, problem: str
) -> None:
    injected = link.endpoint.counters["faults_injected"]
    with pytest.raises(ConfigError, match=problem):
        link.endpoint.inject_fault("bad", fault)
    assert link.endpoint.faults == {}
    assert link.endpoint.counters["faults_injected"] == injected
