"""Every bundled bench is a bench a controller can close the loop on.

For each profile in ``device_profiles/`` (the bases are not benches): ``profile check`` is
clean, the DBC, the Modbus register map and the Zenoh key document carry every channel and
command the profile puts on that fieldbus, and the reference controller, in its own
process and knowing the bench only from those exports, holds the nominal mode over CAN
(socketcand), Modbus and Zenoh in turn on one live gateway. The Table-2 program per
profile is in ``tests/test_program.py``.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import cantools
import pytest

from hilgw.endpoints.base import Endpoint
from hilgw.endpoints.can.dbc import dbc_text
from hilgw.endpoints.can.layout import CanLayout
from hilgw.endpoints.modbus.register_map import RegisterMap
from hilgw.endpoints.zenoh.key_doc import key_doc_json
from hilgw.launch import build_gateway
from hilgw.profile.artifacts import build_artifacts
from hilgw.profile.loader import bundled_dir, load_profile
from hilgw.runtime.gateway import Gateway
from livegateway import Running, free_port, wait_for

BUNDLED = sorted(p.stem for p in bundled_dir("device_profiles").glob("*.yaml"))
#: each transport's controller runs this long (bench seconds, real time) ...
CONTROLLER_S = 9.0
#: ... and the bench is sampled this long while it drives (from its first frames)
SAMPLE_S = 5.0


def test_the_bundled_benches_include_every_loading_scheme_of_the_paper() -> None:
    kinds = {
        load_profile(name).loading_device.kind  # type: ignore[union-attr]
        for name in BUNDLED
        if load_profile(name).loading_device is not None
    }
    assert len(kinds) >= 6, sorted(kinds)  # Figs. 1-6 of §2


@pytest.mark.parametrize("name", BUNDLED)
def test_profile_check_is_clean(name: str) -> None:
    done = subprocess.run(
        [sys.executable, "-m", "hilgw.cli", "profile", "check", name],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    assert "problem" not in done.stdout.lower() and done.stderr == ""


@pytest.mark.parametrize("name", BUNDLED)
def test_every_fieldbus_carries_the_profiles_channels_and_commands(name: str) -> None:
    profile = load_profile(name)
    artifacts = build_artifacts(profile)
    assert artifacts.problems == []
    registry = artifacts.registry
    db = cantools.database.load_string(dbc_text(artifacts.view("can", CanLayout)), "dbc")
    can_signals = {s.name for m in db.messages for s in m.signals}
    modbus_rows = {e.channel.name for e in artifacts.view("modbus", RegisterMap).entries}
    zenoh_keys = json.loads(key_doc_json(profile, artifacts))
    zenoh_text = json.dumps(zenoh_keys)
    commands = [c.name for c in registry.group("command")]
    assert len(commands) >= 12
    for group in ("scp", "discrete", "command"):
        for spec in registry.group(group):
            buses = spec.params.fieldbuses
            if "can" in buses:
                assert spec.name in can_signals, (group, spec.name)
            if "modbus" in buses:
                assert spec.name in modbus_rows, (group, spec.name)
            if "zenoh" in buses:
                assert f'"{spec.name}"' in zenoh_text, (group, spec.name)


# -- the reference controller over each fieldbus ----------------------------------


@dataclass
class Held:
    """What a transport's controller held while it ran alone."""

    transport: str
    n_fr_rpm: list[float]
    torque_knm: list[float]
    power_kw: list[float]
    accepted: int
    rejected: int


def _endpoint(gateway: Gateway, kind: str) -> Endpoint:
    return next(e for e in gateway.endpoints if e.kind == kind)


def _controller(name: str, transport: list[str], duration_s: float) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [
            sys.executable,
            "-m",
            "hilgw.cli",
            "controller",
            name,
            *transport,
            "--schedule",
            "0:nominal",
            "--duration",
            str(duration_s),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _holding(tmp_path: Path, name: str) -> Path:
    """The bundled bench ``name`` with the watchdog's reaction ``hold``: the controllers take
    turns, and the second between one's end and the next one's first frame is no fault."""
    path = tmp_path / f"{name}-hold.yaml"
    path.write_text(f"extends: {name}\nruntime:\n  watchdog_reaction: hold\n", "utf-8")
    return path


@pytest.mark.parametrize("name", BUNDLED)
def test_the_reference_controller_holds_nominal_over_can_modbus_and_zenoh(
    tmp_path: Path, name: str
) -> None:
    zenoh_port, socketcand_port = free_port(), free_port()
    gateway = build_gateway(
        str(_holding(tmp_path, name)),
        controller="external",
        time_mode="realtime",
        can_interface="virtual",
        can_channel=f"every-{name}-{os.getpid()}",
        socketcand_port=socketcand_port,
        modbus_port=0,
        zenoh_listen=f"tcp/127.0.0.1:{zenoh_port}",
        start_speed_rpm=6500,
        start_power_kw=12000,
        opcua_port=-1,
    )
    running = Running(gateway, start_timeout_s=90.0).start()
    links = {
        "socketcand": ["--transport", "can", "--port", str(socketcand_port)],
        "modbus": [
            "--transport",
            "modbus",
            "--modbus-port",
            str(_endpoint(gateway, "modbus").port),
        ],
        "zenoh": ["--transport", "zenoh", "--zenoh-connect", f"tcp/127.0.0.1:{zenoh_port}"],
    }
    held: list[Held] = []
    finished: list[tuple[str, int, str]] = []
    try:
        for kind, link in links.items():
            endpoint = _endpoint(gateway, kind)
            before = endpoint.counters["accepted"], endpoint.counters["rejected"]
            controller = _controller(name, link, CONTROLLER_S)
            try:
                # it drives once its frames arrive (its start-up: imports, connect, exports)
                driving = wait_for(
                    lambda e=endpoint, b=before[0]: e.counters["accepted"] - b > 50, timeout_s=60.0
                )
                samples = []
                deadline = time.monotonic() + SAMPLE_S
                while driving and time.monotonic() < deadline and controller.poll() is None:
                    samples.append(gateway.status())
                    time.sleep(0.25)
                _, err = controller.communicate(timeout=120)
            finally:
                if controller.poll() is None:
                    controller.kill()
            finished.append((kind, controller.returncode, err))
            held.append(
                Held(
                    kind,
                    [s.n_fr_rpm for s in samples],
                    [s.torque_knm for s in samples],
                    [s.power_kw for s in samples],
                    endpoint.counters["accepted"] - before[0],
                    endpoint.counters["rejected"] - before[1],
                )
            )
        tripped = gateway.status().protection_tripped
    finally:
        running.stop()
    assert [(kind, rc) for kind, rc, _ in finished] == [(k, 0) for k in links], finished
    assert not tripped
    for h in held:
        assert len(h.n_fr_rpm) >= 10, h  # it drove alone long enough to be sampled
        assert all(6400.0 < n < 6600.0 for n in h.n_fr_rpm), (h.transport, h.n_fr_rpm)
        assert all(11_500.0 < p < 12_500.0 for p in h.power_kw), (h.transport, h.power_kw)
        assert all(15.5 < m < 22.5 for m in h.torque_knm), (h.transport, h.torque_knm)
        assert h.accepted > 300 and h.rejected == 0, h
