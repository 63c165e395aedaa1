"""Plant faults: switches the plant's equations consult, all "healthy" by default.

Plain dataclasses (:class:`FaultSwitches`) hold them: :class:`PlantFaults` on the plant
(``plant.faults``, the gas turbine) and, declared by a loading device as its ``faults``,
:class:`BrakeFaults` on the hydraulic brake (``device.faults``). A
scenario sets and clears them between cycles; the plant has no clock, so a fault that
grows over time (load-cell drift) is updated by the caller. Healthy switches leave every
equation exactly as printed: the checks are a few attribute reads per solver step. The
physics reading of each fault:

Gas turbine (:class:`PlantFaults`):

* ``fuel_valve_stuck`` - the gas regulator sticks where it is: dA_DI/dt = 0 whatever
  A_DIZ is commanded. The fuel shut-off valve (which the protection trips) still cuts
  the fuel, so a stuck regulator does not defeat a trip.
* ``flame_out`` - combustion is lost: the flame goes out (what the flame scanners read),
  so N_E = 0 at once and the gas generator runs down unfired, by compressor drag and
  friction (tens of seconds). The regulator and the fuel flow still follow their
  commands: unburnt fuel flows until the control system (the bench's start sequence,
  which sees the flame go) or the protection closes it. Clearing the fault
  does not relight: only the igniter does, in the light-off window (a new start).
* ``no_light_off`` - the ignition system fails (igniter plug or exciter): the igniter
  sparks in vain, the fuel does not light. The start sequence waits for light-off and the
  protection's light-off timeout trips.
* ``starter_torque_loss`` - a weak starter (low starter air or hydraulic pressure, a
  slipping clutch): the fraction of its torque lost, 0..1. Below the self-sustaining
  speed the lit engine then cannot accelerate: a hung start.
* ``fuel_metering_excess`` - the fuel metering valve over-delivers (a drifted metering
  characteristic or position feedback): G_FS = (1 + excess)*f1(A_DI). The governor's
  speed loop corrects it in running; the open-loop start schedule does not, so the start
  runs rich and hot (a hot start, the exhaust over its start limit).
* ``fouling_power_loss`` - compressor fouling, as the fraction of available power lost
  at a given gas-generator speed: N_E = (1 - loss) * f3(n_T). 0.05: 5 % less power.
* ``fouling_speed_loss`` - optionally, the fraction of gas-generator speed lost at a given
  fuel flow (a fouled compressor needs more fuel for the same speed):
  n_TS = (1 - loss) * f2(G_F).

Hydraulic brake (:class:`BrakeFaults`):

* ``water_supply_lost`` - the make-up water supply fails (pump trip, closed supply
  valve): the same physics as ``BrakeCommands.water_supply_on = False``, but it
  overrides the command, so a scenario cuts the supply without touching the commands.
  The hydroaccumulator then drains: its air cushion expands (p*V_air = const, the air
  regulator only tops up), the inlet pressure falls past the 250 kPa alarm, then the
  tank's float valve throttles the last water to the supply head, the brake cavitates
  below 150 kPa and the low inlet pressure trip fires (about 27 s and 49 s after the
  loss at nominal); a dry tank feeds the brake nothing above the supply head.
* ``inlet_valve_stuck`` / ``outlet_valve_stuck`` - the valve freezes where it is
  (d(position)/dt = 0), whatever the loading-system controller commands.
* ``cavitation_kpa`` - air ingress or a loss of suction head at the brake's inlet: the
  water cavitates as if the inlet pressure were ``cavitation_kpa`` lower, so the
  cavitation factor (1 at the onset pressure, 0 at the collapse pressure) and with it
  the torque capacity drop. The line pressure the transmitters read is unchanged (the
  gauges look healthy, the torque is not). Severity s in 0..1 maps naturally to
  ``s * (pressure_set_kpa - cavitation_collapse_kpa)``: at s = 1 a brake at its
  regulated pressure has cavitated completely.
* ``air_leak_per_s`` - the hydroaccumulator's air cushion leaks: each second this
  fraction of its air mass escapes, faster than the slow air regulator restores it, so
  the inlet pressure falls (and, below the onset pressure, the brake cavitates).
* ``load_cell_offset_kn`` - the torque-arm load cell drifts: its force reading is offset
  by this many kN (the caller ramps it over time). The true torque and the plant's
  dynamics are unaffected; the measured torque M = F*L and power N = M*w, which is what a
  bench measures and what the ``torque_knm`` and ``n_g_kw`` quantities are, follow it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import ClassVar

from hilgw.errors import ConfigError


@dataclass(slots=True)
class FaultSwitches:
    """Base of a component's fault switches: named fields, healthy at their defaults.

    A component (the gas turbine, a loading device) declares its switches as a subclass,
    so the plant and a scenario's plant faults find a switch by name on whichever
    component has it, without knowing the component's class. The ClassVars say which
    numeric switches are range-checked by :meth:`set`.
    """

    #: switches that are fractions in [0, 1)
    fractions: ClassVar[tuple[str, ...]] = ()
    #: switches in the closed interval [0, 1]
    unit_interval: ClassVar[tuple[str, ...]] = ()
    #: switches that must not be negative
    non_negative: ClassVar[tuple[str, ...]] = ()

    @property
    def healthy(self) -> bool:
        return self == type(self)()

    @property
    def names(self) -> tuple[str, ...]:
        """The switches' names."""
        return tuple(f.name for f in fields(self))

    def clear(self) -> None:
        """Back to healthy."""
        for f in fields(self):
            setattr(self, f.name, f.default)

    def set(self, name: str, value: bool | float) -> None:
        """Set one switch by name after checking its type and range; errors name the
        switch."""
        if name in self.unit_interval and not 0.0 <= float(value) <= 1.0:
            raise ConfigError(f"{float(value)} is outside [0, 1]", field=name)
        kinds = {f.name: f.default for f in fields(self)}
        if name not in kinds:
            raise ConfigError(
                f"no fault '{name}' (known: {', '.join(kinds)})", field=type(self).__name__
            )
        if isinstance(kinds[name], bool):
            setattr(self, name, bool(value))
            return
        number = float(value)
        if not math.isfinite(number):
            raise ConfigError(f"{number} is not a finite number", field=name)
        if name in self.fractions and not 0.0 <= number < 1.0:
            raise ConfigError(f"{number} is outside [0, 1)", field=name)
        if name in self.non_negative and number < 0.0:
            raise ConfigError(f"{number} is negative", field=name)
        setattr(self, name, number)


@dataclass(slots=True)
class PlantFaults(FaultSwitches):
    """Fault switches of the gas turbine (healthy by default)."""

    fractions: ClassVar[tuple[str, ...]] = ("fouling_power_loss", "fouling_speed_loss")
    unit_interval: ClassVar[tuple[str, ...]] = ("starter_torque_loss",)
    non_negative: ClassVar[tuple[str, ...]] = ("fuel_metering_excess",)

    fuel_valve_stuck: bool = False
    flame_out: bool = False
    fouling_power_loss: float = 0.0
    fouling_speed_loss: float = 0.0
    no_light_off: bool = False
    starter_torque_loss: float = 0.0
    fuel_metering_excess: float = 0.0


@dataclass(slots=True)
class BrakeFaults(FaultSwitches):
    """Fault switches of the hydraulic brake (healthy by default)."""

    non_negative: ClassVar[tuple[str, ...]] = ("cavitation_kpa", "air_leak_per_s")

    water_supply_lost: bool = False
    inlet_valve_stuck: bool = False
    outlet_valve_stuck: bool = False
    cavitation_kpa: float = 0.0
    air_leak_per_s: float = 0.0
    load_cell_offset_kn: float = 0.0
