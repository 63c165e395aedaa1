"""Recording (``--record DIR``): continuous from start to stop, readable after a SIGKILL,
complete after a clean stop, offline too, and rotated into parts without gaps."""

from __future__ import annotations

import csv
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import can
import cantools
import numpy as np
import pytest
from nptdms import TdmsFile  # type: ignore[import-untyped]

from hilgw.endpoints.can.dbc import dbc_text
from hilgw.errors import ConfigError
from hilgw.profile.artifacts import build_artifacts
from hilgw.profile.loader import load_profile
from hilgw.recording.endpoint import recorder_for
from hilgw.recording.params import RecordParams
from hilgw.runtime.gateway import Gateway
from hilgw.runtime.launch import build_gateway

CLI = [sys.executable, "-m", "hilgw.cli"]
QUIET_BUSES = [
    *("--socketcand-port", "0", "--modbus-port", "-1", "--zenoh-listen", "off"),
    *("--can-interface", "virtual"),
]
GROUPS = {"SCP", "SCP_status", "RCP", "RCP_blocks", "commands", "events"}
RCP_RATE_HZ = 25600.0


def _gateway(name: str, record_dir: Path | None = None, **kwargs: float) -> Gateway:
    return build_gateway(
        None,
        time_mode="fast",
        can_interface="virtual",
        can_channel=f"{name}-{os.getpid()}",
        socketcand_port=0,
        modbus_port=-1,
        zenoh_listen="off",
        record_dir=record_dir,
        **kwargs,  # type: ignore[arg-type]
    )


def _csv_rows(path: Path) -> list[list[str]]:
    with path.open(newline="", encoding="utf-8") as f:
        rows = list(csv.reader(f))
    assert rows and all(len(row) == len(rows[0]) for row in rows), path
    return rows


def _check_rcp(tdms: TdmsFile) -> None:
    """Every RCP waveform holds exactly the samples of the blocks recorded, on one grid."""
    sequence = tdms["RCP_blocks"]["sequence"][:]
    starts = tdms["RCP_blocks"]["start_s"][:]
    assert len(sequence) > 0
    assert np.all(np.diff(sequence) == 1)  # no block missing
    for channel in tdms["RCP"].channels():
        assert channel.properties["wf_increment"] == pytest.approx(1.0 / RCP_RATE_HZ)
        block = channel.properties["wf_samples"]
        assert len(channel) == len(sequence) * block
        assert channel.properties["wf_start_offset"] == pytest.approx(starts[0])
        assert channel.properties["unit"]
    assert np.allclose(np.diff(starts), block / RCP_RATE_HZ)


def test_sigkill_leaves_every_file_readable_up_to_the_last_second(tmp_path: Path) -> None:
    record = tmp_path / "rec"
    channel = f"kill-{os.getpid()}"
    process = subprocess.Popen(
        [
            *(*CLI, "run", "--record", str(record), "--time-mode", "realtime"),
            *("--duration", "60", *QUIET_BUSES, "--can-channel", channel, "--quiet"),
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        deadline = time.monotonic() + 60
        while not (record / "run.tdms").exists() and time.monotonic() < deadline:
            time.sleep(0.1)
        time.sleep(3.2)
        killed_at = time.time()
        process.send_signal(signal.SIGKILL)
        process.wait(timeout=10)
    finally:
        if process.poll() is None:
            process.kill()
    tdms = TdmsFile.read(record / "run.tdms")
    assert {group.name for group in tdms.groups()} == GROUPS
    start_epoch_s = tdms.properties["start_epoch_s"]
    last_s = tdms["SCP"]["time_s"][-1]
    ran_s = killed_at - start_epoch_s
    assert ran_s - 1.6 <= last_s <= ran_s + 0.1  # at most about the last second is missing
    assert tdms["SCP"]["n_fr_pickup_1_rpm"].properties["unit"] == "rpm"
    assert len(tdms["SCP"]["n_fr_pickup_1_rpm"]) == len(tdms["SCP"]["time_s"])
    assert tdms["RCP"].channels()[0].properties["unit"] == "g"
    rows = _csv_rows(record / "scp.csv")
    assert rows[0][0] == "time_s" and float(rows[-1][0]) >= last_s - 1.5
    _csv_rows(record / "events.csv")
    _csv_rows(record / "commands.csv")
    frames = list(can.LogReader(record / "can.log"))
    assert frames and frames[-1].timestamp - start_epoch_s >= ran_s - 1.6
    db = cantools.database.load_string(dbc_text(build_artifacts(load_profile(None)).can))
    known = {message.frame_id for message in db.messages}
    decoded = [db.decode_message(f.arbitration_id, f.data) for f in frames[-200:]]
    assert all(f.arbitration_id in known for f in frames[-200:]) and decoded[-1]


def test_clean_stop_closes_complete_files(tmp_path: Path) -> None:
    gateway = _gateway("clean", tmp_path)
    gateway.run(2.0)
    tdms = TdmsFile.read(tmp_path / "run.tdms")
    assert {group.name for group in tdms.groups()} == GROUPS
    times = tdms["SCP"]["time_s"][:]
    # the first cycle runs at one period; a row every cycle (there are 1 kHz channels)
    assert times[0] == pytest.approx(1e-3) and times[-1] == pytest.approx(2.0)
    assert np.allclose(np.diff(times), 1e-3)
    recorder = gateway.endpoints[-1]
    assert recorder.kind == "recorder"
    stats = recorder.stats()
    assert stats["scp_rows"] == len(times) and stats["write_errors"] == 0
    assert len(tdms["RCP_blocks"]["sequence"]) == stats["rcp_blocks"]
    _check_rcp(tdms)
    channel = tdms["SCP"]["t_inlet_air_1_c"]
    assert channel.properties["range_low"] < channel.properties["range_high"]
    assert channel.properties["sensor"] == "thermocouple"
    assert set(tdms["events"]["kind"][:]) >= {"mode"}
    assert len(tdms["commands"]["time_s"]) >= 1
    scp_rows = _csv_rows(tmp_path / "scp.csv")
    assert len(scp_rows) - 1 == 21  # a row every 0.1 s, 0 .. 2 s
    frames = list(can.LogReader(tmp_path / "can.log"))
    assert len(frames) == stats["can_frames"]
    manifest = json.loads((tmp_path / "recording.json").read_text())
    assert manifest["files"] == ["run.tdms", "scp.csv", "commands.csv", "events.csv", "can.log"]


SHORT_SCENARIO = """
name: short hold
start: {speed_rpm: 6500, power_kw: 12000}
steps:
  - {name: hold, duration_s: 1.5, governor: {mode: power, power_kw: 12000},
     dynamometer: {mode: speed, speed_rpm: 6500}}
"""


def test_simulate_records_offline_with_the_lower_level(tmp_path: Path) -> None:
    scenario = tmp_path / "short.yaml"
    scenario.write_text(SHORT_SCENARIO, encoding="utf-8")
    record = tmp_path / "rec"
    done = subprocess.run(
        [
            *(*CLI, "simulate", "--scenario", str(scenario), "--record", str(record)),
            *("--out", str(tmp_path / "out"), "--no-plot", "--quiet"),
        ],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert done.returncode == 0, done.stderr + done.stdout
    tdms = TdmsFile.read(record / "run.tdms")
    times = tdms["SCP"]["time_s"][:]
    assert times[-1] == pytest.approx(1.5, abs=0.02)
    assert np.mean(tdms["SCP"]["n_fr_pickup_1_rpm"][-100:]) == pytest.approx(6500, rel=0.02)
    _check_rcp(tdms)
    assert not (record / "can.log").exists()  # offline: no CAN endpoint, no CAN log


@pytest.mark.parametrize("rotate_s", [0.5, 0.7])
def test_time_rotation_parts_hold_the_whole_run_without_gaps(
    tmp_path: Path, rotate_s: float
) -> None:
    gateway = _gateway(f"rot{rotate_s}", tmp_path, record_rotate_s=rotate_s)
    gateway.run(2.0)
    paths = sorted(tmp_path.glob("run-*.tdms"))
    assert [p.name for p in paths] == [
        f"run-{k:04d}.tdms" for k in range(1, math.ceil(2.0 / rotate_s + 1e-9) + 1)
    ]
    parts = [TdmsFile.read(path) for path in paths]
    times = np.concatenate([part["SCP"]["time_s"][:] for part in parts])
    assert times[0] == pytest.approx(1e-3) and times[-1] == pytest.approx(2.0)
    assert np.allclose(np.diff(times), 1e-3)  # no gap, no overlap between parts
    for k, part in enumerate(parts):
        first = part["SCP"]["time_s"][0]
        assert first == pytest.approx(k * rotate_s, abs=1.5e-3)
        assert part["commands"]["time_s"][0] == pytest.approx(first)  # commands in force
        if len(part["RCP_blocks"]["start_s"]):  # (a last part of one row has no block)
            offset = part["RCP"].channels()[0].properties["wf_start_offset"]
            assert offset == pytest.approx(part["RCP_blocks"]["start_s"][0])
    sequence = np.concatenate([part["RCP_blocks"]["sequence"][:] for part in parts])
    assert np.array_equal(sequence, np.arange(sequence[0], sequence[0] + len(sequence)))
    csv_times = [
        float(row[0]) for path in sorted(tmp_path.glob("scp-*.csv")) for row in _csv_rows(path)[1:]
    ]
    assert np.allclose(np.diff(csv_times), 0.1, atol=2e-3)
    frames = [f for path in sorted(tmp_path.glob("can-*.log")) for f in can.LogReader(path)]
    assert len(frames) == gateway.endpoints[-1].stats()["can_frames"]


def test_size_rotation_starts_new_parts(tmp_path: Path) -> None:
    gateway = _gateway("size")
    params = RecordParams(tmp_path, rotate_mb=1.0, batch_rows=200)
    gateway.endpoints.append(recorder_for(gateway, params))
    gateway.run(1.0)
    paths = sorted(tmp_path.glob("run-*.tdms"))
    assert len(paths) >= 3
    rows = sum(len(TdmsFile.read(path)["SCP"]["time_s"]) for path in paths)
    assert rows == gateway.endpoints[-1].stats()["scp_rows"]


@pytest.mark.parametrize(
    "field, value",
    [("rotate_s", 0.0), ("rotate_s", math.nan), ("rotate_mb", -1.0), ("csv_period_s", -0.1)],
)
def test_bad_record_params_are_config_errors(tmp_path: Path, field: str, value: float) -> None:
    with pytest.raises(ConfigError, match=field):
        RecordParams(tmp_path, **{field: value})  # type: ignore[arg-type]
