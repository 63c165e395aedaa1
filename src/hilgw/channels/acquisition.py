"""The bench's lower level for one bench: auxiliary quantities, the SCP and RCP systems.

``update`` is called every runtime cycle with the plant's snapshot; it derives the
auxiliary quantities, samples the SCP channels that are due and generates the dynamic
samples of the RCP block being filled. With ``stagger_s`` (the runtime cycle) a block is
generated one cycle's share at a time (at the shaft speeds of that cycle), so no cycle
carries a whole block; a completed block becomes ``latest_block`` (its first sample at
``latest_block_start_s``, on a sample-accurate grid) and refreshes the RMS values that
SCP channels read as ``<rcp channel>_rms``.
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

#: the gateway's status record, offered to status channels (zero when run without one)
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
    }
)


#: how far RCP generation may fall behind bench time before samples are skipped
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
        self._filling_start_s = 0.0
        self._filling = np.zeros((len(self.rcp.specs), self.block_samples), dtype=np.float32)
        self._filled = 0
        self._samples_made = 0  # per channel, since t = 0
        self.rcp_overflows = 0  # stalls longer than the DAQ buffer: samples skipped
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
        """Generate the samples that fall into this cycle, [t, t + dt), on a sample-accurate
        grid. After a stall at most twice a cycle's share per cycle until the samples catch
        up (a DAQ card buffers them while the host stalls), unless the lag outgrows that
        buffer: then an overflow is counted and the stream skips ahead."""
        rate = self.params.rcp_sample_rate_hz
        due = round((t_s + dt_s) * rate)
        if due - self._samples_made > RCP_BUFFER_S * rate:
            self.rcp_overflows += 1
            self._samples_made = due - self.chunk_samples
            self._filled = 0  # the block being filled is dropped with the skipped samples
        todo = min(due - self._samples_made, 2 * self.chunk_samples)
        n_t_rpm, n_fr_rpm = snapshot["n_t_rpm"], snapshot["n_fr_rpm"]
        while todo > 0:
            todo -= self.next_rcp_chunk(n_t_rpm, n_fr_rpm, todo)

    def next_rcp_chunk(self, n_t_rpm: float, n_fr_rpm: float, samples: int) -> int:
        """Generate up to ``samples`` more of the block being filled (complete it when
        full); returns how many samples per channel it generated."""
        if self._filled == 0:
            self._filling_start_s = self._samples_made / self.params.rcp_sample_rate_hz
        n = min(samples, self.block_samples - self._filled)
        self._filling[:, self._filled : self._filled + n] = self.rcp.block(n, n_t_rpm, n_fr_rpm)
        self._filled += n
        self._samples_made += n
        if self._filled == self.block_samples:
            self.latest_block_start_s = self._filling_start_s
            self._complete(self._filling)
            self._filling = np.empty_like(self._filling)  # readers keep the finished one
            self._filled = 0
        return n

    def _complete(self, block: NDArray[np.float32]) -> None:
        rms = np.sqrt(np.mean(np.square(block, dtype=np.float64), axis=1))
        for spec, value in zip(self.rcp.specs, rms, strict=True):
            self.rms[rms_quantity(spec.name)] = float(value) if math.isfinite(value) else 0.0
        self.latest_block = block
        self.blocks_completed += 1
