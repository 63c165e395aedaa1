"""The command audit log: bounded whatever clients send, and recorded with the run.

Unit tests on :class:`AuditLog` (a flood of refusals from many peers, a controller's
repeats, many sources), the gateway feeding it (accepted and refused commands of a live
Modbus endpoint, operator requests), and ``hilgw run --record`` as a real process with
real clients: pymodbus and mbpoll writing over Modbus TCP, python-can over socketcand;
afterwards ``audit.csv`` holds each accepted command with its source and peer and each
refused one with its reason.
"""

from __future__ import annotations

import csv
import json
import os
import re
import shutil
import signal
import socket
import struct
import subprocess
import sys
import threading
import time
import uuid
from collections import Counter
from pathlib import Path

import can
import cantools
import pytest
from pymodbus.client import ModbusTcpClient

from hilgw.endpoints.audit_entry import CSV_HEADER, AuditEntry
from hilgw.endpoints.base import MAX_REFUSALS_KEPT, CommandUpdate, Endpoint, OperatorRequest
from hilgw.endpoints.can.dbc import dbc_text
from hilgw.endpoints.modbus.endpoint import ModbusEndpoint
from hilgw.errors import CommandRejectedError
from hilgw.launch import build_gateway
from hilgw.profile.artifacts import build_artifacts
from hilgw.profile.schema import Profile
from hilgw.refcontroller.can_link import CanLink
from hilgw.refcontroller.controller import MEASURED
from hilgw.runtime.audit import (
    CAPACITY,
    MAX_REFUSAL_KEYS,
    MAX_SOURCES,
    REFUSAL_BURST,
    REFUSALS_PER_WINDOW,
    AuditLog,
)
from livegateway import Running, free_port, wait_for

DEVICE_ID = 1
MARKER_ID = 0x7F0  # a valid standard CAN ID that is no command frame: refused unknown_id


class Collected:
    """Every entry an AuditLog hands out, counted (a list of 100k entries would be the
    unbounded thing the log exists to avoid)."""

    def __init__(self) -> None:
        self.outcomes: Counter[str] = Counter()
        self.refusals_counted = 0  # refused entries + the suppressed entries' counts
        self.last: AuditEntry | None = None

    def __call__(self, entry: AuditEntry) -> None:
        self.outcomes[entry.outcome] += 1
        if entry.outcome == "refused":
            self.refusals_counted += 1
        elif entry.outcome == "suppressed":
            self.refusals_counted += entry.repeats
        self.last = entry


# -- the log alone --


def test_a_flood_of_refusals_from_many_peers_stays_bounded_and_every_one_is_counted() -> None:
    log = AuditLog()
    seen = Collected()
    log.on_entry = seen
    frames = 100_000
    started = time.perf_counter()
    for k in range(frames):  # 100k frames a second from 20,000 peers, 5 reasons
        t_s = k * 1e-5
        peer = f"10.{k % 200}.{k // 200 % 100}.1:{1024 + k % 20_000}"
        log.refusal(t_s, "modbus", peer, f"reason_{k % 5}", f"frame {k}")
        log.due(t_s)
    per_frame_us = (time.perf_counter() - started) / frames * 1e6
    log.close(1.0)
    assert len(log) <= CAPACITY
    assert len(log._windows) <= MAX_REFUSAL_KEYS
    assert len(log._windows) == 0
    # within the one second: at most the global rate of refused entries
    assert seen.outcomes["refused"] <= REFUSALS_PER_WINDOW * 2
    assert seen.outcomes["suppressed"] <= MAX_REFUSAL_KEYS + 2
    # nothing lost: every refused frame is an entry or inside a suppressed entry's count
    assert seen.refusals_counted == frames
    assert log.refused == frames
    assert log.suppressed == frames - seen.outcomes["refused"]
    assert log.refusal_keys_evicted > 0
    assert per_frame_us < 50.0, f"{per_frame_us:.1f} µs per refused frame"


def test_one_peer_is_rate_limited_per_window_with_a_summary() -> None:
    log = AuditLog()
    for k in range(1000):  # 1000 a second for 3 s
        t_s = k * 0.003
        log.refusal(t_s, "can", "vcan0", "checksum", f"frame {k}")
        log.due(t_s)
    log.close(3.0)
    entries = list(log)
    refused = [e for e in entries if e.outcome == "refused"]
    summaries = [e for e in entries if e.outcome == "suppressed"]
    assert len(refused) == 3 * REFUSAL_BURST  # windows from 0, 1 and 2 s
    assert len(summaries) == 3
    assert sum(e.repeats for e in summaries) + len(refused) == 1000
    assert all(e.reason == "checksum" and e.peer == "vcan0" for e in summaries)
    assert summaries[-1].detail == "the last: frame 999"


def test_a_controllers_repeats_are_counted_into_its_entry() -> None:
    log = AuditLog()
    # a CAN controller: 100 Hz for 60 s, the heartbeat counting, the setpoint held,
    # then one change held for 5 s
    for k in range(6000):
        log.command(k * 0.01, "can", "vcan0", "", {"heartbeat": k % 256, "power_setpoint_kw": 5000})
        log.due(k * 0.01)
    for k in range(6000, 6500):
        log.command(k * 0.01, "can", "vcan0", "", {"heartbeat": k % 256, "power_setpoint_kw": 6000})
        log.due(k * 0.01)
    log.close(65.0)
    entries = list(log)
    accepted = [e for e in entries if e.outcome == "accepted"]
    repeated = [e for e in entries if e.outcome == "repeated"]
    assert [e.commands for e in accepted] == [
        (("power_setpoint_kw", 5000.0),),
        (("power_setpoint_kw", 6000.0),),
    ]
    assert accepted[1].t_s == pytest.approx(60.0)
    # written every 10 s of repeats, at the change and at the end: 6500 frames in all
    assert sum(e.repeats for e in repeated) == 6500 - 2
    assert 6 <= len(repeated) <= 9
    assert len(entries) < 12
    before_change = [e for e in repeated if e.t_s < 60.0]
    assert before_change[-1].t_s == pytest.approx(59.99)
    assert all(e.commands == (("power_setpoint_kw", 5000.0),) for e in before_change)
    assert log.repeats == 6498


def test_two_sources_with_their_own_values_and_partial_updates() -> None:
    log = AuditLog()
    log.command(0.0, "modbus", "127.0.0.1:4000", "", {"speed_setpoint_rpm": 6000.0})
    log.command(0.1, "modbus", "127.0.0.1:4000", "", {"loading_mode": 1.0})  # a new value
    log.command(0.2, "modbus", "127.0.0.1:4000", "", {"speed_setpoint_rpm": 6000.0})  # repeat
    log.command(0.3, "modbus", "127.0.0.1:4001", "", {"speed_setpoint_rpm": 6000.0})  # new peer
    log.command(0.4, "zenoh", "", "controller-a", {"speed_setpoint_rpm": 6000.0})  # identity
    log.close(1.0)
    rows = [(e.outcome, e.source, e.peer, e.identity, e.commands) for e in log]
    assert rows == [
        ("accepted", "modbus", "127.0.0.1:4000", "", (("speed_setpoint_rpm", 6000.0),)),
        ("accepted", "modbus", "127.0.0.1:4000", "", (("loading_mode", 1.0),)),
        ("accepted", "modbus", "127.0.0.1:4001", "", (("speed_setpoint_rpm", 6000.0),)),
        ("accepted", "zenoh", "", "controller-a", (("speed_setpoint_rpm", 6000.0),)),
        (
            "repeated",
            "modbus",
            "127.0.0.1:4000",
            "",
            (("speed_setpoint_rpm", 6000.0), ("loading_mode", 1.0)),
        ),
    ]


def test_the_sources_tracked_are_bounded() -> None:
    log = AuditLog()
    for k in range(10_000):  # every command from a new peer (a client reconnecting)
        log.command(k * 1e-3, "modbus", f"127.0.0.1:{10_000 + k}", "", {"start": 1.0})
        log.command(k * 1e-3, "modbus", f"127.0.0.1:{10_000 + k}", "", {"start": 1.0})
    assert len(log._sources) == MAX_SOURCES
    assert log.sources_evicted == 10_000 - MAX_SOURCES
    assert len(log) <= CAPACITY and log.dropped == log.total - CAPACITY
    # an evicted source's repeat was written when it was dropped
    log.close(10.0)
    assert sum(e.repeats for e in log if e.outcome == "repeated") <= 10_000
    assert log.counts()["repeats"] == 10_000


def test_an_operators_name_is_recorded_as_claimed() -> None:
    log = AuditLog()
    log.operator(1.0, "ivanov", "command", {"power_setpoint_kw": 3000.0}, accepted=True, text="ok")
    log.operator(2.0, "", "trip_reset", {}, accepted=False, text="still tripped", reason="x")
    first, second = list(log)
    assert (first.source, first.identity, first.outcome) == (
        "operator",
        "operator:ivanov (claimed)",
        "accepted",
    )
    assert first.commands == (("power_setpoint_kw", 3000.0),) and first.reason == "command"
    assert (second.identity, second.outcome, second.reason) == (
        "operator:(none) (claimed)",
        "refused",
        "x",
    )


def test_a_row_is_the_csv_header_s_columns() -> None:
    entry = AuditEntry(
        1.5, 1_700_000_000.25, "modbus", "127.0.0.1:5", "", "accepted", (("a", 1.0),)
    )
    row = dict(zip(CSV_HEADER, entry.row(), strict=True))
    assert row["wall_time"] == "2023-11-14T22:13:20.250Z"
    assert row["commands"] == "a=1.0" and row["repeats"] == "0" and row["since_s"] == ""


# -- the endpoint's hand-over --


class _Refusing(Endpoint):
    """An endpoint whose every poll brings the refusals it was given."""

    kind = "test"

    def __init__(self) -> None:
        super().__init__()
        self.items: list[CommandUpdate | CommandRejectedError] = []

    def _start(self) -> None: ...

    def _stop(self) -> None: ...

    def _poll_internal(self, timeout_s: float) -> list[CommandUpdate | CommandRejectedError]:
        items, self.items = self.items, []
        return items

    def _publish_internal(self, t_s: float) -> int:
        return 0


def test_an_endpoint_keeps_a_bounded_list_of_refusals_for_the_gateway() -> None:
    endpoint = _Refusing()
    for _ in range(3):  # nobody takes them: the list stays bounded
        endpoint.items = [CommandRejectedError("bad", f"{k}", "p") for k in range(1000)]
        endpoint.poll()
    refusals, lost = endpoint.take_refusals()
    assert len(refusals) == MAX_REFUSALS_KEPT and lost == 3000 - MAX_REFUSALS_KEPT
    assert endpoint.counters["rejected_bad"] == 3000
    assert endpoint.take_refusals() == ([], 0)


# -- the gateway, live --


def test_the_gateway_audits_modbus_writes_and_refusals_with_their_peer() -> None:
    gateway = build_gateway(
        None,
        controller="external",
        time_mode="realtime",
        can_interface="virtual",
        can_channel=f"audit-{uuid.uuid4().hex}",
        socketcand_port=0,
        modbus_port=0,
        zenoh_listen="off",
        opcua_port=-1,
    )
    modbus = next(e for e in gateway.endpoints if isinstance(e, ModbusEndpoint))
    entry = next(e for e in modbus.register_map.entries if e.channel.name == "speed_setpoint_rpm")
    with Running(gateway):
        client = ModbusTcpClient("127.0.0.1", port=modbus.port)
        assert client.connect()
        peer = f"127.0.0.1:{client.socket.getsockname()[1]}"  # type: ignore[union-attr]
        for value in (6000.0, 6000.0, 9000.0):  # accepted, a repeat, out of range
            client.write_registers(entry.address, _float_words(value), device_id=DEVICE_ID)
        client.close()
        assert wait_for(lambda: gateway.audit.refused >= 1, 5.0)
        request = OperatorRequest("petrov", "command", {"speed_setpoint_rpm": 5000.0})
        assert gateway.run_on_cycle(lambda: gateway.operators.request(request), 5.0)
        assert gateway.run_on_cycle(lambda: gateway.close_audit(), 5.0)
        entries = gateway.run_on_cycle(lambda: None, 5.0) and list(gateway.audit)
        health = gateway.health()
    assert entries
    rows = [(e.source, e.peer, e.outcome, e.commands, e.reason, e.repeats) for e in entries]
    assert ("modbus", peer, "accepted", (("speed_setpoint_rpm", 6000.0),), "", 0) in rows
    assert ("modbus", peer, "refused", (), "illegal_value", 0) in rows
    assert ("modbus", peer, "repeated", (("speed_setpoint_rpm", 6000.0),), "", 1) in rows
    operator = next(e for e in entries if e.source == "operator")
    assert operator.identity == "operator:petrov (claimed)" and operator.outcome == "accepted"
    assert health["audit"]["accepted"] == 3 and health["audit"]["refused"] == 1


def _float_words(value: float) -> list[int]:
    """A float32 as two big-endian registers (the profile's word order)."""
    high, low = struct.unpack(">HH", struct.pack(">f", value))
    return [high, low]


# -- hilgw run, real processes --


class RunProcess:
    """``hilgw run`` in a child process, its stderr read by a thread (so waiting for a
    line never blocks past a deadline)."""

    def __init__(self, command: list[str]) -> None:
        self.process = subprocess.Popen(
            command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
        )
        self.lines: list[str] = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self.process.stderr is not None
        for line in self.process.stderr:
            self.lines.append(line)

    def find(self, pattern: str) -> int:
        """The first match's group 1 (a port) among the lines so far; 0 if none."""
        for line in list(self.lines):
            match = re.search(pattern, line)
            if match:
                return int(match[1])
        return 0

    def stderr(self) -> str:
        self._reader.join(30)
        return "".join(self.lines)

    def finish(self) -> str:
        """SIGINT (a clean stop); its stderr after a clean exit."""
        self.process.send_signal(signal.SIGINT)
        self.process.wait(60)
        err = self.stderr()
        assert self.process.returncode == 0, err
        return err

    def kill(self) -> None:
        self.process.kill()
        self.process.wait(30)
        self.stderr()


def _start_run(record: Path) -> tuple[RunProcess, dict[str, int]]:
    """``hilgw run --record`` with an external controller, Modbus and socketcand on free
    loopback ports; returns once both servers are up."""
    channel = f"audit-run-{os.getpid()}-{uuid.uuid4().hex[:8]}"
    socketcand = free_port()
    run = RunProcess(
        [
            *(sys.executable, "-m", "hilgw.cli", "run", "--controller", "external"),
            *("--time-mode", "realtime", "--record", str(record), "--quiet"),
            *("--status-json", str(record.parent / "status.json")),
            *("--can-interface", "virtual", "--can-channel", channel),
            *("--socketcand-port", str(socketcand), "--modbus-port", "0"),
            *("--zenoh-listen", "off", "--opcua-port", "-1", "--duration", "120"),
        ]
    )
    patterns = {
        "modbus": r"Modbus TCP server on 127\.0\.0\.1:(\d+)",
        "socketcand": r"socketcand server on 127\.0\.0\.1:(\d+)",
    }
    up = wait_for(
        lambda: all(run.find(p) for p in patterns.values()) or run.process.poll() is not None,
        60.0,
        0.05,
    )
    ports = {name: run.find(pattern) for name, pattern in patterns.items()}
    if not (up and all(ports.values())):
        run.kill()
        pytest.fail(f"hilgw run did not start its servers: {ports}\n{run.stderr()}")
    assert ports["socketcand"] == socketcand
    return run, ports


def _audit_rows(record: Path) -> list[dict[str, str]]:
    with (record / "audit.csv").open(encoding="utf-8", newline="") as f:
        reader = csv.DictReader(f)
        assert tuple(reader.fieldnames or ()) == CSV_HEADER
        return list(reader)


def _modbus_writes(port: int) -> str:
    """An accepted write (6000 rpm) and an out-of-range one (9000 rpm: exception 03) by
    pymodbus; returns the client's address as the server saw it."""
    profile_map = build_artifacts(_profile()).views["modbus"]
    entry = next(e for e in profile_map.entries if e.channel.name == "speed_setpoint_rpm")
    client = ModbusTcpClient("127.0.0.1", port=port)
    assert client.connect()
    peer = f"127.0.0.1:{client.socket.getsockname()[1]}"  # type: ignore[union-attr]
    accepted = client.write_registers(entry.address, _float_words(6000.0), device_id=DEVICE_ID)
    refused = client.write_registers(entry.address, _float_words(9000.0), device_id=DEVICE_ID)
    client.close()
    assert not accepted.isError(), accepted
    assert refused.isError() and refused.exception_code == 3, refused
    return peer


def _profile() -> Profile:
    from hilgw.profile.loader import DEFAULT_PROFILE, load_profile, resolve

    return load_profile(str(resolve(None, "device_profiles", DEFAULT_PROFILE)))


def _socketcand_frames(port: int) -> str:
    """A valid command frame (heartbeat and power setpoint, counter and CRC by the DBC)
    and one with an ID no command has, by python-can's socketcand client; returns the
    client's address."""
    db = cantools.database.load_string(dbc_text(build_artifacts(_profile()).can), "dbc")
    with can.Bus(interface="socketcand", host="127.0.0.1", port=port, channel="can0") as bus:
        sock: socket.socket = bus._SocketCanDaemonBus__socket  # type: ignore[attr-defined]
        peer = f"127.0.0.1:{sock.getsockname()[1]}"
        link = CanLink(db, bus, MEASURED)
        link.send({"heartbeat": 1.0, "power_setpoint_kw": 4321.0})
        bus.send(can.Message(arbitration_id=MARKER_ID, data=b"\x01\x02", is_extended_id=False))
        time.sleep(0.5)  # python-can sends from its own socket: let the frames go out
    return peer


def _mbpoll_write(port: int, value: float) -> subprocess.CompletedProcess[str]:
    mbpoll = shutil.which("mbpoll")
    if mbpoll is None:
        pytest.fail(
            "mbpoll is not installed (Debian package mbpoll): the third-party test needs it"
        )
    entry = next(
        e
        for e in build_artifacts(_profile()).views["modbus"].entries
        if e.channel.name == "speed_setpoint_rpm"
    )
    return subprocess.run(
        [
            *(mbpoll, "-m", "tcp", "-a", str(DEVICE_ID), "-0", "-1", "-o", "2"),
            *("-t", "4:float", "-B", "-r", str(entry.address), "-p", str(port)),
            *("127.0.0.1", f"{value:g}"),
        ],
        capture_output=True,
        text=True,
        timeout=15,
        check=False,
    )


def test_hilgw_run_records_every_accepted_and_refused_command_with_its_source(
    tmp_path: Path,
) -> None:
    record = tmp_path / "rec"
    run, ports = _start_run(record)
    try:
        modbus_peer = _modbus_writes(ports["modbus"])
        written = _mbpoll_write(ports["modbus"], 7000.0)
        assert written.returncode == 0, written.stdout + written.stderr
        can_peer = _socketcand_frames(ports["socketcand"])
        time.sleep(0.5)  # polled by the cycle
    except BaseException:
        run.kill()
        raise
    err = run.finish()
    rows = _audit_rows(record)
    modbus = [r for r in rows if r["source"] == "modbus"]
    mine = [r for r in modbus if r["peer"] == modbus_peer]
    assert [(r["outcome"], r["commands"], r["reason"]) for r in mine] == [
        ("accepted", "speed_setpoint_rpm=6000.0", ""),
        ("refused", "", "illegal_value"),
    ], rows
    assert "8000" in mine[1]["detail"]  # the range the value broke
    mbpoll_rows = [r for r in modbus if r["peer"] != modbus_peer]
    assert [(r["outcome"], r["commands"]) for r in mbpoll_rows] == [
        ("accepted", "speed_setpoint_rpm=7000.0")
    ]
    assert re.fullmatch(r"127\.0\.0\.1:\d+", mbpoll_rows[0]["peer"])
    # the CAN endpoint took the frame the socketcand relay put on the bus; the relay
    # refused the other (the refusal's source is the endpoint that refused it)
    can_rows = [r for r in rows if r["source"] in ("can", "socketcand")]
    assert any(
        (r["source"], r["peer"], r["outcome"]) == ("can", can_peer, "accepted")
        and "power_setpoint_kw=4321.0" in r["commands"].split()
        for r in can_rows
    ), can_rows
    refused = [r for r in can_rows if r["outcome"] == "refused"]
    assert [(r["source"], r["peer"], r["reason"]) for r in refused] == [
        ("socketcand", can_peer, "unknown_id")
    ], can_rows
    assert "0x7F0" in refused[0]["detail"]
    assert all(
        re.fullmatch(r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d\.\d{3}Z", r["wall_time"]) for r in rows
    )
    assert re.search(r"audit: \d+ entries \(\d+ accepted, 2 refused commands", err), err
    manifest = (record / "recording.json").read_text(encoding="utf-8")
    assert '"audit": "audit.csv"' in manifest
    counts = json.loads((tmp_path / "status.json").read_text(encoding="utf-8"))["audit"]
    assert counts["refused"] == 2 and counts["accepted"] >= 3 and counts["dropped"] == 0


def test_a_killed_run_keeps_its_audit_up_to_the_last_second(tmp_path: Path) -> None:
    record = tmp_path / "rec"
    run, ports = _start_run(record)
    try:
        modbus_peer = _modbus_writes(ports["modbus"])
        time.sleep(2.5)  # polled and written (the recorder hands over about once a second)
    finally:
        run.kill()
    rows = _audit_rows(record)
    assert [(r["peer"], r["outcome"]) for r in rows if r["source"] == "modbus"] == [
        (modbus_peer, "accepted"),
        (modbus_peer, "refused"),
    ]


def test_zenoh_answers_the_audit_logs_newest_entries_in_a_bounded_reply() -> None:
    from hilgw.endpoints.zenoh.endpoint import AUDIT_IN_ANSWER
    from test_zenoh import make_gateway, open_session, query, query_until_answered, zenoh_of

    gateway = make_gateway()
    endpoint = zenoh_of(gateway)
    with Running(gateway):
        session = open_session("peer", list(endpoint.params.listen))
        try:
            assert query_until_answered(session, f"{endpoint.root}/meta/audit") == b"[]"
            session.put(f"{endpoint.root}/cmd/power_setpoint_kw", "4500")
            session.put(f"{endpoint.root}/cmd/no_such_command", "1")
            assert wait_for(lambda: gateway.audit.refused >= 1, 5.0)
            first = json.loads(query(session, f"{endpoint.root}/meta/audit")[0][1])

            def flood() -> None:  # more than an answer holds, from many peers
                for k in range(3 * AUDIT_IN_ANSWER):
                    gateway.audit.command(1.0, "modbus", f"127.0.0.1:{k}", "", {"start": 1.0})

            assert gateway.run_on_cycle(flood, 5.0)
            second = json.loads(query(session, f"{endpoint.root}/meta/audit")[0][1])
        finally:
            session.close()
    assert [(e["source"], e["outcome"], e["commands"], e["reason"]) for e in first] == [
        ("zenoh", "accepted", {"power_setpoint_kw": 4500.0}, ""),
        ("zenoh", "refused", {}, "unknown_command"),
    ]
    assert "no_such_command" in first[1]["detail"]
    assert len(second) == AUDIT_IN_ANSWER
    assert second[-1]["peer"] == f"127.0.0.1:{3 * AUDIT_IN_ANSWER - 1}"  # the newest
