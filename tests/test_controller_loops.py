"""The reference controller closes the loop over Modbus (alone and beside CAN) and Zenoh.

The controller runs in its own process and knows the bench only from the exported
register map (and the DBC when CAN carries a loop), as a third party's would.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import cantools
import yaml

from hilgw.endpoints.base import Endpoint
from hilgw.endpoints.can.dbc import dbc_text
from hilgw.endpoints.modbus.register_map import register_map_csv
from hilgw.launch import build_gateway
from hilgw.profile.artifacts import build_artifacts
from hilgw.profile.loader import load_profile, resolve, resolve_profile
from livegateway import Running, free_port

GOVERNOR = ("governor_mode", "a_diz_deg", "n_t_setpoint_rpm", "power_setpoint_kw")
LOADING = ("loading_mode", "speed_setpoint_rpm", "torque_setpoint_knm", "load_power_setpoint_kw")


def _controller(*args: str, duration_s: float) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "hilgw.cli", "controller", *args, "--duration", str(duration_s)],
        capture_output=True,
        text=True,
        timeout=duration_s + 120,
        check=False,
    )


def test_controller_over_modbus_holds_nominal_after_a_mode_change() -> None:
    # steady in mode 10,500 (6,200 rpm, 10.3 MW), then the controller commands nominal
    gateway = build_gateway(
        None,
        controller="external",
        time_mode="realtime",
        can_interface="virtual",
        can_channel=f"mbloop-{os.getpid()}",
        socketcand_port=0,
        modbus_port=0,
        zenoh_listen="off",
        start_speed_rpm=6200,
        start_power_kw=10343,
        opcua_port=-1,
    )
    running = Running(gateway, start_timeout_s=60.0).start()
    modbus = next(e for e in gateway.endpoints if e.kind == "modbus")
    try:
        done = _controller(
            "--transport",
            "modbus",
            "--modbus-port",
            str(modbus.port),
            "--schedule",
            "0:mode-10500,2:nominal",
            duration_s=30,
        )
        status = gateway.status()
    finally:
        running.stop()
    assert done.returncode == 0, done.stderr
    assert 6400.0 < status.n_fr_rpm < 6600.0  # 6,500 ± 100 rpm
    assert 15.5 < status.torque_knm < 22.5  # Table 2's nominal band
    assert modbus.counters["accepted"] > 2500  # one atomic write per 10 ms period
    assert modbus.counters["rejected"] == 0
    assert gateway.commands.values["loading_mode"] == 1.0  # speed mode, from the controller


def _split_profile(tmp_path: Path) -> Path:
    """The default bench with the governor on CAN only and the dynamometer on Modbus only."""
    data = resolve_profile(resolve(None, "device_profiles", "gpu12-hydrobrake")).data
    for command in data["acquisition"]["commands"]:
        if command["name"] in GOVERNOR:
            command["fieldbuses"] = ["can"]
        elif command["name"] in LOADING:
            command["fieldbuses"] = ["modbus"]
    path = tmp_path / "split.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    return path


def _accepted(*endpoints: Endpoint) -> int:
    return sum(e.counters["accepted"] for e in endpoints)


def test_one_loop_on_can_the_other_on_modbus(tmp_path: Path) -> None:
    path = _split_profile(tmp_path)
    artifacts = build_artifacts(load_profile(path))
    db = cantools.database.load_string(dbc_text(artifacts.can), "dbc")
    can_signals = {s.name for m in db.messages for s in m.signals}
    modbus_names = {e.channel.name for e in artifacts.modbus.entries}
    assert set(GOVERNOR) <= can_signals and not set(GOVERNOR) & modbus_names
    assert set(LOADING) <= modbus_names and not set(LOADING) & can_signals
    assert "heartbeat" in can_signals and "heartbeat" in modbus_names
    assert "a_diz_deg" not in register_map_csv(artifacts.modbus)  # the published map too

    port = 29536 + (os.getpid() % 1000) + 7
    gateway = build_gateway(
        str(path),
        controller="external",
        time_mode="realtime",
        can_interface="virtual",
        can_channel=f"split-{os.getpid()}",
        socketcand_port=port,
        modbus_port=0,
        zenoh_listen="off",
        start_speed_rpm=6500,
        start_power_kw=12000,
        opcua_port=-1,
    )
    running = Running(gateway, start_timeout_s=60.0).start()
    can_server = next(e for e in gateway.endpoints if e.kind == "socketcand")
    modbus = next(e for e in gateway.endpoints if e.kind == "modbus")
    samples = []  # (n_FR, commands the gateway had accepted when it was read)
    try:
        controller = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "hilgw.cli",
                "controller",
                str(path),
                "--transport",
                "can,modbus",
                "--port",
                str(port),
                "--modbus-port",
                str(modbus.port),
                "--schedule",
                "0:nominal",
                "--duration",
                "10",
            ],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        while controller.poll() is None:
            time.sleep(0.25)
            n_fr = gateway.status().n_fr_rpm
            samples.append((n_fr, _accepted(can_server, modbus)))
        _, err = controller.communicate(timeout=30)
    finally:
        running.stop()
    assert controller.returncode == 0, err
    # the loop's samples: those a command followed. After its last period the controller's
    # process still has to exit (tearing down python-can's imports, asammdf and pandas
    # among them, took 0.3 s on an idle machine and up to 1.2 s beside the gateway on a
    # 2-vCPU guest), its heartbeat silent: past the 0.5-s timeout the watchdog trips the
    # bench as it should (fuel off), and a sample then read the run-down, not the loop.
    last = _accepted(can_server, modbus)
    speeds = [n_fr for n_fr, accepted in samples if accepted < last]
    assert min(speeds[len(speeds) // 2 :]) > 6400.0 and max(speeds) < 6600.0
    assert can_server.counters["accepted"] > 500  # the governor's frames
    assert modbus.counters["accepted"] > 500  # the dynamometer's writes
    assert can_server.counters["rejected"] == 0 and modbus.counters["rejected"] == 0
    assert gateway.commands.values["loading_mode"] == 1.0
    assert gateway.commands.values["governor_mode"] == 1.0


def test_controller_over_zenoh_holds_nominal() -> None:
    """A Zenoh-native controller in another process: the keys from meta/channels only."""
    port = free_port()
    gateway = build_gateway(
        None,
        controller="external",
        time_mode="realtime",
        can_interface="virtual",
        can_channel=f"zloop-{os.getpid()}",
        socketcand_port=0,
        modbus_port=-1,
        zenoh_listen=f"tcp/127.0.0.1:{port}",
        start_speed_rpm=6500,
        start_power_kw=12000,
        opcua_port=-1,
    )
    running = Running(gateway, start_timeout_s=60.0).start()
    zenoh_endpoint = next(e for e in gateway.endpoints if e.kind == "zenoh")
    try:
        done = _controller(
            "--transport",
            "zenoh",
            "--zenoh-connect",
            f"tcp/127.0.0.1:{port}",
            "--schedule",
            "0:nominal",
            duration_s=8,
        )
        status = gateway.status()
    finally:
        running.stop()
    assert done.returncode == 0, done.stderr
    assert 6400.0 < status.n_fr_rpm < 6600.0
    assert 15.5 < status.torque_knm < 22.5
    assert zenoh_endpoint.counters["accepted"] > 500  # one JSON object per 10 ms period
    assert zenoh_endpoint.counters["rejected"] == 0
    assert gateway.commands.values["loading_mode"] == 1.0
    assert not gateway.commands.watchdog.fired
