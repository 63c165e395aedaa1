"""The gateway on Zenoh, over loopback TCP only: publications seen from another process,
RCP blocks without loss, latest values of a channel with its own key, commands validated
like on CAN (and hostile payloads that must not stop the gateway), several benches behind
a router (late joiners, a restart of one bench), a socket audit of the gateway and its
Modbus server process, and the heartbeat watchdog's event.

Every Zenoh session here (the gateways', the router's and the tests' own) listens on
loopback only or not at all, connects to loopback only, and has multicast and gossip
scouting off.
"""

from __future__ import annotations

import contextlib
import ipaddress
import json
import math
import os
import queue
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from itertools import pairwise
from typing import Any

import pytest
import zenoh

from hilgw.endpoints.can.codec import CommandDecoder, FrameCodec
from hilgw.endpoints.modbus.endpoint import ModbusEndpoint
from hilgw.endpoints.zenoh.codec import RcpBlock, ScpSample, decode
from hilgw.endpoints.zenoh.endpoint import ZenohEndpoint
from hilgw.endpoints.zenoh.keys import KeyEntry
from hilgw.errors import CommandRejectedError
from hilgw.launch import build_gateway
from hilgw.runtime.gateway import Gateway
from livegateway import Running, free_port, wait_for

DEFAULT_BENCH = "gpu12-hb"
START_RPM = 6500.0
CAPTURE_S = 2.0
CAN_CHANNELS = iter(range(10_000))


# -- helpers --


def open_session(mode: str, connect: list[str], listen: list[str] | None = None) -> Any:
    """A Zenoh session of this test: loopback endpoints only, no scouting."""
    for endpoint in [*connect, *(listen or [])]:
        assert endpoint.startswith("tcp/127.0.0.1:"), endpoint
    config = zenoh.Config()
    config.insert_json5("mode", json.dumps(mode))
    config.insert_json5("listen/endpoints", json.dumps(listen or []))
    config.insert_json5("connect/endpoints", json.dumps(connect))
    config.insert_json5("scouting/multicast/enabled", "false")
    config.insert_json5("scouting/gossip/enabled", "false")
    return zenoh.open(config)


def make_gateway(
    *,
    bench_id: str | None = None,
    zenoh_port: int | None = None,
    modbus_port: int = -1,
    socketcand_port: int = 0,
) -> Gateway:
    """A real-time gateway with an external controller, Zenoh on a loopback port."""
    return build_gateway(
        None,
        controller="external",
        time_mode="realtime",
        can_interface="virtual",
        can_channel=f"hilgw-zenoh-test-{os.getpid()}-{next(CAN_CHANNELS)}",
        socketcand_port=socketcand_port,
        modbus_port=modbus_port,
        zenoh_listen=f"tcp/127.0.0.1:{zenoh_port or free_port()}",
        bench_id=bench_id,
        start_speed_rpm=START_RPM,
        start_power_kw=12000,
        opcua_port=-1,
    )


def zenoh_of(gateway: Gateway) -> ZenohEndpoint:
    endpoint = next(e for e in gateway.endpoints if e.kind == "zenoh")
    assert isinstance(endpoint, ZenohEndpoint)
    return endpoint


def as_router_client(gateway: Gateway, router_port: int) -> None:
    """Make the gateway's Zenoh endpoint a client of the router (read at start only)."""
    endpoint = zenoh_of(gateway)
    endpoint.params = endpoint.params.model_copy(
        update={
            "mode": "client",
            "connect": [f"tcp/127.0.0.1:{router_port}"],
            "config": {"listen/endpoints": []},  # explicit: a client that listens nowhere
        }
    )


def query(session: Any, selector: str, timeout_s: float = 3.0) -> list[tuple[str, bytes]]:
    """Every successful reply to ``selector``: (key, payload)."""
    replies = []
    for reply in session.get(selector, timeout=timeout_s):
        if reply.ok is not None:
            replies.append((str(reply.ok.key_expr), reply.ok.payload.to_bytes()))
    return replies


def query_until_answered(session: Any, selector: str, timeout_s: float = 10.0) -> bytes:
    """The first reply to ``selector``, asking again until a session is connected."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        replies = query(session, selector, 1.0)
        if replies:
            return replies[0][1]
        time.sleep(0.05)
    pytest.fail(f"no reply to {selector} within {timeout_s} s")


# -- sockets from /proc --

TCP_LISTEN, TCP_CLOSE = "0A", "07"


@dataclass(frozen=True, slots=True)
class SocketRow:
    table: str  # tcp, tcp6, udp, udp6
    local: tuple[ipaddress.IPv4Address | ipaddress.IPv6Address, int]
    remote: tuple[ipaddress.IPv4Address | ipaddress.IPv6Address, int]
    state: str


def _address(text: str) -> tuple[ipaddress.IPv4Address | ipaddress.IPv6Address, int]:
    host, port = text.split(":")
    raw = bytes.fromhex(host)
    # /proc prints each 32-bit word of the address in host (little-endian) order
    ordered = b"".join(raw[i : i + 4][::-1] for i in range(0, len(raw), 4))
    address = ipaddress.ip_address(ordered)
    return address, int(port, 16)


def is_loopback(address: ipaddress.IPv4Address | ipaddress.IPv6Address) -> bool:
    if isinstance(address, ipaddress.IPv6Address) and address.ipv4_mapped is not None:
        return address.ipv4_mapped.is_loopback
    return address.is_loopback


def process_sockets(pid: int | str) -> list[SocketRow]:
    """The TCP and UDP sockets that process ``pid`` holds (inodes of its fds)."""
    inodes = set()
    fd_dir = f"/proc/{pid}/fd"
    for fd in os.listdir(fd_dir):
        with contextlib.suppress(OSError):
            target = os.readlink(f"{fd_dir}/{fd}")
            if target.startswith("socket:["):
                inodes.add(target[len("socket:[") : -1])
    rows = []
    for table in ("tcp", "tcp6", "udp", "udp6"):
        with open(f"/proc/{pid}/net/{table}") as lines:
            next(lines)
            for line in lines:
                fields = line.split()
                if fields[9] in inodes:
                    rows.append(
                        SocketRow(table, _address(fields[1]), _address(fields[2]), fields[3])
                    )
    return rows


def socket_problems(rows: list[SocketRow]) -> list[str]:
    """Every socket that is not loopback-only."""
    problems = []
    for row in rows:
        tcp = row.table.startswith("tcp")
        if tcp and row.state == TCP_CLOSE and row.local[1] == 0:
            continue  # created, never bound nor connected
        if not is_loopback(row.local[0]):
            problems.append(f"{row.table} bound to {row.local[0]}:{row.local[1]} ({row.state})")
        if tcp and row.state != TCP_LISTEN and not is_loopback(row.remote[0]):
            problems.append(f"{row.table} {row.local} connected to {row.remote}")
    return problems


def listening_ports(rows: list[SocketRow]) -> set[int]:
    return {r.local[1] for r in rows if r.table.startswith("tcp") and r.state == TCP_LISTEN}


# -- 1 and 2: a subscriber in another process --

SUBSCRIBER = r"""
import json, math, sys, time
import zenoh
from hilgw.endpoints.zenoh.codec import RcpBlock, ScpSample, Snapshot, decode

port, bench, duration = sys.argv[1], sys.argv[2], float(sys.argv[3])
config = zenoh.Config()
config.insert_json5("mode", json.dumps("peer"))
config.insert_json5("listen/endpoints", json.dumps([]))
config.insert_json5("connect/endpoints", json.dumps([f"tcp/127.0.0.1:{port}"]))
config.insert_json5("scouting/multicast/enabled", "false")
config.insert_json5("scouting/gossip/enabled", "false")
session = zenoh.open(config)
root = f"hilgw/{bench}"

def ask(selector):
    return [
        (str(r.ok.key_expr), r.ok.payload.to_bytes())
        for r in session.get(selector, timeout=2.0)
        if r.ok is not None
    ]

meta = None
deadline = time.monotonic() + 10.0
while meta is None and time.monotonic() < deadline:
    replies = ask(f"{root}/meta/channels")
    if replies:
        meta = json.loads(replies[0][1])
    else:
        time.sleep(0.05)

received = []
subscriber = session.declare_subscriber(
    f"{root}/**", lambda s: received.append((str(s.key_expr), s.payload.to_bytes()))
)
time.sleep(duration)
subscriber.undeclare()
latest = ask(f"{root}/latest/scp/n_fr_pickup_1_rpm")
session.close()

counts = {"scp": 0, "snapshot": 0, "overview": 0, "rcp": 0, "status": 0, "events": 0, "other": 0}
scp_channels, n_fr, rcp, status = set(), [], {}, []
snapshot_len, snapshot_last, errors, all_finite = None, None, [], True
overview_len = None
for key, payload in list(received):
    suffix = key[len(root) + 1:]
    try:
        if suffix in ("status", "events"):
            counts[suffix] += 1
            if suffix == "status":
                status.append(json.loads(payload))
            continue
        item = decode(payload)
    except Exception as exc:
        errors.append(f"{key}: {exc}")
        continue
    if suffix == "scp/snapshot" and isinstance(item, Snapshot):
        counts["snapshot"] += 1
        snapshot_len = len(item.values)
        snapshot_last = [float(v) for v in item.values]
    elif suffix == "scp/overview" and isinstance(item, Snapshot):
        counts["overview"] += 1
        overview_len = len(item.values)
    elif suffix.startswith("scp/") and isinstance(item, ScpSample):
        counts["scp"] += 1
        name = suffix[4:]
        scp_channels.add(name)
        all_finite = all_finite and math.isfinite(item.value) and math.isfinite(item.time_s)
        if name == "n_fr_pickup_1_rpm":
            n_fr.append(item.value)
    elif suffix.startswith("rcp/") and isinstance(item, RcpBlock):
        counts["rcp"] += 1
        finite = bool(all(math.isfinite(float(x)) for x in item.samples))
        rcp.setdefault(suffix[4:], []).append(
            [item.sequence, item.start_time_s, item.sample_period_s, len(item.samples),
             item.unit, finite]
        )
    else:
        counts["other"] += 1
        errors.append(f"{key}: unexpected {type(item).__name__}")

print(json.dumps({
    "meta": meta, "counts": counts, "scp_channels": sorted(scp_channels), "n_fr": n_fr,
    "scp_finite": all_finite, "snapshot_len": snapshot_len, "snapshot_last": snapshot_last,
    "overview_len": overview_len,
    "rcp": rcp, "status": status[-3:], "errors": errors[:20],
    "latest_values": [
        [k, item.value] for k, item in ((k, decode(p)) for k, p in latest)
        if isinstance(item, ScpSample)
    ],
}))
"""


@dataclass(frozen=True, slots=True)
class Capture:
    """What the other process saw, and the gateway it watched (stopped by now)."""

    data: dict[str, Any]
    gateway: Gateway


@pytest.fixture(scope="module")
def capture() -> Capture:
    port = free_port()
    gateway = make_gateway(zenoh_port=port)
    with Running(gateway):
        done = subprocess.run(
            [sys.executable, "-c", SUBSCRIBER, str(port), DEFAULT_BENCH, str(CAPTURE_S)],
            capture_output=True,
            text=True,
            timeout=40.0,
            check=False,
        )
    assert done.returncode == 0, done.stderr[-2000:]
    return Capture(json.loads(done.stdout.strip().splitlines()[-1]), gateway)


def test_other_process_receives_every_kind_of_publication(capture: Capture) -> None:
    data, gateway = capture.data, capture.gateway
    endpoint = zenoh_of(gateway)
    assert data["errors"] == []
    counts = data["counts"]
    assert counts["scp"] > 1000
    assert counts["snapshot"] > 0.3 * CAPTURE_S * 1000  # every 1 ms cycle
    # the stations' overview: the same snapshot at 50 Hz, never faster
    overview_hz = 1.0 / endpoint.params.overview_period_s
    assert 0.3 * CAPTURE_S * overview_hz < counts["overview"] <= CAPTURE_S * overview_hz + 2
    assert data["overview_len"] == len(gateway.acquisition.scp.specs)
    assert counts["status"] >= 0.5 * CAPTURE_S / endpoint.params.status_period_s
    assert counts["other"] == 0
    rcp_names = {key.rsplit("/", 1)[-1] for key in endpoint.rcp_keys if key}
    assert len(rcp_names) == 24
    assert set(data["rcp"]) == rcp_names
    scp_names = {key.rsplit("/", 1)[-1] for key in endpoint.scp_keys if key}
    assert "n_fr_pickup_1_rpm" in data["scp_channels"]
    assert set(data["scp_channels"]) <= scp_names
    assert len(data["scp_channels"]) > 0.9 * len(scp_names)
    assert data["scp_finite"]
    assert len(data["n_fr"]) > 10
    assert all(math.isfinite(v) and abs(v - START_RPM) < 0.03 * START_RPM for v in data["n_fr"])
    assert all(all(block[5] for block in blocks) for blocks in data["rcp"].values())
    status = data["status"][-1]
    assert status["controller"] == "external"
    assert status["time_mode"] == "realtime"
    assert status["bench_time_s"] > 0.5
    assert abs(status["n_fr_rpm"] - START_RPM) < 0.03 * START_RPM


def test_metadata_queryable_answers_the_other_process(capture: Capture) -> None:
    data, gateway = capture.data, capture.gateway
    meta = data["meta"]
    assert isinstance(meta, list)
    by_name = {row["name"]: row for row in meta}
    for row in meta:
        assert {"name", "key", "unit", "low", "high", "rate_hz", "snapshot_index"} <= set(row)
    n_fr = by_name["n_fr_pickup_1_rpm"]
    assert n_fr["key"] == f"hilgw/{DEFAULT_BENCH}/scp/n_fr_pickup_1_rpm"
    assert n_fr["unit"] == "rpm"
    assert n_fr["low"] < START_RPM < n_fr["high"]
    assert n_fr["rate_hz"] > 0
    assert sum(1 for row in meta if row["key"].split("/")[2] == "rcp") == 24
    # the snapshot's layout is the one meta/channels describes
    assert data["snapshot_len"] == len(gateway.acquisition.scp.specs)
    value = data["snapshot_last"][n_fr["snapshot_index"]]
    assert abs(value - START_RPM) < 0.03 * START_RPM
    # and the latest-value queryable answers a process that never subscribed
    [(key, latest)] = data["latest_values"]
    assert key == f"hilgw/{DEFAULT_BENCH}/latest/scp/n_fr_pickup_1_rpm"
    assert abs(latest - START_RPM) < 0.03 * START_RPM


def test_rcp_sequences_are_consecutive_with_full_blocks(capture: Capture) -> None:
    params = capture.gateway.acquisition.params
    samples = round(params.rcp_sample_rate_hz * params.rcp_block_s)
    assert samples == 256
    period = 1.0 / params.rcp_sample_rate_hz
    expected_blocks = CAPTURE_S / params.rcp_block_s
    for name, blocks in capture.data["rcp"].items():
        sequences = [b[0] for b in blocks]
        assert len(sequences) > 0.3 * expected_blocks, name
        gaps = [(a, b) for a, b in pairwise(sequences) if b != a + 1]
        assert gaps == [], f"{name}: lost or repeated blocks {gaps[:5]}"
        assert {b[3] for b in blocks} == {samples}, name
        assert all(abs(b[2] - period) < 1e-15 for b in blocks), name
    assert zenoh_of(capture.gateway).counters["rcp_blocks_skipped"] == 0


def test_rcp_block_start_times_advance_by_one_block_period(capture: Capture) -> None:
    params = capture.gateway.acquisition.params
    block_s = round(params.rcp_sample_rate_hz * params.rcp_block_s) / params.rcp_sample_rate_hz
    for name, blocks in capture.data["rcp"].items():
        steps = [b[1] - a[1] for a, b in pairwise(blocks) if b[0] == a[0] + 1]
        assert steps, name
        wrong = sorted({round(s, 9) for s in steps if abs(s - block_s) > 1e-9})
        assert wrong == [], f"{name}: block starts advance by {wrong[:6]}, not {block_s} s"


def test_latest_answers_a_channel_with_its_own_key() -> None:
    """A profile may give a channel a key outside ``<prefix>/<bench>``; ``latest/**`` then
    answers it under ``latest/scp/<name>`` (and the query must not stop the gateway)."""
    port = free_port()
    gateway = make_gateway(zenoh_port=port)
    original = zenoh_of(gateway)
    own_key = "site/hall-1/speed"
    keys = [
        KeyEntry(e.channel, own_key, e.kind)
        if e.channel is not None and e.channel.name == "n_fr_pickup_1_rpm"
        else e
        for e in gateway.artifacts.zenoh
    ]
    endpoint = ZenohEndpoint(
        original.params,
        original.root,
        keys,
        gateway.acquisition,
        status_record=original.status_record,
        health=original.health,
        profile_json=original.profile_json,
    )
    gateway.endpoints[gateway.endpoints.index(original)] = endpoint
    own: list[bytes] = []
    with Running(gateway) as running:
        session = open_session("peer", [f"tcp/127.0.0.1:{port}"])
        try:
            session.declare_subscriber(own_key, lambda s: own.append(s.payload.to_bytes()))
            query_until_answered(session, f"{endpoint.root}/meta/health")
            everything = query(session, f"{endpoint.root}/latest/**")
            one = query(session, f"{endpoint.root}/latest/scp/n_fr_pickup_1_rpm")
            assert wait_for(lambda: len(own) > 2, 3.0)
            assert running.thread.is_alive()
            assert query(session, f"{endpoint.root}/meta/health")  # still answering
        finally:
            session.close()
    assert len(everything) == sum(1 for key in endpoint.scp_keys if key)
    [(key, payload)] = one
    assert key == f"{endpoint.root}/latest/scp/n_fr_pickup_1_rpm"
    for raw in (payload, own[-1]):
        sample = decode(raw)
        assert isinstance(sample, ScpSample)
        assert abs(sample.value - START_RPM) < 0.03 * START_RPM


# -- 4: several benches behind a router --


@contextlib.contextmanager
def router_process(port: int) -> Iterator[subprocess.Popen[str]]:
    process = subprocess.Popen(
        [sys.executable, "-m", "hilgw.cli", "router", "--listen", f"tcp/127.0.0.1:{port}"],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    lines: queue.Queue[str] = queue.Queue()

    def read() -> None:
        assert process.stdout is not None
        for line in process.stdout:
            lines.put(line)

    threading.Thread(target=read, daemon=True).start()
    try:
        deadline = time.monotonic() + 20.0
        ready = False
        while not ready and time.monotonic() < deadline and process.poll() is None:
            with contextlib.suppress(queue.Empty):
                ready = "listening" in lines.get(timeout=0.1)
        assert ready, "the router did not report listening"
        yield process
    finally:
        if process.poll() is None:
            process.send_signal(signal.SIGTERM)
            try:
                process.wait(10.0)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait(5.0)


class FifoDrain:
    """Subscribers with FIFO handlers, emptied by one Python thread: like the endpoint, no
    Python callback runs on Zenoh's threads (a callback waiting for the GIL behind the
    gateways' cycles would stall the router's queue to this session)."""

    def __init__(self, session: Any, handlers: dict[str, Callable[[float, Any], None]]) -> None:
        self.subscribers = [
            (session.declare_subscriber(key, zenoh.handlers.FifoChannel(1 << 20)), handler)
            for key, handler in handlers.items()
        ]
        self.stop_event = threading.Event()
        self.error: BaseException | None = None
        self.thread = threading.Thread(target=self._drain, daemon=True)
        self.thread.start()

    def _drain(self) -> None:
        try:
            self._drain_until_stopped()
        except BaseException as exc:
            self.error = exc

    def _drain_until_stopped(self) -> None:
        while not self.stop_event.is_set():
            if not self._drain_once():
                time.sleep(0.002)
        while self._drain_once():  # what was queued when asked to stop
            pass

    def _drain_once(self) -> bool:
        drained = False
        for subscriber, handler in self.subscribers:
            for _ in range(10_000):
                sample = subscriber.handler.try_recv()
                if sample is None:
                    break
                handler(time.monotonic(), sample)
                drained = True
        return drained

    def close(self) -> None:
        self.stop_event.set()
        self.thread.join(5.0)
        assert not self.thread.is_alive()
        for subscriber, _ in self.subscribers:
            subscriber.undeclare()
        if self.error is not None:
            raise self.error


# Two 1 kHz gateways share this process's GIL and two cores with the router: Zenoh's TX
# task of a gateway may then wait for a CPU longer than its queue (two batches, 1 ms before
# a sample is dropped) lasts, and RCP blocks are lost whether or not a bench restarts.
# A deeper queue, set through the profile's Zenoh ``config``, keeps this test about the
# restart (the default queue is covered by the one-gateway test above).
DEEP_QUEUE = {"transport/link/tx/queue/size/data": 16}
WINDOW_S = 0.5  # bench time from the stop of bench-a over which bench-b's rate is compared


def test_benches_behind_a_router_late_joiner_and_restart() -> None:
    router_port = free_port()
    router_endpoint = [f"tcp/127.0.0.1:{router_port}"]
    scp: list[tuple[float, str, float]] = []  # (arrival, bench, bench time) of SCP samples
    rcp_b: list[tuple[str, int]] = []  # (key, sequence) of bench-b's RCP blocks

    def on_scp(t: float, sample: Any) -> None:
        item = decode(sample.payload.to_bytes())
        if isinstance(item, ScpSample):  # not the snapshots
            scp.append((t, str(sample.key_expr).split("/")[1], item.time_s))

    def on_rcp(t: float, sample: Any) -> None:
        block = decode(sample.payload.to_bytes())
        assert isinstance(block, RcpBlock)
        rcp_b.append((str(sample.key_expr), block.sequence))

    def seen(bench: str, after: float = 0.0) -> bool:
        return any(b == bench and t > after for t, b, _ in list(scp))

    def bench_gateway(bench: str) -> Gateway:
        gateway = make_gateway(bench_id=bench)
        as_router_client(gateway, router_port)
        endpoint = zenoh_of(gateway)
        config = {**endpoint.params.config, **DEEP_QUEUE}
        endpoint.params = endpoint.params.model_copy(update={"config": config})
        return gateway

    with router_process(router_port) as router:
        router_sockets = process_sockets(router.pid)
        assert router_port in listening_ports(router_sockets)
        assert socket_problems(router_sockets) == []
        subscriber = open_session("client", router_endpoint)
        drain = FifoDrain(subscriber, {"hilgw/*/scp/**": on_scp, "hilgw/bench-b/rcp/*": on_rcp})
        try:
            with Running(bench_gateway("bench-b")) as bench_b:
                with Running(bench_gateway("bench-a")) as bench_a:
                    assert zenoh_of(bench_a.gateway).params.mode == "client"
                    assert wait_for(lambda: seen("bench-a") and seen("bench-b"), 10.0)
                    time.sleep(1.0)
                    # a late subscriber gets both benches' current values by one query
                    late = open_session("client", router_endpoint)
                    try:
                        replies = query(late, "hilgw/*/latest/scp/n_fr_pickup_1_rpm")
                    finally:
                        late.close()
                    # restart bench-a: stop it, then build and start a new one
                    tb_stop = bench_b.gateway.clock.bench_time_s
                    old_a_time = bench_a.gateway.clock.bench_time_s
                    bench_a.stop()
                with Running(bench_gateway("bench-a")):
                    t_started = time.monotonic()
                    assert wait_for(lambda: seen("bench-a", t_started), 5.0), "bench-a is back"
                    assert wait_for(
                        lambda: bench_b.gateway.clock.bench_time_s > tb_stop + WINDOW_S + 0.1, 5.0
                    )
                    # the new bench-a's rate is judged over a second at least (a window of
                    # 0.1 s held one sample once: the subscriber's first batch had not come)
                    time.sleep(max(0.0, 1.0 - (time.monotonic() - t_started)))
                    t_end = time.monotonic()
        finally:
            try:
                drain.close()
            finally:
                subscriber.close()
    assert router.returncode == 0

    assert sorted(key for key, _ in replies) == [
        f"hilgw/{bench}/latest/scp/n_fr_pickup_1_rpm" for bench in ("bench-a", "bench-b")
    ]
    for key, payload in replies:
        sample = decode(payload)
        assert isinstance(sample, ScpSample), key
        assert abs(sample.value - START_RPM) < 0.03 * START_RPM, key
        assert sample.time_s > 0.5, key

    # bench-b's stream, by the bench time its samples carry: the restart of bench-a in the
    # same process (and GIL) slows bench-b's cycle somewhat (building a bench is Python
    # work that competes for the GIL; bench-b skips the cycles it misses), but must not
    # stop it: no pause as long as a restart, and a twenty-fifth of its rate at least
    # (0.64-0.95 seen alone, down to 0.31 within the full suite on a loaded CI machine, and
    # once 0.056 in a fresh-clone CI run, where the new bench's imports and build held the
    # GIL for most of the window: bench-b skipped those cycles but never stopped). Skipped
    # cycles leave gaps in bench time: 0.21 s was seen once in CI, where the restart itself
    # took longer than a second, so a pause of half a second or more means bench-b stopped
    # (the pause check below is the guard; the rate floor says it kept some of its rate).
    b_times = sorted({x for _, b, x in scp if b == "bench-b"})
    before = sum(1 for _, b, x in scp if b == "bench-b" and tb_stop - 1.0 <= x < tb_stop)
    during = sum(1 for _, b, x in scp if b == "bench-b" and tb_stop <= x < tb_stop + WINDOW_S)
    assert before > 1000
    assert during / WINDOW_S > before / 25, f"bench-b {during / WINDOW_S:.0f}/s, was {before}/s"
    window = [x for x in b_times if tb_stop - 1.0 <= x <= tb_stop + WINDOW_S]
    pause = max(b - a for a, b in pairwise(window))
    assert pause < 0.5, f"bench-b's samples stopped for {pause:.3f} s of bench time"
    # and the new bench-a's samples arrive (its bench time starts again from 0)
    new_a = [x for t, b, x in scp if b == "bench-a" and t_started < t <= t_end]
    assert len(new_a) > 0.2 * before * (t_end - t_started)
    assert min(new_a) < 0.5 < old_a_time

    sequences: dict[str, list[int]] = {}
    for key, sequence in rcp_b:
        sequences.setdefault(key, []).append(sequence)
    assert len(sequences) == 24
    counters = zenoh_of(bench_b.gateway).counters
    for key, numbers in sequences.items():
        assert len(numbers) > 40, key
        gaps = [(a, b) for a, b in pairwise(numbers) if b != a + 1]
        assert gaps == [], f"{key}: bench-b's blocks {gaps[:5]} ({dict(counters)})"


# -- 5: socket audit --


def test_every_socket_of_the_gateway_and_its_modbus_server_is_loopback() -> None:
    zenoh_port, socketcand_port = free_port(), free_port()
    gateway = make_gateway(zenoh_port=zenoh_port, modbus_port=0, socketcand_port=socketcand_port)
    modbus = next(e for e in gateway.endpoints if e.kind == "modbus")
    assert isinstance(modbus, ModbusEndpoint)
    with Running(gateway, start_timeout_s=60.0):
        assert {e.kind for e in gateway.endpoints} >= {"can", "socketcand", "modbus", "zenoh"}
        process, modbus_port = modbus.process, modbus.port
        assert process is not None and modbus_port > 0
        session = open_session("peer", [f"tcp/127.0.0.1:{zenoh_port}"])
        try:
            query_until_answered(session, f"hilgw/{DEFAULT_BENCH}/meta/health")
            with (
                socket.create_connection(("127.0.0.1", socketcand_port), timeout=5.0),
                socket.create_connection(("127.0.0.1", modbus_port), timeout=5.0),
            ):
                time.sleep(0.2)
                ours = process_sockets("self")
                theirs = process_sockets(process.pid)
        finally:
            session.close()
    assert {zenoh_port, socketcand_port} <= listening_ports(ours)
    assert modbus_port in listening_ports(theirs)
    for rows in (ours, theirs):
        assert any(r.state == "01" for r in rows if r.table.startswith("tcp"))
    assert socket_problems(ours) == []
    assert socket_problems(theirs) == []


# -- 6: the watchdog's event --


def test_watchdog_event_is_published_on_events() -> None:
    port = free_port()
    gateway = make_gateway(zenoh_port=port)
    root = zenoh_of(gateway).root
    events: list[tuple[float, dict[str, Any]]] = []
    with Running(gateway):
        session = open_session("peer", [f"tcp/127.0.0.1:{port}"])
        try:
            session.declare_subscriber(
                f"{root}/events",
                lambda s: events.append((time.monotonic(), json.loads(s.payload.to_bytes()))),
            )
            query_until_answered(session, f"{root}/meta/health")
            beats_end = time.monotonic() + 0.3
            beat = 0
            while time.monotonic() < beats_end:
                beat += 1
                session.put(f"{root}/cmd/heartbeat", str(beat))
                time.sleep(0.02)
            last_beat = time.monotonic()
            arrived = wait_for(lambda: any(e["kind"] == "watchdog" for _, e in list(events)), 1.5)
        finally:
            session.close()
    assert gateway.commands.controller_seen
    assert zenoh_of(gateway).counters["accepted"] >= beat // 2
    assert arrived, "no watchdog event within 1.5 s of the last heartbeat"
    when, event = next((t, e) for t, e in events if e["kind"] == "watchdog")
    assert when - last_beat > 0.3  # the heartbeat's timeout, not at once
    assert "heartbeat" in event["text"]
    assert event["time_s"] > 0.3
    assert gateway.commands.watchdog.fired


# -- 3: commands (one gateway for every case; last in the file, so nothing overlaps it) --


@dataclass(slots=True)
class CommandLink:
    gateway: Gateway
    endpoint: ZenohEndpoint
    session: Any

    def send(self, suffix: str, payload: bytes) -> dict[str, int]:
        """Put ``payload`` on ``<root>/<suffix>``; the endpoint's counter changes."""
        counters = self.endpoint.counters
        before = dict(counters)
        self.session.put(f"{self.endpoint.root}/{suffix}", payload)

        def handled() -> bool:
            total = counters["accepted"] + counters["rejected"]
            return total > before.get("accepted", 0) + before.get("rejected", 0)

        assert wait_for(handled, 3.0), f"{suffix} {payload!r} never reached the gateway"
        time.sleep(0.02)  # a late second count would show here
        after = dict(counters)
        changes = {k: after.get(k, 0) - before.get(k, 0) for k in after}
        return {k: v for k, v in changes.items() if v and k.startswith(("accepted", "rejected"))}


@pytest.fixture(scope="module")
def command_link() -> Iterator[CommandLink]:
    port = free_port()
    gateway = make_gateway(zenoh_port=port)
    endpoint = zenoh_of(gateway)
    with Running(gateway):
        session = open_session("peer", [f"tcp/127.0.0.1:{port}"])
        try:
            query_until_answered(session, f"{endpoint.root}/meta/health")
            # until the gateway's command subscription is known here, puts go nowhere
            for _ in range(200):
                session.put(f"{endpoint.root}/cmd/trip_reset", "0")
                if wait_for(lambda: endpoint.counters["accepted"] > 0, 0.05):
                    break
            assert endpoint.counters["accepted"] > 0
            yield CommandLink(gateway, endpoint, session)
        finally:
            session.close()


def _ok(suffix: str, payload: str, applied: dict[str, float]) -> Any:
    return pytest.param(suffix, payload.encode(), None, applied, id=f"ok-{suffix}-{payload}")


def _bad(
    suffix: str, payload: bytes | str, reason: str, touched: list[str], id: str | None = None
) -> Any:
    raw = payload.encode() if isinstance(payload, str) else payload
    name = suffix.removeprefix("cmd").strip("/") or "object"
    text = id or raw.decode("utf-8", "replace")
    return pytest.param(
        suffix, raw, reason, dict.fromkeys(touched, math.nan), id=f"{reason}-{name}-{text}"
    )


HUGE = "1" + "0" * 400  # an integer that JSON reads but no float holds


COMMAND_CASES = [
    _ok("cmd/speed_setpoint_rpm", "6400", {"speed_setpoint_rpm": 6400.0}),
    _ok("cmd/power_setpoint_kw", " 1.15e4\n", {"power_setpoint_kw": 11500.0}),
    _ok("cmd/loading_mode", "2", {"loading_mode": 2.0}),
    _ok("cmd/heartbeat", "17", {"heartbeat": 17.0}),
    _bad("cmd/speed_setpoint_rpm", "9000", "out_of_range", ["speed_setpoint_rpm"]),
    _bad("cmd/torque_setpoint_knm", "-0.5", "out_of_range", ["torque_setpoint_knm"]),
    _bad("cmd/speed_setpoint_rpm", "fast", "malformed", ["speed_setpoint_rpm"]),
    _bad("cmd/speed_setpoint_rpm", "", "malformed", ["speed_setpoint_rpm"]),
    _bad("cmd/speed_setpoint_rpm", b"\xff\xfe6500", "malformed", ["speed_setpoint_rpm"]),
    _bad("cmd/speed_setpoint_rpm", "NaN", "malformed", ["speed_setpoint_rpm"]),
    _bad("cmd/power_setpoint_kw", "inf", "malformed", ["power_setpoint_kw"]),  # not JSON
    _bad("cmd/power_setpoint_kw", "-inf", "malformed", ["power_setpoint_kw"]),
    _bad("cmd/power_setpoint_kw", "1e999", "out_of_range", ["power_setpoint_kw"]),
    _bad("cmd/loading_mode", "7", "out_of_range", ["loading_mode"]),
    _bad("cmd/loading_mode", "1.5", "out_of_range", ["loading_mode"]),
    _bad("cmd/heartbeat", "3.5", "out_of_range", ["heartbeat"]),
    _bad("cmd/warp_drive", "1", "unknown_command", []),
    _bad("cmd/speed_setpoint_rpm/extra", "6500", "unknown_command", ["speed_setpoint_rpm"]),
    pytest.param(
        "cmd",
        b'{"governor_mode": 3, "power_setpoint_kw": 11000, "loading_mode": 1,'
        b' "speed_setpoint_rpm": 6450.5}',
        None,
        {
            "governor_mode": 3.0,
            "power_setpoint_kw": 11000.0,
            "loading_mode": 1.0,
            "speed_setpoint_rpm": 6450.5,
        },
        id="ok-object",
    ),
    _bad(
        "cmd",
        '{"loading_mode": 4, "torque_setpoint_knm": 12.5, "speed_setpoint_rpm": 9000}',
        "out_of_range",
        ["loading_mode", "torque_setpoint_knm", "speed_setpoint_rpm"],
    ),
    _bad("cmd", '{"loading_mode": 4, "warp_drive": 1}', "unknown_command", ["loading_mode"]),
    _bad("cmd", '{"loading_mode": 4, "start": true}', "malformed", ["loading_mode", "start"]),
    _bad("cmd", '{"torque_setpoint_knm": NaN}', "out_of_range", ["torque_setpoint_knm"]),
    _bad("cmd/speed_setpoint_rpm", HUGE, "out_of_range", ["speed_setpoint_rpm"], id="1e400"),
    _bad(
        "cmd",
        f'{{"loading_mode": 4, "speed_setpoint_rpm": {HUGE}}}',
        "out_of_range",
        ["loading_mode", "speed_setpoint_rpm"],
        id="1e400",
    ),
    _bad("cmd", "[" * 2000 + "]" * 2000, "malformed", [], id="deeply-nested-array"),
    _bad(
        "cmd",
        '{"loading_mode": 4, "x": ' + "[" * 2000 + "]" * 2000 + "}",
        "malformed",
        ["loading_mode"],
        id="deeply-nested-value",
    ),
    # longer than MAX_COMMAND_BYTES: refused unread, whatever it holds
    _bad("cmd", "[" * 100_000 + "]" * 100_000, "payload_too_large", [], id="200-kB-nesting"),
    _bad(
        "cmd",
        '{"loading_mode": 4, "speed_setpoint_rpm": 6000' + " " * 5000 + "}",
        "payload_too_large",
        ["loading_mode", "speed_setpoint_rpm"],
        id="valid-but-5-kB",
    ),
    _bad("cmd", "{}", "malformed", []),
    _bad("cmd", "[4, 1]", "malformed", []),
    _bad("cmd", "loading_mode=4", "malformed", ["loading_mode"]),
]


@pytest.mark.parametrize(("suffix", "payload", "reason", "expected"), COMMAND_CASES)
def test_commands_over_zenoh_are_validated(
    command_link: CommandLink,
    suffix: str,
    payload: bytes,
    reason: str | None,
    expected: dict[str, float],
) -> None:
    commands = command_link.gateway.commands
    values_before = dict(commands.values)
    delta = command_link.send(suffix, payload)
    if reason is None:
        assert delta == {"accepted": 1}  # one update, however many values
        assert wait_for(lambda: all(commands.values[k] == v for k, v in expected.items()), 1.0)
        assert commands.values == {**values_before, **expected}
    else:
        assert delta == {"rejected": 1, f"rejected_{reason}": 1}
        assert reason in command_link.endpoint.last_rejection
        time.sleep(0.01)  # a cycle boundary, where accepted values would be applied
        assert commands.values == values_before
        assert not set(expected) & set(commands.pending)


def _can_verdict(gateway: Gateway, name: str, value: float) -> str | None:
    """What the CAN endpoint's decoder says about ``name = value`` in its command frame."""
    layout = gateway.artifacts.can
    frame = next(f for f in layout.frames if any(s.channel.name == name for s in f.signals))
    values = [value if s.channel.name == name else s.channel.low for s in frame.signals]
    try:
        CommandDecoder(layout).decode(frame.frame_id, FrameCodec(frame).encode(values, counter=1))
    except CommandRejectedError as rejected:
        return rejected.reason
    return None


@pytest.mark.parametrize(
    ("name", "value", "reason"),
    [
        ("speed_setpoint_rpm", 9000.0, "out_of_range"),
        ("speed_setpoint_rpm", 6300.0, None),
        ("a_diz_deg", 61.0, "out_of_range"),
        ("a_diz_deg", 31.5, None),
        ("loading_mode", 7.0, "out_of_range"),
        ("governor_mode", 2.0, None),
    ],
)
def test_zenoh_and_can_agree_on_a_command_value(
    command_link: CommandLink, name: str, value: float, reason: str | None
) -> None:
    assert _can_verdict(command_link.gateway, name, value) == reason
    delta = command_link.send(f"cmd/{name}", f"{value:g}".encode())
    if reason is None:
        assert delta == {"accepted": 1}
        assert wait_for(lambda: command_link.gateway.commands.values[name] == value, 1.0)
    else:
        assert delta == {"rejected": 1, f"rejected_{reason}": 1}
        assert command_link.gateway.commands.values[name] != value
