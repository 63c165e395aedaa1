"""The fault injector: arms a scenario's faults, starts them when their trigger fires,
ends them after their duration or when a step clears them, and keeps their windows.

It only decides *when*; *what* a fault does is its spec's (:mod:`hilgw.scenarios.fault_specs`:
one class per kind, which starts, follows and stops itself on its layer through this
injector's view of the gateway) and its layer's: sensor faults in the channels
(:mod:`hilgw.channels.faults`), bus faults in the endpoints (:mod:`hilgw.endpoints.faults`),
plant faults on the plant's fault switches (:mod:`hilgw.plant.faults`).
Everything runs on the gateway's cycle thread.
"""

from __future__ import annotations

import fnmatch
import random
from dataclasses import dataclass
from typing import TYPE_CHECKING

from hilgw.channels.rcp import RcpSystem
from hilgw.channels.scp import ScpSystem
from hilgw.endpoints.base import Endpoint
from hilgw.errors import ScenarioError
from hilgw.scenarios.conditions import CompiledCondition, Resolver
from hilgw.scenarios.fault_specs import ChannelFaultSpec, FaultSpec
from hilgw.scenarios.plant_switch import PlantFaultSwitch

if TYPE_CHECKING:
    from hilgw.runtime.gateway import Gateway


@dataclass(slots=True)
class FaultWindow:
    """When one fault was active (``end_s`` None: still active at the end of the run)."""

    fault_id: str
    kind: str
    layer: str
    target: str
    start_s: float
    end_s: float | None = None


class ArmedFault:
    """A fault waiting for its trigger, active, or over."""

    def __init__(self, spec: FaultSpec, armed_s: float, resolve: Resolver) -> None:
        self.spec = spec
        self.armed_s = armed_s
        trigger = spec.start
        self.when = CompiledCondition(trigger.when, resolve) if trigger.when else None
        self.rng = random.Random(spec.seed)
        self.state = "armed"
        self.window: FaultWindow | None = None

    def due(self, t_s: float, dt_s: float) -> bool:
        """True when the trigger fires at ``t_s``."""
        trigger = self.spec.start
        if t_s + 1e-9 < self.armed_s + trigger.after_s:
            return False
        if self.when is not None and not self.when.holds(t_s):
            return False
        if trigger.probability_per_s is not None:
            return self.rng.random() < trigger.probability_per_s * dt_s
        return True


class FaultInjector:
    """Every fault of one scenario run on one gateway."""

    def __init__(self, gateway: Gateway, resolve: Resolver) -> None:
        self.gateway = gateway
        self.resolve = resolve
        self.faults: dict[str, ArmedFault] = {}
        self.windows: list[FaultWindow] = []
        acquisition = gateway.acquisition
        self._rcp_names = {spec.name for spec in acquisition.rcp.specs}
        self._channels = [spec.name for spec in acquisition.scp.specs] + sorted(self._rcp_names)
        self._plant = PlantFaultSwitch(gateway.bench)

    # -- what faults act on (:class:`~hilgw.scenarios.fault_specs.FaultSites`) --

    @property
    def plant(self) -> PlantFaultSwitch:
        return self._plant

    def check(self, spec: FaultSpec, field: str) -> None:
        """Raise a ScenarioError naming ``field`` when ``spec`` cannot act on this gateway."""
        spec.check(self, field)

    def channels_of(self, spec: ChannelFaultSpec, field: str = "") -> list[str]:
        """The SCP and RCP channels a sensor fault's names and patterns select."""
        chosen: list[str] = []
        for pattern in spec.channels:
            matches = fnmatch.filter(self._channels, pattern)
            if not matches:
                close = [n for n in self._channels if pattern.split("*")[0][:6] in n][:8]
                hint = f" (similar: {', '.join(close)})" if close else ""
                raise ScenarioError(f"no channel matches '{pattern}'{hint}", field=field)
            chosen += [name for name in matches if name not in chosen]
        return chosen

    def channel_system(self, name: str) -> ScpSystem | RcpSystem:
        """The channel system (SCP or RCP) a channel belongs to."""
        acquisition = self.gateway.acquisition
        return acquisition.rcp if name in self._rcp_names else acquisition.scp

    def clear_channels(self, fault_id: str) -> None:
        self.gateway.acquisition.scp.clear(fault_id)
        self.gateway.acquisition.rcp.clear(fault_id)

    def endpoint(self, kind: str) -> Endpoint | None:
        return next((e for e in self.gateway.endpoints if e.kind == kind), None)

    def endpoint_kinds(self) -> list[str]:
        return [e.kind for e in self.gateway.endpoints]

    # -- during the run --

    def arm(self, spec: FaultSpec, t_s: float) -> None:
        """Arm a fault; it starts when its trigger fires (possibly this very cycle)."""
        self.faults[spec.id] = ArmedFault(spec, t_s, self.resolve)

    def clear(self, fault_id: str, t_s: float) -> None:
        """End a fault now (or disarm it if it has not started)."""
        armed = self.faults.get(fault_id)
        if armed is None:
            return
        if armed.state == "active":
            self._stop(armed, t_s, "cleared")
        armed.state = "over"

    def update(self, t_s: float, dt_s: float) -> None:
        """Start the faults whose trigger fires, end those whose duration is over."""
        for armed in self.faults.values():
            if armed.state == "armed" and armed.due(t_s, dt_s):
                self._start(armed, t_s)
            elif armed.state == "active":
                duration = armed.spec.duration_s
                start_s = armed.window.start_s if armed.window is not None else t_s
                if duration is not None and t_s + 1e-9 >= start_s + duration:
                    self._stop(armed, t_s, f"ended after {duration:g} s")
                    armed.state = "over"
                    continue
                armed.spec.follow(self, t_s)

    def finish(self, t_s: float) -> None:
        """The run is over: end every active fault so the bench is left healthy."""
        for armed in self.faults.values():
            if armed.state == "active":
                self._stop(armed, t_s, "run ended")
                if armed.window is not None:
                    armed.window.end_s = None
            armed.state = "over"

    def _start(self, armed: ArmedFault, t_s: float) -> None:
        spec = armed.spec
        target = spec.apply(self, t_s)
        armed.state = "active"
        armed.window = FaultWindow(spec.id, spec.kind, spec.layer, target, t_s)
        self.windows.append(armed.window)
        self.gateway.active_faults[spec.id] = f"{spec.kind} on {target}"
        self.gateway.emit("fault", f"{spec.id}: {spec.kind} on {target} started", t_s)

    def _stop(self, armed: ArmedFault, t_s: float, why: str) -> None:
        spec = armed.spec
        spec.stop(self)
        if armed.window is not None:
            armed.window.end_s = t_s
        self.gateway.active_faults.pop(spec.id, None)
        self.gateway.emit("fault", f"{spec.id}: {spec.kind} {why}", t_s)
