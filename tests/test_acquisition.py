"""The lower level on a running bench: every channel reads its quantity through its chain."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hilgw.channels.acquisition import Acquisition
from hilgw.channels.status import STATUS_OK, STATUS_STALE
from hilgw.profile.artifacts import build_registry, plant_quantities
from hilgw.profile.loader import load_profile
from hilgw.profile.schema import Profile
from hilgw.runtime.bench import Bench


@pytest.fixture(scope="module")
def running() -> tuple[Bench, Acquisition]:
    profile = load_profile()
    bench = Bench(profile, solver_step_s=0.001)
    bench.set_steady(speed_rpm=6500, power_kw=12000)
    acquisition = Acquisition(
        profile.acquisition, build_registry(profile), plant_quantities(profile)
    )
    for _ in range(3000):  # 3 s at 1 kHz
        bench.step()
        acquisition.update(bench.time_s, bench.dt_s, bench.plant.snapshot())
    return bench, acquisition


def test_every_scp_channel_has_a_fresh_good_reading(running: tuple[Bench, Acquisition]) -> None:
    _, acquisition = running
    scp = acquisition.scp
    for k, spec in enumerate(scp.specs):
        assert scp.status[k] != STATUS_STALE, spec.name
        assert math.isfinite(scp.values[k]), spec.name
        assert scp.status[k] == STATUS_OK, (spec.name, scp.status[k])
        assert spec.low - 1e-9 <= scp.values[k] <= spec.high + 1e-9, (spec.name, scp.values[k])
        assert scp.sample_time_s[k] >= 3.0 - 1.0 / spec.rate_hz - 1e-9, spec.name


@pytest.mark.parametrize(
    ("channel", "expected", "tolerance"),
    [
        ("n_fr_pickup_1_rpm", 6500.0, 10.0),
        ("n_t_pickup_2_rpm", 10650.0, 10.0),
        ("torque_knm", 17.63, 0.05),
        ("f_load_cell_kn", 17.63 / 1.2, 0.05),
        ("power_kw", 12000.0, 30.0),
        ("g_fuel_kg_s", 0.700, 0.005),
        ("p_brake_inlet_1_kpa", 400.0, 3.0),
        ("t_brake_water_out_1_c", 55.0, 0.5),
        ("a_di_pos_1_deg", 50.56, 0.1),
    ],
)
def test_channels_read_their_quantities(
    running: tuple[Bench, Acquisition], channel: str, expected: float, tolerance: float
) -> None:
    value, _, status = running[1].scp.reading(channel)
    assert status == STATUS_OK
    assert value == pytest.approx(expected, abs=tolerance)


def test_exhaust_spread_shows_around_the_annulus(running: tuple[Bench, Acquisition]) -> None:
    scp = running[1].scp
    readings = [scp.reading(f"t_exhaust_{i:02d}_c")[0] for i in range(1, 25)]
    assert max(readings) - min(readings) > 15.0  # the configured +11/-11 °C pattern
    t4 = running[1].quantities["t4_c"]
    assert sum(readings) / 24 == pytest.approx(t4 + 10 / 24, abs=1.0)


def test_discrete_contacts(running: tuple[Bench, Acquisition]) -> None:
    scp = running[1].scp
    assert scp.reading("flame_detected_1")[0] == 1.0
    assert scp.reading("gg_running")[0] == 1.0
    assert scp.reading("brake_empty")[0] == 0.0
    assert scp.reading("ft_overspeed_switch")[0] == 0.0
    assert scp.reading("brake_water_temp_high")[0] == 0.0


def test_rms_of_the_rcp_blocks_reach_scp(running: tuple[Bench, Acquisition]) -> None:
    _, acquisition = running
    assert acquisition.latest_block is not None
    assert acquisition.latest_block.shape == (24, 256)  # 10 ms at 25.6 kS/s
    level = acquisition.scp.reading("acc_ft_1_rms_g")[0]
    # 0.6 g and 0.2 g and 0.1 g sines plus 0.05 g noise: RMS about 0.46 g
    assert level == pytest.approx(math.sqrt((0.6**2 + 0.2**2 + 0.1**2) / 2 + 0.05**2), rel=0.1)


def test_rcp_blocks_are_generated_a_cycle_share_at_a_time(default_profile: Profile) -> None:
    """With the runtime cycle as stagger, no update generates more than one share of a block,
    and the completed blocks equal one-shot generation at the same constant speeds."""
    data = default_profile.model_dump()
    for entry in data["acquisition"]["rcp"]:
        entry["noise"] = 0.0
    profile = Profile.model_validate(data)
    registry = build_registry(profile)
    staggered = Acquisition(
        profile.acquisition, registry, plant_quantities(profile), stagger_s=0.001
    )
    whole = Acquisition(profile.acquisition, registry, plant_quantities(profile))
    bench = Bench(profile)
    bench.set_steady(speed_rpm=6500.0, power_kw=12000.0)
    snapshot = bench.plant.snapshot()
    channels = len(staggered.rcp.specs)
    blocks = []
    for k in range(40):
        before = staggered.rcp.samples_generated
        staggered.update(k * 0.001, 0.001, snapshot)
        assert staggered.rcp.samples_generated - before <= staggered.chunk_samples * channels
        if staggered.latest_block is not None and (
            not blocks or blocks[-1] is not staggered.latest_block
        ):
            blocks.append(staggered.latest_block)
    assert staggered.chunk_samples < staggered.block_samples
    assert len(blocks) >= 3
    one_shot = whole.rcp.block(
        len(blocks) * whole.block_samples, snapshot["n_t_rpm"], snapshot["n_fr_rpm"]
    )
    np.testing.assert_allclose(np.hstack(blocks), one_shot, atol=2e-4, rtol=1e-5)
