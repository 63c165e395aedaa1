"""The SCP system (slowly changing parameters): analog and discrete channels at their own
rates, sampled on absolute deadlines of the bench clock. With ``stagger_s`` (the runtime
cycle) the channels of one rate are spread over the cycles of their period, so the
gateway does an even share of the sampling in every cycle.

Latest readings live in flat lists indexed like the registry's SCP and discrete channels
(which come first in the registry), so endpoints read them without copying.
"""

from __future__ import annotations

import math
import random
from collections.abc import Mapping

from hilgw.channels.chain import AnalogChain, DiscreteChain, Reading, SpeedPickupChain
from hilgw.channels.registry import ChannelRegistry
from hilgw.channels.schema import AnalogChannelParams, DiscreteChannelParams
from hilgw.channels.sensors import SpeedPickupParams
from hilgw.channels.status import STATUS_STALE

Chain = AnalogChain | SpeedPickupChain | DiscreteChain


class ScpSystem:
    """Every SCP analog and discrete channel, with its latest reading."""

    def __init__(self, registry: ChannelRegistry, seed: int, stagger_s: float = 0.0) -> None:
        self.specs = registry.group("scp", "discrete")
        rng = random.Random(seed)
        self.chains: list[Chain] = []
        for spec in self.specs:
            params = spec.params
            if isinstance(params, DiscreteChannelParams):
                self.chains.append(DiscreteChain(params))
                continue
            if not isinstance(params, AnalogChannelParams):  # pragma: no cover
                raise TypeError(spec.name)
            offset = params.spread[spec.instance] if params.spread else 0.0
            if isinstance(params.sensor, SpeedPickupParams):
                self.chains.append(SpeedPickupChain(params, params.sensor.teeth, offset))
            else:
                self.chains.append(AnalogChain(params, offset, rng))
        n = len(self.specs)
        self.values = [math.nan] * n
        self.counts = [0] * n
        self.status = [STATUS_STALE] * n
        self.sample_time_s = [math.nan] * n
        self.quantity_of = [spec.quantity or "" for spec in self.specs]
        groups: dict[tuple[float, float], list[int]] = {}
        rank: dict[float, int] = {}
        for k, chain in enumerate(self.chains):
            period = chain.period_s
            slots = max(1, round(period / stagger_s)) if stagger_s > 0.0 else 1
            offset = (rank.get(period, 0) % slots) * stagger_s  # spread a rate over cycles
            rank[period] = rank.get(period, 0) + 1
            groups.setdefault((period, offset), []).append(k)
        self._groups = [(period, members) for (period, _), members in sorted(groups.items())]
        self._offsets = [offset for (_, offset) in sorted(groups)]
        self._next_due = [0.0] * len(self._groups)  # everything is sampled at t = 0 first
        self.samples_taken = 0
        #: indices of the channels sampled by the latest update (what is new to publish)
        self.last_sampled: list[int] = []

    def update(self, t_s: float, quantities: Mapping[str, float]) -> int:
        """Sample every channel that is due at ``t_s``; returns how many were sampled.

        Deadlines are absolute (k * period). After a stall, a rate group samples once and
        moves its deadline past ``t_s``: no burst of catch-up samples.
        """
        sampled = 0
        self.last_sampled.clear()
        for g, (period, members) in enumerate(self._groups):
            due = self._next_due[g]
            if t_s + 1e-9 < due:
                continue
            self.last_sampled.extend(members)
            for k in members:
                reading: Reading = self.chains[k].sample(quantities[self.quantity_of[k]], t_s)
                self.values[k], self.counts[k], self.status[k] = reading
                self.sample_time_s[k] = t_s
            sampled += len(members)
            self._next_due[g] = next_slot(t_s, period, self._offsets[g])
        self.samples_taken += sampled
        return sampled

    def reading(self, name: str) -> Reading:
        """(value, counts, status) of one channel by name."""
        for k, spec in enumerate(self.specs):
            if spec.name == name:
                return self.values[k], self.counts[k], self.status[k]
        raise KeyError(f"no SCP channel named '{name}'")


def next_slot(t_s: float, period_s: float, offset_s: float) -> float:
    """The first point of the grid offset + k*period strictly after ``t_s``.

    Absolute, so there is no drift; after a stall the next sample is the next grid point,
    not a burst of the missed ones.
    """
    return offset_s + (math.floor((t_s - offset_s) / period_s + 1e-9) + 1) * period_s
