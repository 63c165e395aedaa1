"""Simulation settings (paper §4.3): solver step <= save step <= simulation time."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from hilgw.cli import main
from hilgw.errors import ConfigError, SimulationSettingsError
from hilgw.profile.loader import load_profile
from hilgw.runtime.bench import Bench
from hilgw.runtime.settings import SimulationSettings


@pytest.mark.parametrize(
    ("solver", "save", "duration", "field", "message"),
    [
        (0.1, 0.01, 10.0, "solver_step_s", "longer than the save step"),
        (0.01, 20.0, 10.0, "save_step_s", "longer than the simulation time"),
        (0.01, 0.015, 10.0, "save_step_s", "whole multiple"),
        (-0.01, 0.1, 10.0, "solver_step_s", "positive"),
        (0.01, 0.1, math.nan, "duration_s", "positive"),
    ],
)
def test_invalid_settings(
    solver: float, save: float, duration: float, field: str, message: str
) -> None:
    with pytest.raises(SimulationSettingsError, match=message) as caught:
        SimulationSettings(solver, save, duration)
    assert caught.value.field == field


def test_valid_settings() -> None:
    settings = SimulationSettings(0.01, 0.1, 10.0)
    assert settings.save_every == 10
    assert SimulationSettings(0.1, 0.1, 0.1).save_every == 1


def test_solver_step_must_resolve_the_fastest_time_constant() -> None:
    with pytest.raises(ConfigError, match=r"smallest time constant 0\.1 s"):
        Bench(load_profile(), solver_step_s=0.08)


def test_simulate_cli_rejects_bad_settings(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code = main(
        [
            "simulate",
            "--solver-step",
            "0.05",
            "--save-step",
            "0.01",
            "--out",
            str(tmp_path),
            "--quiet",
        ]
    )
    assert code == 2
    assert "solver step 0.05 s is longer than the save step 0.01 s" in capsys.readouterr().err
    assert not (tmp_path / "run.csv").exists()
