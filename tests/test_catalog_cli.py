"""The run catalog through the commands: ``hilgw simulate``/``run`` register, ``hilgw
runs`` reads; on SQLite and on a PostgreSQL server started for the session."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from catalog_fixtures import postgres, url
from hilgw.catalog.records import ENDED_WITHOUT_STOP, RunQuery
from hilgw.catalog.store import Catalog
from hilgw.cli import main

__all__ = ["postgres", "url"]  # the fixtures, used by name

HILGW = [sys.executable, "-m", "hilgw.cli"]
SIMULATE = ["simulate", "--scenario", "quick-tour", "--no-plot", "--quiet"]


def listed(catalog: str, capsys: pytest.CaptureFixture[str], *filters: str) -> list[dict]:
    assert main(["runs", "list", "--catalog", catalog, "--json", *filters]) == 0
    runs: list[dict] = json.loads(capsys.readouterr().out)
    return runs


def test_two_simulations_finishing_at_once_are_both_registered(url: str, tmp_path: Path) -> None:
    runs = [
        subprocess.Popen(
            [*HILGW, *SIMULATE, "--out", str(tmp_path / f"out{k}"), "--catalog", url],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
        )
        for k in range(2)
    ]
    for run in runs:
        _, err = run.communicate(timeout=120)
        assert run.returncode == 0, err
        assert "warning" not in err
    with Catalog(url) as catalog:
        found = catalog.runs()
        assert len(found) == 2
        assert all(r.status == "completed" and r.passed and r.assertions == 11 for r in found)
        folders = sorted(catalog.get(r.id).folders[0] for r in found)
        assert folders == [str(tmp_path / "out0"), str(tmp_path / "out1")]
        files = {Path(f.path).name for f in catalog.get(found[0].id).files}
        assert {"run.csv", "summary.json", "junit.xml", "report.json"} <= files


def test_a_killed_run_shows_as_ended_without_stop_with_its_files(url: str, tmp_path: Path) -> None:
    record = tmp_path / "rec"
    command = [*HILGW, "run", "--socketcand-port", "0", "--modbus-port", "-1", "--opcua-port"]
    command += ["-1", "--zenoh-listen", "off", "--quiet", "--record", str(record)]
    command += ["--catalog", url]
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 60
        with Catalog(url) as catalog:
            while time.monotonic() < deadline:
                runs = catalog.runs()
                if runs and (record / "run.tdms").is_file():
                    break
                assert process.poll() is None, "hilgw run ended by itself"
                time.sleep(0.2)
            assert runs and runs[0].status == "running"
            process.send_signal(signal.SIGKILL)
            process.wait(10)
            shown = catalog.get(runs[0].id)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait(10)
    assert shown.summary.status == ENDED_WITHOUT_STOP
    assert shown.summary.ended_wall_s is None
    assert shown.host == socket.gethostname() and shown.pid == process.pid
    assert shown.transports and shown.summary.controller == "internal"
    names = {Path(f.path).name for f in shown.files}
    assert "run.tdms" in names and all(f.bytes >= 0 for f in shown.files)


def test_a_run_registers_how_it_ended(url: str, tmp_path: Path) -> None:
    command = [*HILGW, "run", "--socketcand-port", "0", "--modbus-port", "-1", "--opcua-port"]
    command += ["-1", "--zenoh-listen", "off", "--quiet", "--time-mode", "fast"]
    command += ["--duration", "2", "--out", str(tmp_path / "out"), "--catalog", url]
    done = subprocess.run(command, capture_output=True, text=True, timeout=120, check=False)
    assert done.returncode == 0, done.stderr
    with Catalog(url) as catalog:
        (run,) = catalog.runs()
        record = catalog.get(run.id)
    # --duration ended the quick tour in its first step: stopped, not passed
    assert (run.command, run.status, run.scenario, run.passed) == (
        "run",
        "stopped",
        "quick-tour",
        False,
    )
    assert run.assertions == 3 and run.failed_assertions == 0
    assert record.bench_end_s == pytest.approx(2.0)
    assert record.timing is not None and {"cycles", "lateness_max_ms"} <= set(record.timing)
    assert record.transports == ("can",)
    assert {Path(f.path).name for f in record.files} >= {"run.csv", "report.json"}


def test_simulate_then_the_runs_commands(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    catalog = str(tmp_path / "runs.sqlite")
    cold, warm = tmp_path / "cold", tmp_path / "warm"
    # the quick tour's first mode misses its band at -40 °C: one run fails, one passes
    for out, ambient, code in ((cold, "-40", 1), (warm, "15", 0)):
        argv = [*SIMULATE, "--out", str(out), "--ambient-c", ambient, "--catalog", catalog]
        assert main(argv) == code
    capsys.readouterr()
    runs = listed(catalog, capsys)
    assert [r["ambient_c"] for r in runs] == [15.0, -40.0]  # newest first
    assert [(r["passed"], r["status"], r["assertions"]) for r in runs] == [
        (True, "completed", 11),
        (False, "failed", 11),
    ]
    cold_id = listed(catalog, capsys, "--ambient-max", "-40", "--verdict", "failed")[0]["id"]
    assert cold_id == runs[1]["id"] and runs[1]["failed_assertions"] == 2
    assert listed(catalog, capsys, "--ambient-max", "-40", "--verdict", "passed") == []
    assert listed(catalog, capsys, "--scenario", "quick-tour", "--bench", "nobody") == []
    # a comparison of the two runs' records attaches its Theil table to both
    assert (
        main(["compare", str(cold / "run.csv"), str(warm / "run.csv"), "--catalog", catalog]) == 0
    )
    assert capsys.readouterr().out.count("registered the comparison with run") == 2
    assert main(["runs", "show", cold_id[:8], "--catalog", catalog]) == 0
    shown = capsys.readouterr().out
    assert f"run {cold_id} (simulate): failed" in shown
    assert "ambient -40 °C" in shown and "FAIL nominal mode 12 MW" in shown
    assert "compare (measured)" in shown and "n_t_rpm: C_T" in shown
    assert str(cold / "run.csv") in shown
    assert main(["runs", "compare", cold_id[:8], runs[0]["id"][:8], "--catalog", catalog]) == 0
    side_by_side = capsys.readouterr().out
    assert "* ambient °C" in side_by_side and "C_T n_t_rpm" in side_by_side
    export, copies = tmp_path / "export.json", tmp_path / "copies"
    argv = ["runs", "export", cold_id, "-o", str(export), "--files", str(copies)]
    assert main([*argv, "--catalog", catalog]) == 0
    record = json.loads(export.read_text())
    assert record["id"] == cold_id and record["ambient_c"] == -40.0
    assert len(record["verdicts"]) == 11 and record["comparisons"][0]["channels"]
    assert (copies / "cold" / "summary.json").read_bytes() == (cold / "summary.json").read_bytes()


def test_a_catalog_that_cannot_be_opened_does_not_stop_the_run(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    with socket.socket() as probe:  # a port nothing listens on
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    down = f"postgresql://nobody:secret@127.0.0.1:{port}/runs"
    masked = f"postgresql://nobody:***@127.0.0.1:{port}/runs"  # no password in a log
    for catalog, shown in ((down, masked), ("ftp://example/runs", "ftp://example/runs")):
        assert main([*SIMULATE, "--out", str(tmp_path / "out"), "--catalog", catalog]) == 0
        err = capsys.readouterr().err
        assert err.count(f"warning: run catalog {shown}: cannot open") == 1, err
    assert main(["runs", "list", "--catalog", down]) == 2
    err = capsys.readouterr().err
    assert masked in err and "secret" not in err


def test_catalog_none_registers_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    catalog = tmp_path / "runs.sqlite"
    monkeypatch.setenv("HILGW_CATALOG", str(catalog))
    assert main([*SIMULATE, "--out", str(tmp_path / "a"), "--catalog", "none"]) == 0
    assert not catalog.exists()
    monkeypatch.setenv("HILGW_CATALOG", "none")
    assert main([*SIMULATE, "--out", str(tmp_path / "b")]) == 0
    assert not catalog.exists()
    assert main(["runs", "list"]) == 2
    assert "the catalog is off" in capsys.readouterr().err
    monkeypatch.setenv("HILGW_CATALOG", str(catalog))  # the variable is the default
    assert main([*SIMULATE, "--out", str(tmp_path / "c")]) == 0
    with Catalog(str(catalog)) as opened:
        assert len(opened.runs(RunQuery(scenario="quick-tour"))) == 1


def test_the_session_registers_in_a_temporary_catalog(run_catalog: str) -> None:
    assert os.environ["HILGW_CATALOG"] == run_catalog
    assert not run_catalog.startswith(str(Path.home() / ".local"))
