"""``hilgw identify`` on records as benches write them: foreign column names and units,
several records fitted jointly, gaps, and records with only the measured position A_DI.

The records come from the independent simulator (:mod:`tests.independent.engine_sim`,
shares no code with the package) with other time constants than the prior's, a Froude
brake at a held fill (the load follows n_FR), and measurement noise; they are written as
CSV files and identified through the real command line.
"""

from __future__ import annotations

import csv
import math
import re
from dataclasses import replace
from functools import cache
from pathlib import Path

import numpy as np
import pytest
import yaml

from hilgw.cli import main
from hilgw.identification.identify import identify
from hilgw.identification.records import parse_columns_option, read_records
from hilgw.profile.loader import load_profile
from independent.engine_sim import RPM, EngineSim, Params, params_from_profile, steady_state

#: the truth: the default profile's curves, other time constants and inertia, no K_N
TRUTH: Params = replace(
    params_from_profile(), t_di_s=0.3, t_gf_s=0.13, t_nt_s=1.8, inertia_kg_m2=60.0, k_n=0.0
)
HOLD_S = 20.0
LEVEL_STEPS_DEG = (0.0, 4.0, 8.0)
SAMPLE_S = 0.1
NOISE = {"a_di_deg": 0.02, "g_f_kg_s": 0.0005, "n_t_rpm": 2.0, "n_fr_rpm": 0.5}
#: foreign names and units: name, unit, factor from ours to theirs
FOREIGN = {
    "time_s": ("t", "ms", 1000.0),
    "a_diz_deg": ("ALPHA_CMD", "rad", math.pi / 180.0),
    "load_power_kw": ("PG", "MW", 1e-3),
    "a_di_deg": ("ADI", "deg", 1.0),
    "g_f_kg_s": ("GF", "g/s", 1000.0),
    "n_t_rpm": ("NT", "1/min", 1.0),
    "n_fr_rpm": ("NFR", "rps", 1.0 / 60.0),
}
Columns = dict[str, np.ndarray]


@cache
def _runs() -> dict[str, Columns]:
    """A step increase (three levels up) and, from where it ends, a step decrease."""
    start = steady_state(TRUTH, 5000.0, 6000.0)
    sim = EngineSim(TRUTH, start)
    every = round(SAMPLE_S / 5e-3)
    levels = [start.a_di_deg + d for d in LEVEL_STEPS_DEG]
    rng = np.random.default_rng(19)
    runs: dict[str, Columns] = {}
    for name, program in (("inc", levels), ("dec", levels[::-1])):
        rows: list[dict[str, float]] = []
        t0 = sim.time_s
        for angle in program:
            sim.a_diz_deg = angle  # in effect from this row on (run.csv's convention)
            samples = sim.run(HOLD_S, dt_s=5e-3, every=every)
            rows += [{**s, "a_diz_deg": angle} for s in samples[:-1]]
        rows.append({**samples[-1], "a_diz_deg": program[-1]})
        cols = {key: np.array([r[key] for r in rows]) for key in rows[0]}
        record: Columns = {
            "time_s": cols["t_s"] - t0,
            "a_diz_deg": cols["a_diz_deg"],
            "load_power_kw": cols["torque_knm"] * cols["n_fr_rpm"] * RPM,
        }
        for key, sigma in NOISE.items():
            record[key] = cols[key] + rng.normal(0.0, sigma, cols[key].size)
        runs[name] = record
    return runs


def _write(path: Path, record: Columns, *, foreign: bool, drop: tuple[str, ...] = ()) -> Path:
    """The record as CSV: our names, or the bench's names and units (full precision)."""
    names = [n for n in record if n not in drop]
    with path.open("w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        writer.writerow([FOREIGN[n][0] if foreign else n for n in names])
        factors = [FOREIGN[n][2] if foreign else 1.0 for n in names]
        for k in range(record["time_s"].size):
            writer.writerow(
                [
                    "" if math.isnan(v := record[n][k] * f) else repr(float(v))
                    for n, f in zip(names, factors, strict=True)
                ]
            )
    return path


def _columns_option(drop: tuple[str, ...] = ()) -> str:
    return ",".join(f"{n}={c}[{u}]" for n, (c, u, _) in FOREIGN.items() if n not in drop)


def _identify(tmp: Path, *args: str) -> dict[str, float]:
    """Run the CLI; the identified time constants, read from the profile it wrote."""
    out = tmp / f"identified-{len(list(tmp.glob('identified-*')))}.yaml"
    assert main(["identify", *args, "--out", str(out)]) == 0
    gg = yaml.safe_load(out.read_text(encoding="utf-8"))["engine"]["gas_generator"]
    return {name: float(gg[name]) for name in ("t_di_s", "t_gf_s", "t_nt_s")}


def _error(found: dict[str, float], name: str) -> float:
    return abs(found[name] / getattr(TRUTH, name) - 1.0)


@cache
def _canonical_inc(tmp: Path) -> dict[str, float]:
    return _identify(tmp, str(_write(tmp / "inc.csv", _runs()["inc"], foreign=False)))


@pytest.mark.parametrize("how", ["option", "file", "file+option"])
def test_mapped_columns_and_units_give_the_canonical_result(
    tmp_path_factory: pytest.TempPathFactory, how: str
) -> None:
    canonical = _canonical_inc(tmp_path_factory.getbasetemp())
    tmp = tmp_path_factory.mktemp(how.replace("+", "-"))
    data = _write(tmp / "bench.csv", _runs()["inc"], foreign=True)
    spec = {n: {"column": c, "unit": u} for n, (c, u, _) in FOREIGN.items()}
    if how == "file+option":  # the option overrides the file's entry
        spec["n_t_rpm"] = {"column": "WRONG", "unit": "rpm"}
    map_file = tmp / "map.yaml"
    map_file.write_text(yaml.safe_dump(spec), encoding="utf-8")
    args = {
        "option": ["--columns", _columns_option()],
        "file": ["--columns-file", str(map_file)],
        "file+option": ["--columns-file", str(map_file), "--columns", "n_t_rpm=NT[1/min]"],
    }[how]
    found = _identify(tmp, str(data), *args)
    for name, value in canonical.items():
        assert found[name] == pytest.approx(value, rel=1e-5), name  # float rounding of units
    assert _error(found, "t_nt_s") < 0.05


@pytest.mark.parametrize(
    ("how", "text", "named"),
    [
        ("option", "n_t_rpm=NT[furlongs]", ["--columns", "n_t_rpm", "furlongs"]),
        ("option", "n_t_rpm=NTX", ["bench.csv", "n_t_rpm", "NTX", "--columns"]),
        ("option", "n_x_rpm=NT", ["--columns", "n_x_rpm"]),
        ("file", "n_t_rpm: {column: NT, unit: furlongs}", ["map.yaml", "n_t_rpm.unit", "furlongs"]),
        (
            "file",
            "g_f_kg_s: {column: GFX, unit: g/s}",
            ["bench.csv", "g_f_kg_s", "GFX", "map.yaml"],
        ),
        ("file", "n_x_rpm: NT", ["map.yaml", "n_x_rpm"]),
    ],
)
def test_a_bad_unit_or_column_is_refused_naming_file_and_column(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], how: str, text: str, named: list[str]
) -> None:
    data = _write(tmp_path / "bench.csv", _runs()["inc"], foreign=True)
    map_file = tmp_path / "map.yaml"
    map_file.write_text(text + "\n", encoding="utf-8")
    args = ["--columns", text] if how == "option" else ["--columns-file", str(map_file)]
    if how == "file":  # the others from the option, so only the file's entry is wrong
        args += ["--columns", _columns_option(drop=("g_f_kg_s", "n_t_rpm"))]
    elif "NT[" not in text and "NTX" not in text:
        args = ["--columns", _columns_option() + "," + text]
    out = tmp_path / "out.yaml"
    assert main(["identify", str(data), "--out", str(out), *args]) == 2
    error = capsys.readouterr().err
    for word in named:
        assert word in error
    assert not out.exists()


@pytest.mark.parametrize("dec_every", [1, 2])
def test_a_step_increase_and_a_step_decrease_fit_jointly(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], dec_every: int
) -> None:
    """``dec_every`` = 2: the decrease sampled at 0.2 s, the increase at 0.1 s."""
    runs = _runs()
    inc = _write(tmp_path / "inc.csv", runs["inc"], foreign=False)
    decimated = {name: values[::dec_every] for name, values in runs["dec"].items()}
    dec = _write(tmp_path / "dec.csv", decimated, foreign=False)
    alone = [_identify(tmp_path, str(inc)), _identify(tmp_path, str(dec))]
    capsys.readouterr()
    joint = _identify(tmp_path, str(inc), str(dec))
    assert "2 record(s), 2 segment(s), 0 gap(s)" in capsys.readouterr().out
    for name in ("t_gf_s", "t_nt_s"):
        assert _error(joint, name) <= max(_error(a, name) for a in alone) + 1e-3, name
        assert _error(joint, name) < 0.05, name


def test_a_record_with_gaps_is_split_and_the_gaps_reported(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    record = {name: values.copy() for name, values in _runs()["inc"].items()}
    t = record["time_s"]
    keep = (t < 15.0) | (t > 17.0)  # rows lost: a time step of 2 s
    record = {name: values[keep] for name, values in record.items()}
    record["n_t_rpm"][np.flatnonzero(record["time_s"] >= 35.0)[0]] = math.nan  # an empty cell
    data = _write(tmp_path / "gappy.csv", record, foreign=True)
    found = _identify(tmp_path, str(data), "--columns", _columns_option())
    out = capsys.readouterr().out
    assert "1 record(s), 3 segment(s), 2 gap(s)" in out
    assert out.count("record split there") == 2
    segments = read_records([data], (), parse_columns_option(_columns_option()))
    assert [len(r.time_s) for r in segments.records] == [150, 179, 250]
    assert _error(found, "t_nt_s") < 0.05


def test_a_record_with_only_the_measured_position_holds_t_di(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    drop = ("a_diz_deg",)
    data = _write(tmp_path / "adi.csv", _runs()["inc"], foreign=True, drop=drop)
    found = _identify(tmp_path, str(data), "--columns", _columns_option(drop=drop))
    out = capsys.readouterr().out
    prior = load_profile().engine.gas_generator.t_di_s
    assert found["t_di_s"] == prior
    assert re.search(rf"t_di_s +{prior:.6g} +- +held \(not identifiable\)", out)
    assert "T_DI is held at the prior" in out
    result = identify(
        read_records([data], (), parse_columns_option(_columns_option(drop=drop))), load_profile()
    )
    assert result.held["t_di_s"] == prior
    assert any("a_di_deg" in note for note in result.notes)
    assert _error(found, "t_gf_s") < 0.10
    assert _error(found, "t_nt_s") < 0.05


def test_a_segment_that_starts_in_a_transient_starts_from_its_measured_state(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Rows lost just after the second step: the segment after the gap starts with n_T
    and n_FR still rising, so a model started steady at its first A_DIZ would be wrong."""
    record = _runs()["inc"]
    t = record["time_s"]
    keep = (t < 20.0) | (t > 20.55)
    data = _write(tmp_path / "late.csv", {n: v[keep] for n, v in record.items()}, foreign=False)
    found = _identify(tmp_path, str(data))
    out = capsys.readouterr().out
    assert "1 record(s), 2 segment(s), 1 gap(s)" in out
    # the adequacy table: output, C_T in %, Table 3's, the decomposition
    theil = {
        m.group(1): float(m.group(2))
        for m in re.finditer(r"^ +(n_t_rpm|n_fr_rpm|g_f_kg_s) +([0-9.]+) ", out, re.MULTILINE)
    }
    assert theil["n_t_rpm"] < 0.05  # percent, as Table 3's 0.05 %
    assert theil["n_fr_rpm"] < 0.3
    assert _error(found, "t_nt_s") < 0.05
    assert _error(found, "t_gf_s") < 0.05


def test_records_without_a_step_keep_the_prior_and_say_nothing_was_determined(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Two records of one settled level: one steady point, no transient. The prior's
    curves are scaled through the point and no time constant is claimed as determined."""
    record = _runs()["inc"]
    one_level = {n: v[record["time_s"] < HOLD_S] for n, v in record.items()}
    paths = [str(_write(tmp_path / f"{n}.csv", one_level, foreign=False)) for n in "ab"]
    report = tmp_path / "report.yaml"
    out = tmp_path / "out.yaml"
    assert main(["identify", *paths, "--out", str(out), "--report", str(report)]) == 0
    printed = capsys.readouterr().out
    assert "1 settled point(s) in the records: the prior's f1, f2, f3 corrected locally" in printed
    data = yaml.safe_load(report.read_text(encoding="utf-8"))
    for name in ("t_gf_s", "t_nt_s", "inertia_kg_m2"):
        assert data["parameters"][name]["verdict"] != "determined", name
    assert data["parameters"]["k_n"]["verdict"] == "held (not identifiable)"
    # the steady point's fuel flow is met: the prior's f1 scaled through it
    f1 = yaml.safe_load(out.read_text(encoding="utf-8"))["engine"]["gas_generator"]["f1_fuel_flow"]
    angle = float(np.mean(one_level["a_diz_deg"]))
    fuel = float(np.mean(one_level["g_f_kg_s"][one_level["time_s"] > HOLD_S - 10.0]))
    assert np.interp(angle, f1["x"], f1["y"]) == pytest.approx(fuel, rel=2e-3)
