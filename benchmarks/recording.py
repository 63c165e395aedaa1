"""Recording benchmark (issue 8): the most SCP+RCP data rate the recorder sustains to disk
without loss, beside raw npTDMS writing speed in the same run.

The data's shape is the default bench's: 201 SCP channels (analog + discrete, float64, a
row every 1 ms cycle, with the ``time_s`` channel and the uint16 ``SCP_status`` group the
recorder writes too) and 24 float32 RCP waveforms at S samples/s per channel, blocks of
``rcp_block_s`` (10 ms).

* raw npTDMS: the same data, one segment per second (all channels in one segment), with
  :class:`nptdms.TdmsWriter` to a file as fast as it goes for ``--raw-seconds``, without
  and with an fsync per segment (the recorder fsyncs every batch): MB/s;
* gateway: a real :class:`Gateway` in ``fast`` time mode from the default profile
  (``lower_level`` on, only the recorder endpoint, as ``--record`` adds it: TDMS + CSV) at
  ``acquisition.rcp_sample_rate_hz`` 25.6k, 51.2k and 102.4k for ``--bench-seconds`` of
  bench time, and the same gateway without the recorder (its own speed, the ``x real
  time`` in brackets). Fast mode runs the gateway several times faster than real time, so
  the recorder sees several seconds of data per second;
* synthetic flat out: the recorder endpoint driven directly (its ``publish``, as the
  gateway calls it) with prepared readings at the 102.4k shape, as fast as the cycle
  thread goes: the recorder's ceiling on this machine, to compare with raw npTDMS;
* synthetic paced: the same, paced to real time (a 1 ms cycle that sleeps to its deadline)
  at increasing RCP rates, 102.4k .. 3276.8k S/s per channel (beyond the DAQ's 102.4k: the
  load only), ``--paced-seconds`` each: the highest that keeps up.

Lost data: in real time (the paced runs) a writer that is behind sheds the oldest
waiting RCP (``rcp_blocks_shed``, a NaN gap in the file) and, far behind, SCP rows
(``scp_rows_shed``); the fast gateway and flat-out runs have no deadline, so ``submit``
waits for the writer instead (``submit_waits``). ``write_errors``, the endpoint's
``rcp_blocks_missed`` and the acquisition's ``rcp_samples_skipped`` count the rest. Every
run's TDMS file is read back with npTDMS: SCP rows and RCP samples per channel (block
rows of ``RCP_blocks`` contiguous, no gap rows) against what was produced (SCP rows of
the cycles that sampled, RCP blocks completed while recording). The ``shed/waits``
column shows shed blocks + rows in real time, submit waits otherwise. A run
*keeps up* when nothing is lost or shed, no submit waited, and (paced) no cycle starts more than
50 ms after its wall deadline (``late max``; cycles starting over 1 ms late counted; the
cyclic GC is off as in the gateway's real time, ``gc.collect(0)`` once a second) and the
writer writes its last batch (``drain``, after the last cycle) within a flush period.

Columns: ``MB/s`` is TDMS bytes per wall second (including the final close and fsync);
``data MB/s`` the stream's bytes per bench second; ``x rt`` bench seconds per wall
second; ``publish`` the recorder's per-cycle cost p50/p99/max (wrapping its ``publish``);
``writer CPU`` the writer thread's CPU seconds per wall second (``time.thread_time``
around each batch it writes).

MDF4 (issue 20, ``--record-format mdf4``; ``--mdf4-only`` runs just these): the same
SCP (float64, no status group: the MDF4 file has none) and RCP data at 102.4k

* raw asammdf: :class:`asammdf.MDF` ``append`` of the first second, ``extend`` of every
  further second (its own in-memory/temporary-file path, no fsync), ``save`` at the end
  (included in the wall time): MB/s of the saved file;
* MDF4 writer: :class:`hilgw.recording.mdf4.Mdf4Part` fed prepared one-second batches
  (``write`` + ``sync``, an fsync each, as the recorder's writer thread does) for
  ``--raw-seconds``: the writer's sustained rate, goal >= 0.7x raw asammdf;
* recorder direct, flat out, MDF4 only: the recorder endpoint with its cycle thread and
  writer thread, as the TDMS flat-out row, the file read back with asammdf;
* recorder direct, paced 1 ms, MDF4 only, at 102.4k .. 409.6k: keeps up in real time?
* gateway fast, default profile, MDF4 (with CAN): the default bench's MDF4 data rate
  (bytes per bench second, CAN frames included), the goal being a writer >= 10x it.

Run: ``python benchmarks/recording.py [--bench-seconds 20] [--paced-seconds 6]``; files go to
a temporary directory, removed afterwards.
"""

from __future__ import annotations

import argparse
import gc
import os
import shutil
import tempfile
import time
from array import array
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np

from hilgw.channels.acquisition import Acquisition
from hilgw.profile.loader import load_profile
from hilgw.profile.schema import Profile
from hilgw.recording.endpoint import RecorderEndpoint, recorder_for
from hilgw.recording.params import RecordParams
from hilgw.runtime.gateway import Gateway

CYCLE_S = 1e-3
GATEWAY_RATES = (25600.0, 51200.0, 102400.0)
PACED_RATES = (102400.0, 204800.0, 409600.0, 819200.0, 1638400.0, 3276800.0)
FLAT_RATE = 102400.0
MB = 1e6


def profile_at(rate_hz: float) -> Profile:
    """The default profile with ``acquisition.rcp_sample_rate_hz`` = ``rate_hz``."""
    profile = load_profile(None)
    acquisition = profile.acquisition.model_copy(update={"rcp_sample_rate_hz": rate_hz})
    return profile.model_copy(update={"acquisition": acquisition})


def percentile(samples: array[float], q: float) -> float:
    return float(np.percentile(np.frombuffer(samples, dtype=np.float64), q)) if samples else 0.0


# -- raw npTDMS --


def raw_nptdms(folder: Path, rate_hz: float, seconds: float, fsync: bool) -> dict[str, Any]:
    """One-second segments of the stream's shape with a bare TdmsWriter, for ``seconds``."""
    from nptdms import ChannelObject, TdmsWriter  # type: ignore[import-untyped]

    profile = profile_at(rate_hz)
    acquisition = Gateway(profile, time_mode="fast").acquisition
    scp = [spec.name for spec in acquisition.scp.specs]
    rcp = [spec.name for spec in acquisition.rcp.specs]
    rows, samples = round(1.0 / CYCLE_S), round(rate_hz)
    rng = np.random.default_rng(1)
    values = rng.normal(size=(len(scp), rows))
    status = rng.integers(0, 4, size=(len(scp), rows), dtype=np.uint16)
    waves = rng.normal(size=(len(rcp), samples)).astype(np.float32)
    path = folder / f"raw-{'fsync' if fsync else 'nofsync'}.tdms"
    segments = 0
    started = time.perf_counter()
    with path.open("wb") as f:
        writer = TdmsWriter(f)
        while time.perf_counter() - started < seconds:
            t = (segments + np.arange(1, rows + 1) / rows).astype(np.float64)
            objects = [ChannelObject("SCP", "time_s", t)]
            objects += [ChannelObject("SCP", n, values[k]) for k, n in enumerate(scp)]
            objects.append(ChannelObject("SCP_status", "time_s", t))
            objects += [ChannelObject("SCP_status", n, status[k]) for k, n in enumerate(scp)]
            objects += [ChannelObject("RCP", n, waves[k]) for k, n in enumerate(rcp)]
            writer.write_segment(objects)
            if fsync:
                f.flush()
                os.fsync(f.fileno())
            segments += 1
        f.flush()
        os.fsync(f.fileno())
    wall = time.perf_counter() - started
    size = path.stat().st_size
    path.unlink()
    return {
        "run": f"raw npTDMS, 1 segment/s{', fsync each' if fsync else ''}",
        "rate_hz": rate_hz,
        "data_mb_s": size / segments / MB,
        "mb_s": size / wall / MB,
        "x_rt": segments / wall,
        "wall_s": wall,
    }


# -- measuring the recorder --


@dataclass
class Probe:
    """Wraps a recorder's ``publish`` (per-cycle cost, SCP rows produced) and, once it has
    started, its writer's ``_write`` (the writer thread's CPU per batch)."""

    recorder: RecorderEndpoint
    publish_us: array[float] = field(default_factory=lambda: array("d"))
    rows_produced: int = 0
    writer_cpu_s: float = 0.0
    blocks_at_start: int = 0

    def __post_init__(self) -> None:
        recorder = self.recorder
        publish, start = recorder.publish, recorder.start
        scp = recorder.acquisition.scp
        clock = time.perf_counter
        samples = self.publish_us

        def timed_publish(t_s: float) -> int:
            if scp.last_sampled:
                self.rows_produced += 1
            began = clock()
            sent = publish(t_s)
            samples.append((clock() - began) * 1e6)
            return sent

        def probed_start() -> None:
            start()
            self.blocks_at_start = recorder.acquisition.blocks_completed
            writer = recorder.writer
            assert writer is not None
            write = writer._write

            def timed_write(batch: Any) -> None:
                began = time.thread_time()
                try:
                    write(batch)
                finally:
                    self.writer_cpu_s += time.thread_time() - began

            writer._write = timed_write  # type: ignore[method-assign]

        recorder.publish = timed_publish  # type: ignore[method-assign]
        recorder.start = probed_start  # type: ignore[method-assign]


def read_back(path: Path, block_samples: int) -> dict[str, int | bool]:
    """SCP rows, RCP blocks and samples per channel in the TDMS file at ``path``."""
    from nptdms import TdmsFile

    with TdmsFile.open(path) as tdms:
        scp_lengths = {len(channel) for channel in tdms["SCP"].channels()}
        status_lengths = {len(channel) for channel in tdms["SCP_status"].channels()}
        rcp_lengths = {len(channel) for channel in tdms["RCP"].channels()}
        gap = tdms["RCP_blocks"]["gap"][:].astype(bool)
        sequence = tdms["RCP_blocks"]["sequence"][:][~gap]
        samples = tdms["RCP_blocks"]["samples"][:]
    contiguous = bool(not gap.any() and (len(sequence) == 0 or np.all(np.diff(sequence) == 1)))
    return {
        "rows": min(scp_lengths | status_lengths),
        "rows_equal": len(scp_lengths | status_lengths) == 1,
        "blocks": len(sequence),
        "contiguous": contiguous,
        "rcp_samples": int(samples[~gap].sum()),
        "rcp_equal": len(rcp_lengths) <= 1
        and (not rcp_lengths or min(rcp_lengths) == int(samples.sum()))
        and bool(np.all(samples[~gap] == block_samples)),
    }


def read_back_mdf4(path: Path, block_samples: int) -> dict[str, int | bool]:
    """SCP rows and RCP samples per channel in the MDF4 file at ``path`` (the RCP time
    axis on one grid stands for the TDMS file's contiguous block rows)."""
    import asammdf

    mdf = asammdf.MDF(path)
    cycles = {g.channel_group.acq_name: g.channel_group.cycles_nr for g in mdf.groups}
    rcp_group = next(g for g in mdf.groups if g.channel_group.acq_name == "RCP")
    first = next(ch.name for ch in rcp_group.channels if ch.name != "time")
    t = mdf.get(first).timestamps
    steps = np.diff(t)
    contiguous = bool(len(t) < 2 or np.allclose(steps, steps[0]))
    mdf.close()
    samples = int(cycles.get("RCP", 0))
    return {
        "rows": int(cycles.get("SCP", 0)),
        "rows_equal": True,
        "blocks": samples // block_samples,
        "contiguous": contiguous,
        "rcp_samples": samples,
        "rcp_equal": samples % block_samples == 0,
    }


def verdict(
    probe: Probe,
    blocks: int,
    block_samples: int,
    path: Path,
    extra_ok: bool = True,
    reader: Callable[[Path, int], dict[str, int | bool]] = read_back,
) -> dict[str, Any]:
    """The recorder's counters and the file read back against what was produced."""
    stats = probe.recorder.stats()
    back = reader(path, block_samples)
    lost_rows = probe.rows_produced - int(back["rows"])
    lost_samples = blocks * block_samples - int(back["rcp_samples"])
    intact = bool(back["rows_equal"] and back["contiguous"] and back["rcp_equal"])
    waits = stats.get("submit_waits", 0)
    shed = stats.get("rcp_blocks_shed", 0) + stats.get("scp_rows_shed", 0)
    errors = stats.get("write_errors", 0)
    missed = stats.get("rcp_blocks_missed", 0)
    skipped = stats.get("rcp_samples_skipped", 0)  # the acquisition fell behind
    lossless = (
        lost_rows == 0 and lost_samples == 0 and intact and not (errors or missed or shed)
    ) and not skipped
    return {
        "rows": probe.rows_produced,
        "lost_rows": lost_rows,
        "blocks": blocks,
        "block_samples": block_samples,
        "lost_samples": lost_samples,
        "submit_waits": waits,
        "shed": shed,
        "write_errors": errors,
        "blocks_missed": missed,
        "write_ms_max": stats.get("write_ms_max", 0),
        "lossless": lossless,
        "keeps_up": lossless and waits == 0 and extra_ok,
        "p50_us": percentile(probe.publish_us, 50),
        "p99_us": percentile(probe.publish_us, 99),
        "max_us": max(probe.publish_us, default=0.0),
    }


# -- the gateway in fast mode --


def gateway_run(
    folder: Path, rate_hz: float, bench_s: float, record_format: str = "tdms"
) -> dict[str, Any]:
    """The gateway (fast, recorder only) for ``bench_s``, and without the recorder; with
    ``record_format`` mdf4 the default profile as it is (its CAN endpoint too, so the
    file has the CAN frames) and the MDF4 file measured."""
    if record_format == "mdf4":
        return gateway_mdf4_run(folder, bench_s)
    bare = Gateway(profile_at(rate_hz), time_mode="fast")
    started = time.perf_counter()
    bare.run(bench_s)
    bare_wall = time.perf_counter() - started

    directory = folder / f"gateway-{rate_hz:.0f}"
    gateway = Gateway(profile_at(rate_hz), time_mode="fast")
    recorder = recorder_for(gateway, RecordParams(directory))
    gateway.endpoints.append(recorder)
    probe = Probe(recorder)
    started = time.perf_counter()
    gateway.run(bench_s)  # stops the recorder: the writer has written and closed the file
    wall = time.perf_counter() - started
    acquisition = gateway.acquisition
    blocks = acquisition.blocks_completed - probe.blocks_at_start
    path = directory / "run.tdms"
    size = path.stat().st_size
    result = verdict(probe, blocks, acquisition.block_samples, path)
    bench = gateway.clock.bench_time_s
    shutil.rmtree(directory)
    return {
        "run": "gateway fast, recorder only",
        "rate_hz": rate_hz,
        "data_mb_s": size / bench / MB,
        "mb_s": size / wall / MB,
        "x_rt": bench / wall,
        "x_rt_bare": bench / bare_wall,
        "writer_cpu": probe.writer_cpu_s / wall,
        "wall_s": wall,
        **result,
    }


def gateway_mdf4_run(folder: Path, bench_s: float) -> dict[str, Any]:
    """The default bench (its profile as is, with its CAN endpoint on a virtual bus) in
    fast mode recording MDF4 only: the default bench's MDF4 data rate."""
    from hilgw.launch import build_gateway

    directory = folder / "gateway-mdf4"
    gateway = build_gateway(
        None,
        time_mode="fast",
        can_interface="virtual",
        can_channel=f"bench-recording-{os.getpid()}",
        socketcand_port=0,
        modbus_port=-1,
        zenoh_listen="off",
        opcua_port=-1,
    )
    params = replace(RecordParams(directory).with_format("mdf4"), csv=False, can_log=False)
    recorder = recorder_for(gateway, params)
    gateway.endpoints.append(recorder)
    probe = Probe(recorder)
    started = time.perf_counter()
    gateway.run(bench_s)
    wall = time.perf_counter() - started
    acquisition = gateway.acquisition
    blocks = acquisition.blocks_completed - probe.blocks_at_start
    path = directory / "run.mf4"
    size = path.stat().st_size
    result = verdict(probe, blocks, acquisition.block_samples, path, reader=read_back_mdf4)
    bench = gateway.clock.bench_time_s
    frames = recorder.stats().get("can_frames", 0)
    shutil.rmtree(directory)
    return {
        "run": f"gateway fast, default bench, MDF4 ({frames / bench:.0f} CAN frames/s)",
        "rate_hz": float(acquisition.params.rcp_sample_rate_hz),
        "data_mb_s": size / bench / MB,
        "mb_s": size / wall / MB,
        "x_rt": bench / wall,
        "writer_cpu": probe.writer_cpu_s / wall,
        "wall_s": wall,
        **result,
    }


# -- MDF4: raw asammdf and the part writer alone --


def stream_data(rate_hz: float) -> tuple[Acquisition, Any, Any]:
    """The bench's acquisition at ``rate_hz`` and a second of SCP values (channels x
    rows) and RCP samples (channels x samples), random."""
    acquisition = Gateway(profile_at(rate_hz), time_mode="fast").acquisition
    rng = np.random.default_rng(1)
    values = rng.normal(size=(len(acquisition.scp.specs), round(1.0 / CYCLE_S)))
    waves = rng.normal(size=(len(acquisition.rcp.specs), round(rate_hz))).astype(np.float32)
    return acquisition, values, waves


def segments_row(run: str, rate_hz: float, size: int, segments: int, wall: float) -> dict[str, Any]:
    """A row of a writer fed one-second segments: ``size`` bytes in ``wall`` seconds."""
    return {
        "run": run,
        "rate_hz": rate_hz,
        "data_mb_s": size / segments / MB,
        "mb_s": size / wall / MB,
        "x_rt": segments / wall,
        "wall_s": wall,
    }


def raw_asammdf(folder: Path, rate_hz: float, seconds: float) -> dict[str, Any]:
    """asammdf appending a second at a time (``append`` then ``extend``), then ``save``."""
    from asammdf import MDF, Signal

    acquisition, values, waves = stream_data(rate_hz)
    scp = acquisition.scp.specs
    rcp = acquisition.rcp.specs
    rows, samples = values.shape[1], waves.shape[1]
    path = folder / "raw-asammdf.mf4"
    mdf = MDF(version="4.10")
    segments = 0
    started = time.perf_counter()
    while time.perf_counter() - started < seconds:
        t = segments + np.arange(1, rows + 1) / rows
        tr = segments + np.arange(samples) / rate_hz
        if segments == 0:
            mdf.append(
                [Signal(values[k], t, name=s.name, unit=s.unit) for k, s in enumerate(scp)],
                common_timebase=True,
            )
            mdf.append(
                [Signal(waves[k], tr, name=s.name, unit=s.unit) for k, s in enumerate(rcp)],
                common_timebase=True,
            )
        else:
            mdf.extend(0, [(t, None), *((values[k], None) for k in range(len(scp)))])
            mdf.extend(1, [(tr, None), *((waves[k], None) for k in range(len(rcp)))])
        segments += 1
    saved = mdf.save(path, overwrite=True)
    mdf.close()
    wall = time.perf_counter() - started
    size = Path(saved).stat().st_size
    Path(saved).unlink()
    return segments_row("raw asammdf, append/extend 1 s, save", rate_hz, size, segments, wall)


def mdf4_part_writer(folder: Path, rate_hz: float, seconds: float) -> dict[str, Any]:
    """:class:`Mdf4Part` alone, a prepared one-second batch written and fsynced at a time."""
    from hilgw.recording.batch import Batch, RcpBlock
    from hilgw.recording.layout import RecordingLayout
    from hilgw.recording.mdf4 import Mdf4Part

    acquisition, values, waves = stream_data(rate_hz)
    layout = RecordingLayout.of(acquisition, [])
    rows, samples = values.shape[1], waves.shape[1]
    block = acquisition.block_samples
    path = folder / "writer.mf4"
    segments = 0
    started = time.perf_counter()
    part = Mdf4Part(path, layout, {"name": "benchmark"}, can_log=False, start_epoch_s=0.0)
    status = np.zeros(len(layout.scp), dtype=np.uint16)
    while time.perf_counter() - started < seconds:
        batch = Batch.empty(rows, len(layout.scp))
        batch.scp_time_s[:] = segments + np.arange(1, rows + 1) / rows
        batch.scp_values[:] = values.T
        batch.scp_status[:] = status
        batch.rows = rows
        first = segments * samples
        batch.rcp = [
            RcpBlock(k, (first + j) / rate_hz, waves[:, j : j + block], first + j)
            for k, j in enumerate(range(0, samples, block))
        ]
        part.write(batch)
        part.sync()
        segments += 1
    part.close()
    wall = time.perf_counter() - started
    size = path.stat().st_size
    path.unlink()
    return segments_row(
        "MDF4 writer (Mdf4Part), 1 s batches, fsync each", rate_hz, size, segments, wall
    )


# -- the recorder driven directly --


class Readings:
    """What the recorder reads of an :class:`Acquisition`, prepared instead of computed:
    the real bench's channel specs, SCP readings as lists (as the SCP system keeps them),
    RCP blocks of ``rcp_block_s`` from a pool of prepared arrays."""

    def __init__(self, real: Acquisition, rate_hz: float, block_s: float) -> None:
        n_scp = len(real.scp.specs)
        rng = np.random.default_rng(2)
        self.registry = real.registry
        self.scp = SimpleNamespace(
            specs=real.scp.specs,
            values=rng.normal(size=n_scp).tolist(),
            status=[0] * n_scp,
            last_sampled=[0],  # every cycle samples (the bench has 1 kHz channels)
        )
        self.rcp = SimpleNamespace(specs=real.rcp.specs)
        self.params = SimpleNamespace(rcp_sample_rate_hz=rate_hz)
        self.block_samples = max(1, round(block_s * rate_hz))
        self.cycles_per_block = max(1, round(block_s / CYCLE_S))
        shape = (len(real.rcp.specs), self.block_samples)
        self.pool = [rng.normal(size=shape).astype(np.float32) for _ in range(4)]
        self.blocks_completed = 0
        self.latest_block: np.ndarray[Any, Any] | None = None
        self.latest_block_start_s = 0.0
        self.latest_block_first_sample = 0
        self.rcp_samples_skipped = 0  # prepared blocks never fall behind

    def stats(self) -> dict[str, int]:
        """What the recorder reports of the acquisition's RCP health (nothing to report)."""
        return {"rcp_blocks_completed": self.blocks_completed, "rcp_samples_skipped": 0}

    def advance(self, cycle: int) -> None:
        """The readings of cycle ``cycle`` (a block completes every cycles_per_block)."""
        self.scp.values[cycle % len(self.scp.values)] = float(cycle)
        if cycle % self.cycles_per_block == 0:
            n = self.blocks_completed
            self.latest_block_first_sample = n * self.block_samples
            self.latest_block_start_s = n * self.block_samples / self.params.rcp_sample_rate_hz
            self.latest_block = self.pool[n % len(self.pool)]
            self.blocks_completed = n + 1


def direct_run(
    folder: Path, real: Acquisition, commands: dict[str, float], rate_hz: float, seconds: float,
    paced: bool, record_format: str = "tdms",
) -> dict[str, Any]:  # fmt: skip
    """The recorder alone, its ``publish`` called every cycle: paced to a 1 ms wall cycle
    for ``seconds``, or flat out for ``seconds`` of wall time; ``record_format`` mdf4:
    the MDF4 file only (no CSV)."""
    readings = Readings(real, rate_hz, real.params.rcp_block_s)
    directory = folder / f"direct-{'paced' if paced else 'flat'}-{rate_hz:.0f}"
    bench_time = [0.0]
    params = RecordParams(directory)
    if record_format == "mdf4":
        params = replace(params.with_format("mdf4"), csv=False)
    recorder = RecorderEndpoint(
        params,
        readings,  # type: ignore[arg-type]
        dict(commands),
        bench_time_s=lambda: bench_time[0],
        root={"name": "benchmarks/recording.py"},
        realtime=paced,  # paced: shed when behind; flat out: the writer sets the pace
    )
    probe = Probe(recorder)
    recorder.start()
    publish = recorder.publish
    cycle = 0
    late_s = 0.0
    late_cycles = 0
    if paced:  # as the gateway runs in real time: the cyclic GC only between status lines
        gc.collect()
        gc.freeze()
        gc.disable()
    started = time.perf_counter()
    now: Callable[[], float] = time.perf_counter
    while True:
        cycle += 1
        elapsed = now() - started
        if paced:
            if cycle * CYCLE_S > seconds + 1e-9:
                break
            deadline = cycle * CYCLE_S  # the cycle's work is due at the end of its period
            lateness = elapsed - deadline - CYCLE_S
            late_s = max(late_s, lateness)
            late_cycles += lateness > 0.0
            if cycle % 1000 == 0:
                gc.collect(0)
            if elapsed < deadline:
                time.sleep(deadline - elapsed)
        elif elapsed >= seconds:
            break
        t_s = cycle * CYCLE_S
        bench_time[0] = t_s
        readings.advance(cycle)
        publish(t_s)
    produced_s = now() - started
    if paced:
        gc.enable()
        gc.unfreeze()
    recorder.stop()  # hands over the last batch and waits for the writer to close
    wall = time.perf_counter() - started
    drain = wall - produced_s
    bench = (cycle - 1) * CYCLE_S
    mdf4 = record_format == "mdf4"
    path = directory / ("run.mf4" if mdf4 else "run.tdms")
    size = path.stat().st_size
    on_time = not paced or (late_s < 0.05 and drain < recorder.params.flush_period_s)
    reader = read_back_mdf4 if mdf4 else read_back
    result = verdict(
        probe, readings.blocks_completed, readings.block_samples, path, on_time, reader
    )
    shutil.rmtree(directory)
    return {
        "run": f"recorder direct{', MDF4' if mdf4 else ''}, "
        f"{'paced 1 ms' if paced else 'flat out'}",
        "rate_hz": rate_hz,
        "data_mb_s": size / bench / MB,
        "mb_s": size / wall / MB,
        "x_rt": bench / wall,
        "writer_cpu": probe.writer_cpu_s / wall,
        "late_ms": late_s * 1e3,
        "late_cycles": late_cycles,
        "drain_s": drain,
        "wall_s": wall,
        **result,
    }


# -- the table --


def keeps_up(r: dict[str, Any]) -> str:
    if r["run"].endswith("flat out") or r["run"].startswith(
        "gateway fast"
    ):  # nothing to keep up with: the writer sets the pace
        return ("lossless" if r["lossless"] else "LOST") + (
            ", writer-bound" if r["submit_waits"] else ", cycle-bound"
        )
    return "yes" if r["keeps_up"] else "NO"


def print_table(rows: list[dict[str, Any]]) -> None:
    head = (
        "run", "RCP S/s/ch", "data MB/s", "MB/s", "x rt", "lost rows/samples",
        "shed/waits", "errors", "publish p50/p99/max us", "writer CPU s/s", "write ms max",
        "keeps up",
    )  # fmt: skip
    print("| " + " | ".join(head) + " |")
    print("|---|" + "---|" * (len(head) - 1))
    for r in rows:
        recorder = "rows" in r
        x_rt = f"{r['x_rt']:.2f}"
        if "x_rt_bare" in r:
            x_rt += f" ({r['x_rt_bare']:.2f})"
        if "late_ms" in r:
            x_rt += f", late max {r['late_ms']:.1f} ms"
            if "paced" in r["run"]:
                x_rt += f" ({r['late_cycles']} cycles > 1 ms)"
            x_rt += f", drain {r['drain_s']:.2f} s"
        cells = [
            r["run"],
            f"{r['rate_hz'] / 1000:g}k",
            f"{r['data_mb_s']:.1f}",
            f"{r['mb_s']:.1f}",
            x_rt,
            f"{r['lost_rows']}/{r['lost_samples']} of {r['rows']}/"
            f"{r['blocks'] * r['block_samples']}"
            if recorder
            else "-",
            f"{r['shed']}/{r['submit_waits']}" if recorder else "-",
            f"{r['write_errors']}+{r['blocks_missed']} missed" if recorder else "-",
            f"{r['p50_us']:.1f}/{r['p99_us']:.1f}/{r['max_us']:.0f}" if recorder else "-",
            f"{r['writer_cpu']:.2f}" if recorder else "-",
            str(r["write_ms_max"]) if recorder else "-",
            keeps_up(r) if recorder else "-",
        ]
        print("| " + " | ".join(cells) + " |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--raw-seconds", type=float, default=6.0)
    parser.add_argument("--bench-seconds", type=float, default=20.0)
    parser.add_argument("--flat-seconds", type=float, default=8.0)
    parser.add_argument("--paced-seconds", type=float, default=6.0)
    parser.add_argument("--dir", default=None, help="parent of the temporary directory")
    parser.add_argument("--mdf4-only", action="store_true", help="only the MDF4 rows")
    args = parser.parse_args()
    began = time.perf_counter()
    folder = Path(tempfile.mkdtemp(prefix="hilgw-bench-recording-", dir=args.dir))
    rows: list[dict[str, Any]] = []
    if args.mdf4_only:
        try:
            rows = mdf4_rows(folder, args)
        finally:
            shutil.rmtree(folder, ignore_errors=True)
        print_table(rows)
        print_mdf4_summary(rows)
        print(f"benchmark wall time {time.perf_counter() - began:.0f} s")
        return
    try:
        for fsync in (False, True):
            rows.append(raw_nptdms(folder, FLAT_RATE, args.raw_seconds, fsync))
        for rate in GATEWAY_RATES:
            rows.append(gateway_run(folder, rate, args.bench_seconds))
        template = Gateway(profile_at(FLAT_RATE), time_mode="fast")
        real, commands = template.acquisition, template.commands.values
        rows.append(direct_run(folder, real, commands, FLAT_RATE, args.flat_seconds, False))
        for rate in PACED_RATES:
            rows.append(direct_run(folder, real, commands, rate, args.paced_seconds, True))
        rows += mdf4_rows(folder, args)
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    n_scp = len(real.scp.specs)
    print(
        f"{n_scp} SCP channels (float64 + uint16 status) a row per 1 ms, 24 RCP float32 at "
        f"S/s per channel; {os.cpu_count()} CPUs; files under {folder.parent}"
    )
    print_table(rows)
    raw = rows[0]["mb_s"]
    raw_fsync = rows[1]["mb_s"]
    flat = next(r for r in rows if r["run"].endswith("flat out"))
    paced_ok = [r for r in rows if r["run"].endswith("paced 1 ms") and r["keeps_up"]]
    print(
        f"recorder flat out / raw npTDMS: {flat['mb_s'] / raw:.2f}x "
        f"({flat['mb_s']:.1f} vs {raw:.1f} MB/s; vs fsync each segment "
        f"{flat['mb_s'] / raw_fsync:.2f}x of {raw_fsync:.1f} MB/s)"
    )
    if paced_ok:
        best = max(paced_ok, key=lambda r: r["data_mb_s"])
        print(
            f"highest sustained in real time without loss: {best['data_mb_s']:.1f} MB/s "
            f"(RCP {best['rate_hz'] / 1000:g}k S/s x 24 + SCP), "
            f"writer CPU {best['writer_cpu']:.2f} s/s"
        )
    else:
        print("highest sustained in real time without loss: none of the paced loads")
    print_mdf4_summary(rows)
    print(f"benchmark wall time {time.perf_counter() - began:.0f} s")


def mdf4_rows(folder: Path, args: argparse.Namespace) -> list[dict[str, Any]]:
    """The MDF4 rows: raw asammdf and the part writer back to back (the same machine
    state), the recorder flat out, the default bench."""
    rows = [
        raw_asammdf(folder, FLAT_RATE, args.raw_seconds),
        mdf4_part_writer(folder, FLAT_RATE, args.raw_seconds),
    ]
    template = Gateway(profile_at(FLAT_RATE), time_mode="fast")
    real, commands = template.acquisition, template.commands.values
    rows.append(direct_run(folder, real, commands, FLAT_RATE, args.flat_seconds, False, "mdf4"))
    for rate in PACED_RATES[:3]:  # in real time: shed when behind, and late cycles
        rows.append(direct_run(folder, real, commands, rate, args.paced_seconds, True, "mdf4"))
    rows.append(gateway_run(folder, 0.0, args.bench_seconds, "mdf4"))
    return rows


def print_mdf4_summary(rows: list[dict[str, Any]]) -> None:
    raw = next(r for r in rows if r["run"].startswith("raw asammdf"))
    writer = next(r for r in rows if r["run"].startswith("MDF4 writer"))
    flat = next(r for r in rows if r["run"] == "recorder direct, MDF4, flat out")
    bench = next(r for r in rows if "default bench, MDF4" in r["run"])
    print(
        f"MDF4 writer / raw asammdf: {writer['mb_s'] / raw['mb_s']:.2f}x "
        f"({writer['mb_s']:.1f} vs {raw['mb_s']:.1f} MB/s; goal >= 0.7x); recorder flat "
        f"out MDF4 / raw asammdf {flat['mb_s'] / raw['mb_s']:.2f}x ({flat['mb_s']:.1f} MB/s)"
    )
    paced = [r for r in rows if r["run"] == "recorder direct, MDF4, paced 1 ms" and r["keeps_up"]]
    if paced:
        best = max(paced, key=lambda r: r["data_mb_s"])
        print(
            f"MDF4 highest sustained in real time without loss: {best['data_mb_s']:.1f} MB/s "
            f"(RCP {best['rate_hz'] / 1000:g}k S/s x 24 + SCP), "
            f"{best['data_mb_s'] / bench['data_mb_s']:.1f}x the default bench's"
        )
    print(
        f"MDF4 writer / the default bench's MDF4 data rate: "
        f"{writer['mb_s'] / bench['data_mb_s']:.1f}x ({bench['data_mb_s']:.2f} MB per bench "
        f"second; goal >= 10x); recorder flat out {flat['mb_s'] / bench['data_mb_s']:.1f}x"
    )


if __name__ == "__main__":
    main()
