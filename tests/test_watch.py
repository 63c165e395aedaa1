"""``hilgw watch``: the pure statistics and table, the recorders, and the command end to end.

The end-to-end tests run a gateway in this process, listening on a free loopback port
with scouting off, and ``python -m hilgw.cli watch`` as a subprocess connected to it.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import signal
import subprocess
import sys
import time
import warnings
from collections.abc import Iterator
from dataclasses import dataclass
from itertools import pairwise
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hilgw.cli import build_parser
from hilgw.cli.watch_output import CSV_COLUMNS, CsvRecorder, JsonlRecorder, open_recorder
from hilgw.cli.watch_view import (
    ChannelMeta,
    KeyStats,
    Message,
    RateWindow,
    WatchState,
    block_mean_rms,
    clip,
    decode_message,
    format_columns,
    format_event,
    format_status_bits,
    meta_selector,
    parse_meta,
    render,
)
from hilgw.endpoints.zenoh.codec import RcpBlock, decode, encode_rcp, encode_scp, encode_snapshot
from hilgw.launch import build_gateway
from hilgw.runtime.gateway import Gateway
from livegateway import Running, free_port

POWER_KEY = "hilgw/b1/scp/power_kw"
RCP_KEY = "hilgw/b1/rcp/acc_gg_1_g"
PERIOD_S = 1.0 / 25600.0
ON_TIME_OVERRUNS = 250  # missed 1 ms cycles during a 2 s watch: 12.5 %


def rcp_payload(sequence: int, samples: list[float], unit: str = "g") -> bytes:
    return encode_rcp(sequence, 0.01 * sequence, PERIOD_S, unit, np.array(samples, np.float32))


# -- rates --


@pytest.mark.parametrize(
    ("now_s", "rate_hz"),
    [
        (1.0, 10.0),  # periodic: (n - 1) / span, exactly
        (1.05, 10.0),  # within one interval of the newest arrival: unchanged
        (1.5, 10.0 / 1.4),  # stopped: the span runs to now less one interval
        (2.05, 9.0 / 1.85),  # the first arrival left the 2 s window
        (3.5, 0.0),  # no arrival left in the window
    ],
)
def test_rate_window_is_exact_for_a_periodic_stream_and_decays_after_it_stops(
    now_s: float, rate_hz: float
) -> None:
    window = RateWindow(2.0)
    for k in range(11):
        window.add(k / 10)
    assert window.rate_hz(now_s) == pytest.approx(rate_hz, rel=1e-9)


@pytest.mark.parametrize("arrivals_s", [[], [0.5], [0.5, 0.5]])
def test_rate_window_needs_two_distinct_arrivals(arrivals_s: list[float]) -> None:
    window = RateWindow(2.0)
    for t_s in arrivals_s:
        window.add(t_s)
    assert window.rate_hz(0.5) == 0.0


# -- RCP blocks: RMS, sample rate, lost blocks --


@pytest.mark.parametrize(
    ("sequences", "lost"),
    [
        ([5, 6, 7], 0),
        ([5, 7, 8], 1),
        ([5, 9], 3),
        ([0, 2, 3, 6], 3),
        ([5, 6, 2, 3], 0),  # the gateway restarted: a new baseline, nothing lost
        ([4, 4, 5], 0),  # a repeated block is not a loss
    ],
)
def test_lost_blocks_are_the_gaps_in_the_sequence(sequences: list[int], lost: int) -> None:
    state = WatchState()
    for k, sequence in enumerate(sequences):
        stats = state.record(decode_message(RCP_KEY, rcp_payload(sequence, [1.0])), k * 0.01)
    assert stats.lost_blocks == lost
    assert stats.count == len(sequences)
    assert stats.last_sequence == sequences[-1]


@pytest.mark.parametrize(
    ("samples", "rms"),
    [([3.0, -3.0, 3.0, -3.0], 3.0), ([1.0, 2.0, 3.0, 4.0], math.sqrt(7.5)), ([2.0], 2.0)],
)
def test_block_statistics(samples: list[float], rms: float) -> None:
    stats = WatchState().record(decode_message(RCP_KEY, rcp_payload(0, samples)), 0.0)
    assert stats.kind == "rcp"
    assert stats.rms == pytest.approx(rms, rel=1e-6)
    assert stats.value == pytest.approx(sum(samples) / len(samples), rel=1e-6)
    assert stats.sample_rate_hz == pytest.approx(25600.0)
    assert stats.unit == "g"


def test_mean_and_rms_of_an_empty_block_are_nan() -> None:
    assert all(math.isnan(x) for x in block_mean_rms(np.array([], np.float32)))


# -- decoding --


def test_decode_every_publication_kind() -> None:
    scp = decode_message(POWER_KEY, encode_scp(1.5, 12000.0, 4095, 0))
    assert (scp.kind, scp.data is not None and scp.data.time_s) == ("scp", 1.5)
    values = np.array([1.0, 2.0, 3.0])
    snapshot = decode_message(
        "hilgw/b1/scp/snapshot", encode_snapshot(2.0, values, np.zeros(3, np.uint16))
    )
    assert snapshot.kind == "snapshot"
    assert decode_message(RCP_KEY, rcp_payload(3, [0.5])).kind == "rcp"
    status = decode_message("hilgw/b1/status", b'{"cycle": 3, "bench_time_s": 0.003}')
    assert (status.kind, status.record) == ("status", {"cycle": 3, "bench_time_s": 0.003})
    event = decode_message("hilgw/b1/events", b'{"time_s": 1.0, "kind": "mode", "text": "x"}')
    assert event.kind == "event"
    command = decode_message("hilgw/b1/cmd/speed_setpoint_rpm", b" 6500\n")
    assert (command.kind, command.text) == ("command", "6500")
    assert decode_message("hilgw/b1/cmd", b'{"loading_mode": 1}').kind == "command"


@pytest.mark.parametrize(
    ("key", "payload", "reason"),
    [
        (POWER_KEY, b"", "payload of 0 bytes"),
        (POWER_KEY, b"S\x02" + bytes(22), "payload version 2, this decoder reads 1"),
        (POWER_KEY, b"X\x01", "unknown payload type 0x58"),
        (POWER_KEY, encode_scp(1.0, 2.0, 3, 0)[:-1], "'S' payload: unpack requires"),
        (RCP_KEY, rcp_payload(0, [1.0, 2.0])[:-3], "'R' payload:"),
        ("hilgw/b1/status", b"{not json", "not JSON:"),
        ("hilgw/b1/events", b"[1, 2]", "JSON that is not an object"),
        ("hilgw/b1/cmd/start", b"\xff\xfe", "command that is not UTF-8"),
    ],
)
def test_bad_payloads_are_counted_not_raised(key: str, payload: bytes, reason: str) -> None:
    state = WatchState()
    message = decode_message(key, payload)
    assert message.kind == "bad"
    assert message.text.startswith(reason)
    assert message.size_bytes == len(payload)
    stats = state.record(message, 0.0)
    assert (stats.kind, stats.bad, stats.count, state.bad, state.messages) == ("bad", 1, 1, 1, 1)


@settings(max_examples=300, deadline=None)
@given(
    key=st.sampled_from([POWER_KEY, RCP_KEY, "hilgw/b1/status", "hilgw/b1/events", "hilgw/b1/cmd"]),
    payload=st.binary(max_size=64)
    | st.sampled_from([b"S\x01", b"N\x01", b"R\x01"]).flatmap(
        lambda head: st.binary(max_size=64).map(lambda tail: head + tail)
    ),
)
def test_no_payload_crashes_the_state_or_the_recorders(key: str, payload: bytes) -> None:
    state = WatchState()
    message = decode_message(key, payload)
    stats = state.record(message, 0.0)
    render(state, 0.0, 0.0, "t")
    for recorder in (CsvRecorder(io.StringIO()), JsonlRecorder(io.StringIO())):
        recorder.write(message, stats.unit, 0.0)
    assert state.messages == 1


def test_a_bad_payload_on_a_good_key_keeps_its_kind_and_value() -> None:
    state = WatchState()
    state.record(decode_message(POWER_KEY, encode_scp(1.0, 42.0, 0, 0)), 0.0)
    stats = state.record(decode_message(POWER_KEY, b"junk"), 0.1)
    assert (stats.kind, stats.value, stats.count, stats.bad) == ("scp", 42.0, 2, 1)


# -- meta/channels --


@pytest.mark.parametrize(
    ("keyexpr", "selector"),
    [
        ("hilgw/**", "hilgw/*/meta/channels"),
        ("hilgw/*/scp/n_fr_pickup_1_rpm", "hilgw/*/meta/channels"),
        ("hilgw", "hilgw/*/meta/channels"),
        ("**", "**/meta/channels"),
        ("*/gpu12-hb/**", "**/meta/channels"),
    ],
)
def test_meta_selector_from_the_first_chunk(keyexpr: str, selector: str) -> None:
    assert meta_selector(keyexpr) == selector


def test_meta_gives_units_also_to_keys_seen_before_it() -> None:
    payload = json.dumps(
        [
            {
                "name": "power_kw",
                "key": POWER_KEY,
                "group": "scp",
                "kind": "publication",
                "unit": "kW",
                "low": 0,
                "high": 20000,
                "rate_hz": 10.0,
                "description": "",
                "snapshot_index": 7,
            },
            {
                "name": "start",
                "key": "hilgw/b1/cmd/start",
                "group": "command",
                "kind": "subscription",
                "unit": "",
                "rate_hz": 0.0,
                "snapshot_index": None,
            },
        ]
    ).encode()
    channels = parse_meta(payload)
    assert channels[0] == ChannelMeta("power_kw", POWER_KEY, "scp", "publication", "kW", 10.0, 7)
    assert channels[1].snapshot_index is None
    state = WatchState()
    early = state.record(decode_message(POWER_KEY, encode_scp(0.0, 1.0, 0, 0)), 0.0)
    assert early.unit == "" and state.needs_meta()
    state.add_meta(channels)
    assert early.unit == "kW" and not state.needs_meta()
    later = state.record(decode_message("hilgw/b1/scp/other", encode_scp(0.0, 1.0, 0, 0)), 0.1)
    assert later.unit == "" and state.needs_meta()


@pytest.mark.parametrize(
    "payload",
    [
        b"{}",
        b"[{}]",
        b"nope",
        b"[1]",
        b'[{"name": "x"}]',
        b"\xff",
        b'[{"name": 1, "key": "k", "rate_hz": []}]',
    ],
)
def test_a_malformed_meta_reply_is_a_value_error(payload: bytes) -> None:
    with pytest.raises(ValueError):
        parse_meta(payload)


def test_all_expected_seen() -> None:
    state = WatchState()
    state.expected = {POWER_KEY, RCP_KEY}
    state.record(decode_message(POWER_KEY, encode_scp(0.0, 1.0, 0, 0)), 0.0)
    assert not state.all_expected_seen()
    state.record(decode_message(RCP_KEY, rcp_payload(0, [1.0])), 0.0)
    assert state.all_expected_seen()


# -- formatting --


@pytest.mark.parametrize(
    ("bits", "text"),
    [(0, ""), (8, "stale"), (1 | 4, "fault_low,saturated"), (2 | 0x30, "fault_high,0x30")],
)
def test_status_bits_by_name(bits: int, text: str) -> None:
    assert format_status_bits(bits) == text


@pytest.mark.parametrize(
    ("text", "clipped"),
    [("short", "short"), ("two\nlines  here", "two lines here"), ("x" * 40, "x" * 31 + "…")],
)
def test_clip(text: str, clipped: str) -> None:
    assert clip(text) == clipped


def test_columns_align_numbers_right_and_text_left() -> None:
    table = format_columns(("key", "count"), [("a/long/key", "7"), ("b", "1234")])
    assert table == "key         count\na/long/key      7\nb            1234"


@pytest.mark.parametrize(
    ("record", "line"),
    [
        (
            {"time_s": 12.3456, "kind": "watchdog", "text": "heartbeat lost"},
            "event hilgw/b1/events: t=12.346 s watchdog: heartbeat lost",
        ),
        ({"other": 1}, 'event hilgw/b1/events: {"other": 1}'),
    ],
)
def test_event_line(record: dict[str, Any], line: str) -> None:
    assert format_event("hilgw/b1/events", record) == line


def golden_state() -> WatchState:
    """Eleven SCP samples at 10 Hz, three RCP blocks with one lost, a status and an event."""
    arrivals: list[tuple[float, str, bytes]] = [
        (k / 10, POWER_KEY, encode_scp(k / 10, 12000 + k, 100, 8 if k == 10 else 0))
        for k in range(11)
    ]
    arrivals += [
        (k / 100, RCP_KEY, rcp_payload(sequence, [3.0, -3.0, 3.0, -1.0]))
        for k, sequence in enumerate((0, 1, 3))
    ]
    status = b'{"cycle": 1000, "bench_time_s": 1.0, "time_mode": "realtime", "overruns": 0}'
    event = b'{"time_s": 0.25, "kind": "mode", "text": "speed"}'
    arrivals += [(0.55, "hilgw/b1/status", status), (0.65, "hilgw/b1/events", event)]
    state = WatchState()
    state.add_meta([ChannelMeta("power_kw", POWER_KEY, "scp", "publication", "kW", 10.0, 0)])
    for t_s, key, payload in sorted(arrivals):
        state.record(decode_message(key, payload), t_s)
    return state


GOLDEN = """\
hilgw watch hilgw/**: 4 keys, 16 messages (15.0/s), 0 bad, 1.0 s
key                      kind    value  unit  flags  rate Hz  count    rms  fs Hz  lost  info
hilgw/b1/events          event                           0.0      1                      mode: speed
hilgw/b1/rcp/acc_gg_1_g  rcp       0.5  g                2.0      3  2.646  25600     1
hilgw/b1/scp/power_kw    scp     12010  kW    stale     10.0     11
hilgw/b1/status          status                          0.0      1                      t=1.0 s
status hilgw/b1/status: cycle=1000 bench_time_s=1 time_mode=realtime overruns=0
last 1 events:
  event hilgw/b1/events: t=0.250 s mode: speed"""


def test_render_golden() -> None:
    assert render(golden_state(), 1.0, 1.0, "hilgw watch hilgw/**") == GOLDEN


def test_render_shows_bad_payloads_in_their_own_column() -> None:
    state = golden_state()
    state.record(decode_message("hilgw/b1/scp/broken", b"\x00\x01garbage"), 1.0)
    state.record(decode_message(POWER_KEY, b"junk"), 1.0)
    lines = render(state, 1.0, 1.0, "t").splitlines()
    assert lines[0] == "t: 5 keys, 18 messages (17.0/s), 2 bad, 1.0 s"
    assert lines[1].endswith("  lost  bad  info")
    rows = {line.split()[0]: line.split() for line in lines[2:7]}
    assert rows["hilgw/b1/scp/broken"] == [
        *("hilgw/b1/scp/broken", "bad", "0.0", "1", "1"),
        *("unknown", "payload", "type", "0x00"),
    ]
    assert rows[POWER_KEY] == [
        *(POWER_KEY, "scp", "12010", "kW", "stale", "11.0", "12", "1"),  # junk counts
        *("payload", "version", "117,", "this", "decod…"),
    ]


def test_render_limits_rows_on_a_terminal_and_drops_the_bad_column_without_bad() -> None:
    state = WatchState()
    for k in range(4):
        key = f"hilgw/b1/scp/c{k}"
        state.record(decode_message(key, encode_scp(0.0, float(k), 0, 0)), 0.0)
    view = render(state, 0.0, 0.0, "t", max_rows=2).splitlines()
    assert view[0] == "t: 4 keys, 4 messages (0.0/s), 0 bad, 0.0 s"
    header = ["key", "kind", "value", "unit", "flags", "rate", "Hz", "count", "rms", "fs", "Hz"]
    assert view[1].split() == [*header, "lost", "info"]
    assert [line.split()[0] for line in view[2:4]] == ["hilgw/b1/scp/c0", "hilgw/b1/scp/c1"]
    assert view[4] == "… 2 more keys"


# -- recorders --


def recorded_messages() -> list[Message]:
    values = np.array([1.0, math.nan])
    return [
        decode_message(POWER_KEY, encode_scp(0.5, 12000.0, 4095, 0)),
        decode_message(RCP_KEY, rcp_payload(7, [3.0, -3.0])),
        decode_message("hilgw/b1/scp/snapshot", encode_snapshot(0.5, values, np.zeros(2, "u2"))),
        decode_message("hilgw/b1/status", b'{"n_fr_rpm": NaN}'),
        decode_message("hilgw/b1/cmd/start", b"1"),
        decode_message(POWER_KEY, b"junk"),
    ]


def test_csv_recorder_writes_scp_samples_and_rcp_blocks() -> None:
    stream = io.StringIO()
    recorder = CsvRecorder(stream)
    for message in recorded_messages():
        recorder.write(message, "kW" if message.key == POWER_KEY else "", 1.7e9)
    rows = list(csv.reader(io.StringIO(stream.getvalue())))
    assert rows == [
        list(CSV_COLUMNS),
        ["0.5", POWER_KEY, "12000.0", "kW", "0", "", "", "", ""],
        ["0.07", RCP_KEY, "0.0", "g", "", "7", "3.0", "2", "25600.0"],
    ]


def test_jsonl_recorder_writes_one_valid_object_per_message() -> None:
    stream = io.StringIO()
    recorder = JsonlRecorder(stream)
    for message in recorded_messages():
        recorder.write(message, "kW" if message.key == POWER_KEY else "", 1.7e9)
    lines = stream.getvalue().splitlines()
    assert len(lines) == 6
    objects = [json.loads(line, parse_constant=pytest.fail) for line in lines]  # no NaN
    assert [o["kind"] for o in objects] == ["scp", "rcp", "snapshot", "status", "command", "bad"]
    assert objects[0] == {
        "received_unix_s": 1.7e9,
        "key": POWER_KEY,
        "kind": "scp",
        "time_s": 0.5,
        "value": 12000.0,
        "unit": "kW",
        "counts": 4095,
        "status": 0,
    }
    assert objects[1]["sequence"] == 7 and objects[1]["rms"] == 3.0
    assert objects[1]["samples"] == 2 and "values" not in objects[1]
    assert objects[2]["values"] == [1.0, None] and objects[2]["status"] == [0, 0]
    assert objects[3]["record"] == {"n_fr_rpm": None}
    assert objects[4]["text"] == "1"
    assert objects[5]["error"] == "payload version 117, this decoder reads 1"


@pytest.mark.parametrize("name", ["out.txt", "out", "out.json"])
def test_output_must_be_csv_or_jsonl(tmp_path: Path, name: str) -> None:
    with pytest.raises(ValueError, match=r"\.csv or \.jsonl"):
        open_recorder(tmp_path / name)
    assert not (tmp_path / name).exists()
    with pytest.raises(SystemExit):
        build_parser().parse_args(["watch", "--output", name])


def test_watch_defaults() -> None:
    args = build_parser().parse_args(["watch"])
    assert (args.keyexpr, args.connect, args.mode, args.duration) == (
        "hilgw/**",
        None,
        "client",
        None,
    )
    assert (args.output, args.once) == (None, False)


def test_keystats_status_text_without_bench_time() -> None:
    stats = KeyStats("hilgw/b1/status", "status", RateWindow())
    stats.update(Message("hilgw/b1/status", "status", record={"cycle": 1}), 0.0)
    assert stats.text == ""


# -- end to end, against a gateway in this process --


class RcpSpy:
    """Wraps one of the gateway's RCP publishers: the block sequences it put, in order."""

    def __init__(self, endpoint: Any, publisher: Any, published: list[int]) -> None:
        self.endpoint, self.publisher, self.published = endpoint, publisher, published

    def put(self, payload: bytes) -> None:
        block = decode(payload)
        assert isinstance(block, RcpBlock)
        self.published.append(block.sequence)
        self.publisher.put(payload)


@dataclass
class LiveGateway:
    gateway: Gateway
    port: int
    published: dict[str, list[int]]  # RCP key → the sequences the gateway put

    @property
    def root(self) -> str:
        return f"hilgw/{self.gateway.profile.bench.id}"


@pytest.fixture(scope="module")
def live() -> Iterator[LiveGateway]:
    port = free_port()
    gateway = build_gateway(
        None,
        time_mode="realtime",
        can_interface="virtual",
        can_channel=f"watch-{os.getpid()}",
        socketcand_port=0,
        modbus_port=-1,
        zenoh_listen=f"tcp/127.0.0.1:{port}",
        start_speed_rpm=6500,
        start_power_kw=12000,
        opcua_port=-1,
    )
    running = Running(gateway, start_timeout_s=20.0).start()
    deadline = time.monotonic() + 20
    zenoh_endpoint = next(e for e in gateway.endpoints if e.kind == "zenoh")
    published: dict[str, list[int]] = {}
    zenoh_endpoint._rcp_publishers = [  # type: ignore[attr-defined]
        RcpSpy(zenoh_endpoint, publisher, published.setdefault(key, []))
        for publisher, key in zip(
            zenoh_endpoint._rcp_publishers,  # type: ignore[attr-defined]
            zenoh_endpoint.rcp_keys,  # type: ignore[attr-defined]
            strict=True,
        )
    ]
    while gateway.status().bench_time_s < 1.0:  # past the start-up transients
        assert time.monotonic() < deadline, "the gateway does not advance"
        time.sleep(0.05)
    yield LiveGateway(gateway, port, published)
    running.stop()


def watch_command(port: int, *args: str) -> list[str]:
    return [sys.executable, "-m", "hilgw.cli", "watch", *args, "--connect", f"tcp/127.0.0.1:{port}"]


def table_rows(stdout: str) -> dict[str, list[str]]:
    """The summary table's rows by key (cells split on whitespace)."""
    return {
        line.split()[0]: line.split()
        for line in stdout.splitlines()
        if line.startswith("hilgw/") and len(line.split()) > 1
    }


def test_watch_one_channel_to_csv(live: LiveGateway, tmp_path: Path) -> None:
    spec = live.gateway.artifacts.registry["n_fr_pickup_1_rpm"]
    key = f"{live.root}/scp/n_fr_pickup_1_rpm"
    out = tmp_path / "out.csv"
    done = subprocess.run(
        watch_command(
            live.port, "hilgw/*/scp/n_fr_pickup_1_rpm", "--duration", "2", "--output", str(out)
        ),
        capture_output=True,
        text=True,
        timeout=30,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith("hilgw watch hilgw/*/scp/n_fr_pickup_1_rpm: 1 keys, ")
    rows = table_rows(done.stdout)
    assert list(rows) == [key]
    _, kind, value, unit, rate_hz, count = rows[key]  # no status flags on a good channel
    assert (kind, unit) == ("scp", spec.unit) == ("scp", "rpm")
    assert float(value) == pytest.approx(6500, abs=100)
    assert float(rate_hz) == pytest.approx(spec.rate_hz, rel=0.2)
    with out.open(newline="") as handle:
        records = list(csv.DictReader(handle))
    assert len(records) == int(count) >= 1.2 * spec.rate_hz
    assert {r["key"] for r in records} == {key}
    assert {r["unit"] for r in records} == {"rpm"}
    assert all(abs(float(r["value"]) - 6500) < 100 and r["status"] == "0" for r in records)
    times_s = [float(r["time_s"]) for r in records]
    assert times_s == sorted(times_s)


def test_watch_everything_to_jsonl_sees_rcp_blocks_without_loss(
    live: LiveGateway, tmp_path: Path
) -> None:
    """Lost blocks are the gaps in what arrived; with the gateway on time (the rule), none.

    The gateway's RCP publishers are spied on, so what arrived is compared with what was
    put. On a starved machine (the gateway missing more than ON_TIME_OVERRUNS cycles in
    the run) Zenoh may drop blocks from its queues; then only the counting is checked.
    """
    gateway = live.gateway
    rcp_keys = {f"{live.root}/rcp/{s.name}" for s in gateway.artifacts.registry.on("zenoh", "rcp")}
    out = tmp_path / "out.jsonl"
    overruns_before = gateway.status().overruns
    done = subprocess.run(
        watch_command(live.port, "--duration", "2", "--output", str(out)),
        capture_output=True,
        text=True,
        timeout=30,
        check=False,
    )
    missed = gateway.status().overruns - overruns_before
    on_time = missed <= ON_TIME_OVERRUNS
    if not on_time:
        warnings.warn(f"the gateway missed {missed} cycles: no-loss not checked", stacklevel=1)
    assert done.returncode == 0, done.stderr
    rows = table_rows(done.stdout)
    assert ", 0 bad, " in done.stdout.splitlines()[0]
    assert rows[f"{live.root}/status"][1] == "status"
    assert f"status {live.root}/status: cycle=" in done.stdout
    received: dict[str, list[int]] = {}
    kinds: set[str] = set()
    with out.open() as handle:
        for line in handle:
            record = json.loads(line)
            kinds.add(record["kind"])
            if record["kind"] == "rcp":
                received.setdefault(record["key"], []).append(record["sequence"])
    assert {"scp", "snapshot", "rcp", "status"} <= kinds <= {*kinds, "event"}
    assert rcp_keys and set(received) == rcp_keys <= set(rows)
    for key in rcp_keys:
        _, kind, _, unit, _, count, _, sample_rate_hz, lost = rows[key]
        assert (kind, unit) == ("rcp", gateway.artifacts.registry[key.rsplit("/", 1)[-1]].unit)
        assert float(sample_rate_hz) == pytest.approx(gateway.acquisition.params.rcp_sample_rate_hz)
        seen = received[key]
        assert len(seen) == int(count) > 50, key
        assert int(lost) == sum(b - a - 1 for a, b in pairwise(seen)), key
        published = list(live.published[key])
        start = published.index(seen[0])
        assert set(seen) <= set(published[start:]), key
        if on_time:  # the rule; a starved machine may drop blocks in Zenoh's queues
            assert seen == published[start : start + len(seen)], f"{key}: blocks lost"
            assert int(lost) == 0, key


@pytest.mark.parametrize(("sig", "suffix"), [(signal.SIGINT, ".csv"), (signal.SIGTERM, ".jsonl")])
def test_a_signal_ends_watch_cleanly_with_a_valid_file_and_the_final_table(
    live: LiveGateway, tmp_path: Path, sig: signal.Signals, suffix: str
) -> None:
    out = tmp_path / f"out{suffix}"
    process = subprocess.Popen(
        watch_command(live.port, "hilgw/*/scp/*", "--output", str(out)),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert process.stderr is not None
        assert "client session to" in process.stderr.readline()
        time.sleep(1.5)
        process.send_signal(sig)
        stdout, stderr = process.communicate(timeout=15)
    finally:
        process.kill()
    assert process.returncode == 0, stderr
    power_key = f"{live.root}/scp/power_kw"
    assert stdout.startswith("hilgw watch hilgw/*/scp/*: ")
    assert float(table_rows(stdout)[power_key][2]) == pytest.approx(12000, rel=0.05)
    text = out.read_text()
    assert text.endswith("\n")
    if suffix == ".csv":
        rows = list(csv.reader(io.StringIO(text)))
        assert rows[0] == list(CSV_COLUMNS) and len(rows) > 100
        assert all(len(row) == len(CSV_COLUMNS) for row in rows)
    else:
        records = [json.loads(line) for line in text.splitlines()]
        assert len(records) > 100 and {r["kind"] for r in records} == {"scp", "snapshot"}


def test_once_stops_after_every_matching_channel_was_seen(live: LiveGateway) -> None:
    started_s = time.monotonic()
    done = subprocess.run(
        watch_command(live.port, "hilgw/*/scp/p_$*", "--once"),
        capture_output=True,
        text=True,
        timeout=30,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    assert time.monotonic() - started_s < 8
    rows = table_rows(done.stdout)
    assert len(rows) > 20 and all(int(cells[-1]) >= 1 for cells in rows.values())


def test_no_gateway_is_an_error_with_exit_code_2() -> None:
    done = subprocess.run(
        watch_command(free_port(), "--duration", "1"),
        capture_output=True,
        text=True,
        timeout=30,
        check=False,
    )
    assert done.returncode == 2
    assert "hilgw watch: error: Zenoh session (client, connect" in done.stderr
