"""The SCP system (slowly changing parameters): analog and discrete channels at their own
rates, sampled on absolute deadlines of the bench clock. With ``stagger_s`` (the runtime
cycle) the channels of one rate are spread over the cycles of their period, so the
gateway does an even share of the sampling in every cycle.

Latest readings live in flat lists indexed like the registry's SCP and discrete channels
(which come first in the registry), so endpoints read them without copying.

Sensor and channel faults (:mod:`hilgw.channels.faults`) are injected per channel under a
fault id. A channel with faults is sampled through its chain's ``sample_faulted`` path:
``update`` calls one stored sampler per channel, swapped when faults come and go, so a
channel without faults costs nothing more than before.
"""

from __future__ import annotations

import functools
import math
import random
from collections.abc import Callable, Mapping

from hilgw.channels.chain import AnalogChain, DiscreteChain, Reading, SpeedPickupChain
from hilgw.channels.faults import ChannelFault, FaultStack, channels_by_fault, unknown_channel
from hilgw.channels.process_image import ProcessImage
from hilgw.channels.registry import ChannelRegistry
from hilgw.channels.schema import AnalogChannelParams, DiscreteChannelParams
from hilgw.channels.sensors import SpeedPickupParams

Chain = AnalogChain | SpeedPickupChain | DiscreteChain
Sampler = Callable[[float, float], Reading]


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
        self._index = {spec.name: k for k, spec in enumerate(self.specs)}
        self._rcp_names = frozenset(spec.name for spec in registry.group("rcp"))
        #: what ``update`` calls per channel: ``chain.sample``, or its faulted path
        self._samplers: list[Sampler] = [chain.sample for chain in self.chains]
        #: per faulted channel: its (fault id, started fault) in injection order
        self._faults: dict[int, list[tuple[str, ChannelFault]]] = {}
        #: what endpoints read: the lists below are the image's own (one copy of the data)
        self.image = ProcessImage(tuple(spec.name for spec in self.specs))
        self.values = self.image.values
        self.counts = self.image.counts
        self.status = self.image.status
        self.sample_time_s = self.image.sample_time_s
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
        self.last_sampled: list[int] = self.image.last_sampled

    def update(self, t_s: float, quantities: Mapping[str, float]) -> int:
        """Sample every channel that is due at ``t_s``; returns how many were sampled.

        Deadlines are absolute (k * period). After a stall, a rate group samples once and
        moves its deadline past ``t_s``: no burst of catch-up samples.
        """
        sampled = 0
        self.last_sampled.clear()
        samplers = self._samplers
        for g, (period, members) in enumerate(self._groups):
            due = self._next_due[g]
            if t_s + 1e-9 < due:
                continue
            self.last_sampled.extend(members)
            for k in members:
                reading: Reading = samplers[k](quantities[self.quantity_of[k]], t_s)
                self.values[k], self.counts[k], self.status[k] = reading
                self.sample_time_s[k] = t_s
            sampled += len(members)
            self._next_due[g] = next_slot(t_s, period, self._offsets[g])
        self.samples_taken += sampled
        return sampled

    def reading(self, name: str) -> Reading:
        """(value, counts, status) of one channel by name."""
        k = self._index.get(name)
        if k is None:
            raise KeyError(f"no SCP channel named '{name}'")
        return self.values[k], self.counts[k], self.status[k]

    # -- fault injection --

    def inject(self, name: str, fault_id: str, fault: ChannelFault) -> None:
        """Start ``fault`` on channel ``name`` under ``fault_id`` from the next sample on.

        Faults on one channel stack (each stage in injection order); one id may cover
        several channels (inject it on each). ConfigError for an unknown channel or a
        fault that does not apply to the channel's kind. Call it on the cycle thread
        (``Gateway.call_soon``) while the gateway runs.
        """
        k = self._position(name)
        reading = (self.values[k], self.counts[k], self.status[k])
        started = fault.start(self.chains[k].fault_target(name, reading))
        self._faults.setdefault(k, []).append((fault_id, started))
        self._route(k)

    def clear(self, fault_id: str) -> None:
        """End fault ``fault_id`` on every channel it covers (the others' faults stay).

        An id that is not active is no error (clearing is idempotent, so a scenario may
        clear after a failed or partial injection).
        """
        for k in [k for k, faults in self._faults.items() if any(f == fault_id for f, _ in faults)]:
            self._faults[k] = [(f, fault) for f, fault in self._faults[k] if f != fault_id]
            self._route(k)

    def active_faults(self) -> dict[str, list[str]]:
        """Fault id -> the names of the channels it is active on."""
        return channels_by_fault(self._faults, [spec.name for spec in self.specs])

    def faults_on(self, name: str) -> list[tuple[str, ChannelFault]]:
        """(fault id, fault) active on channel ``name``, in injection order."""
        return list(self._faults.get(self._position(name), ()))

    def _position(self, name: str) -> int:
        k = self._index.get(name)
        if k is None:
            if name in self._rcp_names:
                hint = " (it is an RCP channel: inject it on the RCP system, acquisition.rcp)"
                raise unknown_channel(name, (), "SCP or discrete channel", hint)
            raise unknown_channel(name, self._index, "SCP or discrete channel")
        return k

    def _route(self, k: int) -> None:
        """Point channel ``k``'s sampler at its faulted path, or back at the plain one."""
        chain = self.chains[k]
        faults = self._faults.get(k)
        if not faults:
            self._faults.pop(k, None)
            self._samplers[k] = chain.sample
            return
        stack = FaultStack([fault for _, fault in faults])
        self._samplers[k] = functools.partial(chain.sample_faulted, stack)


def next_slot(t_s: float, period_s: float, offset_s: float) -> float:
    """The first point of the grid offset + k*period strictly after ``t_s``.

    Absolute, so there is no drift; after a stall the next sample is the next grid point,
    not a burst of the missed ones.
    """
    return offset_s + (math.floor((t_s - offset_s) / period_s + 1e-9) + 1) * period_s
