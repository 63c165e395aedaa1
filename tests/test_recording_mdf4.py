"""MDF4 recording (``hilgw run --record DIR --record-format mdf4|both``): asammdf opens
the file, every channel has the registry's unit, the samples equal the TDMS file's of the
same run, ``extract_bus_logging`` with the exported DBC decodes every CAN frame, and after
a SIGKILL the unfinalized file opens and misses at most the last second."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import asammdf
import can
import numpy as np
from nptdms import TdmsFile  # type: ignore[import-untyped]

from hilgw.launch import build_gateway
from hilgw.recording.endpoint import recorder_for
from hilgw.recording.params import RecordParams
from hilgw.runtime.gateway import Gateway

CLI = [sys.executable, "-m", "hilgw.cli"]
QUIET_BUSES = [
    *("--socketcand-port", "0", "--modbus-port", "-1", "--zenoh-listen", "off"),
    *("--can-interface", "virtual"),
]


def _fast_gateway(name: str) -> Gateway:
    return build_gateway(
        None,
        time_mode="fast",
        can_interface="virtual",
        can_channel=f"{name}-{os.getpid()}",
        socketcand_port=0,
        modbus_port=-1,
        zenoh_listen="off",
        opcua_port=-1,
    )


def _registry_units() -> dict[str, str]:
    """Every recorded channel's unit as the registry (the profile) says."""
    gateway = _fast_gateway("units")
    acquisition = gateway.acquisition
    specs = [*acquisition.scp.specs, *acquisition.rcp.specs]
    specs += [acquisition.registry[name] for name in gateway.commands.values]
    return {spec.name: spec.unit for spec in specs}


def _export_dbc(path: Path) -> Path:
    subprocess.run([*CLI, "profile", "export-dbc", "-o", str(path)], check=True)
    return path


def _data_frames(log: Path) -> list[can.Message]:
    return [m for m in can.LogReader(log) if not m.is_error_frame]


def _decoded_frames(mdf: asammdf.MDF, dbc: Path, until_s: float = np.inf) -> Counter[int]:
    """Frames per CAN id that extract_bus_logging decoded with the DBC (up to bench time
    ``until_s``)."""
    decoded = mdf.extract_bus_logging({"CAN": [(str(dbc), 0)]})
    counts: Counter[int] = Counter()
    for index, group in enumerate(decoded.groups):
        name = group.channel_group.acq_name  # "CAN1 message ID=0x200 EXT=False"
        frame_id = int(name.split("ID=")[1].split()[0], 16)
        counts[frame_id] += int(np.count_nonzero(decoded.get_master(index) <= until_s))
    return counts


def test_both_formats_hold_the_same_samples_and_every_can_frame(tmp_path: Path) -> None:
    record = tmp_path / "rec"
    channel = f"both-{os.getpid()}"
    subprocess.run(
        [
            *(*CLI, "run", "--record", str(record), "--record-format", "both"),
            *("--time-mode", "fast", "--duration", "3", *QUIET_BUSES),
            *("--can-channel", channel, "--quiet"),
        ],
        check=True,
        timeout=120,
    )
    path = record / "run.mf4"
    assert path.read_bytes()[:8] == b"MDF     "  # closed: finalized in place
    manifest = json.loads((record / "recording.json").read_text())
    assert manifest["complete"] and "run.mf4" in manifest["files"]
    mdf = asammdf.MDF(path)
    tdms = TdmsFile.read(record / "run.tdms")
    units = _registry_units()
    recorded = {
        ch.name: ch.unit for group in mdf.groups for ch in group.channels if ch.name != "time"
    }
    for name, unit in units.items():
        assert recorded[name] == unit, name  # every SCP, RCP and command channel
    comment = mdf.get("t_inlet_air_1_c").comment
    assert "thermocouple" in comment and "fieldbus code" in comment
    rcp = tdms["RCP"].channels()
    assert rcp
    for waveform in rcp:
        signal_ = mdf.get(waveform.name)
        assert np.array_equal(signal_.samples, waveform[:]), waveform.name
        assert np.allclose(signal_.timestamps, waveform.time_track(), atol=1e-9)
    scp_time = tdms["SCP"]["time_s"][:]
    speed = mdf.get("n_fr_pickup_1_rpm")
    assert np.array_equal(speed.timestamps, scp_time)
    assert np.array_equal(speed.samples, tdms["SCP"]["n_fr_pickup_1_rpm"][:])
    mode = mdf.get("governor_mode")  # an enum command: value-to-text
    assert mode.samples.dtype.kind == "S" and len(mode) == len(tdms["commands"]["time_s"])

    frames = _data_frames(record / "can.log")
    assert len(frames) > 1000
    dbc = _export_dbc(tmp_path / "hilgw.dbc")
    decoded = _decoded_frames(mdf, dbc)
    assert decoded == Counter(m.arbitration_id for m in frames)
    # the frames' bench times are the candump's minus the recording's start
    start_epoch_s = tdms.properties["start_epoch_s"]
    times = mdf.get("CAN_DataFrame.ID").timestamps
    logged = np.array([m.timestamp - start_epoch_s for m in frames])
    assert np.allclose(np.sort(times), np.sort(logged), atol=1e-5)


def test_sigkill_leaves_an_mdf4_that_opens_and_misses_at_most_the_last_second(
    tmp_path: Path,
) -> None:
    record = tmp_path / "rec"
    channel = f"mdfkill-{os.getpid()}"
    process = subprocess.Popen(
        [
            *(*CLI, "run", "--record", str(record), "--record-format", "mdf4"),
            *("--time-mode", "realtime", "--duration", "60", *QUIET_BUSES),
            *("--can-channel", channel, "--quiet"),
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    path = record / "run.mf4"
    try:
        deadline = time.monotonic() + 60
        while not path.exists() and process.poll() is None and time.monotonic() < deadline:
            time.sleep(0.1)
        assert process.poll() is None, process.communicate()[1]  # it must not have ended
        time.sleep(3.2)
        killed_at = time.time()
        process.send_signal(signal.SIGKILL)
        process.wait(timeout=10)
    finally:
        if process.poll() is None:
            process.kill()
    assert not (record / "run.tdms").exists()
    assert path.read_bytes()[:8] == b"UnFinMF "  # killed: never finalized
    manifest = json.loads((record / "recording.json").read_text())
    ran_s = killed_at - manifest["start_epoch_s"]
    mdf = asammdf.MDF(path)  # asammdf finalizes a copy as it opens it
    speed = mdf.get("n_fr_pickup_1_rpm")
    assert ran_s - 1.6 <= speed.timestamps[-1] <= ran_s + 0.1
    assert len(speed) > 1000 and np.all(np.diff(speed.timestamps) > 0)
    assert speed.unit == "rpm"
    rcp_name = next(
        ch.name
        for g in mdf.groups
        if g.channel_group.acq_name == "RCP"
        for ch in g.channels
        if ch.name != "time"
    )
    fast = mdf.get(rcp_name)
    assert ran_s - 1.7 <= fast.timestamps[-1] <= ran_s + 0.1
    step = np.diff(fast.timestamps)
    assert np.allclose(step, step[0])  # no record torn: every sample on the grid
    frames = _data_frames(record / "can.log")
    dbc = _export_dbc(tmp_path / "hilgw.dbc")
    last_frame_s = mdf.get("CAN_DataFrame.ID").timestamps.max()
    assert last_frame_s >= ran_s - 1.6
    # the kill may fall between the two files' writes of a batch: up to the earlier end,
    # every frame of the candump log is decoded from the MDF4 file
    logged_s = np.array([m.timestamp for m in frames]) - manifest["start_epoch_s"]
    until_s = min(last_frame_s, logged_s.max()) + 1e-6
    logged = Counter(
        m.arbitration_id for m, t in zip(frames, logged_s, strict=True) if t <= until_s
    )
    assert sum(logged.values()) > 1000
    assert _decoded_frames(mdf, dbc, until_s) == logged


def test_rotated_mdf4_parts_hold_the_run_without_gaps(tmp_path: Path) -> None:
    gateway = _fast_gateway("mdfrot")
    params = RecordParams(tmp_path, rotate_s=1.0).with_format("mdf4")
    gateway.endpoints.append(recorder_for(gateway, params))
    gateway.run(2.5)
    parts = sorted(tmp_path.glob("run-*.mf4"))
    assert [p.name for p in parts] == ["run-0001.mf4", "run-0002.mf4", "run-0003.mf4"]
    times = [asammdf.MDF(p).get("n_fr_pickup_1_rpm").timestamps for p in parts]
    joined = np.concatenate(times)
    assert joined[0] == 1e-3 and abs(joined[-1] - 2.5) < 1e-9
    assert np.allclose(np.diff(joined), 1e-3)  # neither a gap nor an overlap
    for part, t in zip(parts[1:], times[1:], strict=True):
        commands = asammdf.MDF(part).get("governor_mode", raw=True)
        assert len(commands) >= 1 and commands.timestamps[0] <= t[0]  # commands in force


def test_a_tdms_only_run_does_not_import_asammdf() -> None:
    code = (
        "import sys, hilgw.cli.run, hilgw.launch, hilgw.recording.endpoint; "
        "print('asammdf' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_mdf4_without_asammdf_is_refused_before_the_bench_starts(tmp_path: Path) -> None:
    """asammdf is an optional extra: without it ``--record-format mdf4`` exits 2 naming
    the extra, before anything is recorded."""
    code = (
        "import sys; sys.modules['asammdf'] = None\n"  # as if not installed
        "from hilgw.cli import main\n"
        f"sys.exit(main(['run', '--duration', '1', '--record', {str(tmp_path / 'rec')!r}, "
        "'--record-format', 'mdf4', '--catalog', 'none']))"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 2, done.stderr
    assert "pip install 'hilgw[mdf4]'" in done.stderr
    assert not (tmp_path / "rec").exists()
