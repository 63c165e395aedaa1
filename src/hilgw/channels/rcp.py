"""The RCP system (rapidly changing parameters): up to 24 dynamic channels, in blocks.

Each channel is a sum of rotor harmonics of both shafts (1x, 2x ... of n_T/60 and
n_FR/60, amplitude ~ (n/n_ref)^exponent), fixed tones and Gaussian noise, digitised by a
24-bit converter (PXI-4472 class). Every harmonic of a shaft is the same waveform in every
channel up to amplitude and phase, so a block is one small matrix product: channel
weights (channels x 2H) times sin/cos basis signals (2H x samples); phases carry over
from block to block, so the signals are continuous.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from hilgw.channels.registry import ChannelRegistry
from hilgw.channels.schema import RcpChannelParams

Basis = tuple[str, float]  # ("gas_generator" | "free_turbine" | "tone", order or Hz)


class RcpSystem:
    """Generates sample blocks for every RCP channel."""

    def __init__(self, registry: ChannelRegistry, sample_rate_hz: float, seed: int) -> None:
        self.specs = registry.group("rcp")
        self.sample_rate_hz = sample_rate_hz
        self.rng = np.random.default_rng(seed)
        params: list[RcpChannelParams] = []
        for spec in self.specs:
            if not isinstance(spec.params, RcpChannelParams):  # pragma: no cover
                raise TypeError(spec.name)
            params.append(spec.params)
        bases: list[Basis] = []
        for p in params:
            for h in p.harmonics:
                if (h.shaft, h.order) not in bases:
                    bases.append((h.shaft, h.order))
            for tone in p.tones:
                if ("tone", tone.frequency_hz) not in bases:
                    bases.append(("tone", tone.frequency_hz))
        self.bases = bases
        n_ch, n_b = len(params), len(bases)
        # amplitude at reference speed, reference speed, exponent and phase per (channel, basis)
        self._amp = np.zeros((n_ch, n_b))
        self._ref = np.ones((n_ch, n_b))
        self._exp = np.zeros((n_ch, n_b))
        phase = np.zeros((n_ch, n_b))
        for c, p in enumerate(params):
            for h in p.harmonics:
                b = bases.index((h.shaft, h.order))
                self._amp[c, b] = h.amplitude
                self._ref[c, b] = h.reference_rpm
                self._exp[c, b] = h.speed_exponent
                phase[c, b] = math.radians(h.phase_deg)
            for tone in p.tones:
                b = bases.index(("tone", tone.frequency_hz))
                self._amp[c, b] = tone.amplitude
        self._cos_phase = np.cos(phase)
        self._sin_phase = np.sin(phase)
        self._is_tone = np.array([kind == "tone" for kind, _ in bases])
        self._noise = np.array([p.noise for p in params], dtype=np.float32)[:, None]
        lsb = [
            (p.adc_range_v[1] - p.adc_range_v[0])
            / ((1 << p.adc_bits) - 1)
            / (p.sensitivity_mv_per_unit / 1000.0)
            for p in params
        ]
        self._lsb = np.array(lsb)[:, None]
        self._full_scale = np.array(
            [
                max(abs(v) for v in p.adc_range_v) / (p.sensitivity_mv_per_unit / 1000.0)
                for p in params
            ]
        )[:, None]
        self._theta = np.zeros(n_b)  # basis phases at the start of the next block
        self.samples_generated = 0

    def frequencies_hz(self, n_t_rpm: float, n_fr_rpm: float) -> NDArray[np.float64]:
        """Frequency of every basis signal at the given shaft speeds."""
        out = np.empty(len(self.bases))
        for b, (kind, value) in enumerate(self.bases):
            if kind == "tone":
                out[b] = value
            else:
                speed = n_t_rpm if kind == "gas_generator" else n_fr_rpm
                out[b] = value * speed / 60.0
        return out

    def block(self, n_samples: int, n_t_rpm: float, n_fr_rpm: float) -> NDArray[np.float32]:
        """The next ``n_samples`` of every channel (channels x samples, engineering units)."""
        freqs = self.frequencies_hz(n_t_rpm, n_fr_rpm)
        step = 2.0 * math.pi * freqs / self.sample_rate_hz
        angles = self._theta[:, None] + step[:, None] * np.arange(n_samples)
        self._theta = np.mod(self._theta + step * n_samples, 2.0 * math.pi)
        speeds = np.array(
            [
                0.0 if kind == "tone" else (n_t_rpm if kind == "gas_generator" else n_fr_rpm)
                for kind, _ in self.bases
            ]
        )
        scale = np.where(self._is_tone, 1.0, (np.maximum(speeds, 0.0) / self._ref) ** self._exp)
        amplitude = self._amp * scale
        # a*sin(theta + phi) = a*cos(phi)*sin(theta) + a*sin(phi)*cos(theta)
        weights = np.hstack([amplitude * self._cos_phase, amplitude * self._sin_phase])
        signals = weights @ np.vstack([np.sin(angles), np.cos(angles)])
        out = signals.astype(np.float32)
        if self._noise.any():
            out += self._noise * self.rng.standard_normal(out.shape, dtype=np.float32)
        np.clip(out, -self._full_scale, self._full_scale, out=out)
        quantised: NDArray[np.float32] = (np.round(out / self._lsb) * self._lsb).astype(np.float32)
        self.samples_generated += n_samples * len(self.specs)
        return quantised
