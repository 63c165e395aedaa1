"""Identification on synthetic step-load tests of a known engine, with noise."""

from __future__ import annotations

from functools import cache
from pathlib import Path

import pytest

from hilgw.cli import main
from hilgw.identification.identify import Identification, identify, prior_constants
from hilgw.identification.records import Record, write_record
from hilgw.identification.synthetic import DEFAULT_LEVELS_DEG, engine_with, step_test_record
from hilgw.profile.loader import load_profile
from hilgw.profile.model_files import read_model_xml
from hilgw.profile.schema import Profile

# paper Table 3 (worst of the two tests), as fractions
TABLE3 = {"n_t_rpm": 0.0005, "n_fr_rpm": 0.003, "g_f_kg_s": 0.004}
SEEDS = [1, 2, 3]


@cache
def _truth() -> Profile:
    """The default engine with other coefficients (the fit starts from the default).

    Its characteristics are the default's curves, which the record samples at only its
    steady points: identification has to interpolate between them as it would on a
    real engine.
    """
    return engine_with(
        load_profile(), t_di_s=0.25, t_gf_s=0.12, t_nt_s=1.8, inertia_kg_m2=45.0, k_n=0.2, t_n_s=0.7
    )


@cache
def _identified(seed: int) -> tuple[Record, Identification]:
    record = step_test_record(_truth(), seed=seed)
    return record, identify(record, load_profile())


@pytest.mark.parametrize("seed", SEEDS)
def test_every_coefficient_recovered_within_5_percent(seed: int) -> None:
    _, result = _identified(seed)
    truth = prior_constants(_truth()).as_dict()
    found = result.constants.as_dict()
    assert set(found) == {"t_di_s", "t_gf_s", "t_nt_s", "t_nfr_w_s_per_rpm2", "k_n", "t_n_s"}
    for name, value in truth.items():
        assert found[name] == pytest.approx(value, rel=0.05), name
    assert len(result.steady_points) == len(DEFAULT_LEVELS_DEG)


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("channel", sorted(TABLE3))
def test_theil_at_least_as_good_as_table_3(seed: int, channel: str) -> None:
    _, result = _identified(seed)
    assert result.theil[channel] <= TABLE3[channel]


def test_fast_enough() -> None:
    """A guard against a pathological slow-down only (minutes, as with an ODE solver in the
    loop); the speed itself is benchmarks/identify.py's to measure, on a quiet machine: a
    shared VM under load took 5.2-9.5 s for what takes ~2 s alone."""
    _, result = _identified(1)
    assert result.wall_s < 30.0


def test_cli_writes_a_loadable_profile_and_a_reimportable_xml(tmp_path: Path) -> None:
    record, result = _identified(1)
    data, out, xml = tmp_path / "step.csv", tmp_path / "identified.yaml", tmp_path / "model.xml"
    write_record(data, record.time_s, record.columns)
    assert main(["identify", str(data), "--out", str(out), "--xml", str(xml)]) == 0
    profile = load_profile(out)
    gg = profile.engine.gas_generator
    assert gg.t_nt_s == pytest.approx(result.constants.t_nt_s, rel=1e-3)
    engine = read_model_xml(xml, load_profile())
    assert engine == profile.engine
