"""The README's first command as a new user runs it: ``hilgw run --duration 60``.

Its first minute has to show the product: the default scenario (the quick tour) starts
in the static mode at a Table-2 point, so the status line shows the free turbine turning
from the first second, and the tour's verdicts come before the minute is over. The
integer counters and the offline run of the same tour are checked here too.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import pytest

#: the README's first command; fixed ports replaced by free ones or none, so a bench or
#: a test elsewhere on this machine does not make it fail (the rest as the README has it)
RUN = [sys.executable, "-m", "hilgw.cli", "run"]
PORTS = [
    *("--opcua-port", "-1", "--modbus-port", "0", "--socketcand-port", "0"),
    *("--zenoh-listen", "off"),
]
QUICK_START = [*RUN, "--duration", "60", *PORTS]
SIMULATE = [sys.executable, "-m", "hilgw.cli", "simulate"]
OFFLINE = ["--no-plot", "--quiet", "--ambient-c", "15"]
#: the run itself lasts at most 60 s; the interpreter, the imports and the endpoints
#: take a few seconds more on a loaded CI machine
STARTUP_ALLOWANCE_S = 30.0
STATUS = re.compile(r"t=\s*(?P<t>[\d.]+)s \w+ n_FR=\s*(?P<n_fr>[-\d.]+) ")
VERDICT = re.compile(
    r"^scenario (?P<name>.+): (?P<passed>\d+) of (?P<total>\d+) assertions passed$"
)
TIMING = re.compile(r"^timing: (?P<fields>.+)$")


@dataclass(frozen=True)
class QuickStart:
    """What the quick start printed, and when the first turning status line came."""

    returncode: int
    stdout: str
    stderr: str
    wall_s: float
    first_turning_s: float | None


@pytest.fixture(scope="module")
def quick_start(tmp_path_factory: pytest.TempPathFactory) -> QuickStart:
    """One real-time run of the quick start for every test of it (it takes a minute)."""
    stdout_path = tmp_path_factory.mktemp("quick-start") / "stdout.txt"
    started = time.monotonic()
    first_turning_s: float | None = None
    lines: list[str] = []
    with stdout_path.open("w", encoding="utf-8") as stdout:
        process = subprocess.Popen(QUICK_START, stdout=stdout, stderr=subprocess.PIPE, text=True)
        assert process.stderr is not None
        try:
            for line in process.stderr:  # the status line, one a line: stderr is no tty
                lines.append(line)
                match = STATUS.search(line)
                if first_turning_s is None and match and float(match["n_fr"]) > 1000.0:
                    first_turning_s = time.monotonic() - started
                if time.monotonic() - started > 60.0 + STARTUP_ALLOWANCE_S:
                    break
            process.wait(timeout=30)
        finally:
            if process.poll() is None:
                process.kill()
                process.wait()
    return QuickStart(
        returncode=process.returncode,
        stdout=stdout_path.read_text(encoding="utf-8"),
        stderr="".join(lines),
        wall_s=time.monotonic() - started,
        first_turning_s=first_turning_s,
    )


def test_quick_start_shows_the_free_turbine_turning_within_the_minute(
    quick_start: QuickStart,
) -> None:
    assert quick_start.returncode == 0, quick_start.stderr[-2000:]
    assert quick_start.first_turning_s is not None, quick_start.stderr[-2000:]
    assert quick_start.first_turning_s < 60.0 + STARTUP_ALLOWANCE_S
    assert quick_start.wall_s < 60.0 + STARTUP_ALLOWANCE_S


def test_quick_start_ends_with_a_passing_verdict(quick_start: QuickStart) -> None:
    verdicts = [m for m in map(VERDICT.match, quick_start.stdout.splitlines()) if m]
    assert len(verdicts) == 1, quick_start.stdout
    verdict = verdicts[0]
    assert verdict["name"] == "quick tour"
    assert int(verdict["total"]) >= 1
    assert verdict["passed"] == verdict["total"], quick_start.stdout
    assert "FAILED" not in quick_start.stdout
    assert "NOT FINISHED" not in quick_start.stdout  # the tour fits in the minute


def test_quick_start_prints_counts_as_integers(quick_start: QuickStart) -> None:
    lines = [m for m in map(TIMING.match, quick_start.stdout.splitlines()) if m]
    assert len(lines) == 1, quick_start.stdout
    fields = dict(item.split("=", 1) for item in lines[0]["fields"].split(", "))
    assert re.fullmatch(r"\d+", fields["cycles"]), fields
    assert re.fullmatch(r"\d+", fields["overruns"]), fields
    assert int(fields["cycles"]) > 1000  # 45 s at 1 kHz, less what a loaded machine misses
    assert re.fullmatch(r"\d+\.\d{3}", fields["lateness_p99_ms"]), fields  # a duration


def test_status_json_counts_are_integers_and_a_short_run_says_how_far_it_got(
    tmp_path: Path,
) -> None:
    """``--status-json``: counts as JSON integers, durations as numbers. A duration that
    ends the tour early (here in its 3rd step, the maximum mode's checks) says what
    share ran, where it ended and how many assertions it did not reach."""
    status = tmp_path / "status.json"
    done = subprocess.run(
        [*RUN, "--duration", "22", *PORTS, "--quiet", "--status-json", str(status)],
        capture_output=True,
        text=True,
        timeout=22 + 60,
        check=False,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    timing = json.loads(status.read_text(encoding="utf-8"))["timing"]
    assert type(timing["cycles"]) is int and timing["cycles"] > 1000  # a loaded CI misses some
    assert type(timing["overruns"]) is int
    assert isinstance(timing["work_p99_ms"], float)
    assert re.search(r"^timing: cycles=\d+, overruns=\d+, ", done.stdout, re.M), done.stdout
    assert re.search(r"^scenario quick tour: 7 of 7 assertions passed$", done.stdout, re.M)
    assert re.search(
        r"^scenario progress: 22\.0 s of the 45 s planned \(49 %\); 2 of 5 steps complete, "
        r"step 3 'maximum mode 13 MW' cut short, 2 steps \(4 assertions\) not reached; "
        r"to run all of it: without --duration .* hilgw simulate --scenario quick-tour ",
        done.stdout,
        re.M,
    ), done.stdout


def test_quick_tour_passes_offline(tmp_path: Path) -> None:
    """The same tour offline at +15 °C, as the README's simulate command runs it."""
    out = tmp_path / "qt"
    done = subprocess.run(
        [*SIMULATE, "--scenario", "quick-tour", "--out", str(out), *OFFLINE],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    assert "all checks passed" in done.stdout
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    assert summary["passed"] is True
    assert [mode["passed"] for mode in summary["modes"] if mode["checked"]] == [True] * 3


CUT_SHORT = """\
name: cut-short
description: a window that opens after the run's --duration
start: {speed_rpm: 6500, power_kw: 12000}
steps:
  - name: hold
    duration_s: 60
    governor: {mode: power, power_kw: 12000}
    dynamometer: {mode: speed, speed_rpm: 6500}
    expect:
      - {value: plant.n_fr_rpm, within: [6400, 6600], how: always, after_s: 1, for_s: 2}
      - {value: plant.n_fr_rpm, within: [6400, 6600], how: always, after_s: 40}
"""


def test_a_window_the_run_never_reached_is_not_a_failure(tmp_path: Path) -> None:
    """Cut short by --duration, an assertion whose window had not opened is reported as not
    reached (with the steps that did not run), not failed for having no samples."""
    scenario = tmp_path / "cut-short.yaml"
    scenario.write_text(CUT_SHORT, "utf-8")
    done = subprocess.run(
        [*RUN, "--scenario", str(scenario), "--duration", "6", "--time-mode", "fast", *PORTS],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    out = done.stdout + done.stderr
    assert "no samples" not in out
    verdict = next(m for line in out.splitlines() if (m := VERDICT.match(line)))
    assert (verdict["passed"], verdict["total"]) == ("1", "1"), out  # the one it saw
    assert "(1 assertions) not reached" in out, out
    assert done.returncode == 0, out
