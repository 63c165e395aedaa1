"""Identification of eq. 8 (the field gas pumping unit) from records of an independent
simulator (:mod:`tests.independent.field_sim`: shares no code with the package, its own
analytic characteristics, its own lags and T_NFR'), with the field unit's instrument
noise, at a non-ISO ambient, the shipped ``gpu12-field.yaml`` as the prior.

The program: seven settled A_DIZ levels (up in steps, then down), 40 s each, sampled at
0.1 s, row k's A_DIZ in effect from t_k on (``run.csv``'s convention).
"""

from __future__ import annotations

from functools import cache
from pathlib import Path

import numpy as np
import pytest

from hilgw.errors import ConfigError
from hilgw.identification.field import FieldIdentification, field_turbine_speed, identify_field
from hilgw.identification.records import Record, Segments, split_gaps
from hilgw.identification.report import report_lines
from hilgw.profile.loader import load_profile
from hilgw.profile.schema import Profile
from independent.field_sim import FieldParams, noisy, program_record

PROFILES = Path(__file__).resolve().parents[1] / "device_profiles"
#: the truth: its own lags (the prior's are 0.2, 0.1, 1.5 s) and T_NFR' (prior 0.0008)
TRUTH = FieldParams(
    t_di_s=0.25, t_gf_s=0.12, t_nt_s=1.8, t_nfr_s_per_rpm=0.001, ambient_c=25.0, ambient_kpa=99.0
)
ANGLES_DEG = (33.0, 35.5, 38.0, 40.5, 42.5, 39.0, 36.0)
HOLD_S = 40.0
SEEDS = (1, 2, 3, 4, 5)


@cache
def _clean() -> dict[str, np.ndarray]:
    return program_record(TRUTH, ANGLES_DEG, HOLD_S)


@cache
def _prior() -> Profile:
    """gpu12-field.yaml at the ambient the unit ran in (the bench knows its ambient)."""
    data = load_profile(str(PROFILES / "gpu12-field.yaml")).model_dump(mode="json")
    data["ambient"] = {"temperature_c": TRUTH.ambient_c, "pressure_kpa": TRUTH.ambient_kpa}
    return Profile.model_validate(data)


def _segments(seed: int, drop: tuple[str, ...] = ()) -> Segments:
    record = noisy(_clean(), seed)
    columns = {k: v for k, v in record.items() if k != "time_s" and k not in drop}
    return Segments(records=[Record(record["time_s"], columns, f"field-{seed}.csv")])


@cache
def _identified(seed: int, drop: tuple[str, ...] = ()) -> FieldIdentification:
    return identify_field(_segments(seed, drop), _prior())


def _true_steady() -> list[tuple[float, float, float]]:
    """(n_T, corrected N_E, n_FR) at rest at every level of the program."""
    out = []
    for angle in ANGLES_DEG:
        _, _, n_t, n_fr = TRUTH.steady(angle)
        out.append((n_t, TRUTH.power_kw(n_t) / TRUTH.flow_factor, n_fr))
    return out


@pytest.mark.parametrize("seed", SEEDS)
def test_t_nfr_and_f4_from_records_with_the_power(seed: int) -> None:
    result = _identified(seed)
    unit = result.profile.engine.field_unit
    assert unit is not None
    t_nfr = result.estimate("t_nfr_s_per_rpm")
    assert t_nfr.determined and not t_nfr.held
    assert abs(t_nfr.value / TRUTH.t_nfr_s_per_rpm - 1.0) <= 0.05
    assert unit.t_nfr_s_per_rpm == pytest.approx(t_nfr.value, rel=1e-9)
    # f4 of the written profile, as the plant evaluates it, at the truth's steady powers
    f4 = unit.f4_speed.build("f4_speed", "kW", "rpm")
    for _, n_e_corrected_kw, _ in _true_steady():
        truth = TRUTH.curves.f4(n_e_corrected_kw)
        assert abs(f4(n_e_corrected_kw) / truth - 1.0) <= 0.01, n_e_corrected_kw
    assert len(result.steady_points) == len(ANGLES_DEG)
    assert result.theil["n_fr_rpm"] <= 0.005
    assert result.theil["n_t_rpm"] <= 0.005
    for name, truth_s in (("t_di_s", TRUTH.t_di_s), ("t_nt_s", TRUTH.t_nt_s)):
        assert abs(result.estimate(name).value / truth_s - 1.0) <= 0.05, name
    assert result.wall_s < 15.0
    # what hilgw identify prints: every estimate, and C_T with its decomposition
    lines = report_lines(result.estimates, result.adequacy)
    assert any(line.split()[:1] == ["t_nfr_s_per_rpm"] for line in lines)
    assert result.adequacy["n_fr_rpm"].theil_u == result.theil["n_fr_rpm"]


@pytest.mark.parametrize("seed", SEEDS[:2])
def test_without_the_power_f4_is_identified_through_the_priors_f3(seed: int) -> None:
    """No n_e_kw: f3 stays the prior's; T_NFR' and the static chain n_T -> n_FR are still
    the truth's, f4 alone is not (the truth's f3 differs from the prior's)."""
    result = _identified(seed, ("n_e_kw",))
    engine = result.profile.engine
    assert (
        engine.gas_generator.f3_available_power == _prior().engine.gas_generator.f3_available_power
    )
    assert any("f3 stays the prior's" in note for note in result.notes)
    assert abs(result.estimate("t_nfr_s_per_rpm").value / TRUTH.t_nfr_s_per_rpm - 1.0) <= 0.05
    assert engine.field_unit is not None
    f3 = engine.gas_generator.f3_available_power.build("f3", "rpm", "kW")
    f4 = engine.field_unit.f4_speed.build("f4", "kW", "rpm")
    sf = TRUTH.speed_factor
    for n_t, _, n_fr in _true_steady():
        model_n_fr = f4(f3(n_t / sf)) * sf  # f3's ambient factor cancels in f4's input
        assert abs(model_n_fr / n_fr - 1.0) <= 0.01, n_t
    assert result.theil["n_fr_rpm"] <= 0.005


def test_a_record_with_only_the_measured_position_holds_t_di() -> None:
    result = _identified(1, ("a_diz_deg",))
    t_di = result.estimate("t_di_s")
    assert t_di.held and t_di.value == _prior().engine.gas_generator.t_di_s
    assert any("T_DI is held" in note for note in result.notes)
    assert abs(result.estimate("t_nfr_s_per_rpm").value / TRUTH.t_nfr_s_per_rpm - 1.0) <= 0.05
    assert len(result.steady_points) == len(ANGLES_DEG)
    assert result.theil["n_fr_rpm"] <= 0.005


def test_a_record_with_a_gap_is_fitted_as_two_segments_from_their_own_starts() -> None:
    record = noisy(_clean(), 2)
    keep = np.ones(record["time_s"].size, dtype=bool)
    keep[1000:1030] = False  # 3 s of rows lost, 20 s into the third level
    columns = {k: v[keep] for k, v in record.items() if k != "time_s"}
    segments = split_gaps(Record(record["time_s"][keep], columns, "gap.csv"))
    result = identify_field(segments, _prior())
    assert (result.segments, result.gaps) == (2, 1)
    assert any("gap 1" in note for note in result.notes)
    assert abs(result.estimate("t_nfr_s_per_rpm").value / TRUTH.t_nfr_s_per_rpm - 1.0) <= 0.05
    assert result.theil["n_fr_rpm"] <= 0.005


def test_a_record_without_the_free_turbine_speed_is_refused_naming_the_column() -> None:
    with pytest.raises(ConfigError, match="n_fr_rpm") as caught:
        identify_field(_segments(1, ("n_fr_rpm",)), _prior())
    assert caught.value.field == "n_fr_rpm"
    assert caught.value.source == "field-1.csv"


def test_a_bench_prior_is_refused() -> None:
    prior = load_profile(str(PROFILES / "gpu12-hydrobrake.yaml"))
    with pytest.raises(ConfigError, match="field model") as caught:
        identify_field(_segments(1), prior)
    assert caught.value.field == "engine.model"


@pytest.mark.parametrize("t_nfr", [0.001, 0.0001])
def test_the_vectorised_free_turbine_agrees_with_a_fine_runge_kutta(t_nfr: float) -> None:
    """field_turbine_speed against a classic RK4 of n dn/dt = (u - n)/T' written here,
    on a target with steps of +12 % and -15 % and a slow swing; at T' = 0.0001 s/rpm
    (0.5 s at 5,000 rpm) its weights are rebased in chunks (they would reach e^400)."""
    step_s = 0.01
    t = np.arange(0.0, 200.0, step_s)
    target = 5000.0 + 600.0 * (t > 10.0) - 900.0 * (t > 60.0) + 300.0 * np.sin(t / 7.0)
    n = [5000.0]
    for k in range(t.size - 1):
        u0, um, u1 = target[k], 0.5 * (target[k] + target[k + 1]), target[k + 1]

        def rate(x: float, u: float) -> float:
            return (u - x) / (t_nfr * x)

        x = n[-1]
        k1 = rate(x, u0)
        k2 = rate(x + 0.5 * step_s * k1, um)
        k3 = rate(x + 0.5 * step_s * k2, um)
        k4 = rate(x + step_s * k3, u1)
        n.append(x + step_s / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4))
    fast = field_turbine_speed(step_s, target, t_nfr, 5000.0)
    assert np.max(np.abs(fast - np.array(n))) < 0.05  # rpm, against 3 rpm of noise


def test_hilgw_identify_dispatches_a_field_prior_to_eq_8(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Through the real command line: a field profile as the prior fits eq. 8 from a CSV
    without load power and writes the profile, the paper's XML and the report."""
    import csv

    import yaml

    from hilgw.cli import main

    record = noisy(_clean(), 1)
    data = tmp_path / "field.csv"
    with data.open("w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        writer.writerow(list(record))
        writer.writerows(zip(*(record[n].tolist() for n in record), strict=True))
    prior = tmp_path / "prior.yaml"
    prior.write_text(yaml.safe_dump(_prior().model_dump(mode="json")), encoding="utf-8")
    out, xml, report = tmp_path / "id.yaml", tmp_path / "id.xml", tmp_path / "report.yaml"
    args = ["identify", str(data), "--profile", str(prior), "--out", str(out)]
    assert main([*args, "--xml", str(xml), "--report", str(report)]) == 0
    printed = capsys.readouterr().out
    assert "t_nfr_s_per_rpm" in printed
    found = yaml.safe_load(out.read_text(encoding="utf-8"))["engine"]["field_unit"]
    assert abs(found["t_nfr_s_per_rpm"] / TRUTH.t_nfr_s_per_rpm - 1.0) < 0.05
    assert xml.read_text(encoding="utf-8").startswith("<?xml")
    parameters = yaml.safe_load(report.read_text(encoding="utf-8"))["parameters"]
    assert parameters["t_nfr_s_per_rpm"]["verdict"] == "determined"
