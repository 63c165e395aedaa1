"""The static mode: Table 1 steady states and the energy balance N_E = N_G."""

from __future__ import annotations

import json
import math
from collections.abc import Callable

import pytest

from hilgw.cli import main
from hilgw.errors import OperatingPointError
from hilgw.runtime.bench import Bench

TABLE_1 = [  # (mode, speed band rpm, power band kW) of the paper's Table 1
    ("minimum", (4400, 4600), (3790, 3790)),
    ("nominal", (6400, 6600), (11760, 12240)),
    ("maximum", (6630, 6830), (13068, 13596)),
]


def _max_relative_rate(bench: Bench) -> float:
    """Largest |dx/dt| relative to the state's scale (MW for power states): 0 when steady."""
    plant = bench.plant
    dx = [0.0] * len(plant.state)
    plant.evaluate(plant.state, dx)
    scales = [
        1e6 if name.endswith("_w") else max(abs(v), 1.0)
        for name, v in zip(plant.state_names, plant.state, strict=True)
    ]
    return max(abs(d) / scale for d, scale in zip(dx, scales, strict=True))


@pytest.mark.parametrize(("mode", "speeds", "powers"), TABLE_1)
@pytest.mark.parametrize("where", ["low", "mid", "high"])
def test_table1_steady_states(
    make_bench: Callable[..., Bench],
    mode: str,
    speeds: tuple[float, float],
    powers: tuple[float, float],
    where: str,
) -> None:
    pick = {"low": 0, "high": 1}
    speed = speeds[pick[where]] if where in pick else sum(speeds) / 2
    power = powers[pick[where]] if where in pick else sum(powers) / 2
    bench = make_bench()
    state = bench.set_steady(speed_rpm=speed, power_kw=power)
    assert _max_relative_rate(bench) < 1e-9
    assert state["n_e_kw"] == pytest.approx(power, rel=1e-9)
    assert state["n_g_kw"] == pytest.approx(state["n_e_kw"], rel=1e-9)  # N_E = N_G
    omega = speed * math.pi / 30
    assert state["torque_knm"] == pytest.approx(power / omega, rel=1e-9)
    assert 0.0 < state["brake_fill"] < 1.0
    assert state["outlet_water_c"] - state["inlet_water_c"] == pytest.approx(30.0, abs=0.5)
    assert state["load_cell_force_kn"] == pytest.approx(state["torque_knm"] / 1.2, rel=1e-9)
    assert 0.0 < state["a_di_deg"] < 60.0


def test_steady_state_holds_when_integrated(make_bench: Callable[..., Bench]) -> None:
    bench = make_bench()
    start = bench.set_steady(speed_rpm=6500, power_kw=12000)
    bench.run_for(120.0)
    end = bench.plant.snapshot()
    for key in ("n_fr_rpm", "n_t_rpm", "torque_knm", "brake_fill", "inlet_pressure_kpa"):
        assert end[key] == pytest.approx(start[key], rel=2e-3), key


@pytest.mark.parametrize("profile", ["gpu12-dcgen", "gpu12-syncgen"])
def test_electric_loads_have_the_same_steady_state(
    make_bench: Callable[..., Bench], profile: str
) -> None:
    bench = make_bench(profile)
    state = bench.set_steady(speed_rpm=6500, power_kw=12000)
    assert _max_relative_rate(bench) < 1e-9
    assert state["n_g_kw"] == pytest.approx(12000.0, rel=1e-9)
    assert state["electrical_power_kw"] < 12000.0  # losses in armature, reducer, friction
    assert 0.0 < state["flux_rel"] < 1.3


def test_field_unit_speed_follows_its_characteristic(make_bench: Callable[..., Bench]) -> None:
    bench = make_bench("gpu12-field")
    state = bench.set_steady(power_kw=12000)
    assert state["n_fr_rpm"] == pytest.approx(6500.0, abs=0.5)
    assert _max_relative_rate(bench) < 1e-9
    with pytest.raises(OperatingPointError, match="field unit"):
        bench.set_steady(speed_rpm=5000, power_kw=12000)


def test_steady_from_gas_regulator_angle(make_bench: Callable[..., Bench]) -> None:
    bench = make_bench()
    nominal = bench.set_steady(speed_rpm=6500, power_kw=12000)
    again = make_bench().set_steady(speed_rpm=6500, a_diz_deg=nominal["a_di_deg"])
    assert again["n_e_kw"] == pytest.approx(12000.0, rel=1e-6)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"speed_rpm": 6500, "power_kw": 30000}, "outside the engine"),
        ({"speed_rpm": 1000, "power_kw": 12000}, "exceeds the brake's capacity"),
        ({"speed_rpm": 7000, "power_kw": 50}, "below the empty brake's windage"),
        ({"speed_rpm": 6500, "a_diz_deg": 75}, "outside 0..60"),
        ({"speed_rpm": 6500}, "exactly one"),
        ({"power_kw": 5000}, "positive speed_rpm"),
    ],
)
def test_unreachable_operating_points(
    make_bench: Callable[..., Bench], kwargs: dict[str, float], message: str
) -> None:
    with pytest.raises(OperatingPointError, match=message):
        make_bench().set_steady(**kwargs)


def test_steady_cli_prints_json_with_units(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["steady", "--speed-rpm", "6500", "--power-kw", "12000"]) == 0
    state = json.loads(capsys.readouterr().out)
    for key in ("n_t_rpm", "g_f_kg_s", "a_di_deg", "torque_knm", "brake_fill"):
        assert key in state
    assert state["torque_knm"] == pytest.approx(17.63, abs=0.01)


def test_steady_cli_reports_unreachable_point(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["steady", "--speed-rpm", "1000", "--power-kw", "12000"]) == 2
    assert "capacity" in capsys.readouterr().err
