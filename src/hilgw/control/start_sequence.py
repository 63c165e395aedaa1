"""The bench control system's start and stop sequence of the gas generator.

A gas turbine does not start by opening its fuel valve: the control system cranks it with
the starter, purges the gas path, lights it, helps it accelerate to where it sustains
itself and hands the fuel to the governor at idle. The steps (the usual sequence of
aero-derivative and industrial gas turbines; Walsh & Fletcher, Gas Turbine Performance,
2nd ed., on starting; the purge is the ventilation of the gas path and exhaust before
ignition that gas-turbine safety standards such as ISO 21789 require, here a plausible
20 s for a bench exhaust):

``off``         fuel gate closed (A_DIZ = 0), starter and igniter off.
``crank``       the starter engages (below ``starter_engage_rpm``) and turns the spool up
                to the purge speed.
``purge``       held at purge speed for ``purge_s``, no fuel.
``ignition``    igniter on, the light-off fuel (``light_off_angle_deg``); light-off is
                detected by the flame scanners, not by the fuel flow: on a gateway their
                channels (:attr:`StartSequence.flame_scanner`, one scanner seeing flame
                is light-off), without channels the plant's flame intensity above
                ``flame_detect``. No light-off: the sequence waits, the protection's
                light-off timeout trips.
``accelerate``  the acceleration schedule: fuel ``accel_fuel_ratio`` times the steady
                fuel at the current speed (the governor's copy of f1 and f2), so the
                engine accelerates without a rich spike; the starter assists until
                ``starter_cutout_rpm`` (past the self-sustaining speed), the igniter stays
                on ``igniter_hold_s`` after light-off. A weak starter leaves the engine
                hanging below self-sustaining speed: the protection's hung-start trip.
``running``     at ``handover_rpm``, just below idle, the governor takes the fuel,
                bumplessly (preset at the current speed and angle), and its own ramp and
                speed loop catch the acceleration (the open-loop schedule would overshoot
                idle); a governor that was off holds ``idle_rpm`` (n_T mode).
                A flame lost while running (a trip, a flame-out, the governor off: every
                scanner dark) ends the run: ``rundown``.
``rundown``     fuel gate closed, starter off, until the gas generator stands still
                (``standstill_rpm``); then ``off``. A relight needs a new start.

The protection inhibits starts while it is tripped and aborts a running sequence when it
trips. Speeds are corrected (ISO) gas-generator speeds unless named otherwise, so the
sequence runs the same on a hot or a cold day.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from typing import Literal

from pydantic import Field, model_validator

from hilgw.control.governor import Governor
from hilgw.plant.plant import GG, Plant
from hilgw.schema import PositiveFloat, StrictModel

SequenceState = Literal["off", "crank", "purge", "ignition", "accelerate", "running", "rundown"]
SEQUENCE_STATES: tuple[SequenceState, ...] = (
    "off",
    "crank",
    "purge",
    "ignition",
    "accelerate",
    "running",
    "rundown",
)
EVENTS_KEPT = 100


class StartSequenceParams(StrictModel):
    """The start sequence's speeds, times and fuel schedule."""

    starter_engage_rpm: PositiveFloat = Field(
        2500.0, description="the starter engages only below this (corrected) speed"
    )
    purge_speed_rpm: PositiveFloat = Field(2000.0, description="purge at or above this speed")
    purge_s: PositiveFloat = Field(20.0, description="purge time before ignition")
    light_off_angle_deg: PositiveFloat = Field(
        7.0, description="A_DIZ at ignition: the light-off fuel (~0.046 kg/s)"
    )
    flame_detect: PositiveFloat = Field(
        0.2, description="flame-scanner reading (0..1) that counts as light-off"
    )
    igniter_hold_s: PositiveFloat = Field(3.0, description="igniter on after light-off")
    accel_fuel_ratio: PositiveFloat = Field(
        1.3, description="acceleration schedule: fuel per steady fuel at the current speed"
    )
    max_start_angle_deg: PositiveFloat = Field(20.0, description="A_DIZ ceiling of the start")
    starter_cutout_rpm: PositiveFloat = Field(
        4700.0, description="starter disengages (past the self-sustaining speed)"
    )
    handover_rpm: PositiveFloat = Field(5700.0, description="the governor takes over here")
    idle_rpm: PositiveFloat = Field(6000.0, description="idle, held by a governor left off")
    standstill_rpm: PositiveFloat = Field(
        50.0, description="physical n_T below which a run-down has ended"
    )

    @model_validator(mode="after")
    def _check_order(self) -> StartSequenceParams:
        if not self.purge_speed_rpm < self.starter_engage_rpm:
            raise ValueError("purge_speed_rpm must be below starter_engage_rpm")
        if not self.starter_engage_rpm < self.starter_cutout_rpm < self.handover_rpm:
            raise ValueError("need starter_engage_rpm < starter_cutout_rpm < handover_rpm")
        if self.handover_rpm > self.idle_rpm:
            raise ValueError("handover_rpm must not be above idle_rpm")
        return self


class StartSequence:
    """Owns the fuel (A_DIZ) and the starter and igniter of one plant except while the
    engine is ``running``; :meth:`update` returns the A_DIZ command while it owns it."""

    def __init__(self, params: StartSequenceParams, plant: Plant, governor: Governor) -> None:
        self.params = params
        self.plant = plant
        self.governor = governor
        self.state: SequenceState = "off"
        self.since_s = 0.0  # bench time the current state began
        self.light_off_at_s: float | None = None
        self.started_at_s: float | None = None
        #: while True (the protection is tripped) a start is refused
        self.inhibited = False
        #: (bench time, text) of the newest sequence events, each also given to ``emit``
        self.events: deque[tuple[float, str]] = deque(maxlen=EVENTS_KEPT)
        self.emit: Callable[[str, float], None] | None = None
        #: the flame scanners as the control system reads them, set by the protection
        #: from the flame-detector channels (a burner control sees the flame through its
        #: scanners, never the combustion itself): 1.0 while one sees flame, 0.0 while
        #: all are dark, NaN without a reading (none yet, no lower level): the plant's
        #: own flame then
        self.flame_scanner: Callable[[], float] | None = None
        self._elapsed_s = 0.0

    @property
    def owns_fuel(self) -> bool:
        """The sequence, not the governor, commands A_DIZ (every state but running)."""
        return self.state != "running"

    # -- requests --

    def start(self, t_s: float) -> bool:
        """A start request (the ``start`` command, a program's start step)."""
        if self.inhibited:
            self._event(t_s, "start refused: the protection is tripped (reset it first)")
            return False
        if self.state not in ("off", "rundown"):
            self._event(t_s, f"start ignored: the sequence is in '{self.state}'")
            return False
        self.started_at_s = t_s
        self.light_off_at_s = None
        self._enter("crank", t_s, "start: cranking")
        return True

    def stop(self, t_s: float, why: str = "normal stop") -> None:
        """Fuel off, starter and igniter off: the engine runs down."""
        if self.governor.mode != "off":
            self.governor.set_mode("off", 0.0)
        if self.state in ("off", "rundown"):
            return
        self._enter("rundown", t_s, f"{why}: fuel off, running down")

    def abort(self, t_s: float, why: str) -> None:
        """The protection tripped: any start or run ends (fuel, starter, igniter off)."""
        if self.state in ("off", "rundown"):
            self._actuators(starter=False, igniter=False)
            return
        self._enter("rundown", t_s, f"{why}: sequence aborted, running down")

    def set_running(self) -> None:
        """The static mode initialised a running engine (no event)."""
        self.state = "running"
        self._actuators(starter=False, igniter=False)

    # -- every solver step --

    def watch(self, t_s: float) -> None:
        """While running: a lost flame ends the run (the governor cannot relight it)."""
        if not self._flame_on():
            self._enter("rundown", t_s, "flame lost while running: running down")

    def update(self, dt_s: float, t_s: float) -> float:
        """One step of the sequence; returns the A_DIZ command (deg)."""
        p = self.params
        plant = self.plant
        gg = plant.gas_generator
        x = plant.state
        n_t = x[GG + 2]
        n_c = n_t / gg.speed_factor
        state = self.state
        self._elapsed_s = t_s - self.since_s
        if state == "off":
            return 0.0
        if state == "rundown":
            if n_t < p.standstill_rpm:
                self._enter("off", t_s, "gas generator at standstill")
            return 0.0
        if state == "crank":
            gg.starter_on = n_c < p.starter_engage_rpm
            if gg.starter_on and n_c >= p.purge_speed_rpm:
                self._enter("purge", t_s, f"purge at {n_t:.0f} rpm")
            return 0.0
        if state == "purge":
            gg.starter_on = True
            if n_c < p.purge_speed_rpm:
                self.since_s = t_s  # the purge needs its speed for its whole time
            elif self._elapsed_s >= p.purge_s:
                gg.igniter_on = True
                self._enter("ignition", t_s, "ignition: igniter on, light-off fuel")
            return 0.0
        if state == "ignition":
            seen = self._scanners()
            if seen > 0.5 if seen == seen else gg.flame_intensity(x[GG + 1], n_t) >= p.flame_detect:
                self.light_off_at_s = t_s
                self._enter("accelerate", t_s, f"light-off detected at {n_t:.0f} rpm")
            return p.light_off_angle_deg
        # accelerate
        if (
            gg.igniter_on
            and self.light_off_at_s is not None
            and t_s - self.light_off_at_s >= p.igniter_hold_s
        ):
            gg.igniter_on = False
        if gg.starter_on and n_c >= p.starter_cutout_rpm:
            gg.starter_on = False
            self._event(t_s, f"starter cut out at {n_t:.0f} rpm")
        if not self._flame_on():
            self._enter("rundown", t_s, "flame lost during the start: running down")
            return 0.0
        engine = self.governor.engine
        fuel = p.accel_fuel_ratio * engine.steady_fuel_kg_s(n_t)
        angle = engine.f1.inverse(min(fuel, engine.f1(p.max_start_angle_deg)))
        angle = max(angle, p.light_off_angle_deg)
        if n_c >= p.handover_rpm:
            self._hand_over(n_t, angle, t_s)
        return angle

    # -- pieces --

    def _scanners(self) -> float:
        scanner = self.flame_scanner
        return scanner() if scanner is not None else math.nan

    def _flame_on(self) -> bool:
        """The flame as the scanners see it (the plant's without a scanner reading)."""
        seen = self._scanners()
        return seen > 0.5 if seen == seen else self.plant.gas_generator.flame_on

    def _hand_over(self, n_t_rpm: float, angle_deg: float, t_s: float) -> None:
        governor = self.governor
        if governor.mode == "off":
            governor.set_mode("n_t", self.params.idle_rpm * self.governor.engine.speed_factor)
        if governor.mode in ("n_t", "power"):
            governor.preset(n_t_rpm, angle_deg)
        self._actuators(starter=False, igniter=False)
        started = self.started_at_s if self.started_at_s is not None else t_s
        self._enter(
            "running",
            t_s,
            f"governor ({governor.mode}) takes over at {n_t_rpm:.0f} rpm, "
            f"{t_s - started:.1f} s after the start",
        )

    def _enter(self, state: SequenceState, t_s: float, text: str) -> None:
        self.state = state
        self.since_s = t_s
        if state in ("off", "rundown"):
            self._actuators(starter=False, igniter=False)
        self._event(t_s, text)

    def _actuators(self, *, starter: bool, igniter: bool) -> None:
        gg = self.plant.gas_generator
        gg.starter_on = starter
        gg.igniter_on = igniter

    def _event(self, t_s: float, text: str) -> None:
        self.events.append((t_s, text))
        if self.emit is not None:
            self.emit(text, t_s)
