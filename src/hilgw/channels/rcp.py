"""The RCP system (rapidly changing parameters): up to 24 dynamic channels, in blocks.

Each channel is a sum of rotor harmonics of both shafts (1x, 2x ... of n_T/60 and
n_FR/60, amplitude ~ (n/n_ref)^exponent), fixed tones and Gaussian noise, digitised by a
24-bit converter (PXI-4472 class). Every harmonic of a shaft is the same waveform in every
channel up to amplitude and phase, so a block is one small matrix product: channel
weights (channels x 2H) times sin/cos basis signals (2H x samples); phases carry over
from block to block, so the signals are continuous.

Channel faults (:mod:`hilgw.channels.faults`: StuckAt, Offset, Saturation before the
converter, Dropout after it) act on a faulted channel's rows of each block; with none
active a block costs one truth test more.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from hilgw.channels.faults import (
    ChannelFault,
    FaultStack,
    FaultTarget,
    channels_by_fault,
    unknown_channel,
)
from hilgw.channels.registry import ChannelRegistry
from hilgw.channels.schema import RcpChannelParams

Basis = tuple[str, float]
NOISE_TABLE = 1 << 20  # ("gas_generator" | "free_turbine" | "tone", order or Hz)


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
        kinds = {"tone": 0, "gas_generator": 1, "free_turbine": 2}
        self._kind = np.array([kinds[kind] for kind, _ in bases], dtype=np.intp)
        self._order = np.array([0.0 if kind == "tone" else v for kind, v in bases])
        self._tone_hz = np.array([v if kind == "tone" else 0.0 for kind, v in bases])
        self._has_noise = bool(self._noise.any())
        self._noise_table = self.rng.standard_normal(NOISE_TABLE, dtype=np.float32)
        self._per_lsb = (1.0 / self._lsb).astype(np.float32)
        self._lsb32 = self._lsb.astype(np.float32)
        self._ramp = np.arange(0, dtype=np.float64)
        self.samples_generated = 0
        self._index = {spec.name: k for k, spec in enumerate(self.specs)}
        #: per faulted channel: its (fault id, started fault) in injection order
        self._faults: dict[int, list[tuple[str, ChannelFault]]] = {}
        self._faulted: list[tuple[int, FaultStack]] = []  # what ``block`` applies
        self._last_block: NDArray[np.float32] | None = None

    def _noise_slice(self, shape: tuple[int, ...]) -> NDArray[np.float32]:
        """Unit Gaussian noise for one block, read from a seeded table at a random offset.

        Drawing 24 x 256 normals every 10 ms was a third of the block's cost; a 2^20-sample
        table read at a fresh random offset per block keeps the noise white and seeded.
        """
        size = shape[0] * shape[1]
        if size * 4 > NOISE_TABLE:  # a long block (analysis, tests): draw it afresh
            fresh: NDArray[np.float32] = self.rng.standard_normal(shape, dtype=np.float32)
            return fresh
        start = int(self.rng.integers(0, NOISE_TABLE - size))
        return self._noise_table[start : start + size].reshape(shape)

    def frequencies_hz(self, n_t_rpm: float, n_fr_rpm: float) -> NDArray[np.float64]:
        """Frequency of every basis signal at the given shaft speeds."""
        speeds = np.array((0.0, n_t_rpm, n_fr_rpm))[self._kind]
        freqs: NDArray[np.float64] = np.where(
            self._is_tone, self._tone_hz, self._order * speeds / 60.0
        )
        return freqs

    def block(self, n_samples: int, n_t_rpm: float, n_fr_rpm: float) -> NDArray[np.float32]:
        """The next ``n_samples`` of every channel (channels x samples, engineering units)."""
        if self._ramp.shape[0] < n_samples:
            self._ramp = np.arange(n_samples, dtype=np.float64)
        freqs = self.frequencies_hz(n_t_rpm, n_fr_rpm)
        step = (2.0 * math.pi / self.sample_rate_hz) * freqs
        angles = self._theta[:, None] + step[:, None] * self._ramp[:n_samples]
        self._theta = np.mod(self._theta + step * n_samples, 2.0 * math.pi)
        speeds = np.maximum(np.array((0.0, n_t_rpm, n_fr_rpm))[self._kind], 0.0)
        scale = np.where(self._is_tone, 1.0, (speeds / self._ref) ** self._exp)
        amplitude = self._amp * scale
        # a*sin(theta + phi) = a*cos(phi)*sin(theta) + a*sin(phi)*cos(theta)
        weights = np.hstack([amplitude * self._cos_phase, amplitude * self._sin_phase])
        out: NDArray[np.float32] = (weights @ np.vstack([np.sin(angles), np.cos(angles)])).astype(
            np.float32
        )
        if self._has_noise:
            out += self._noise * self._noise_slice(out.shape)
        faulted = self._faulted
        if faulted:
            for row, stack in faulted:
                for fault in stack.block:
                    fault.on_block(out[row])
        np.clip(out, -self._full_scale, self._full_scale, out=out)
        out *= self._per_lsb  # quantise to the converter's step, in place
        np.rint(out, out=out)
        out *= self._lsb32
        if faulted:
            for row, stack in faulted:
                for fault in stack.block_output:
                    fault.on_block_output(out[row])
        self._last_block = out
        self.samples_generated += n_samples * len(self.specs)
        return out

    # -- fault injection --

    def inject(self, name: str, fault_id: str, fault: ChannelFault) -> None:
        """Start ``fault`` on RCP channel ``name`` under ``fault_id`` from the next block
        on (StuckAt, Offset, Saturation, Dropout; ConfigError for the others and for
        unknown names). Call it on the cycle thread while the gateway runs."""
        k = self._index.get(name)
        if k is None:
            raise unknown_channel(name, self._index, "RCP channel")
        last = self._last_block
        value = float(last[k, -1]) if last is not None and last.shape[1] else math.nan
        target = FaultTarget(
            name, self.specs[k].sensor, (value, 0, 0), full_scale=float(self._full_scale[k, 0])
        )
        self._faults.setdefault(k, []).append((fault_id, fault.start(target)))
        self._restack()

    def clear(self, fault_id: str) -> None:
        """End fault ``fault_id`` on every RCP channel it covers (an inactive id: no-op)."""
        for k in list(self._faults):
            self._faults[k] = [(f, fault) for f, fault in self._faults[k] if f != fault_id]
            if not self._faults[k]:
                del self._faults[k]
        self._restack()

    def active_faults(self) -> dict[str, list[str]]:
        """Fault id -> the names of the RCP channels it is active on."""
        return channels_by_fault(self._faults, [spec.name for spec in self.specs])

    def _restack(self) -> None:
        self._faulted = [
            (k, FaultStack([fault for _, fault in faults])) for k, faults in self._faults.items()
        ]
