"""Property-based: random command sequences never give NaN, negative speed or runaway."""

from __future__ import annotations

import math

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hilgw.profile.loader import load_profile
from hilgw.profile.schema import Profile
from hilgw.runtime.bench import Bench

PROFILES: dict[str, Profile] = {
    name: load_profile(name)
    for name in ("gpu12-hydrobrake", "gpu12-dcgen", "gpu12-syncgen", "gpu12-field")
}

governor_commands = st.one_of(
    st.tuples(st.just("off"), st.just(0.0)),
    st.tuples(st.just("angle"), st.floats(0.0, 60.0)),
    st.tuples(st.just("n_t"), st.floats(0.0, 11000.0)),
    st.tuples(st.just("power"), st.floats(0.0, 16000.0)),
)
dyno_commands = st.one_of(
    st.tuples(st.just("off"), st.just(0.0)),
    st.tuples(st.just("speed"), st.floats(0.0, 8000.0)),
    st.tuples(st.just("torque"), st.floats(0.0, 30.0)),
    st.tuples(st.just("power"), st.floats(0.0, 16000.0)),
    st.tuples(st.just("cubic"), st.floats(0.0, 16000.0)),
)
programs = st.lists(
    st.tuples(st.floats(0.5, 40.0), governor_commands, dyno_commands), min_size=1, max_size=6
)


def _apply(bench: Bench, governor: tuple[str, float], dyno: tuple[str, float]) -> None:
    bench.governor.set_mode(governor[0], governor[1])  # type: ignore[arg-type]
    mode, value = dyno
    bench.dyno.set_mode(
        mode,  # type: ignore[arg-type]
        speed_rpm=value if mode == "speed" else 6500.0,
        torque_nm=value * 1000.0,
        power_w=value * 1000.0,
    )


def _speed_bound(profile: Profile) -> float:
    if profile.engine.free_turbine is not None:
        return profile.engine.free_turbine.runaway_rpm
    assert profile.engine.field_unit is not None
    return max(profile.engine.field_unit.f4_speed.y)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(name=st.sampled_from(sorted(PROFILES)), program=programs)
def test_random_commands_keep_the_plant_physical(
    name: str, program: list[tuple[float, tuple[str, float], tuple[str, float]]]
) -> None:
    profile = PROFILES[name]
    bench = Bench(profile)
    n_t_bound = max(profile.engine.gas_generator.f2_gas_generator_speed.y)
    n_fr_bound = _speed_bound(profile)
    for duration_s, governor, dyno in program:
        _apply(bench, governor, dyno)
        for _ in range(round(duration_s / bench.dt_s / 50)):
            bench.run_for(50 * bench.dt_s)
            values = bench.plant.snapshot()
            assert all(math.isfinite(v) for v in values.values()), values
            assert values["n_fr_rpm"] >= 0.0
            assert values["n_t_rpm"] >= 0.0
            assert values["n_fr_rpm"] <= n_fr_bound * 1.01
            assert values["n_t_rpm"] <= n_t_bound * 1.01
            if "brake_fill" in values:
                assert 0.0 <= values["brake_fill"] <= 1.0
                assert values["outlet_water_c"] <= 100.0 + 1e-9


@settings(max_examples=15, deadline=None)
@given(a_diz=st.floats(0.0, 60.0), speed=st.floats(2000.0, 7400.0))
def test_static_mode_is_a_fixed_point_where_reachable(a_diz: float, speed: float) -> None:
    bench = Bench(PROFILES["gpu12-hydrobrake"])
    try:
        bench.set_steady(speed_rpm=speed, a_diz_deg=a_diz)
    except ValueError:
        return  # outside the brake's capacity or below its windage: reported, not solved
    before = list(bench.plant.state)
    bench.plant.step(bench.dt_s)
    for name, a, b in zip(bench.plant.state_names, before, bench.plant.state, strict=True):
        assert math.isclose(a, b, rel_tol=1e-6, abs_tol=1e-6), name
