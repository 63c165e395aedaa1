"""``hilgw run`` end to end: a clean stop after a duration and on SIGINT/SIGTERM."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from pymodbus.client import ModbusTcpClient

from hilgw.launch import build_gateway
from hilgw.runtime.gateway import Gateway
from hilgw.runtime.timing import LatenessStats

RUN = [
    *(sys.executable, "-m", "hilgw.cli", "run", "--socketcand-port", "0", "--modbus-port", "0"),
    *("--zenoh-listen", "off"),
]


def test_fast_run_writes_its_status(tmp_path: Path) -> None:
    status = tmp_path / "status.json"
    done = subprocess.run(
        [*RUN, "--time-mode", "fast", "--duration", "2", "--quiet", "--status-json", str(status)],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    assert "virtual bus" in done.stderr  # no AF_CAN here: said in the log
    record = json.loads(status.read_text())
    assert record["status"]["bench_time_s"] == pytest.approx(2.0)
    assert record["endpoints"]["can"]["sent"] > 500
    assert record["status"]["n_t_rpm"] > 0.0  # the internal start-up program is running
    # the duration ends the run inside the Table-2 program: said plainly, not a failure
    assert re.search(
        r"NOT FINISHED: run ended at 2\.0 s in step '[^']+' \(1 of \d+\); "
        r"the rest of the scenario did not run",
        done.stdout,
    ), done.stdout


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_signal_stops_the_realtime_run_cleanly(tmp_path: Path, sig: signal.Signals) -> None:
    status = tmp_path / "status.json"
    process = subprocess.Popen(
        [*RUN, "--status-json", str(status)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    assert process.stderr is not None
    deadline = time.monotonic() + 60
    seen = ""
    while "misses=" not in seen and time.monotonic() < deadline:  # the live status line
        seen += process.stderr.readline()
    time.sleep(0.5)
    process.send_signal(sig)
    out, _ = process.communicate(timeout=30)
    assert process.returncode == 0
    assert "timing: cycles=" in out
    record = json.loads(status.read_text())
    assert record["status"]["bench_time_s"] > 0.5
    assert record["timing"]["cycles"] > 400
    # the lateness histogram itself: what the summary says, for pooling runs afterwards
    run = LatenessStats.from_histogram(record["lateness_histogram"])
    assert run.count == record["timing"]["cycles"]
    assert run.summary()["lateness_p99_ms"] == pytest.approx(record["timing"]["lateness_p99_ms"])
    # the drift the run had (stalls are skipped, so within a cycle or two of 1 ms), not
    # the shutdown's time between the last cycle and the report
    assert 0.0 <= record["timing"]["max_drift_ms"] <= 2.0
    assert abs(record["drift_s"]) <= 0.002


def test_quick_start_main_job() -> None:
    """The README's first quick-start command, shortened: the defaults in real time."""
    done = subprocess.run(
        [sys.executable, "-m", "hilgw.cli", "run", "--duration", "2"],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    assert "socketcand server on 127.0.0.1:29536" in done.stderr
    assert "Modbus TCP server on 127.0.0.1:5020 (device id 1)" in done.stderr
    assert "Zenoh peer on tcp/127.0.0.1:7447 under hilgw/gpu12-hb/ (scouting off)" in done.stderr
    assert "misses=" in done.stderr  # the live status line
    assert "timing: cycles=" in done.stdout


def realtime_gateway(name: str, **options: int) -> Gateway:
    """A real-time gateway on its own virtual bus, CAN only."""
    return build_gateway(
        None,
        time_mode="realtime",
        can_interface="virtual",
        can_channel=f"{name}-{os.getpid()}",
        socketcand_port=0,
        modbus_port=-1,
        zenoh_listen="off",
        **options,  # type: ignore[arg-type]
        opcua_port=-1,
    )


def test_rt_priority_puts_the_cycle_under_sched_fifo_and_restores_it(
    caplog: pytest.LogCaptureFixture,
) -> None:
    """--rt-priority: the cycle thread runs under SCHED_FIFO while the gateway runs."""
    gateway = realtime_gateway("rt", realtime_priority=20)
    seen: list[tuple[int, int]] = []
    gateway.on_status = lambda _: seen.append(
        (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority)
    )
    before = os.sched_getscheduler(0)
    gateway.run(1.2)
    assert seen
    if any("refused" in record.message for record in caplog.records):  # not root here
        assert all(policy == before for policy, _ in seen)
    else:
        assert all(entry == (os.SCHED_FIFO, 20) for entry in seen)
    assert os.sched_getscheduler(0) == before  # restored after the run


def start_run(*options: str) -> tuple[subprocess.Popen[str], int]:
    """``hilgw run`` in a child process, once its Modbus server is up; (process, port)."""
    process = subprocess.Popen(
        [*RUN, *options], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    assert process.stderr is not None
    port = 0
    deadline = time.monotonic() + 60
    while not port and time.monotonic() < deadline:
        line = process.stderr.readline()
        if "Modbus TCP server on 127.0.0.1:" in line:
            port = int(line.split("127.0.0.1:")[1].split()[0])
    assert port, "hilgw run did not start its Modbus server"
    return process, port


def test_run_serves_modbus_and_reports_its_server_counters(tmp_path: Path) -> None:
    """hilgw run starts the profile's Modbus endpoint; the status JSON carries its counters."""
    status = tmp_path / "status.json"
    process, port = start_run("--duration", "4", "--quiet", "--status-json", str(status))
    client = ModbusTcpClient("127.0.0.1", port=port)
    assert client.connect()
    answers = [client.read_input_registers(0, count=10, device_id=1) for _ in range(6)]
    client.close()
    out, _ = process.communicate(timeout=60)
    assert process.returncode == 0
    assert all(not answer.isError() for answer in answers)
    modbus = json.loads(status.read_text())["endpoints"]["modbus"]
    assert modbus["server_requests"] == 6
    assert modbus["server_connections"] == 1
    assert "modbus: " in out and "server_requests=6" in out


def _affinities(pid: int) -> dict[int, set[int]]:
    """CPU sets of every thread of a process (threads that end meanwhile are left out)."""
    found: dict[int, set[int]] = {}
    for name in os.listdir(f"/proc/{pid}/task"):
        try:
            found[int(name)] = os.sched_getaffinity(int(name))
        except OSError:
            continue
    return found


def test_cycle_cpu_gives_the_cycle_a_cpu_of_its_own_and_moves_the_rest() -> None:
    """--cycle-cpu: seen from outside, one thread on that CPU, the others and the Modbus
    server process on the remaining ones."""
    mask = os.sched_getaffinity(0)
    cpu = max(mask)
    process, _ = start_run("--duration", "8", "--quiet", "--cycle-cpu", str(cpu))
    # the Modbus server is up; the loop (and so the placement) starts once every endpoint
    # has (the OPC UA server process takes a second or two more)
    deadline = time.monotonic() + 30
    threads = _affinities(process.pid)
    while {cpu} not in threads.values() and time.monotonic() < deadline and len(mask) > 1:
        time.sleep(0.2)
        threads = _affinities(process.pid)
    time.sleep(0.5)  # threads started since are placed at the next status line
    threads = _affinities(process.pid)
    children = [
        int(pid)
        for tid in threads
        for pid in Path(f"/proc/{process.pid}/task/{tid}/children").read_text().split()
    ]
    child_threads = {tid: cpus for pid in children for tid, cpus in _affinities(pid).items()}
    _, err = process.communicate(timeout=60)
    assert process.returncode == 0, err
    if len(mask) < 2:  # one CPU: nothing to place, said in the log
        assert "not usable" in err
        return
    assert children, "the Modbus server runs in a child process"
    assert [cpus for cpus in threads.values() if cpus == {cpu}] == [{cpu}], threads
    assert all(cpus == mask - {cpu} for cpus in threads.values() if cpus != {cpu}), threads
    assert child_threads and all(cpus == mask - {cpu} for cpus in child_threads.values())


def test_cycle_cpu_out_of_the_mask_is_refused_with_a_warning(
    caplog: pytest.LogCaptureFixture,
) -> None:
    gateway = realtime_gateway("cpu", cycle_cpu=4096)
    seen: list[set[int]] = []
    gateway.on_status = lambda _: seen.append(os.sched_getaffinity(0))
    before = os.sched_getaffinity(0)
    gateway.run(0.6)
    assert seen and all(cpus == before for cpus in seen)
    assert any("cycle CPU 4096 not usable" in r.message for r in caplog.records)
