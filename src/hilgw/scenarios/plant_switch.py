"""A scenario's plant faults, switched on the plant's fault switches (:mod:`hilgw.plant.faults`).

A plant fault kind (:class:`~hilgw.scenarios.fault_specs.PlantFaultSpec`) names one
switch; this finds it by name on the loading device's own switches (``device.faults``,
declared by the device: the hydraulic brake's water supply, valves, cavitation and load
cell) or on the gas turbine's (``plant.faults``), so neither side names a device class.
A fault whose switch this bench's device lacks is refused before the run. Severities map
to a switch's value through the device (:meth:`~hilgw.plant.loads.base.LoadingDevice.fault_level`:
the brake turns a cavitation share into kPa); a load-cell drift is a ramp that the fault
advances every cycle, because the plant has no clock.
"""

from __future__ import annotations

from dataclasses import fields
from typing import TYPE_CHECKING

from hilgw.plant.faults import FaultSwitches
from hilgw.runtime.bench import Bench

if TYPE_CHECKING:
    from hilgw.scenarios.fault_specs import PlantFaultSpec


class PlantFaultSwitch:
    """Turns a scenario's plant faults on and off on one bench."""

    def __init__(self, bench: Bench) -> None:
        self.bench = bench
        self._start_s: dict[str, float] = {}

    def switches(self, switch: str) -> FaultSwitches | None:
        """The switch set that has ``switch`` (the device's first), or None."""
        plant = self.bench.plant
        device_faults = plant.device_faults
        if device_faults is not None and switch in device_faults.names:
            return device_faults
        return plant.faults if switch in plant.faults.names else None

    def problem(self, spec: PlantFaultSpec) -> str | None:
        """Why ``spec`` cannot act on this bench (None: it can)."""
        switch = spec.switch_name()
        if self.switches(switch) is not None:
            return None
        device = self.bench.plant.device
        if device is None:
            return f"a '{spec.kind}' fault needs a loading device with a {switch} switch"
        own = ", ".join(device.faults.names) if device.faults is not None else "none"
        return (
            f"a '{spec.kind}' fault needs a loading device with a {switch} switch "
            f"(this bench has {type(device).__name__}, whose fault switches are: {own})"
        )

    def device_problem(self, switch: str, graded: bool) -> str | None:
        """Why the loading device's ``switch`` cannot be set as a ``graded`` (a severity)
        or an on/off fault (None: it can)."""
        device = self.bench.plant.device
        faults = device.faults if device is not None else None
        if device is None or faults is None or switch not in faults.names:
            own = ", ".join(faults.names) if faults is not None else "none"
            what = type(device).__name__ if device is not None else "no loading device"
            return f"this bench has {what}, whose fault switches are: {own}; not {switch!r}"
        on_off = isinstance(getattr(faults, switch), bool)
        if graded == on_off:
            need = "no severity (it is on or off)" if on_off else "a severity (it is graded)"
            return f"the switch {switch!r} takes {need}"
        return None

    def level(self, switch: str, severity: float) -> float:
        """The value of ``switch`` for ``severity`` (the device's mapping, if it has it)."""
        device = self.bench.plant.device
        if device is not None and device.faults is not None and switch in device.faults.names:
            return device.fault_level(switch, severity)
        return severity

    def turn_on(self, spec: PlantFaultSpec, t_s: float) -> None:
        """Start ``spec``: its switch to the fault's value (checked)."""
        name = spec.switch_name()
        self._owner(name).set(name, spec.level(self))
        self.note_start(spec, t_s)

    def note_start(self, spec: PlantFaultSpec, t_s: float) -> None:
        """Remember when ``spec`` started (a ramp grows from then)."""
        self._start_s[spec.id] = t_s

    def started_s(self, spec: PlantFaultSpec, default_s: float) -> float:
        """When ``spec`` started (``default_s`` if it has not)."""
        return self._start_s.get(spec.id, default_s)

    def hold(self, switch: str, value: float) -> None:
        """Set a numeric switch every cycle (a ramp), unchecked: the fault computed it."""
        setattr(self._owner(switch), switch, value)

    def turn_off(self, spec: PlantFaultSpec) -> None:
        """End ``spec``: its switch back to healthy."""
        self._start_s.pop(spec.id, None)
        owner = self._owner(spec.switch_name())
        default = next(f.default for f in fields(owner) if f.name == spec.switch_name())
        setattr(owner, spec.switch_name(), default)

    def _owner(self, switch: str) -> FaultSwitches:
        owner = self.switches(switch)
        if owner is None:  # checked before the run
            raise ValueError(f"this bench has no fault switch {switch}")
        return owner
