"""The OPC UA endpoint: the address space builder alone, then independent clients (asyncua's
Client and its command-line tools, in other processes) against one live gateway.

The module's gateway runs in real time, steady at 6,500 rpm, with an external controller
(so an accepted write shows in the command state) and the OPC UA server on a free
loopback port; every wait is bounded.
"""

from __future__ import annotations

import argparse
import asyncio
import math
import os
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from dataclasses import asdict
from pathlib import Path
from typing import Any

import pytest
from asyncua import Client, ua

from hilgw.channels.faults import OpenCircuit, Saturation
from hilgw.channels.status import (
    STATUS_FAULT_HIGH,
    STATUS_FAULT_LOW,
    STATUS_OK,
    STATUS_SATURATED,
    STATUS_STALE,
)
from hilgw.endpoints.opcua import quality
from hilgw.endpoints.opcua.endpoint import OpcUaEndpoint
from hilgw.endpoints.opcua.kind import KIND
from hilgw.endpoints.opcua.params import OpcUaParams
from hilgw.endpoints.opcua.server import is_loopback, may_write
from hilgw.endpoints.opcua.space import STATUS_FIELDS, build_address_space, unit_id
from hilgw.endpoints.registry import EndpointContext, GatewayServices
from hilgw.errors import EndpointError
from hilgw.launch import build_gateway
from hilgw.runtime.gateway import Gateway
from livegateway import Running, wait_for

TOOL_TIMEOUT_S = 30.0
PUBLISHING_INTERVAL_MS = 100.0


def _gateway(opcua_port: int = -1) -> Gateway:
    """The module's kind of gateway: CAN on a virtual bus and OPC UA (``opcua_port``: 0
    any free port, -1 none) only."""
    return build_gateway(
        None,
        opcua_port=opcua_port,
        controller="external",
        time_mode="realtime",
        can_interface="virtual",
        can_channel=f"opcua-{os.getpid()}",
        socketcand_port=0,
        modbus_port=-1,
        zenoh_listen="off",
        start_speed_rpm=6500,
        start_power_kw=12000,
    )


def _endpoint(gateway: Gateway, params: OpcUaParams | None = None) -> OpcUaEndpoint:
    """The OPC UA endpoint of ``gateway``, made by the kind's factory from the context
    ``hilgw.launch`` gives it."""
    params = params or OpcUaParams(port=0)
    profile = gateway.profile
    context = EndpointContext(
        bench_id=profile.bench.id,
        bench_name=profile.bench.name,
        params=params,
        artifact=KIND.build_artifact(gateway.artifacts.registry, params, profile.bench.id),
        registry=gateway.artifacts.registry,
        image=gateway.acquisition.scp.image,
        acquisition=gateway.acquisition,
        cycle_s=profile.runtime.cycle_s,
        services=GatewayServices(
            status_record=lambda: asdict(gateway.status()),
            health=gateway.health_snapshot,
            operators=gateway.operators,
        ),
    )
    (endpoint,) = KIND.build(context)
    assert isinstance(endpoint, OpcUaEndpoint)
    return endpoint


class Live:
    """The running gateway (built by ``hilgw.launch`` from the profile, the OPC UA
    endpoint on a free port), that endpoint and what reached its command state."""

    def __init__(self) -> None:
        self.gateway = _gateway(opcua_port=0)  # the profile's endpoints.opcua, any port
        endpoint = next(e for e in self.gateway.endpoints if e.kind == "opcua")
        assert isinstance(endpoint, OpcUaEndpoint)
        self.endpoint = endpoint
        self.received: list[dict[str, float]] = []
        receive = self.gateway.commands.receive

        def recording(values: dict[str, float], t_s: float) -> None:
            self.received.append(dict(values))
            receive(values, t_s)

        self.gateway.commands.receive = recording  # type: ignore[method-assign]
        self.running = Running(self.gateway, start_timeout_s=60.0)
        self.space = self.endpoint.space

    @property
    def url(self) -> str:
        return self.endpoint.url

    def index(self, name: str) -> int:
        return self.gateway.acquisition.scp.image.names.index(name)


@pytest.fixture(scope="module")
def live() -> Iterator[Live]:
    live = Live()
    live.running.start()
    try:
        yield live
    finally:
        live.running.stop()


def run(coro: Any) -> Any:
    return asyncio.run(asyncio.wait_for(coro, 50.0))


# -- the address space alone --


def test_address_space_has_every_channel_with_units_and_range() -> None:
    gateway = _gateway()
    registry = gateway.artifacts.registry
    space = build_address_space(registry, OpcUaParams(), "gpu12", 256)
    assert space.problems == []
    assert space.namespace_uri == "urn:hilgw:gpu12"
    scp = {v.browse_name: v for v in space.of("scp")}
    for k, spec in enumerate(registry.group("scp", "discrete")):
        if spec.group == "scp":
            variable = scp[spec.name]
            assert variable.node_id == f"ns=2;s=scp.{spec.name}"
            assert (variable.data_type, variable.unit) == ("Double", spec.unit)
            assert (variable.low, variable.high, variable.index) == (spec.low, spec.high, k)
    assert {v.browse_name for v in space.of("discrete")} == {
        s.name for s in registry.group("discrete")
    }
    assert all(v.data_type == "Boolean" for v in space.of("discrete"))
    rcp = space.of("rcp")
    assert len(rcp) == len(registry.group("rcp")) and all(v.array_length == 256 for v in rcp)
    commands = space.of("command")
    assert space.commands == tuple(s.name for s in registry.group("command"))
    assert all(v.writable for v in commands) and not any(v.writable for v in space.of("scp"))
    assert [v.browse_name for v in space.of("status")] == [f for f, _, _ in STATUS_FIELDS]
    node_ids = [v.node_id for v in space.variables]
    assert len(node_ids) == len(set(node_ids))


@pytest.mark.parametrize(
    ("update", "problem_field"),
    [
        ({"namespace_uri": "not-a-uri"}, "endpoints.opcua.namespace_uri"),
        (
            {
                "security": {
                    "policies": ["Basic256Sha256_SignAndEncrypt"],
                    "certificate": "/nonexistent/cert.der",
                    "private_key": "/nonexistent/key.pem",
                }
            },
            "endpoints.opcua.security.certificate",
        ),
    ],
)
def test_address_space_problems(update: dict[str, Any], problem_field: str) -> None:
    registry = _gateway().artifacts.registry
    space = build_address_space(registry, OpcUaParams.model_validate(update), "b")
    assert problem_field in [field for field, _ in space.problems]


@pytest.mark.parametrize(
    "security",
    [
        {"policies": ["Basic256Sha256_SignAndEncrypt"]},  # no certificate
        {"users": [{"username": "op", "password": "x"}]},  # passwords without encryption
        {"policies": ["none", "none"]},
    ],
)
def test_params_refuse_insecure_or_incomplete_security(security: dict[str, Any]) -> None:
    with pytest.raises(ValueError):
        OpcUaParams.model_validate({"security": security})


def test_status_codes_are_asyncuas() -> None:
    for name in (
        "BadSensorFailure",
        "BadWaitingForInitialData",
        "UncertainLastUsableValue",
        "UncertainEngineeringUnitsExceeded",
        "BadOutOfRange",
        "BadUserAccessDenied",
        "BadTypeMismatch",
        "BadResourceUnavailable",
    ):
        snake = "".join("_" + c if c.isupper() else c.upper() for c in name).lstrip("_")
        assert getattr(quality, snake) == getattr(ua.StatusCodes, name), name


@pytest.mark.parametrize(
    ("bits", "sampled", "code"),
    [
        (STATUS_OK, True, quality.GOOD),
        (STATUS_FAULT_LOW, True, quality.BAD_SENSOR_FAILURE),
        (STATUS_FAULT_HIGH | STATUS_SATURATED, True, quality.BAD_SENSOR_FAILURE),
        (STATUS_SATURATED, True, quality.UNCERTAIN_ENGINEERING_UNITS_EXCEEDED),
        (STATUS_STALE, True, quality.UNCERTAIN_LAST_USABLE_VALUE),
        (STATUS_STALE, False, quality.BAD_WAITING_FOR_INITIAL_DATA),
    ],
)
def test_status_code_of_status_bits(bits: int, sampled: bool, code: int) -> None:
    assert quality.status_code(bits, sampled) == code


def test_unit_ids_are_unece_codes() -> None:
    assert unit_id("rpm") == (ord("R") << 16) | (ord("P") << 8) | ord("M")
    assert unit_id("°C") == (ord("C") << 16) | (ord("E") << 8) | ord("L")
    assert unit_id("furlongs") == -1


@pytest.mark.parametrize(
    ("host", "loopback"),
    [("127.0.0.1", True), ("127.8.0.2", True), ("::1", True), ("10.0.0.7", False), ("x", False)],
)
def test_only_loopback_peers_count_as_local(host: str, loopback: bool) -> None:
    assert is_loopback(host) is loopback


@pytest.mark.parametrize(
    ("user", "host", "remote", "allowed"),
    [
        (None, "127.0.0.1", False, True),
        (None, "10.0.0.7", False, False),
        (None, "10.0.0.7", True, True),
        ("operator", "10.0.0.7", False, True),
    ],
)
def test_who_may_write(user: str | None, host: str, remote: bool, allowed: bool) -> None:
    assert may_write(user, host, remote) is allowed


@pytest.mark.parametrize(
    ("argv", "params"),
    [([], {}), (["--opcua-port", "0"], {"port": 0}), (["--opcua-port", "-1"], {"enabled": False})],
)
def test_opcua_port_option(argv: list[str], params: dict[str, Any]) -> None:
    parser = argparse.ArgumentParser()
    assert KIND.add_options is not None and KIND.overrides is not None
    KIND.add_options(parser)
    assert dict(KIND.overrides(parser.parse_args(argv)).params) == params
    with pytest.raises(SystemExit):
        parser.parse_args(["--opcua-port", "-2"])


def test_kind_modules_do_not_import_asyncua() -> None:
    code = (
        "import sys, hilgw.endpoints.opcua.kind, hilgw.endpoints.opcua.endpoint; "
        "sys.exit('asyncua' in sys.modules)"
    )
    assert subprocess.run([sys.executable, "-c", code], check=False).returncode == 0


# -- a live gateway --


def test_browse_finds_every_channel_with_units_and_range(live: Live) -> None:
    async def browse() -> tuple[set[tuple[str, str]], dict[str, tuple[str, float, float]]]:
        async with Client(live.url) as client:
            objects = client.nodes.objects
            bench = await objects.get_child([f"2:{live.gateway.profile.bench.id}"])
            folders = {(await f.read_browse_name()).Name: f for f in await bench.get_children()}
            assert set(folders) == {"SCP", "Discrete", "RCP", "Commands", "Status"}
            found: set[tuple[str, str]] = set()
            units: dict[str, tuple[str, float, float]] = {}
            for name, folder in folders.items():
                for node in await folder.get_children():
                    found.add((name, (await node.read_browse_name()).Name))
            for variable in live.space.of("scp"):
                node = client.get_node(variable.node_id)
                eu = await (await node.get_child(["0:EngineeringUnits"])).read_value()
                eu_range = await (await node.get_child(["0:EURange"])).read_value()
                units[variable.browse_name] = (eu.DisplayName.Text, eu_range.Low, eu_range.High)
            return found, units

    found, units = run(browse())
    registry = live.gateway.artifacts.registry
    for spec in registry.group("scp"):
        assert ("SCP", spec.name) in found
        assert units[spec.name] == (spec.unit, spec.low, spec.high)
    for spec in registry.group("discrete"):
        assert ("Discrete", spec.name) in found
    for spec in registry.group("rcp"):
        assert ("RCP", spec.name) in found
    for spec in registry.group("command"):
        assert ("Commands", spec.name) in found
    assert ("Commands", "TripReset") in found


def test_values_match_the_process_image(live: Live) -> None:
    """A channel not sampled between two looks at the image (before the read and after
    it) reads exactly the image's value; the status record's bench time is current."""
    image = live.gateway.acquisition.scp.image
    variables = sorted(live.space.of("scp") + live.space.of("discrete"), key=lambda v: v.index)

    async def read() -> tuple[list[float], list[float], list[float], list[ua.DataValue], Any]:
        async with Client(live.url) as client:
            nodes = [client.get_node(v.node_id) for v in variables]
            values, times = list(image.values), list(image.sample_time_s)
            await asyncio.sleep(0.05)  # the server refreshes every 10 ms
            read = list(await client.read_attributes(nodes, ua.AttributeIds.Value))
            after = list(image.sample_time_s)
            bench_time = await client.get_node("ns=2;s=status.bench_time_s").read_value()
            return values, times, after, read, bench_time

    values, times, after, read_values, bench_time_s = run(read())
    steady = [k for k in range(len(image)) if times[k] == after[k]]
    assert len(steady) >= 10  # the 2 Hz channels, most of them (33 in the default profile)
    for k in steady:
        variable, value, expected = variables[k], read_values[k].Value.Value, values[k]
        if variable.data_type == "Boolean":
            assert value == (expected >= 0.5), variable.browse_name
        elif math.isnan(expected):
            assert math.isnan(value), variable.browse_name
        else:
            assert value == expected, variable.browse_name
    assert abs(bench_time_s - live.gateway.clock.bench_time_s) < 2.0


async def _read_value(url: str, node_id: str) -> Any:
    async with Client(url) as client:
        return await client.get_node(node_id).read_value()


def test_subscription_at_10_hz_sees_every_change(live: Live) -> None:
    """Every SCP and discrete channel (204 in the default profile) and the status
    variables at a publishing interval of 100 ms. A thread watching the process image
    (every 2 ms) notes each channel's changes of value with their sample's bench time;
    the notifications' source timestamps (epoch + bench time) say which sample each one
    is. Inside a window of bench time well within the subscription, every change of a
    channel up to 20 Hz arrives; of the faster ones, at least one per publishing
    interval (the server writes their newest sample per refresh)."""
    variables = live.space.of("scp") + live.space.of("discrete") + live.space.of("status")
    assert len(variables) >= 200
    image = live.gateway.acquisition.scp.image
    rates = {spec.name: spec.rate_hz for spec in live.gateway.artifacts.registry}
    observed_s = 6.0
    seen: dict[str, list[float]] = {v.identifier: [] for v in variables}
    changes: list[list[float]] = [[] for _ in range(len(image))]
    done = threading.Event()

    def watch() -> None:
        last = list(image.values)
        while not done.is_set():
            now, times = list(image.values), list(image.sample_time_s)
            for k, (a, b) in enumerate(zip(last, now, strict=True)):
                if a != b and not (a != a and b != b):
                    changes[k].append(times[k])
            last = now
            time.sleep(0.002)

    class Handler:
        def datachange_notification(self, node: Any, value: Any, data: Any) -> None:
            stamp = data.monitored_item.Value.SourceTimestamp
            seen[node.nodeid.Identifier].append(stamp.timestamp())

    async def subscribe() -> tuple[float, float]:
        async with Client(live.url) as client:
            subscription = await client.create_subscription(PUBLISHING_INTERVAL_MS, Handler())
            nodes = [client.get_node(v.node_id) for v in variables]
            await subscription.subscribe_data_change(nodes, queuesize=50, sampling_interval=0)
            await asyncio.sleep(0.5)
            start_s = live.gateway.clock.bench_time_s
            await asyncio.sleep(observed_s)
            end_s = live.gateway.clock.bench_time_s
            await asyncio.sleep(1.0)  # the last notifications of the window
            await subscription.delete()
            return start_s + 0.5, end_s - 1.0

    watcher = threading.Thread(target=watch, daemon=True)
    watcher.start()
    try:
        low_s, high_s = run(subscribe())
    finally:
        done.set()
        watcher.join(5.0)
    block = live.endpoint.block
    assert block is not None
    epoch_s = float(block.epoch[0])
    window_s = high_s - low_s
    assert window_s > 3.0

    def inside(times: list[float], offset_s: float = 0.0) -> int:
        return sum(1 for t in times if low_s <= t - offset_s < high_s)

    checked = 0
    for variable in live.space.of("scp") + live.space.of("discrete"):
        rate = rates[variable.browse_name]
        changed = inside(changes[variable.index])
        got = inside(seen[variable.identifier], epoch_s)
        if rate <= 20.0:
            assert got >= changed - 1, (variable.browse_name, rate, changed, got)
            checked += changed > 0
        elif changed > window_s * 20:
            assert got >= 0.8 * window_s * 1000.0 / PUBLISHING_INTERVAL_MS, variable.browse_name
    assert checked > 100
    # the status record: made at 10 Hz, served as the server's refreshes find it new
    assert len(seen["status.cycle"]) >= observed_s * 5
    assert live.endpoint.stats()["server_samples_lost"] == 0


def test_rcp_channels_are_arrays_of_the_latest_block(live: Live) -> None:
    acquisition = live.gateway.acquisition
    variable = live.space.of("rcp")[0]

    async def read() -> ua.DataValue:
        async with Client(live.url) as client:
            return await client.get_node(variable.node_id).read_data_value()

    value = run(read())
    samples = value.Value.Value
    assert value.Value.VariantType == ua.VariantType.Float
    assert len(samples) == acquisition.block_samples > 0
    assert any(sample != 0.0 for sample in samples)  # a vibration signal, not the zeros
    assert acquisition.blocks_completed > 0 and value.SourceTimestamp is not None


def test_write_in_range_reaches_the_bench(live: Live) -> None:
    spec = live.gateway.artifacts.registry["speed_setpoint_rpm"]
    value = round((spec.low + spec.high) / 2.0, 1)

    async def write() -> None:
        async with Client(live.url) as client:
            await client.get_node("ns=2;s=command.speed_setpoint_rpm").write_value(
                ua.DataValue(ua.Variant(value, ua.VariantType.Double))
            )

    run(write())
    assert wait_for(lambda: live.gateway.commands.values["speed_setpoint_rpm"] == value, 5.0)
    assert run(_read_value(live.url, "ns=2;s=command.speed_setpoint_rpm")) == value


@pytest.mark.parametrize("excess", [1.0, 1000.0, math.inf])
def test_write_out_of_range_answers_bad_out_of_range(live: Live, excess: float) -> None:
    spec = live.gateway.artifacts.registry["speed_setpoint_rpm"]
    before = live.gateway.commands.values["speed_setpoint_rpm"]
    rejected = live.endpoint.stats()["server_rejected_out_of_range"]

    async def write() -> None:
        async with Client(live.url) as client:
            node = client.get_node("ns=2;s=command.speed_setpoint_rpm")
            await node.write_value(
                ua.DataValue(ua.Variant(spec.high + excess, ua.VariantType.Double))
            )

    with pytest.raises(ua.uaerrors.BadOutOfRange):
        run(write())
    assert live.endpoint.stats()["server_rejected_out_of_range"] == rejected + 1
    assert wait_for(lambda: live.endpoint.counters["rejected_out_of_range"] >= rejected + 1, 2.0)
    time.sleep(0.1)
    assert live.gateway.commands.values["speed_setpoint_rpm"] == before


def test_measurements_are_read_only(live: Live) -> None:
    node_id = live.space.of("scp")[0].node_id

    async def write() -> None:
        async with Client(live.url) as client:
            await client.get_node(node_id).write_value(
                ua.DataValue(ua.Variant(1.0, ua.VariantType.Double))
            )

    with pytest.raises(ua.uaerrors.BadUserAccessDenied):
        run(write())


def test_trip_reset_method_pulses_the_command_for_a_cycle(live: Live) -> None:
    live.received.clear()

    async def call() -> None:
        async with Client(live.url) as client:
            folder = client.get_node("ns=2;s=command")
            await folder.call_method("2:TripReset")

    run(call())
    assert wait_for(lambda: {"trip_reset": 0.0} in live.received, 5.0)
    pulses = [r["trip_reset"] for r in live.received if "trip_reset" in r]
    assert pulses == [1.0, 0.0]
    assert live.endpoint.stats()["server_trip_resets"] >= 1


@pytest.mark.parametrize(
    ("fault", "code"),
    [
        (lambda: OpenCircuit(), quality.BAD_SENSOR_FAILURE),
        (lambda: Saturation(high=True), quality.UNCERTAIN_ENGINEERING_UNITS_EXCEEDED),
    ],
    ids=["open_circuit", "saturation"],
)
def test_channel_fault_shows_in_the_status_code(live: Live, fault: Any, code: int) -> None:
    name = "p_fuel_kpa" if "p_fuel_kpa" in live.gateway.artifacts.registry else None
    if name is None:
        name = next(
            s.name for s in live.gateway.artifacts.registry.group("scp") if s.rate_hz >= 10.0
        )
    scp = live.gateway.acquisition.scp
    fault_id = f"opcua-{code:x}"
    assert live.gateway.run_on_cycle(lambda: scp.inject(name, fault_id, fault()), 5.0)
    node_id = f"ns=2;s=scp.{name}"

    async def status() -> int:
        async with Client(live.url) as client:
            value = await client.get_node(node_id).read_data_value(raise_on_bad_status=False)
            return int(value.StatusCode.value) if value.StatusCode is not None else 0

    try:
        assert wait_for(lambda: run(status()) == code, 10.0, step_s=0.2)
    finally:
        assert live.gateway.run_on_cycle(lambda: scp.clear(fault_id), 5.0)
    assert wait_for(lambda: run(status()) == quality.GOOD, 10.0, step_s=0.2)


def _tool(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        list(args), capture_output=True, text=True, timeout=TOOL_TIMEOUT_S, check=False
    )


def test_command_line_tools_browse_read_and_write(live: Live) -> None:
    url = live.url
    listing = _tool("uals", "-u", url, "-n", "ns=2;s=scp", "-l")
    assert listing.returncode == 0, listing.stderr
    for variable in live.space.of("scp")[:20]:
        assert variable.browse_name in listing.stdout
    name = live.space.of("scp")[0].browse_name
    read = _tool("uaread", "-u", url, "-n", f"ns=2;s=scp.{name}")
    assert read.returncode == 0, read.stderr
    float(read.stdout.strip())  # a number
    wrote = _tool(
        "uawrite", "-u", url, "-n", "ns=2;s=command.n_t_setpoint_rpm", "-t", "double", "7000"
    )
    assert wrote.returncode == 0, wrote.stderr
    assert wait_for(lambda: live.gateway.commands.values["n_t_setpoint_rpm"] == 7000.0, 5.0)
    refused = _tool(
        "uawrite", "-u", url, "-n", "ns=2;s=command.n_t_setpoint_rpm", "-t", "double", "1e9"
    )
    assert "BadOutOfRange" in refused.stdout + refused.stderr
    assert live.gateway.commands.values["n_t_setpoint_rpm"] == 7000.0
    called = _tool("uacall", "-u", url, "-n", "ns=2;s=command", "-m", "2:TripReset")
    assert called.returncode == 0, called.stderr


def test_uasubscribe_prints_data_changes(live: Live) -> None:
    process = subprocess.Popen(
        ["uasubscribe", "-u", live.url, "-n", "ns=2;s=status.cycle"],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    lines: list[str] = []

    def read() -> None:
        stdout = process.stdout
        if stdout is not None:
            lines.extend(iter(stdout.readline, ""))

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    try:  # a 500 ms publishing interval: a change of the cycle count each time
        started = wait_for(lambda: "Type Ctr-C to exit\n" in lines, TOOL_TIMEOUT_S)
        printed = wait_for(lambda: len(lines) >= 6, 10.0)
    finally:
        process.terminate()
        process.wait(10.0)
        reader.join(5.0)
    assert started and printed, lines
    assert all("DataChange" in line or "Ctr-C" in line for line in lines), lines


def test_port_in_use_raises_endpoint_error() -> None:
    gateway = _gateway()
    with socket.socket() as holder:
        holder.bind(("127.0.0.1", 0))
        holder.listen()
        port = holder.getsockname()[1]
        endpoint = _endpoint(gateway, OpcUaParams(port=port))
        with pytest.raises(EndpointError, match=f"127.0.0.1:{port}"):
            endpoint.start()
    assert endpoint.process is None and endpoint.block is None and not endpoint.running


def test_controller_over_opcua_holds_nominal(live: Live) -> None:
    """The reference controller in another process, node ids from browsing only."""
    accepted = live.endpoint.counters["accepted"]
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "hilgw.cli",
            "controller",
            "--transport",
            "opcua",
            "--opcua-url",
            live.url,
            "--schedule",
            "0:nominal",
            "--period",
            "0.02",
            "--duration",
            "10",
        ],
        capture_output=True,
        text=True,
        timeout=60.0,
        check=False,
    )
    status = live.gateway.status()
    assert done.returncode == 0, done.stderr
    assert 6400.0 < status.n_fr_rpm < 6600.0
    assert 15.5 < status.torque_knm < 22.5
    assert live.endpoint.counters["accepted"] - accepted > 200  # one Write per 20 ms
    assert live.gateway.commands.values["loading_mode"] == 1.0
    assert not live.gateway.commands.watchdog.fired


async def _certificate(directory: Path, name: str, uri: str, server: bool) -> tuple[Path, Path]:
    from asyncua.crypto.cert_gen import setup_self_signed_certificate
    from cryptography.x509.oid import ExtendedKeyUsageOID

    key, cert = directory / f"{name}-key.pem", directory / f"{name}-cert.der"
    use = [ExtendedKeyUsageOID.SERVER_AUTH if server else ExtendedKeyUsageOID.CLIENT_AUTH]
    await setup_self_signed_certificate(key, cert, uri, "localhost", use, {"commonName": name})
    return cert, key


def test_signed_and_encrypted_with_a_user_login(tmp_path: Path) -> None:
    """Basic256Sha256 SignAndEncrypt only: the listed user logs in and writes, a wrong
    password is refused, and an unencrypted client finds no endpoint to use."""
    from asyncua.crypto.security_policies import SecurityPolicyBasic256Sha256

    gateway = _gateway()
    server_cert, server_key = run(
        _certificate(tmp_path, "server", f"urn:hilgw:server:{gateway.profile.bench.id}", True)
    )
    client_uri = "urn:hilgw:test-client"
    client_cert, client_key = run(_certificate(tmp_path, "client", client_uri, False))
    params = OpcUaParams.model_validate(
        {
            "port": 0,
            "security": {
                "policies": ["Basic256Sha256_SignAndEncrypt"],
                "certificate": str(server_cert),
                "private_key": str(server_key),
                "users": [{"username": "operator", "password": "s3cret"}],
            },
        }
    )
    gateway.endpoints.clear()
    endpoint = _endpoint(gateway, params)
    gateway.endpoints.append(endpoint)

    async def session(password: str | None) -> float:
        client = Client(endpoint.url)
        if password is not None:
            client.application_uri = client_uri
            await client.set_security(
                SecurityPolicyBasic256Sha256,
                str(client_cert),
                str(client_key),
                mode=ua.MessageSecurityMode.SignAndEncrypt,
            )
            client.set_user("operator")
            client.set_password(password)
        async with client:
            node = client.get_node("ns=2;s=command.speed_setpoint_rpm")
            await node.write_value(ua.DataValue(ua.Variant(4321.0, ua.VariantType.Double)))
            return float(await node.read_value())

    with Running(gateway, start_timeout_s=60.0):
        assert run(session("s3cret")) == 4321.0
        assert wait_for(lambda: gateway.commands.values["speed_setpoint_rpm"] == 4321.0, 5.0)
        with pytest.raises(ua.UaError):
            run(session("wrong"))
        with pytest.raises((ua.UaError, OSError, asyncio.TimeoutError)):
            run(session(None))
    assert endpoint.stats()["server_writes_queued"] == 1
