"""Replay: recorded inputs through the plant reproduce the run that made them."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hilgw.cli import main
from hilgw.errors import ConfigError
from hilgw.identification.records import Record, read_record, write_record
from hilgw.identification.replay import replay
from hilgw.profile.loader import load_profile
from hilgw.runtime.bench import Bench

NAMES = ("a_diz_deg", "a_di_deg", "g_f_kg_s", "n_t_rpm", "n_fr_rpm", "n_e_kw", "n_g_kw")


def _bench_run(duration_s: float = 60.0) -> Record:
    """A Bench run (governor in angle mode, brake holding speed), saved every 0.1 s."""
    bench = Bench(load_profile())
    bench.set_steady(speed_rpm=6500.0, a_diz_deg=45.0)
    steps = {50: 50.0, 250: 42.0, 450: 47.0}
    rows = []
    for k in range(round(duration_s / 0.1)):
        if k in steps:
            bench.governor.set_mode("angle", steps[k])
        for j in range(10):
            bench.step()
            if j == 0:
                rows.append(bench.plant.snapshot_evaluated())
    columns = {n: np.array([row[n] for row in rows]) for n in NAMES}
    columns["load_power_kw"] = columns.pop("n_g_kw")
    return Record(np.arange(len(rows)) * 0.1, columns, "<bench run>")


def test_replay_reproduces_a_bench_run() -> None:
    record = _bench_run()
    result = replay(record, load_profile())
    assert set(result.theil) == {"a_di_deg", "g_f_kg_s", "n_t_rpm", "n_fr_rpm", "n_e_kw"}
    for name, value in result.theil.items():
        assert value < 1e-4, name
    assert np.max(np.abs(result.model["n_fr_rpm"] - record.columns["n_fr_rpm"])) < 2.0


def test_replay_cli_writes_model_columns_beside_measured(tmp_path: Path) -> None:
    record = _bench_run(20.0)
    columns = dict(record.columns)
    columns["n_g_kw"] = columns.pop("load_power_kw")  # our run.csv's name is accepted
    inputs, out = tmp_path / "in.csv", tmp_path / "out.csv"
    write_record(inputs, record.time_s, columns)
    assert main(["replay", str(inputs), "--out", str(out)]) == 0
    header = out.read_text().splitlines()[0].split(",")
    assert {"n_t_rpm", "n_t_rpm_model", "n_fr_rpm_model", "g_f_kg_s_model"} <= set(header)
    back = read_record(out)
    assert np.allclose(back.columns["n_t_rpm"], record.columns["n_t_rpm"], rtol=1e-6)


@pytest.mark.parametrize(
    ("text", "column"),
    [
        ("time_s,load_power_kw\n0,1\n0.1,1\n", "a_diz_deg"),
        ("time_s,a_diz_deg\n0,40\n0.1,forty\n", "a_diz_deg"),
        ("time_s,a_diz_deg\n0,40\n0,40\n", "time_s"),
    ],
)
def test_bad_csv_names_file_and_column(tmp_path: Path, text: str, column: str) -> None:
    path = tmp_path / "bad.csv"
    path.write_text(text + "0.2,40\n")
    with pytest.raises(ConfigError) as info:
        read_record(path)
    assert str(path) in str(info.value)
    assert column in str(info.value)


def test_replay_without_load_column_is_a_clear_error(tmp_path: Path) -> None:
    path = tmp_path / "no_load.csv"
    path.write_text("time_s,a_diz_deg,n_fr_rpm\n0,40,6000\n0.1,40,6000\n0.2,40,6000\n")
    with pytest.raises(ConfigError, match=r"load_power_kw.*n_g_kw"):
        replay(read_record(path), load_profile())
