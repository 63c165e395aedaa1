"""Bad start-up input, through the console script: one error line naming what is wrong, exit 2.

Every case runs ``python -m hilgw.cli`` as a user would and checks the exit code, that
stderr is exactly one line without a traceback, and that the line names the option or
file and the field. ``hilgw run`` cases fail before anything starts (no bus, no server).
"""

from __future__ import annotations

import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from hilgw.cli import main
from hilgw.files import MAX_ALIAS_NODES
from hilgw.profile.loader import load_profile
from hilgw.scenarios.loader import load_scenario

HILGW = (sys.executable, "-m", "hilgw.cli")
#: ``run`` without endpoints on fixed ports, in case a case got past its check
RUN = ("run", "--socketcand-port", "0", "--modbus-port", "-1", "--zenoh-listen", "off")
RUN_QUIET = (*RUN, "--quiet", "--duration", "1", "--time-mode", "fast")

#: the classic "billion laughs": 10 levels, each ten aliases of the one before (10^9 lols)
BILLION_LAUGHS = 'lol0: &lol0 "lol"\n' + "".join(
    f"lol{k}: &lol{k} [{', '.join([f'*lol{k - 1}'] * 10)}]\n" for k in range(1, 10)
)
SCENARIO = (
    "name: s\nsteps:\n  - {name: a, duration_s: 10, governor: {mode: power, power_kw: 5000}}\n"
)
PARAMETERISED = 'name: s\nparameters: {hold: 10}\nsteps:\n  - {name: a, duration_s: "${hold}"}\n'
FIXTURES = Path(__file__).parent / "fixtures"
OK_CSV = "time_s,n_t_rpm\n0,9000\n1,9100\n2,9200\n"


def _profile(edit: tuple[str, str]) -> str:
    """The bundled bench's profile text with one exact edit (which must apply)."""
    text = (FIXTURES / "gpu12-hydrobrake-flat.yaml").read_text()
    old, new = edit
    assert text.count(old) == 1, old
    return text.replace(old, new)


def _write_inputs(folder: Path) -> None:
    """Every bad (and a few good) input file the cases below name."""
    files = {
        "bomb.yaml": BILLION_LAUGHS,
        "deep.yaml": "name: " + "[" * 200 + "]" * 200 + "\n",
        "recursive.yaml": "name: &a [1, *a]\nsteps: []\n",
        "fast.yaml": "name: s\nstart: {speed_rpm: 1e9, power_kw: 5000}\n"
        + SCENARIO.split("\n", 1)[1],
        "long.yaml": "name: s\nsteps:\n  - {name: a, duration_s: 1e12}\n",
        "soak.yaml": "name: s\nsteps:\n"
        + "".join(f"  - {{name: s{k}, duration_s: 100000}}\n" for k in range(2)),
        "nan.yaml": SCENARIO.replace("power_kw: 5000", "power_kw: .nan"),
        "param.yaml": PARAMETERISED,
        "ok.yaml": SCENARIO,
        "ok.csv": OK_CSV,
        "one-row.csv": "time_s,n_t_rpm\n0,9000\n",
        "repeated.csv": "time_s,n_t_rpm\n0,9000\n1,9100\n1,9150\n2,9200\n",
        "nan-time.csv": "time_s,n_t_rpm\n0,9000\nnan,9100\n2,9200\n",
        "inf.csv": "time_s,n_t_rpm\n0,9000\n1,inf\n2,9200\n",
        "falling-range.yaml": _profile(
            (
                "{name: a_diz_deg, unit: deg, range: [0, 60]",
                "{name: a_diz_deg, unit: deg, range: [60, 0]",
            )
        ),
        "collide.yaml": _profile(("command_base_id: 0x100", "command_base_id: 0x200")),
        "nan-profile.yaml": _profile(("stop_rate_rpm_s: 500.0", "stop_rate_rpm_s: .nan")),
        "bad-load.csv": "parameter,value,unit\nkind,hydraulic_brake,\nmap,1 2|3|4,\n",
        "a-file": "not a folder\n",
    }
    for name, text in files.items():
        (folder / name).write_text(text, encoding="utf-8")
    latin1 = "name: Prüfstand\nsteps: []\n".encode("latin-1")
    (folder / "latin1.yaml").write_bytes(latin1)
    (folder / "latin1.csv").write_bytes("time_s,n_t_rpm\n0,9000\n1,9100 # Prüf\n".encode("latin-1"))
    for name in ("huge.yaml", "huge.csv"):
        with (folder / name).open("wb") as handle:
            handle.truncate(8 * 1024**3)  # sparse: 8 GiB that take no disk
    (folder / "a-dir").mkdir()


def _hilgw(folder: Path, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [*HILGW, *args], cwd=folder, capture_output=True, text=True, timeout=60, check=False
    )


CASES = [
    # ports
    (["run", "--modbus-port", "70000"], ["--modbus-port", "70000", "65535"]),
    (["run", "--socketcand-port", "-5"], ["--socketcand-port", "-5"]),
    (["controller", "--port", "0"], ["--port", "0"]),
    (["controller", "--modbus-port", "99999"], ["--modbus-port", "99999"]),
    # numbers typed on the command line
    (["steady", "--speed-rpm", "nan", "--power-kw", "5000"], ["--speed-rpm", "'nan'", "finite"]),
    (["steady", "--power-kw", "inf"], ["--power-kw", "finite"]),
    (["steady", "--speed-rpm", "1e9", "--power-kw", "5000"], ["--speed-rpm", "1e9"]),
    (["simulate", "--solver-step", "0"], ["--solver-step", "0"]),
    (["simulate", "--save-step", "-0.1"], ["--save-step"]),
    (["simulate", "--ambient-c", "1e6"], ["--ambient-c", "1e6"]),
    ([*RUN, "--duration", "nan"], ["--duration", "finite"]),
    ([*RUN_QUIET, "--rt-priority", "0"], ["--rt-priority", "1..99"]),
    ([*RUN_QUIET, "--start-speed-rpm", "1e9"], ["--start-speed-rpm"]),
    ([*RUN_QUIET, "--bench-id", "a/b"], ["--bench-id", "a/b"]),
    ([*RUN_QUIET, "--bench-id", "ab\n"], ["--bench-id", "'ab"]),
    (["compare", "ok.csv", "ok.csv", "--operating-point-s", "nan"], ["--operating-point-s"]),
    (["replay", "ok.csv", "--out", "o.csv", "--speed-exponent", "inf"], ["--speed-exponent"]),
    (["controller", "--period", "0"], ["--period"]),
    (["simulate", "--scenario", "ok.yaml", "--param", "nosuch=1"], ["--param", "nosuch", "known"]),
    (["simulate", "--scenario", "param.yaml", "--param", "hold=nan"], ["hold", "finite"]),
    # YAML that expands, nests or refers to itself without bound
    (["simulate", "--scenario", "bomb.yaml"], ["bomb.yaml", "aliases expand"]),
    ([*RUN_QUIET, "--scenario", "bomb.yaml"], ["bomb.yaml", "aliases expand"]),
    (["simulate", "bomb.yaml"], ["bomb.yaml", "aliases expand"]),
    (["simulate", "--scenario", "deep.yaml"], ["deep.yaml", "nest deeper"]),
    (["simulate", "--scenario", "recursive.yaml"], ["recursive.yaml", "contains it"]),
    # files that are no text file of a sane size
    (["simulate", "--scenario", "latin1.yaml"], ["latin1.yaml", "UTF-8", "offset 8", "line 1"]),
    (["simulate", "latin1.yaml"], ["latin1.yaml", "UTF-8", "offset 8"]),
    (["simulate", "/dev/zero"], ["/dev/zero", "character device"]),
    (["simulate", "--scenario", "/dev/zero"], ["/dev/zero", "character device"]),
    ([*RUN_QUIET, "--scenario", "/dev/zero"], ["/dev/zero", "character device"]),
    (["simulate", "huge.yaml"], ["huge.yaml", "8 GiB", "1 MiB"]),
    (["simulate", "a-dir"], ["a-dir", "directory"]),
    (["compare", "/dev/zero", "ok.csv"], ["/dev/zero", "character device"]),
    (["compare", "huge.csv", "ok.csv"], ["huge.csv", "8 GiB", "256 MiB"]),
    (["compare", "latin1.csv", "ok.csv"], ["latin1.csv", "UTF-8", "line 3"]),
    (["identify", "latin1.csv", "--out", "o.yaml"], ["latin1.csv", "UTF-8"]),
    (["replay", "a-dir", "--out", "o.csv"], ["a-dir", "directory"]),
    (["profile", "import-model", "--model", "/dev/zero", "-o", "p.yaml"], ["/dev/zero"]),
    (
        ["profile", "import-model", "--model", "m.xml", "--load", "bad-load.csv", "-o", "p.yaml"],
        ["bad-load.csv", "map", "line 3", "x values | y values"],
    ),
    # CSV content compare cannot mean anything with
    (["compare", "one-row.csv", "ok.csv"], ["one-row.csv", "time_s", "at least two"]),
    (["compare", "repeated.csv", "ok.csv"], ["repeated.csv", "time_s", "must rise", "sample 3"]),
    (["compare", "nan-time.csv", "ok.csv"], ["nan-time.csv", "time_s", "sample 2"]),
    (["compare", "inf.csv", "ok.csv"], ["inf.csv", "n_t_rpm", "line 3", "not finite"]),
    # output paths
    (["profile", "export-dbc", "-o", "a-dir"], ["--output", "a-dir", "directory"]),
    (["simulate", "--scenario", "ok.yaml", "--out", "a-file"], ["--out", "a-file", "is a file"]),
    ([*RUN_QUIET, "--out", "a-file/results"], ["--out", "a-file"]),
    ([*RUN_QUIET, "--status-json", "a-dir"], ["--status-json", "a-dir"]),
    (["identify", "ok.csv", "--out", "a-dir"], ["--out", "a-dir", "directory"]),
    (["compare", "ok.csv", "ok.csv", "--json", "no-such-dir/x.json"], ["--json", "no-such-dir"]),
    # absurd scenario numbers
    (["simulate", "--scenario", "fast.yaml"], ["fast.yaml", "start.speed_rpm", "100000"]),
    (["simulate", "--scenario", "long.yaml"], ["long.yaml", "steps.0.duration_s", "172800"]),
    (["simulate", "--scenario", "soak.yaml"], ["soak.yaml", "200000 s", "172800"]),
    (["simulate", "--scenario", "nan.yaml"], ["nan.yaml", "governor.power_kw", "finite"]),
    # profiles the schema or the CAN layout refuses
    (
        ["simulate", "falling-range.yaml"],
        ["falling-range.yaml", "acquisition.commands.", ".range: ", "[60, 0] must rise"],
    ),
    (["simulate", "nan-profile.yaml"], ["protection.stop_rate_rpm_s", "finite"]),
    (["profile", "check", "collide.yaml"], ["collide.yaml", "command_base_id 0x200"]),
    ([*RUN_QUIET, "collide.yaml"], ["collide.yaml", "measurement_base_id 0x200"]),
]


@pytest.mark.parametrize(("argv", "names"), CASES, ids=[" ".join(a) for a, _ in CASES])
def test_bad_input_is_one_error_line_and_exit_2(
    argv: list[str], names: list[str], tmp_path: Path
) -> None:
    _write_inputs(tmp_path)
    done = _hilgw(tmp_path, *argv)
    assert done.returncode == 2, (done.stdout, done.stderr)
    assert "Traceback" not in done.stderr, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1, done.stderr
    assert lines[0].startswith(f"hilgw {argv[0]}"), lines[0]
    assert ": error: " in lines[0], lines[0]
    for name in names:
        assert name in lines[0], (name, lines[0])
    assert not (tmp_path / "hilgw-out").exists()  # nothing ran, nothing was written


def test_billion_laughs_fails_fast(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The 1 KB document that expands to 10^9 nodes is refused while it is parsed."""
    bomb = tmp_path / "bomb.yaml"
    bomb.write_text(BILLION_LAUGHS)
    assert bomb.stat().st_size < 1024
    started = time.perf_counter()
    code = main(["simulate", "--scenario", str(bomb), "--out", str(tmp_path / "out")])
    elapsed_s = time.perf_counter() - started
    assert code == 2
    assert elapsed_s < 2.0
    assert f"more than {MAX_ALIAS_NODES} nodes" in capsys.readouterr().err
    started = time.perf_counter()
    with pytest.raises(ValueError, match="aliases expand"):
        load_profile(bomb)
    assert time.perf_counter() - started < 2.0


def test_anchors_and_aliases_within_the_bound_still_work(tmp_path: Path) -> None:
    """The cap is on expansion, not on the feature: a reused setpoint block loads."""
    path = tmp_path / "anchored.yaml"
    path.write_text(
        "name: s\nsteps:\n"
        "  - {name: a, duration_s: 10, dynamometer: &hold {mode: speed, speed_rpm: 6000}}\n"
        "  - {name: b, duration_s: 10, dynamometer: *hold}\n"
    )
    scenario = load_scenario(path)
    assert [step.dynamometer for step in scenario.steps] == [scenario.steps[0].dynamometer] * 2
    assert scenario.steps[1].dynamometer is not None
    assert scenario.steps[1].dynamometer.speed_rpm == 6000.0


def test_a_declared_parameter_still_overrides(tmp_path: Path) -> None:
    path = tmp_path / "param.yaml"
    path.write_text(PARAMETERISED)
    assert load_scenario(path, parameters={"hold": 25.0}).steps[0].duration_s == 25.0


@pytest.mark.parametrize("endpoint", ["modbus", "zenoh"])
def test_a_port_in_use_is_one_error_line(endpoint: str, tmp_path: Path) -> None:
    """The port is taken when the server starts: an EndpointError line naming it."""
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        options = {
            "modbus": ["--modbus-port", str(port), "--zenoh-listen", "off"],
            "zenoh": ["--modbus-port", "-1", "--zenoh-listen", f"tcp/127.0.0.1:{port}"],
        }[endpoint]
        done = _hilgw(
            tmp_path,
            *("run", "--socketcand-port", "0", "--quiet", "--duration", "5", *options),
        )
    assert done.returncode == 2, done.stderr
    assert "Traceback" not in done.stderr, done.stderr
    errors = [line for line in done.stderr.splitlines() if line.startswith("hilgw run: error:")]
    assert len(errors) == 1, done.stderr
    assert str(port) in errors[0]
