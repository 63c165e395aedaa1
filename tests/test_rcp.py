"""RCP dynamic channels: the spectrum peaks at the shafts' 1x and 2x, blocks are continuous."""

from __future__ import annotations

import numpy as np
import pytest

from hilgw.channels.rcp import RcpSystem
from hilgw.profile.artifacts import build_registry
from hilgw.profile.loader import load_profile
from hilgw.profile.schema import Profile

FS = 25600.0


def _system(profile: Profile, noise: bool = True) -> RcpSystem:
    if not noise:
        data = profile.model_dump()
        for entry in data["acquisition"]["rcp"]:
            entry["noise"] = 0.0
        profile = Profile.model_validate(data)
    return RcpSystem(build_registry(profile), FS, seed=5)


def test_default_bench_has_24_rcp_channels(default_profile: Profile) -> None:
    assert len(_system(default_profile).specs) == 24


@pytest.mark.parametrize(("n_t_rpm", "n_fr_rpm"), [(10650.0, 6500.0), (9543.0, 4500.0)])
def test_vibration_spectrum_peaks_at_shaft_harmonics(
    default_profile: Profile, n_t_rpm: float, n_fr_rpm: float
) -> None:
    system = _system(default_profile)
    n = 2**16  # 2.56 s at 25.6 kS/s: 0.39 Hz bins
    block = system.block(n, n_t_rpm, n_fr_rpm)
    names = [spec.name for spec in system.specs]
    freqs = np.fft.rfftfreq(n, 1.0 / FS)
    window = np.hanning(n)
    for name, shaft_hz in (("acc_gg_1_g", n_t_rpm / 60.0), ("acc_ft_1_g", n_fr_rpm / 60.0)):
        spectrum = np.abs(np.fft.rfft(block[names.index(name)] * window))
        top = freqs[np.argsort(spectrum)[-12:]]  # the strongest bins
        for order in (1.0, 2.0):
            assert np.min(np.abs(top - order * shaft_hz)) < 1.0, (name, order)
        noise_floor = np.median(spectrum)
        assert spectrum[np.argmin(np.abs(freqs - shaft_hz))] > 50 * noise_floor


def test_amplitude_grows_with_the_square_of_speed(default_profile: Profile) -> None:
    system = _system(default_profile, noise=False)
    k = [spec.name for spec in system.specs].index("acc_brake_1_g")
    fast = system.block(25600, 10650.0, 6500.0)[k]
    slow = system.block(25600, 10650.0, 3250.0)[k]
    assert np.sqrt(np.mean(fast**2)) / np.sqrt(np.mean(slow**2)) == pytest.approx(4.0, rel=0.02)


def test_blocks_are_phase_continuous(default_profile: Profile) -> None:
    one = _system(default_profile, noise=False).block(2560, 10650.0, 6500.0)
    split = _system(default_profile, noise=False)
    two = np.hstack([split.block(1280, 10650.0, 6500.0), split.block(1280, 10650.0, 6500.0)])
    np.testing.assert_allclose(one, two, atol=1e-4)


def test_samples_are_24_bit_quantised(default_profile: Profile) -> None:
    system = _system(default_profile)
    block = system.block(4096, 10650.0, 6500.0).astype(np.float64)
    lsb = 20.0 / (2**24 - 1) / 0.1  # ±10 V over 24 bits at 100 mV/g
    codes = block[0] / lsb
    assert np.max(np.abs(codes - np.round(codes))) < 0.05


def test_seeded_noise_is_reproducible() -> None:
    profile = load_profile()
    a = _system(profile).block(1000, 10000.0, 6000.0)
    b = _system(profile).block(1000, 10000.0, 6000.0)
    np.testing.assert_array_equal(a, b)
