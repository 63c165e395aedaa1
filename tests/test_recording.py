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
import threading
import time
from pathlib import Path

import can
import cantools
import numpy as np
import pytest
import yaml
from nptdms import TdmsFile  # type: ignore[import-untyped]

from hilgw.channels.acquisition import RCP_BUFFER_S
from hilgw.endpoints.can.dbc import dbc_text
from hilgw.errors import ConfigError
from hilgw.launch import build_gateway
from hilgw.profile.artifacts import build_artifacts
from hilgw.profile.loader import DEFAULT_PROFILE, load_profile, resolve
from hilgw.recording.batch import Batch, RcpBlock
from hilgw.recording.endpoint import NAN_FILL_MAX_S, recorder_for
from hilgw.recording.layout import RecordingLayout
from hilgw.recording.params import RecordParams
from hilgw.recording.writer import RCP_WAITING_BATCHES, WAITING_BATCHES, RecordingWriter
from hilgw.runtime.clock import FastClock
from hilgw.runtime.gateway import Gateway
from livegateway import wait_for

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
        opcua_port=-1,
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
    assert not np.any(tdms["RCP_blocks"]["gap"][:])  # and no gap
    for channel in tdms["RCP"].channels():
        assert channel.properties["wf_increment"] == pytest.approx(1.0 / RCP_RATE_HZ)
        block = channel.properties["wf_samples"]
        assert len(channel) == len(sequence) * block
        assert channel.properties["wf_start_offset"] == pytest.approx(starts[0])
        assert channel.properties["unit"]
    assert np.allclose(np.diff(starts), block / RCP_RATE_HZ)
    assert np.all(tdms["RCP_blocks"]["samples"][:] == block)


def _check_rcp_time_axis(tdms: TdmsFile, killed: bool = False) -> tuple[float, int, int]:
    """The RCP waveforms against ``RCP_blocks``, gaps included: the rows' samples add up
    to every waveform (after a kill: to a prefix of each, the rest being at most the last
    stretch written without its row), each row starts where ``wf_start_offset + i *
    wf_increment`` puts it, gap rows and only they are NaN, block numbers go up.
    Returns the bench time the rows reach, the gaps and their samples per channel."""
    rows = tdms["RCP_blocks"]
    sequence, starts = rows["sequence"][:], rows["start_s"][:]
    samples, gap = rows["samples"][:].astype(np.int64), rows["gap"][:].astype(bool)
    assert len(sequence) == len(starts) == len(samples) == len(gap) > 0
    first_sample = np.concatenate(([0], np.cumsum(samples)[:-1]))
    covered = int(samples.sum())
    assert np.all(sequence[gap] == -1)
    # block numbers go up by one, across a gap by one or more (blocks shed)
    at = np.flatnonzero(~gap)
    steps, across_gap = np.diff(sequence[at]), np.diff(at) > 1
    assert np.all(steps[~across_gap] == 1) and np.all(steps[across_gap] >= 1)
    assert not gap[0] and not np.any(gap[1:] & gap[:-1])  # a gap lies between blocks
    in_gap = np.repeat(gap, samples)
    for channel in tdms["RCP"].channels():
        increment = channel.properties["wf_increment"]
        offset = channel.properties["wf_start_offset"]
        if killed:
            assert covered <= len(channel) <= covered + NAN_FILL_MAX_S / increment
        else:
            assert len(channel) == covered
        np.testing.assert_allclose(starts, offset + first_sample * increment, atol=1e-7)
        nan = np.isnan(channel[:covered])
        assert np.array_equal(nan, in_gap), channel.name
    end_s = float(offset + covered * increment)
    return end_s, int(gap.sum()), int(samples[gap].sum())


def _profile_at(folder: Path, rcp_rate_hz: float) -> Path:
    """The default profile at another RCP sample rate, as a YAML file for ``hilgw run``."""
    data = yaml.safe_load(resolve(None, "device_profiles", DEFAULT_PROFILE).read_text())
    data["acquisition"]["rcp_sample_rate_hz"] = rcp_rate_hz
    path = folder / "profile.yaml"
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    return path


#: a busy loop for ``hogs``, pinned to one CPU, that ends itself after argv[2] seconds
HOG = "import os, sys, time\nos.sched_setaffinity(0, {int(sys.argv[1])})\n" + (
    "end = time.monotonic() + float(sys.argv[2])\nwhile time.monotonic() < end: pass\n"
)


def _starve(pid: int, seconds: float, hogs: int = 3) -> list[subprocess.Popen[bytes]]:
    """Pin every thread of process ``pid`` to one CPU and start ``hogs`` busy loops on
    the same CPU for ``seconds``: the process gets about 1 / (hogs + 1) of a CPU."""
    cpu = max(os.sched_getaffinity(0))
    for tid in os.listdir(f"/proc/{pid}/task"):
        os.sched_setaffinity(int(tid), {cpu})
    return [
        subprocess.Popen([sys.executable, "-c", HOG, str(cpu), str(seconds)]) for _ in range(hogs)
    ]


def test_starved_recording_keeps_up_or_marks_its_gaps_after_a_sigkill(tmp_path: Path) -> None:
    """102.4 kS/s RCP on a gateway that gets a quarter of one CPU, killed while starved:
    recording.json listed the files from the start, every file reaches to within about
    a second of the kill, and the RCP waveforms end with the SCP rows; what the starved
    cycle could not generate is a NaN gap, counted in ``RCP_blocks``."""
    record = tmp_path / "rec"
    profile = _profile_at(tmp_path, 102400.0)
    process = subprocess.Popen(
        [
            *(*CLI, "run", str(profile), "--record", str(record), "--time-mode", "realtime"),
            *("--duration", "60", *QUIET_BUSES, "--can-channel", f"starve-{os.getpid()}"),
            "--quiet",
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    manifest = record / "recording.json"
    hogs: list[subprocess.Popen[bytes]] = []
    try:
        deadline = time.monotonic() + 60
        while not manifest.exists() and time.monotonic() < deadline:
            time.sleep(0.01)
        at_start = json.loads(manifest.read_text())
        while not (record / "run.tdms").exists() and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(1.5)
        hogs = _starve(process.pid, 8.0)
        time.sleep(5.0)
        killed_at = time.time()
        process.send_signal(signal.SIGKILL)
        process.wait(timeout=10)
    finally:
        if process.poll() is None:
            process.kill()
        for hog in hogs:
            hog.kill()
            hog.wait()
    files = ["run.tdms", "scp.csv", "commands.csv", "events.csv", "can.log"]
    assert at_start["files"] == files and at_start["complete"] is False
    after = json.loads(manifest.read_text())
    assert after["files"] == files and after["complete"] is False
    assert not list(record.glob(".*.tmp"))  # renamed, never left half-written
    tdms = TdmsFile.read(record / "run.tdms")
    ran_s = killed_at - tdms.properties["start_epoch_s"]
    scp_last_s = tdms["SCP"]["time_s"][-1]
    assert ran_s - 2.0 <= scp_last_s <= ran_s + 0.1  # starved: a batch and its writing
    assert after["written_to_s"] <= scp_last_s + 1e-9
    rcp_end_s, gaps, gap_samples = _check_rcp_time_axis(tdms, killed=True)
    assert scp_last_s - 1.0 <= rcp_end_s <= scp_last_s + 0.002
    assert after["rcp_gaps"] <= gaps and after["rcp_gap_samples"] <= gap_samples
    rows = tdms["SCP"]["time_s"][:]
    print(
        f"ran {ran_s:.2f} s, SCP to {scp_last_s:.3f} s ({len(rows)} rows), RCP to "
        f"{rcp_end_s:.3f} s, {gaps} gaps of {gap_samples / 102400.0:.2f} s in all"
    )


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


class StallingClock(FastClock):
    """Fast, except that the cycle after cycle number k (of ``stalls``) advances bench
    time by ``stalls[k]`` periods at once, as the realtime clock reports a stall."""

    def __init__(self, period_s: float, stalls: dict[int, int]) -> None:
        super().__init__(period_s)
        self.stalls = stalls

    def wait(self, stop: threading.Event) -> int:
        if stop.is_set():
            return 0
        periods = self.stalls.get(self.cycle, 1)
        self.cycle += periods
        return periods


@pytest.mark.parametrize(
    ("stall_s", "parts"), [(0.1, 1), (0.6, 1), (3.0, 1), (NAN_FILL_MAX_S + 2.5, 2)]
)
def test_a_stall_is_a_marked_gap_or_a_new_part(tmp_path: Path, stall_s: float, parts: int) -> None:
    """A stall within the DAQ buffer leaves no gap; a longer one skips ahead and is a NaN
    gap on the waveforms' time axis, counted alike by the acquisition, the writer and
    ``RCP_blocks``; one beyond NAN_FILL_MAX_S ends the part, and the next part's
    waveforms start after the stall."""
    gateway = _gateway(f"stall{stall_s}", tmp_path)
    stall = round(stall_s / 1e-3)
    gateway.clock = StallingClock(1e-3, {1000: stall})
    gateway.run(2.0 + stall_s)
    recorder = gateway.endpoints[-1]
    stats = recorder.stats()
    names = ["run.tdms", "scp.csv", "commands.csv", "events.csv", "can.log"]
    expected = names + [
        f"{name.split('.')[0]}-{part:04d}.{name.split('.')[1]}"
        for part in range(2, parts + 1)
        for name in names
    ]
    manifest = json.loads((tmp_path / "recording.json").read_text())
    assert manifest["files"] == expected and manifest["complete"] is True
    paths = [tmp_path / "run.tdms"] + [
        tmp_path / f"run-{part:04d}.tdms" for part in range(2, parts + 1)
    ]
    files = [TdmsFile.read(path) for path in paths]
    axes = [_check_rcp_time_axis(tdms) for tdms in files]
    skipped = stats["rcp_samples_skipped"]
    assert stats["rcp_overflows"] == (1 if stall_s > RCP_BUFFER_S else 0)
    if stall_s > RCP_BUFFER_S:
        assert skipped > (stall_s - RCP_BUFFER_S) * RCP_RATE_HZ
    else:
        assert skipped == 0
    gaps = sum(gaps for _, gaps, _ in axes)
    gap_samples = sum(samples for _, _, samples in axes)
    assert stats["rcp_gaps"] == manifest["rcp_gaps"] == gaps
    assert stats["rcp_gap_samples"] == manifest["rcp_gap_samples"] == gap_samples
    if parts == 1:
        assert gap_samples == skipped and gaps == stats["rcp_overflows"]
        assert stats.get("rcp_long_gaps", 0) == 0
    else:  # the gap lies between the parts: the second one starts where RCP resumed
        assert gaps == 0 and stats["rcp_long_gaps"] == 1
        first, second = files
        end_s = axes[0][0]
        resume_s = second["RCP"].channels()[0].properties["wf_start_offset"]
        assert resume_s - end_s == pytest.approx(skipped / RCP_RATE_HZ, abs=1e-9)
        assert first["SCP"]["time_s"][-1] < 1.0 + 1e-9
        assert second["SCP"]["time_s"][0] == pytest.approx(1.0 + stall_s)
        assert second["commands"]["time_s"][0] == pytest.approx(1.0 + stall_s)
    times = np.concatenate([tdms["SCP"]["time_s"][:] for tdms in files])
    assert np.count_nonzero(np.diff(times) > 1.5e-3) == 1  # the stall, in SCP too


@pytest.mark.parametrize("batches", [3, 12])
def test_a_writer_behind_sheds_the_oldest_rcp_and_marks_it(tmp_path: Path, batches: int) -> None:
    """Batches handed over faster than they are written never block a real-time cycle: beyond
    RCP_WAITING_BATCHES waiting, the oldest waiting batch's RCP is shed (a marked NaN
    gap in the file), beyond WAITING_BATCHES its SCP rows too; commands always stay."""
    gateway = _gateway(f"shed{batches}")
    layout = RecordingLayout.of(gateway.acquisition, list(gateway.commands.values))
    params = RecordParams(tmp_path, can_log=False)
    writer = RecordingWriter(params, layout, {"name": "shed"}, realtime=True)
    n_scp, n_rcp, block = len(layout.scp), len(layout.rcp), layout.rcp_block_samples
    blocks_per_batch, rows_per_batch = 3, 30
    rng = np.random.default_rng(3)

    def batch(k: int) -> Batch:
        """Batch ``k``: 30 SCP rows, commands all k, three blocks numbered on."""
        out = Batch.empty(rows_per_batch, n_scp)
        out.start_s = k * 0.03
        for row in range(rows_per_batch):
            out.add_scp(k * 0.03 + row * 1e-3, [float(k)] * n_scp, [0] * n_scp)
        out.commands.append((k * 0.03, (float(k),) * len(layout.commands)))
        for j in range(blocks_per_batch):
            n = k * blocks_per_batch + j
            samples = rng.normal(size=(n_rcp, block)).astype(np.float32)
            out.rcp.append(RcpBlock(n, n * block / RCP_RATE_HZ, samples, n * block))
        return out

    writer.start()
    writer.submit(batch(0))
    assert wait_for(lambda: writer.batches == 1, 30.0)
    # the writer thread takes batches under this lock: holding it, the writer is as
    # busy as one stuck in a long write, and the cycle goes on handing batches over
    with writer._ready:
        for k in range(1, batches + 1):
            writer.submit(batch(k))
        assert writer.waiting == writer.waiting_max == batches
    kept = RCP_WAITING_BATCHES
    assert writer.rcp_blocks_shed == (batches - kept) * blocks_per_batch
    bulk = max(0, batches - WAITING_BATCHES)
    assert writer.scp_rows_shed == bulk * rows_per_batch
    writer.close()
    tdms = TdmsFile.read(tmp_path / "run.tdms")
    end_s, gaps, gap_samples = _check_rcp_time_axis(tdms)
    assert gaps == 1 and gap_samples == writer.rcp_blocks_shed * block
    assert gaps == writer.rcp_gaps and gap_samples == writer.rcp_gap_samples
    sequence = tdms["RCP_blocks"]["sequence"][:]
    written = [*range(blocks_per_batch), *range((batches + 1 - kept) * blocks_per_batch,
               (batches + 1) * blocks_per_batch)]  # fmt: skip
    assert list(sequence[sequence >= 0]) == written
    assert end_s == pytest.approx((batches + 1) * blocks_per_batch * block / RCP_RATE_HZ)
    assert len(tdms["SCP"]["time_s"]) == (batches + 1 - bulk) * rows_per_batch
    command = layout.commands[0].name
    assert list(tdms["commands"][command][:]) == [float(k) for k in range(batches + 1)]
    manifest = json.loads((tmp_path / "recording.json").read_text())
    assert manifest["complete"] is True and manifest["files"][0] == "run.tdms"
    assert manifest["rcp_blocks_shed"] == writer.rcp_blocks_shed
    assert manifest["scp_rows_shed"] == writer.scp_rows_shed
    assert manifest["rcp_gap_samples"] == gap_samples


def test_a_recorded_command_is_stamped_from_when_it_acts(tmp_path: Path) -> None:
    """A command applied at the start of the cycle at t drives the plant's step from the
    previous cycle's time to t: the record says it is in force from there, as a SCP row
    at t holds the state at t."""
    gateway = _gateway("stamp", tmp_path, controller="external")  # type: ignore[arg-type]
    recorder = gateway.endpoints[-1]
    recorder.start()
    period_s = gateway.clock.period_s
    for cycle in range(1, 301):
        gateway.clock.wait(gateway.stop_event)
        if cycle == 200:  # received before the cycle at 0.200 s
            gateway.commands.receive(
                {"heartbeat": 1.0, "a_diz_deg": 30.0}, gateway.clock.bench_time_s
            )
        gateway.cycle()
    recorder.stop()
    commands = TdmsFile.read(tmp_path / "run.tdms")["commands"]
    times = commands["time_s"][:]
    angles = commands["a_diz_deg"][:]
    assert times[0] == pytest.approx(period_s)  # the commands in force at the start
    assert angles[-1] == 30.0
    assert times[-1] == pytest.approx(199 * period_s)  # from the step that began at 0.199 s
