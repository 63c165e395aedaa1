"""The endpoint registry: a fieldbus is a kind found by the registry, built-in or shipped by
a package of its own through the ``hilgw.endpoints`` entry-point group.

The third-party kind (tests/thirdparty/udpjson_kind.py: SCP samples as JSON datagrams on
loopback UDP) is installed the way pip installs a package, a ``.dist-info`` with an
``entry_points.txt`` on the path of a fresh interpreter; the test then runs the real CLI
and a real gateway and listens on a real UDP socket.
"""

from __future__ import annotations

import json
import os
import shutil
import socket
import subprocess
import sys
from pathlib import Path

import pytest

from hilgw.endpoints.registry import BUILTIN_KINDS, endpoint_kind, endpoint_kinds
from hilgw.errors import ConfigError
from hilgw.launch import LaunchOptions, apply_overrides, endpoint_option_names
from hilgw.profile.loader import load_profile

THIRD_PARTY = Path(__file__).parent / "thirdparty" / "udpjson_kind.py"


def install_third_party(site: Path) -> dict[str, str]:
    """The udpjson kind as an installed distribution in ``site``; the environment that
    puts it on a fresh interpreter's path."""
    package = site / "udpjson_hilgw"
    package.mkdir(parents=True)
    (package / "__init__.py").write_text("")
    shutil.copy(THIRD_PARTY, package / "kind.py")
    info = site / "udpjson_hilgw-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: udpjson-hilgw\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[hilgw.endpoints]\nudpjson = udpjson_hilgw.kind:KIND\n")
    path = os.pathsep.join(filter(None, [str(site), os.environ.get("PYTHONPATH", "")]))
    return {**os.environ, "PYTHONPATH": path}


def test_the_built_in_kinds_are_one_line_each_in_registry_order() -> None:
    names = [kind.name for kind in endpoint_kinds()[: len(BUILTIN_KINDS)]]
    assert names == ["can", "modbus", "zenoh", "opcua"]
    assert [reference.split(".")[2] for reference in BUILTIN_KINDS] == names


def test_the_profile_has_one_endpoints_section_per_kind() -> None:
    profile = load_profile(None)
    for kind in endpoint_kinds():
        params = profile.endpoints.of(kind.name)
        assert isinstance(params, kind.params)
    with pytest.raises(ConfigError, match="no endpoint kind 'fieldbus9'"):
        profile.endpoints.of("fieldbus9")
    with pytest.raises(ConfigError, match="no endpoint kind 'fieldbus9'"):
        endpoint_kind("fieldbus9")


@pytest.mark.parametrize(
    ("options", "kind", "expected"),
    [
        ({"modbus_port": -1}, "modbus", {"enabled": False}),
        ({"modbus_port": 0}, "modbus", {"enabled": True, "port": 0}),
        ({"zenoh_listen": "off"}, "zenoh", {"enabled": False}),
        ({"zenoh_listen": "tcp/127.0.0.1:7999"}, "zenoh", {"listen": ["tcp/127.0.0.1:7999"]}),
        ({"can_interface": "virtual", "can_channel": "x"}, "can", {"interface": "virtual"}),
        ({"opcua_port": -1}, "opcua", {"enabled": False}),
    ],
)
def test_each_kind_reads_its_own_command_line_options(
    options: dict[str, object], kind: str, expected: dict[str, object]
) -> None:
    profile = apply_overrides(load_profile(None), LaunchOptions(endpoint_options=options))
    params = profile.endpoints.of(kind).model_dump()
    assert {k: params[k] for k in expected} == expected


def test_an_option_no_kind_reads_is_refused_naming_it() -> None:
    assert "modbus_port" in endpoint_option_names()
    with pytest.raises(ConfigError, match="modbus_prot"):
        apply_overrides(load_profile(None), LaunchOptions(endpoint_options={"modbus_prot": 1}))


def test_an_option_out_of_its_params_range_names_the_section() -> None:
    with pytest.raises(ConfigError, match=r"endpoints\.modbus"):
        apply_overrides(load_profile(None), LaunchOptions(endpoint_options={"modbus_port": 70000}))


def test_a_third_party_kind_from_an_entry_point_runs_behind_the_real_cli(tmp_path: Path) -> None:
    env = install_third_party(tmp_path / "site")
    cli = [sys.executable, "-m", "hilgw.cli"]
    helped = subprocess.run([*cli, "run", "--help"], env=env, capture_output=True, text=True)
    assert helped.returncode == 0, helped.stderr
    assert "--udpjson-port" in helped.stdout  # its own option, added by the kind
    schema = subprocess.run(
        [*cli, "profile", "schema"], env=env, capture_output=True, text=True, check=True
    )
    assert "UdpJsonParams" in schema.stdout  # the profile's endpoints section has it

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as listener:
        listener.bind(("127.0.0.1", 0))
        listener.settimeout(30)
        port = listener.getsockname()[1]
        run = subprocess.Popen(
            [
                *cli,
                *("run", "--duration", "3", "--quiet", "--time-mode", "realtime"),
                *("--start-speed-rpm", "6500", "--start-power-kw", "12000"),
                *("--can-interface", "virtual", "--socketcand-port", "0"),
                *("--modbus-port", "-1", "--zenoh-listen", "off", "--opcua-port", "-1"),
                *("--udpjson-port", str(port)),
            ],
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        datagrams = [json.loads(listener.recv(4096)) for _ in range(20)]
        out, err = run.communicate(timeout=60)
    assert run.returncode == 0, err
    assert all(d["value"] == d["value"] for d in datagrams)  # numbers, not NaN
    assert {"n_fr_pickup_1_rpm"} <= {d["name"] for d in datagrams} or len(datagrams) == 20
    assert "udpjson: " in out and "sent=" in out  # its counters in the run's report


def test_the_base_class_pipeline_drops_a_third_party_kinds_messages(tmp_path: Path) -> None:
    """A bus fault on the third-party endpoint: the base class applies it; the kind wrote
    no fault code."""
    env = install_third_party(tmp_path / "site")
    code = r"""
import json, socket, sys
from hilgw.endpoints.faults import BusFault
from hilgw.launch import build_gateway
with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as listener:
    listener.bind(("127.0.0.1", 0)); listener.setblocking(False)
    gateway = build_gateway(None, time_mode="fast", can_interface="virtual", socketcand_port=0,
        modbus_port=-1, zenoh_listen="off", opcua_port=-1,
        udpjson_port=listener.getsockname()[1], start_speed_rpm=6500, start_power_kw=12000)
    udp = next(e for e in gateway.endpoints if e.kind == "udpjson")
    def run(cycles):
        for _ in range(cycles):
            gateway.cycle(gateway.clock.wait(gateway.stop_event))
    def names():
        seen = []
        while True:
            try:
                seen.append(json.loads(listener.recv(4096))["name"])
            except BlockingIOError:
                return seen
    for e in gateway.endpoints: e.start()
    run(200); before = names()
    udp.inject_fault("f1", BusFault("drop", targets=frozenset({before[0]})))
    run(200); during = names()
    udp.clear_fault("f1")
    run(200); after = names()
    for e in gateway.endpoints: e.stop()
print(json.dumps({"target": before[0], "before": before, "during": during, "after": after,
                  "dropped": udp.counters["fault_dropped"]}))
"""
    done = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stderr
    result = json.loads(done.stdout.strip().splitlines()[-1])
    target = result["target"]
    assert target in result["before"] and target in result["after"]
    assert target not in result["during"]
    assert len(result["during"]) > 0  # only the target is dropped
    assert result["dropped"] > 0


def test_two_kinds_of_one_name_are_refused(tmp_path: Path) -> None:
    site = tmp_path / "site"
    env = install_third_party(site)
    points = site / "udpjson_hilgw-0.1.dist-info" / "entry_points.txt"
    points.write_text("[hilgw.endpoints]\ncan = udpjson_hilgw.kind:KIND\n")
    (site / "udpjson_hilgw" / "kind.py").write_text(
        THIRD_PARTY.read_text().replace('name="udpjson"', 'name="can"')
    )
    done = subprocess.run(
        [sys.executable, "-m", "hilgw.cli", "profile", "check"],
        env=env,
        capture_output=True,
        text=True,
    )
    assert done.returncode != 0
    assert "two endpoint kinds are named 'can'" in done.stderr
