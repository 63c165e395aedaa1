"""The bench's lower level for one bench: auxiliary quantities, the SCP and RCP systems.

``update`` is called every runtime cycle with the plant's snapshot; it derives the
auxiliary quantities, samples the SCP channels that are due and generates the dynamic
samples of the RCP block being filled. With ``stagger_s`` (the runtime cycle) a block is
generated one cycle's share at a time (at the shaft speeds of that cycle), so no cycle
carries a whole block; a completed block becomes ``latest_block`` (its first sample at
``latest_block_start_s``, on a sample-accurate grid) and refreshes the RMS values that
SCP channels read as ``<rcp channel>_rms``.

RCP behaves like a DAQ card's buffer under a slow host: after a stall the stream catches
up at most one extra cycle's share per cycle; while it is behind, ``rcp_lag_s`` says by
how much. A lag beyond ``RCP_BUFFER_S`` is an overrun: the oldest unproduced samples are
discarded (with the block being filled), the stream resumes one cycle's share before
bench time, and ``rcp_overflows`` / ``rcp_samples_skipped`` count it. Every completed
block carries the index of its first sample (``latest_block_first_sample``), so a reader
sees a gap as a jump in that index: a recorder marks it, never closes it up.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from hilgw.channels.rcp import RcpSystem
from hilgw.channels.registry import ChannelRegistry
from hilgw.channels.schema import AcquisitionParams
from hilgw.channels.scp import ScpSystem
from hilgw.plant.auxiliary import AuxiliaryQuantities

#: the gateway's status record, offered to status channels (zero when run without one);
#: the enumerated ones' codes are :mod:`hilgw.channels.value_tables`'
GATEWAY_QUANTITIES = frozenset(
    {
        "gateway_cycle",
        "gateway_time_mode",
        "gateway_overruns",
        "gateway_rejected_commands",
        "gateway_watchdog_fired",
        "gateway_protection_tripped",
        "gateway_controller_seen",
        "gateway_active_faults",
        "gateway_bench_state",
        "gateway_sequence_state",
        "gateway_trip_cause",
    }
)


#: how far RCP generation may fall behind bench time before samples are skipped (the DAQ
#: card's buffer: a quarter of a second, whatever the sample rate)
RCP_BUFFER_S = 0.25


def rms_quantity(rcp_channel: str) -> str:
    """The quantity name under which an RCP channel's block RMS is offered to SCP."""
    return f"{rcp_channel}_rms"


class Acquisition:
    """Auxiliary quantities, SCP and RCP of one bench, driven by the runtime."""

    def __init__(
        self,
        params: AcquisitionParams,
        registry: ChannelRegistry,
        plant_quantities: set[str],
        stagger_s: float = 0.0,
    ) -> None:
        self.params = params
        self.registry = registry
        rcp_names = {rms_quantity(spec.name) for spec in registry.group("rcp")}
        self.auxiliary = AuxiliaryQuantities(params.quantities, plant_quantities | rcp_names)
        self.scp = ScpSystem(registry, params.seed, stagger_s)
        self.rcp = RcpSystem(registry, params.rcp_sample_rate_hz, params.seed + 1)
        self.block_samples = max(1, round(params.rcp_block_s * params.rcp_sample_rate_hz))
        # a cycle's share of samples (the whole block when there is no runtime cycle)
        rate = params.rcp_sample_rate_hz
        self.chunk_samples = math.ceil(rate * stagger_s - 1e-9) if stagger_s else self.block_samples
        self.rms = {name: 0.0 for name in rcp_names}
        self.latest_block: NDArray[np.float32] | None = None
        self.blocks_completed = 0
        self.latest_block_start_s = 0.0  # bench time of the latest block's first sample
        #: sample index (per channel, since t = 0) of the latest block's first sample
        self.latest_block_first_sample = 0
        self._stagger_s = stagger_s
        self._filling_first = 0  # sample index of the first sample of the block being filled
        self._filling = np.zeros((len(self.rcp.specs), self.block_samples), dtype=np.float32)
        self._filled = 0
        self._samples_made = 0  # per channel, since t = 0
        #: bench seconds the RCP stream was behind after the latest cycle (0: caught up)
        self.rcp_lag_s = 0.0
        self.rcp_lag_max_s = 0.0
        #: lags beyond RCP_BUFFER_S: each one skipped ahead (a DAQ buffer overrun)
        self.rcp_overflows = 0
        #: samples per channel that no completed block holds because of a skip-ahead
        self.rcp_samples_skipped = 0
        self.quantities: dict[str, float] = {}

    def update(self, t_s: float, dt_s: float, snapshot: dict[str, float]) -> None:
        """Advance the lower level to ``t_s`` from the plant's ``snapshot``."""
        if self.rcp.specs:
            self._advance_rcp(t_s, dt_s, snapshot)
        values = dict.fromkeys(GATEWAY_QUANTITIES, 0.0)
        values.update(snapshot)
        values.update(self.rms)
        self.auxiliary.update(values, dt_s)
        self.quantities = values
        self.scp.update(t_s, values)

    def _advance_rcp(self, t_s: float, dt_s: float, snapshot: dict[str, float]) -> None:
        """Generate the samples that fall into this cycle, up to ``t_s`` plus one cycle,
        on a sample-accurate grid. After a stall at most twice a cycle's share per cycle
        until the samples catch up (a DAQ card buffers them while the host stalls), unless
        the lag outgrows that buffer: then the stream skips ahead (:meth:`_skip_ahead`).

        The target is one *runtime* cycle past ``t_s`` even when a stalled cycle advances
        bench time by several (``dt_s``): the skipped periods lie before ``t_s``, and RCP
        must not run ahead of the plant by the length of the stall."""
        rate = self.params.rcp_sample_rate_hz
        ahead_s = min(dt_s, self._stagger_s) if self._stagger_s else dt_s
        due = round((t_s + ahead_s) * rate)
        if due - self._samples_made > RCP_BUFFER_S * rate:
            self._skip_ahead(due - self.chunk_samples)
        todo = min(due - self._samples_made, 2 * self.chunk_samples)
        n_t_rpm, n_fr_rpm = snapshot["n_t_rpm"], snapshot["n_fr_rpm"]
        while todo > 0:
            todo -= self.next_rcp_chunk(n_t_rpm, n_fr_rpm, todo)
        lag_s = max(0, due - self._samples_made) / rate
        self.rcp_lag_s = lag_s
        if lag_s > self.rcp_lag_max_s:
            self.rcp_lag_max_s = lag_s

    def _skip_ahead(self, resume: int) -> None:
        """A DAQ buffer overrun: discard the samples before sample ``resume`` that are
        not in a completed block yet (the oldest unproduced ones and the block being
        filled), count them, and go on from ``resume``; the next block starts there, so
        its first-sample index jumps by exactly the samples skipped."""
        first_missing = self._filling_first if self._filled else self._samples_made
        self.rcp_overflows += 1
        self.rcp_samples_skipped += resume - first_missing
        self._samples_made = resume
        self._filled = 0

    def next_rcp_chunk(self, n_t_rpm: float, n_fr_rpm: float, samples: int) -> int:
        """Generate up to ``samples`` more of the block being filled (complete it when
        full); returns how many samples per channel it generated."""
        if self._filled == 0:
            self._filling_first = self._samples_made
        n = min(samples, self.block_samples - self._filled)
        self._filling[:, self._filled : self._filled + n] = self.rcp.block(n, n_t_rpm, n_fr_rpm)
        self._filled += n
        self._samples_made += n
        if self._filled == self.block_samples:
            self.latest_block_first_sample = self._filling_first
            self.latest_block_start_s = self._filling_first / self.params.rcp_sample_rate_hz
            self._complete(self._filling)
            self._filling = np.empty_like(self._filling)  # readers keep the finished one
            self._filled = 0
        return n

    def stats(self) -> dict[str, int]:
        """The RCP stream's health, for status JSON and the recorder's counters: the lag
        now and at most (ms), overruns and samples per channel skipped."""
        return {
            "rcp_blocks_completed": self.blocks_completed,
            "rcp_lag_ms": round(self.rcp_lag_s * 1e3),
            "rcp_lag_max_ms": round(self.rcp_lag_max_s * 1e3),
            "rcp_overflows": self.rcp_overflows,
            "rcp_samples_skipped": self.rcp_samples_skipped,
        }

    def _complete(self, block: NDArray[np.float32]) -> None:
        rms = np.sqrt(np.mean(np.square(block, dtype=np.float64), axis=1))
        for spec, value in zip(self.rcp.specs, rms, strict=True):
            self.rms[rms_quantity(spec.name)] = float(value) if math.isfinite(value) else 0.0
        self.latest_block = block
        self.blocks_completed += 1
