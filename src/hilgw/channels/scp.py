"""The SCP system (slowly changing parameters): analog and discrete channels at their own
rates, sampled on absolute deadlines of the bench clock.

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

    def __init__(self, registry: ChannelRegistry, seed: int) -> None:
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
        groups: dict[float, list[int]] = {}
        for k, chain in enumerate(self.chains):
            groups.setdefault(chain.period_s, []).append(k)
        self._groups = sorted(groups.items())
        self._next_due = [0.0] * len(self._groups)
        self.samples_taken = 0

    def update(self, t_s: float, quantities: Mapping[str, float]) -> int:
        """Sample every channel that is due at ``t_s``; returns how many were sampled.

        Deadlines are absolute (k * period). After a stall, a rate group samples once and
        moves its deadline past ``t_s``: no burst of catch-up samples.
        """
        sampled = 0
        for g, (period, members) in enumerate(self._groups):
            due = self._next_due[g]
            if t_s + 1e-9 < due:
                continue
            for k in members:
                reading: Reading = self.chains[k].sample(quantities[self.quantity_of[k]], t_s)
                self.values[k], self.counts[k], self.status[k] = reading
                self.sample_time_s[k] = t_s
            sampled += len(members)
            due += period
            if due <= t_s:
                due = (math.floor(t_s / period) + 1) * period
            self._next_due[g] = due
        self.samples_taken += sampled
        return sampled

    def reading(self, name: str) -> Reading:
        """(value, counts, status) of one channel by name."""
        for k, spec in enumerate(self.specs):
            if spec.name == name:
                return self.values[k], self.counts[k], self.status[k]
        raise KeyError(f"no SCP channel named '{name}'")
