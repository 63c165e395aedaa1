"""Modbus and socketcand beyond loopback: who may connect, and what a profile must say.

What must hold: a profile binding either listener to an address that is not loopback
without naming ``allowed_clients`` is refused at validation, naming the file, line and
field (``hilgw profile check`` and ``hilgw run`` as real processes, exit 2); ``hilgw
profile check`` warns (exit 0) about every listener the network reaches without
authentication and every allow-list open to any address; a running gateway bound to a
second, non-loopback address (a veth pair into a network namespace the test makes)
serves a client from an allowed address and closes one from another at accept, counted
by reason and logged once per address.
"""

from __future__ import annotations

import ipaddress
import logging
import os
import shutil
import socket
import subprocess
import sys
import uuid
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
import yaml

from hilgw.endpoints.can.endpoint import CanEndpoint
from hilgw.endpoints.can.socketcand import MAX_LOGGED_ADDRESSES, SocketcandServer
from hilgw.endpoints.modbus.endpoint import ModbusEndpoint
from hilgw.launch import build_gateway
from hilgw.profile.artifacts import build_artifacts
from hilgw.profile.loader import load_profile
from hilgw.profile.problems import ProfileError
from livegateway import Running, free_port, wait_for

BENCH = "gpu12-hydrobrake"
FIELDS = {
    "modbus": "endpoints.modbus.host",
    "socketcand": "endpoints.can.socketcand.host",
}


def _section(which: str, settings: dict[str, Any]) -> dict[str, Any]:
    """The ``endpoints`` mapping that gives ``which`` listener these settings."""
    if which == "modbus":
        return {"modbus": settings}
    return {"can": {"socketcand": settings}}


def _profile(tmp_path: Path, endpoints: dict[str, Any], name: str = "hall.yaml") -> Path:
    """The default bench with these endpoint settings, as a profile file."""
    path = tmp_path / name
    text = yaml.safe_dump({"extends": BENCH, "endpoints": endpoints}, sort_keys=False)
    path.write_text(text, "utf-8")
    return path


def _host_lines(path: Path) -> list[int]:
    """The 1-based lines of the file's ``host:`` keys, in order."""
    lines = path.read_text("utf-8").splitlines()
    return [k for k, line in enumerate(lines, 1) if line.strip().startswith("host:")]


def _hilgw(*arguments: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "hilgw.cli", *arguments],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )


# -- the bind policy at validation --


@pytest.mark.parametrize("which", ["modbus", "socketcand"])
@pytest.mark.parametrize("host", ["0.0.0.0", "::", "10.231.0.1", "bench.hall.example"])
def test_a_non_loopback_bind_without_an_allow_list_is_refused_naming_the_field(
    tmp_path: Path, which: str, host: str
) -> None:
    path = _profile(tmp_path, _section(which, {"host": host}))
    with pytest.raises(ProfileError) as caught:
        load_profile(path)
    (problem,) = caught.value.located
    assert problem.field == FIELDS[which]
    assert problem.source == str(path)
    assert problem.line == _host_lines(path)[0]
    assert host in problem.message and "allowed_clients" in problem.message


@pytest.mark.parametrize(
    "settings",
    [
        {"host": "127.0.0.1"},
        {"host": "127.0.0.5"},
        {"host": "::1"},
        {"host": "localhost"},
        {"host": "0.0.0.0", "allowed_clients": ["10.231.0.0/24"]},
        {"host": "10.231.0.1", "allowed_clients": ["10.231.0.2"]},
        {"host": "::", "allowed_clients": []},  # named: nobody may connect
    ],
)
@pytest.mark.parametrize("which", ["modbus", "socketcand"])
def test_loopback_or_a_named_allow_list_is_accepted(
    tmp_path: Path, which: str, settings: dict[str, Any]
) -> None:
    profile = load_profile(_profile(tmp_path, _section(which, settings)))
    params = profile.endpoints.modbus if which == "modbus" else profile.endpoints.can.socketcand
    assert params.host == settings["host"]


def test_hilgw_run_refuses_to_start_naming_the_file_and_the_fields(tmp_path: Path) -> None:
    endpoints = {"modbus": {"host": "0.0.0.0"}, "can": {"socketcand": {"host": "::"}}}
    path = _profile(tmp_path, endpoints)
    modbus_line, socketcand_line = _host_lines(path)
    for command in (["run", str(path), "--duration", "1", "--quiet"], ["profile", "check"]):
        done = _hilgw(*command, *([str(path)] if command[0] == "profile" else []))
        assert done.returncode == 2, done.stderr
        assert "Traceback" not in done.stderr
        assert (
            f"{path}:{modbus_line}: endpoints.modbus.host: the Modbus server binds to 0.0.0.0"
            in done.stderr
        )
        assert (
            f"{path}:{socketcand_line}: endpoints.can.socketcand.host: "
            "the socketcand server binds to ::"
        ) in done.stderr


# -- profile check's warnings --


def _warnings(done: subprocess.CompletedProcess[str]) -> list[str]:
    return [line for line in done.stderr.splitlines() if line.startswith("warning: ")]


def test_profile_check_warns_about_listeners_open_to_the_network_and_exits_0(
    tmp_path: Path,
) -> None:
    endpoints = {
        "modbus": {"host": "0.0.0.0", "allowed_clients": ["10.231.0.0/24", "0.0.0.0/0"]},
        "can": {"socketcand": {"host": "10.231.0.1", "allowed_clients": ["10.231.0.2"]}},
    }
    path = _profile(tmp_path, endpoints)
    done = _hilgw("profile", "check", str(path))
    assert done.returncode == 0, done.stderr
    assert f"{path}: OK" in done.stdout
    warnings = _warnings(done)
    assert len(warnings) == 3, done.stderr
    by_field = {line.split(": ")[2]: line for line in warnings}
    assert "no authentication" in by_field["endpoints.modbus.host"]
    assert "0.0.0.0/0" in by_field["endpoints.modbus.allowed_clients"]
    assert "without TLS" in by_field["endpoints.can.socketcand.host"]
    assert by_field["endpoints.modbus.host"].startswith(f"warning: {path}:{_host_lines(path)[0]}: ")


def test_socketcand_behind_tls_with_client_certificates_is_no_warning_but_any_address_is(
    tmp_path: Path,
) -> None:
    tls: dict[str, Any] = {
        "certificate": "bench.pem",
        "private_key": "bench-key.pem",
        "ca": "ca.pem",
        "senders": ["controller-b1"],
    }
    settings = {"host": "0.0.0.0", "allowed_clients": ["::/0", "10.0.0.0/8"], "tls": tls}

    def check() -> list[str]:
        done = _hilgw("profile", "check", str(_profile(tmp_path, _section("socketcand", settings))))
        assert done.returncode == 0, done.stderr
        return _warnings(done)

    (warning,) = check()
    assert ": endpoints.can.socketcand.allowed_clients: " in warning and "::/0" in warning
    del tls["senders"]  # every certificate of the CA may send
    fields = {line.split(": ")[2]: line for line in check()}
    assert "observers'" in fields["endpoints.can.socketcand.tls"]
    tls["require_client_certificate"] = False
    fields = {line.split(": ")[2]: line for line in check()}
    assert "no client certificates" in fields["endpoints.can.socketcand.tls"]
    assert sorted(fields) == [
        "endpoints.can.socketcand.allowed_clients",
        "endpoints.can.socketcand.tls",
    ]


def test_the_bundled_profile_has_no_exposure_warning() -> None:
    done = _hilgw("profile", "check", BENCH)
    assert done.returncode == 0, done.stderr
    assert _warnings(done) == []


# -- a second address: a veth pair into a network namespace --


@dataclass(frozen=True)
class HallNet:
    """A namespace reached over a veth pair: the host's address on it, and two
    addresses of the namespace (one to allow, one not)."""

    namespace: str
    host: str
    allowed: str
    other: str


def _ip(*arguments: str) -> None:
    subprocess.run(["ip", *arguments], check=True, capture_output=True, timeout=10)


@pytest.fixture(scope="module")
def hall_net() -> Iterator[HallNet]:
    assert shutil.which("ip") is not None, "the network namespace tests need iproute2"
    tag = os.getpid() % 100_000
    subnet = f"10.231.{20 + os.getpid() % 200}"
    namespace, outside, inside = f"hilgw-bind-{tag}", f"hgw{tag}h", f"hgw{tag}n"
    net = HallNet(namespace, f"{subnet}.1", f"{subnet}.2", f"{subnet}.3")
    try:
        _ip("netns", "add", namespace)
        _ip("link", "add", outside, "type", "veth", "peer", "name", inside)
        _ip("link", "set", inside, "netns", namespace)
        _ip("addr", "add", f"{net.host}/24", "dev", outside)
        _ip("link", "set", outside, "up")
        for address in (net.allowed, net.other):
            _ip("-n", namespace, "addr", "add", f"{address}/24", "dev", inside)
        _ip("-n", namespace, "link", "set", inside, "up")
        _ip("-n", namespace, "link", "set", "lo", "up")
        yield net
    finally:
        subprocess.run(["ip", "link", "del", outside], capture_output=True, timeout=10)
        subprocess.run(["ip", "netns", "del", namespace], capture_output=True, timeout=10)


#: a client in the namespace: connects from a source address, (Modbus) sends a read,
#: prints "served" with what it got, "closed" when the server closed it, or "timeout"
CLIENT = """
import socket, sys
source, host, port, mode = sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4]
sock = socket.socket()
sock.settimeout(5.0)
sock.bind((source, 0))
sock.connect((host, port))
if mode == "modbus":
    sock.sendall(bytes.fromhex("000100000006010300000001"))
got = b""
try:
    while True:
        chunk = sock.recv(256)
        if not chunk:
            print("closed", got.hex())
            break
        got += chunk
        if (mode == "modbus" and len(got) >= 9) or (mode != "modbus" and b"< hi >" in got):
            print("served", got.hex())
            break
except TimeoutError:
    print("timeout", got.hex())
except OSError as exc:
    print("closed", type(exc).__name__)
"""


def _from_namespace(net: HallNet, source: str, port: int, mode: str) -> str:
    done = subprocess.run(
        [
            *("ip", "netns", "exec", net.namespace, sys.executable, "-c", CLIENT),
            *(source, net.host, str(port), mode),
        ],
        capture_output=True,
        text=True,
        timeout=30,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    return done.stdout.split()[0]


def _port_on(host: str) -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        probe.bind((host, 0))
        port: int = probe.getsockname()[1]
    return port


def _gateway(profile: Path | None, **options: Any) -> Running:
    """A realtime gateway (not started) on a virtual bus, waiting for an external
    controller, Zenoh and OPC UA off."""
    gateway = build_gateway(
        None if profile is None else str(profile),
        controller="external",
        time_mode="realtime",
        can_interface="virtual",
        can_channel=f"hilgw-bind-{uuid.uuid4().hex}",
        zenoh_listen="off",
        opcua_port=-1,
        **options,
    )
    return Running(gateway)


def test_socketcand_on_a_hall_address_serves_the_allowed_client_only(
    hall_net: HallNet, tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    settings = {"host": hall_net.host, "allowed_clients": [hall_net.allowed]}
    profile = _profile(tmp_path, _section("socketcand", settings))
    port = _port_on(hall_net.host)
    caplog.set_level(logging.WARNING, logger="hilgw.endpoints.can.socketcand")
    with _gateway(profile, socketcand_port=port, modbus_port=-1) as running:
        server = next(e for e in running.gateway.endpoints if isinstance(e, SocketcandServer))
        assert (server.host, server.port) == (hall_net.host, port)
        assert _from_namespace(hall_net, hall_net.allowed, port, "socketcand") == "served"
        for _ in range(2):
            assert _from_namespace(hall_net, hall_net.other, port, "socketcand") == "closed"
        assert wait_for(lambda: server.counters["refused_address"] == 2, 2.0)
        assert server.counters["refused"] == 2
        assert server.counters["clients"] == 1  # the refused ones never became clients
    refusals = [r for r in caplog.records if "refused a connection" in r.getMessage()]
    assert len(refusals) == 1  # once per address per minute
    assert hall_net.other in refusals[0].getMessage()


def test_modbus_on_a_hall_address_serves_the_allowed_client_only(
    hall_net: HallNet, tmp_path: Path
) -> None:
    settings = {"host": hall_net.host, "allowed_clients": [f"{hall_net.allowed}/32"]}
    profile = _profile(tmp_path, _section("modbus", settings))
    with _gateway(profile, modbus_port=0, socketcand_port=0) as running:
        modbus = next(e for e in running.gateway.endpoints if isinstance(e, ModbusEndpoint))
        assert _from_namespace(hall_net, hall_net.allowed, modbus.port, "modbus") == "served"
        assert _from_namespace(hall_net, hall_net.other, modbus.port, "modbus") == "closed"
        assert wait_for(lambda: modbus.counters["rejected_refused_address"] == 1, 3.0)
        assert modbus.server_stats()["refused_connections"] == 1
        assert modbus.server_stats()["connections"] == 1


def test_an_allowed_loopback_address_is_served_and_another_refused() -> None:
    """The allow-list on loopback alone (127.0.0.0/8 has many source addresses)."""
    running = _gateway(None, socketcand_port=free_port(), modbus_port=-1)
    server = next(e for e in running.gateway.endpoints if isinstance(e, SocketcandServer))
    server.allowed_clients = [ipaddress.ip_network("127.0.0.2/32")]
    with running:
        for source, expected in (("127.0.0.2", b"< hi >"), ("127.0.0.1", b"")):
            with socket.socket() as sock:
                sock.settimeout(5.0)
                sock.bind((source, 0))
                sock.connect(("127.0.0.1", server.port))
                assert sock.recv(256) == expected
        assert wait_for(lambda: server.counters["refused_address"] == 1, 2.0)


def test_refusals_are_logged_once_a_minute_per_address_for_a_bounded_number_of_addresses(
    caplog: pytest.LogCaptureFixture,
) -> None:
    """A sweep from many addresses (or one address hammering) costs a bounded memory
    and a bounded log; every refusal is still counted."""
    profile = load_profile()
    layout = build_artifacts(profile).can
    size = 1 + max(s.channel.index for f in layout.frames for s in f.signals)
    endpoint = CanEndpoint(layout, [0.0] * size, interface="virtual", channel="unused")
    server = SocketcandServer(endpoint)  # not started: its refusals are fed by hand
    caplog.set_level(logging.WARNING, logger="hilgw.endpoints.can.socketcand")
    sweep = [f"10.232.{k // 250}.{k % 250 + 1}" for k in range(MAX_LOGGED_ADDRESSES + 44)]
    for host in sweep + sweep[:10]:
        server._refused("refused_address", host, "not in allowed_clients")
    assert server.counters["refused_address"] == len(sweep) + 10
    assert server.counters["refused"] == len(sweep) + 10
    logged = [r for r in caplog.records if "refused a connection" in r.getMessage()]
    assert len(logged) == MAX_LOGGED_ADDRESSES  # the first ones, once each
    assert len(server._refusals_logged) == MAX_LOGGED_ADDRESSES
    assert server.counters["refusals_not_logged"] == 44
