"""``hilgw identify`` on records from somebody else's engine (issue 19's tests).

The records come from :mod:`independent.id_records`: the independent simulator (shares no
code with the package) with its own analytic f1-f3 (4-14 % off the default profile, the
prior), T_DI 0.35 s, T_GF 0.15 s, T_NT 1.2 s, 180 kg*m^2 on the free-turbine shaft and no
K_N, loaded by a brake at a held fill (N_G ~ n_FR^3) or by a power loop, with the issue's
noise (5 rpm n_T, 3 rpm n_FR, 2 g/s G_F, 40 kW N_G). Five noise seeds each.
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest
import yaml

from hilgw.cli import main
from hilgw.identification.identify import Identification, identify
from hilgw.identification.records import Record
from hilgw.identification.report import TABLE3_PERCENT, Estimate
from hilgw.profile.loader import load_profile
from independent.id_records import (
    RPM,
    TRUTH_K_N,
    load_pulse_record,
    own_params,
    program_record,
    step_records,
    write_csv,
)

SEEDS = (1, 2, 3, 4, 5)
TRUTH = own_params()
LAGS = {"t_di_s": TRUTH.t_di_s, "t_gf_s": TRUTH.t_gf_s, "t_nt_s": TRUTH.t_nt_s}


def _record(columns: dict, name: str, drop: tuple[str, ...] = ()) -> Record:
    kept = {k: v for k, v in columns.items() if k != "time_s" and k not in drop}
    return Record(columns["time_s"], kept, name)


def _inertia_kg_m2(result: Identification) -> float:
    return result.constants.t_nfr_w_s_per_rpm2 / RPM**2


def _estimate(result: Identification, name: str) -> Estimate:
    return next(e for e in result.estimates if e.name == name)


def _error(found: float, truth: float) -> float:
    return abs(found / truth - 1.0)


def _check_lags(result: Identification, tolerance: float, *, skip: tuple[str, ...] = ()) -> None:
    found = result.constants.as_dict()
    for name, truth in LAGS.items():
        if name not in skip:
            assert _error(found[name], truth) < tolerance, (name, found[name], truth)
    inertia = _inertia_kg_m2(result)
    assert _error(inertia, TRUTH.inertia_kg_m2) < tolerance, ("inertia", inertia)


def _check_table3(result: Identification) -> None:
    for name, paper in TABLE3_PERCENT.items():
        assert 100.0 * result.theil[name] <= min(paper), (name, result.theil[name])


@pytest.mark.parametrize("load", ["cube", "power"])
@pytest.mark.parametrize("seed", SEEDS)
def test_an_eight_level_program_identifies_the_engine(load: str, seed: int) -> None:
    """The issue's case (which gave T_NT -16 % and 24x the inertia): every settled level
    found, the lags and the inertia within 5 %, K_N held as not identifiable (no load
    pulses), C_T within Table 3's for n_T, n_FR and G_F."""
    record = _record(program_record(TRUTH, seed=seed, load=load), f"{load}-{seed}")  # type: ignore[arg-type]
    result = identify(record, load_profile())
    assert len(result.steady_points) == 8
    _check_lags(result, 0.05)
    k_n = _estimate(result, "k_n")
    assert k_n.held and not k_n.determined
    assert "no load pulses" in k_n.note
    _check_table3(result)
    truth = {**LAGS, "inertia_kg_m2": TRUTH.inertia_kg_m2}
    for name, value in truth.items():
        estimate = _estimate(result, name)
        assert estimate.determined, name
        if name != "t_di_s":  # the interval holds the truth (T_DI's is 0.15 % wide)
            assert estimate.low <= value <= estimate.high, (name, estimate)


@pytest.mark.parametrize("seed", SEEDS)
def test_a_single_step_increase_with_the_default_prior(seed: int) -> None:
    """Two settled levels only: the prior's curves corrected locally, T_NT within 10 %."""
    increase = step_records(TRUTH, seed=seed)["increase"]
    result = identify(_record(increase, "increase"), load_profile())
    assert _error(result.constants.t_nt_s, TRUTH.t_nt_s) < 0.10
    assert any("corrected locally" in note for note in result.notes)


@pytest.mark.parametrize("seed", SEEDS[:2])
def test_step_increase_and_decrease_fitted_jointly(seed: int) -> None:
    records = step_records(TRUTH, seed=seed, levels=3)
    result = identify(
        [_record(records["increase"], "inc"), _record(records["decrease"], "dec")], load_profile()
    )
    assert result.segments == 2
    _check_lags(result, 0.05)
    _check_table3(result)


@pytest.mark.parametrize("seed", SEEDS[:2])
def test_a_record_with_only_the_measured_position(seed: int) -> None:
    """No A_DIZ: everything but T_DI identified, T_DI held at the prior and said so."""
    record = _record(program_record(TRUTH, seed=seed), "adi-only", drop=("a_diz_deg",))
    prior = load_profile()
    result = identify(record, prior)
    t_di = _estimate(result, "t_di_s")
    assert t_di.held and t_di.value == prior.engine.gas_generator.t_di_s
    assert any("T_DI is held" in note for note in result.notes)
    _check_lags(result, 0.05, skip=("t_di_s",))


@pytest.mark.parametrize("k_n", [0.0, TRUTH_K_N])
@pytest.mark.parametrize("seed", SEEDS[:3])
def test_load_pulses_decide_k_n(k_n: float, seed: int) -> None:
    """Load pulses at a held angle excite the imbalance-rate term: K_N comes out near the
    truth's and determined, or undetermined (and near or consistent with 0) when the truth
    has none."""
    truth = own_params(k_n=k_n)
    records = [
        _record(program_record(truth, seed=seed), "program"),
        _record(load_pulse_record(truth, seed=seed), "pulses"),
    ]
    result = identify(records, load_profile())
    estimate = _estimate(result, "k_n")
    assert not estimate.held
    if k_n == 0.0:  # whatever value the fit lands on, the report does not claim it
        assert not estimate.determined
        assert estimate.low <= 0.0 or estimate.value < 0.2 * TRUTH_K_N
    else:
        assert estimate.determined
        assert _error(estimate.value, k_n) < 0.25
    _check_lags(result, 0.05)


def test_the_report_through_the_command_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """``--report`` writes every parameter's estimate, interval and verdict, and each
    output's C_T with its decomposition beside Table 3; the terminal shows the same."""
    data = write_csv(tmp_path / "program.csv", program_record(TRUTH, seed=1))
    out, report = tmp_path / "engine.yaml", tmp_path / "report.yaml"
    assert main(["identify", str(data), "--out", str(out), "--report", str(report)]) == 0
    printed = capsys.readouterr().out
    assert "held (not identifiable)" in printed and "Table 3" in printed
    found = yaml.safe_load(report.read_text(encoding="utf-8"))
    t_nt = found["parameters"]["t_nt_s"]
    assert t_nt["verdict"] == "determined"
    low, high = t_nt["ci95"]
    assert low < t_nt["estimate"] < high and high - low < 0.1 * t_nt["estimate"]
    assert found["parameters"]["k_n"]["verdict"] == "held (not identifiable)"
    n_fr = found["adequacy"]["n_fr_rpm"]
    assert n_fr["table3_percent"] == [0.3, 0.5]
    shares = n_fr["bias_proportion"] + n_fr["variance_proportion"] + n_fr["covariance_proportion"]
    assert math.isclose(shares, 1.0, rel_tol=1e-6)
    assert n_fr["theil_percent"] < 0.3
    engine = yaml.safe_load(out.read_text(encoding="utf-8"))["engine"]
    assert _error(engine["gas_generator"]["t_nt_s"], TRUTH.t_nt_s) < 0.05
