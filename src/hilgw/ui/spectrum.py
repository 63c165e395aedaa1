"""The amplitude spectrum of one RCP block, reduced to what a browser can draw (pure).

A 102.4 kS/s block of 10,240 samples has 5,121 bins; the view gets at most MAX_BINS of
them, each the largest of the bins it covers, so a shaft order's narrow line is never
averaged away. Amplitudes are peak values of a sine (a Hann window, corrected for its
coherent gain), in the channel's unit. The shafts' rotation orders (1x and 2x of n_FR and
n_T) are computed from the bench's speeds for the view to mark.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hilgw.endpoints.zenoh.codec import RcpBlock

MAX_BINS = 1024


@dataclass(frozen=True, slots=True)
class SpectrumView:
    frequencies_hz: list[float]
    amplitudes: list[float]
    unit: str
    sample_rate_hz: float
    block_start_s: float
    orders_hz: dict[str, float]


def spectrum_view(block: RcpBlock, n_fr_rpm: float, n_t_rpm: float) -> SpectrumView:
    samples = np.asarray(block.samples, dtype=np.float64)
    n = len(samples)
    rate_hz = 1.0 / block.sample_period_s if block.sample_period_s > 0 else 0.0
    if n < 4 or rate_hz <= 0:
        return SpectrumView([], [], block.unit, rate_hz, block.start_time_s, {})
    window = np.hanning(n)
    amplitude = 2.0 * np.abs(np.fft.rfft((samples - samples.mean()) * window)) / window.sum()
    frequency = np.fft.rfftfreq(n, block.sample_period_s)
    if len(amplitude) > MAX_BINS:
        per = -(-len(amplitude) // MAX_BINS)
        pad = (-len(amplitude)) % per
        amplitude = np.pad(amplitude, (0, pad)).reshape(-1, per).max(axis=1)
        frequency = np.pad(frequency, (0, pad), mode="edge").reshape(-1, per)[:, 0]
    orders = {
        "1x n_FR": n_fr_rpm / 60.0,
        "2x n_FR": 2.0 * n_fr_rpm / 60.0,
        "1x n_T": n_t_rpm / 60.0,
        "2x n_T": 2.0 * n_t_rpm / 60.0,
    }
    return SpectrumView(
        [round(float(f), 3) for f in frequency],
        [float(f"{a:.4g}") for a in amplitude],
        block.unit,
        rate_hz,
        block.start_time_s,
        {k: v for k, v in orders.items() if v > 0},
    )
