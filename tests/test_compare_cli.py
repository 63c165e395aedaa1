"""``hilgw compare`` end to end on runs written by ``hilgw simulate``."""

from __future__ import annotations

import csv
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from hilgw.cli import main

#: column name -> new value from the old one, or None to drop the column
Change = dict[str, Callable[[float], "float | str"] | None]

STEP = """
name: step increase load
start: {speed_rpm: 6000, power_kw: 9000}
steps:
  - name: hold
    duration_s: 5
    governor: {mode: power, power_kw: 9000}
    dynamometer: {mode: speed, speed_rpm: 6000}
  - name: step up
    duration_s: 55
    governor: {mode: power, power_kw: 12000}
    dynamometer: {mode: speed, speed_rpm: 6500}
"""


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """A 60 s step from a steady start at 15 °C and at 30 °C (about 0.1 s each)."""
    root = tmp_path_factory.mktemp("compare")
    scenario = root / "step.yaml"
    scenario.write_text(STEP)
    out: dict[str, Path] = {}
    for name, ambient in (("at15", "15"), ("at30", "30")):
        code = main(
            [
                *("simulate", "--scenario", str(scenario), "--out", str(root / name)),
                *("--ambient-c", ambient, "--no-plot", "--quiet"),
            ]
        )
        assert code == 0
        out[name] = root / name / "run.csv"
    return out


def _rewrite(source: Path, target: Path, change: Change) -> Path:
    """A copy of ``source`` with columns transformed (name -> callable) or dropped (None)."""
    with source.open(newline="") as handle:
        rows = list(csv.DictReader(handle))
    names = [n for n in rows[0] if change.get(n, 1) is not None]
    with target.open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=names, extrasaction="ignore")
        writer.writeheader()
        for row in rows:
            for name, fn in change.items():
                if fn is not None:
                    value = fn(float(row[name]))
                    row[name] = value if isinstance(value, str) else f"{value:.7g}"
            writer.writerow(row)
    return target


def _report(path: Path) -> dict[str, dict[str, Any]]:
    data = json.loads(path.read_text())
    return {channel["channel"]: channel for channel in data["channels"]}


def test_run_against_itself_scores_zero(
    runs: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    report = tmp_path / "self.json"
    code = main(["compare", str(runs["at15"]), str(runs["at15"]), "--json", str(report)])
    assert code == 0
    out = capsys.readouterr().out
    assert "C_T %" in out and "U^M" in out and "C_T dev %" in out
    channels = _report(report)
    assert list(channels) == ["n_t_rpm", "n_fr_rpm", "g_f_kg_s"]  # the paper's Table 3
    for channel in channels.values():
        assert channel["theil_u"] == 0.0
        assert channel["deviation_theil_u"] == 0.0
        assert channel["bias_proportion"] is None  # undefined at MSE 0: null, not NaN
        assert channel["n_samples"] == 601


def test_other_ambient_scores_above_zero_with_table_json_and_plot(
    runs: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    report, plot = tmp_path / "c.json", tmp_path / "c.png"
    argv = ["compare", str(runs["at15"]), str(runs["at30"]), "--json", str(report)]
    assert main([*argv, "--plot", str(plot)]) == 0
    lines = capsys.readouterr().out.splitlines()
    rows = {line.split()[0]: line.split() for line in lines[2:5]}
    assert set(rows) == {"n_t_rpm", "n_fr_rpm", "g_f_kg_s"}
    assert rows["n_t_rpm"][6] == "rpm" and rows["g_f_kg_s"][6] == "kg/s"
    channels = _report(report)
    for channel in channels.values():
        assert 0.0 < float(channel["theil_u"]) < 0.05
        assert float(channel["deviation_theil_u"]) > float(channel["theil_u"])
        parts = [
            float(channel[k])
            for k in ("bias_proportion", "variance_proportion", "covariance_proportion")
        ]
        assert sum(parts) == pytest.approx(1.0)
    assert channels["n_t_rpm"]["unit"] == "rpm"
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_perturbed_copy_coarser_and_shorter(
    runs: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Only the perturbed channel scores; the simulated file is resampled onto the
    measured times over the overlap only (10-50 s: 401 measured samples)."""
    with runs["at15"].open(newline="") as handle:
        rows = list(csv.reader(handle))
    keep = [rows[0]] + [r for r in rows[1:] if 10.0 <= float(r[0]) <= 50.0]
    part = tmp_path / "part.csv"
    with part.open("w", newline="") as handle:
        csv.writer(handle).writerows(keep)
    perturbed = _rewrite(part, tmp_path / "perturbed.csv", {"n_fr_rpm": lambda v: v * 1.01})
    report = tmp_path / "p.json"
    assert main(["compare", str(runs["at15"]), str(perturbed), "--json", str(report)]) == 0
    channels = _report(report)
    assert channels["n_t_rpm"]["theil_u"] == pytest.approx(0.0, abs=1e-7)
    assert channels["n_fr_rpm"]["theil_u"] == pytest.approx(0.01 / 2.01, rel=1e-3)
    assert {c["n_samples"] for c in channels.values()} == {401}
    assert json.loads(report.read_text())["overlap_s"] == [10.0, 50.0]
    capsys.readouterr()


def test_channels_option_and_default_fallback(
    runs: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["compare", str(runs["at15"]), str(runs["at30"]), "--channels", "torque_knm"]) == 0
    assert "torque_knm" in capsys.readouterr().out
    a = tmp_path / "a.csv"
    b = tmp_path / "b.csv"
    a.write_text("t,x_kw,y\n0,1,2\n1,2,3\n2,3,4\n")
    b.write_text("t,x_kw,z\n0,1,2\n1,2.5,3\n2,3,4\n")
    report = tmp_path / "f.json"
    assert main(["compare", str(a), str(b), "--time-column", "t", "--json", str(report)]) == 0
    assert list(_report(report)) == ["x_kw"]  # no Table-3 column: every shared one


@pytest.mark.parametrize(
    ("make", "expected"),
    [
        ("missing column", ["g_f_kg_s", "no such column", "sim.csv"]),
        ("no overlap", ["no time overlap", "time_s", "sim.csv", "run.csv"]),
        ("missing time", ["time_s", "no such column", "sim.csv"]),
        ("text column", ["n_fr_rpm", "not numeric", "sim.csv"]),
    ],
)
def test_bad_input_exits_2_naming_file_and_column(
    make: str,
    expected: list[str],
    runs: dict[str, Path],
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    change: Change = {
        "missing column": {"g_f_kg_s": None},
        "no overlap": {"time_s": lambda t: t + 1000.0},
        "missing time": {"time_s": None},
        "text column": {"n_fr_rpm": lambda v: "fast" if v > 6100 else v},
    }[make]
    simulated = _rewrite(runs["at15"], tmp_path / "sim.csv", change)
    argv = ["compare", str(runs["at15"]), str(simulated)]
    if make == "missing column":
        argv += ["--channels", "n_t_rpm,g_f_kg_s"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("hilgw compare: error:")
    for text in expected:
        assert text in err


def test_operating_point_from_the_first_seconds(
    runs: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """``--operating-point-s 4``: x_0 is the measured mean over 0-4 s (the steady hold)."""
    report = tmp_path / "op.json"
    argv = ["compare", str(runs["at15"]), str(runs["at30"]), "--json", str(report)]
    assert main([*argv, "--operating-point-s", "4"]) == 0
    with runs["at15"].open(newline="") as handle:
        head = [float(r["n_t_rpm"]) for r in csv.DictReader(handle) if float(r["time_s"]) <= 4.0]
    assert _report(report)["n_t_rpm"]["operating_point"] == pytest.approx(sum(head) / len(head))
    assert main([*argv, "--operating-point-s", "-1"]) == 2
    assert "--operating-point-s" in capsys.readouterr().err
