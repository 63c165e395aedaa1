"""Step responses follow the configured time constants; the rotor obeys its energy balance."""

from __future__ import annotations

import math
from collections.abc import Callable

import pytest

from hilgw.plant.ambient import Ambient
from hilgw.plant.gas_turbine import RPM_TO_RAD_S, BenchFreeTurbine, GasGenerator
from hilgw.plant.loads.dc_generator import DcGenerator
from hilgw.plant.loads.hydraulic_brake import HydraulicBrake
from hilgw.profile.schema import Profile
from hilgw.runtime.bench import Bench

STEP_63 = 1.0 - math.exp(-1.0)


def _integrate(
    evaluate: Callable[[list[float], list[float]], None], x: list[float], t_end: float, dt: float
) -> list[float]:
    dx = [0.0] * len(x)
    for _ in range(round(t_end / dt)):
        evaluate(x, dx)
        x = [v + dt * d for v, d in zip(x, dx, strict=True)]
    return x


def _share(start: float, end: float, value: float) -> float:
    return (value - start) / (end - start)


def test_gas_regulator_angle_lags_with_t_di(default_profile: Profile) -> None:
    gg = GasGenerator(default_profile.engine.gas_generator, Ambient())
    t_di = gg.params.t_di_s
    x = _integrate(
        lambda x, dx: gg.evaluate(x, 0, 40.0, dx), [30.0, gg.f1(30.0), 9000.0], t_di, 1e-4
    )
    assert _share(30.0, 40.0, x[0]) == pytest.approx(STEP_63, abs=2e-3)


def test_fuel_flow_lags_with_t_gf(default_profile: Profile) -> None:
    gg = GasGenerator(default_profile.engine.gas_generator, Ambient())
    start = gg.f1(30.0)
    target = gg.f1(40.0)
    # regulator already at 40 deg, held there: G_F alone follows f1(40) with T_GF
    x = _integrate(
        lambda x, dx: gg.evaluate(x, 0, 40.0, dx), [40.0, start, 9000.0], gg.params.t_gf_s, 1e-4
    )
    assert _share(start, target, x[1]) == pytest.approx(STEP_63, abs=2e-3)


def test_gas_generator_speed_lags_with_t_nt(default_profile: Profile) -> None:
    gg = GasGenerator(default_profile.engine.gas_generator, Ambient())
    g_f = gg.f1(40.0)
    target = gg.f2(g_f)
    x = _integrate(
        lambda x, dx: gg.evaluate(x, 0, 40.0, dx), [40.0, g_f, 8000.0], gg.params.t_nt_s, 1e-3
    )
    assert _share(8000.0, target, x[2]) == pytest.approx(STEP_63, abs=2e-3)


def test_free_turbine_energy_balance(default_profile: Profile) -> None:
    assert default_profile.engine.free_turbine is not None
    params = default_profile.engine.free_turbine.model_copy(update={"k_n": 0.0})
    turbine = BenchFreeTurbine(params, device_inertia_kg_m2=12.0)
    assert turbine.t_nfr == pytest.approx(50.0 * RPM_TO_RAD_S**2)
    dx = [0.0, 0.0]
    n_rpm, power_w, torque_nm = 6000.0, 10e6, 14e3
    turbine.evaluate([n_rpm, 0.0], 0, power_w, torque_nm, dx)
    omega = n_rpm * RPM_TO_RAD_S
    # J*w*dw/dt = N_E - N_G  ->  dn/dt = (N_E - M*w) / (J*w) * 30/pi
    assert dx[0] == pytest.approx((power_w - torque_nm * omega) / (50.0 * omega) / RPM_TO_RAD_S)


def test_imbalance_rate_term_decays_with_t_n(default_profile: Profile) -> None:
    assert default_profile.engine.free_turbine is not None
    params = default_profile.engine.free_turbine
    turbine = BenchFreeTurbine(params.model_copy(update={"k_n": 0.0}), 12.0)
    with_kn = BenchFreeTurbine(params, 12.0)
    n_rpm, power_w, torque_nm = 6000.0, 10e6, 15e3
    imbalance = power_w - torque_nm * n_rpm * RPM_TO_RAD_S

    def extra_rate(z: float) -> float:
        a, b = [0.0, 0.0], [0.0, 0.0]
        turbine.evaluate([n_rpm, z], 0, power_w, torque_nm, a)
        with_kn.evaluate([n_rpm, z], 0, power_w, torque_nm, b)
        return b[0] - a[0]

    initial = extra_rate(0.0)  # imbalance just stepped from 0
    assert initial == pytest.approx(params.k_n * imbalance / (params.t_n_s * n_rpm))
    # integrate the lag state z with the speed held, using the turbine's own rates
    z, dt, dx = 0.0, 1e-4, [0.0, 0.0]
    for _ in range(round(params.t_n_s / dt)):
        with_kn.evaluate([n_rpm, z], 0, power_w, torque_nm, dx)
        z += dt * dx[1]
    assert extra_rate(z) / initial == pytest.approx(math.exp(-1.0), abs=2e-3)


def test_no_standstill_singularity(default_profile: Profile) -> None:
    assert default_profile.engine.free_turbine is not None
    params = default_profile.engine.free_turbine.model_copy(update={"k_n": 0.0})
    turbine = BenchFreeTurbine(params, 12.0)
    dx = [0.0, 0.0]
    turbine.evaluate([0.0, 0.0], 0, 500e3, 0.0, dx)
    floor = params.n_floor_rpm
    assert math.isfinite(dx[0]) and dx[0] == pytest.approx(500e3 / (turbine.t_nfr * floor))
    turbine.evaluate([0.0, 0.0], 0, 0.0, 100.0, dx)
    assert dx[0] == 0.0  # a braked rotor at rest stays at rest, never turns backwards


@pytest.mark.parametrize(("step", "rate_limited"), [(0.05, False), (0.8, True)])
def test_brake_valve_lag_and_rate_limit(
    default_profile: Profile, step: float, rate_limited: bool
) -> None:
    assert default_profile.loading_device is not None
    brake = HydraulicBrake(default_profile.loading_device)  # type: ignore[arg-type]
    p = brake.params
    x = brake.initial_state()
    x[1] = 0.1
    brake.commands.outlet_valve = 0.1 + step

    def evaluate(x: list[float], dx: list[float]) -> None:
        brake.evaluate(x, 0, 0.0, dx)

    if rate_limited:
        after = _integrate(evaluate, x, 1.0, 1e-3)
        assert after[1] - 0.1 == pytest.approx(p.valve_rate_per_s * 1.0, rel=1e-6)
    else:
        after = _integrate(evaluate, x, p.valve_time_constant_s, 1e-3)
        assert _share(0.1, 0.1 + step, after[1]) == pytest.approx(STEP_63, abs=2e-3)


def test_excitation_flux_lags_with_field_and_eddy_time_constants() -> None:
    profile = Profile.model_validate(
        {**_dc_profile_dict(), "loading_device": {"kind": "dc_generator"}}
    )
    generator = DcGenerator(profile.loading_device)  # type: ignore[arg-type]
    ex = generator.params.excitation
    generator.commands.excitation_control_v = ex.rated_field_voltage_v / ex.exciter_gain
    tau = ex.field_time_constant_s + ex.eddy_time_constant_s
    start = generator.initial_state()  # the reducer temperatures follow the exciter and flux
    x = _integrate(lambda x, dx: generator.evaluate(x, 0, 6500.0, dx), start, tau, 1e-4)
    # the exciter (20 ms) delays the flux a little beyond a pure first-order lag
    assert x[1] == pytest.approx(STEP_63, abs=0.02)


def _dc_profile_dict() -> dict[str, object]:
    from hilgw.profile.loader import load_profile

    return load_profile("gpu12-dcgen").model_dump()


def test_field_unit_speed_follows_power_step(make_bench: Callable[..., Bench]) -> None:
    bench = make_bench("gpu12-field", solver_step_s=0.002)
    bench.set_steady(power_kw=12000)
    field = bench.plant.field_turbine
    assert field is not None
    target = field.speed_target_rpm(13332e3)
    bench.governor.set_mode("angle", bench.plant.gas_generator.steady_state(13332e3)[0])
    bench.run_for(60.0)
    assert bench.plant.n_fr_rpm == pytest.approx(target, abs=1.0)
    snapshot = bench.plant.snapshot()
    assert snapshot["n_g_kw"] == pytest.approx(13332.0, rel=1e-3)  # implied load = N_E
