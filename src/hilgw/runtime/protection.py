"""The bench's protection system: trips on measured channels, latches, shuts down safely.

Like a real protection system it reads its own sensors (the SCP readings the channels
deliver, after their sensors, lags, noise and faults), never the true plant state. Each
trip of the profile's ``protection`` section is a k-out-of-n vote: it fires when at least
``vote`` of its ``channels`` read beyond its threshold (``above`` or ``below``)
continuously for ``delay_s``, while it is armed (``armed_when``: only while another channel
reads above a value, e.g. the low-inlet-pressure trip only while the free turbine runs, so
a bench at standstill with an unfilled brake does not trip). A channel without a sample
yet (NaN) never votes.

A channel whose status bits say NE43 fault (:data:`~hilgw.channels.status.STATUS_FAULT_LOW`
or ``_HIGH``: an open or shorted loop, a burnt-out thermocouple) does not vote by its
value, which then reads beyond the range by accident of the failure: the trip's (or the
protection's) ``faulted_channels`` says whether it votes toward the trip (``trip``, the
fail-safe default: a 2oo3 degrades to 1oo2) or leaves the vote (``exclude``: k out of the
healthy channels, a 2oo3 degrades to 2oo2; none healthy fires the trip). A channel
entering or leaving fault is an event naming the trip's vote from then on. The arming
channel reads its value whatever its status. A trip with ``while_tripped: false`` is not
evaluated while the protection is tripped (the flame failure: the shut-off valve puts the
flame out before the regulator has closed, a condition of the shutdown, not a cause).

Trip sequence: the first trip latches the protection (its name is the first-out
``cause``; later trips are logged too) and emits a ``protection`` event. While tripped,
:meth:`Protection.enforce` overrides whatever the external controller or the test program
commands, every cycle before the plant steps: the fuel shut-off valve closes (cutting the
fuel at once, without the gas regulator's lag, so a stuck regulator cannot defeat it), the
governor is off, and the loading-system controller holds speed 0 with a steep ramp, so the
brake keeps loading until the rotor stands still (the watchdog's trip reaction, with its
own ramp). When every ``standstill_rpm`` channel reads below its value a second event says
the shutdown is complete. A ``trip_reset`` (a rising edge of the command, or
:meth:`Protection.reset`) clears the latch only when no trip condition holds any more.

The protection and the bench's start sequence (:mod:`hilgw.control.start_sequence`) work
together: a trip aborts a start or a run (starter and igniter off, run-down), and while
tripped no start is accepted; the sequence's events go to the same event log (kind
``sequence``). The start faults are trips like any other, on the profile's channels: no
light-off (the flame scanners see no flame while the igniter sparks), a hung start (the
gas generator stays below its self-sustaining speed while lit) and a hot start (the
exhaust thermocouples over the start limit while the starter is engaged).

Overspeed trips may state ``limit_rpm``, the never-exceed speed the trip must protect: its
threshold plus the overshoot after the trip (detection latency plus the engine's power
run-down) must stay below it; the threshold must lie below it.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from hilgw.channels.registry import ChannelRegistry
from hilgw.channels.status import STATUS_FAULT_HIGH, STATUS_FAULT_LOW, STATUS_OK
from hilgw.errors import ConfigError
from hilgw.protection.params import ProtectionParams, TripParams

if TYPE_CHECKING:
    from hilgw.runtime.bench import Bench

EVENTS_KEPT = 1000  # the gateway's event log keeps the run's events; this is a short tail
FAULT_BITS = STATUS_FAULT_LOW | STATUS_FAULT_HIGH  # NE43: the channel reports itself failed


@dataclass(slots=True)
class _Trip:
    """A trip's resolved channels, its persistence timer and its channels in fault."""

    params: TripParams
    indices: tuple[int, ...]
    threshold: float
    is_above: bool
    arm_index: int
    arm_above: float
    exclude_faulted: bool  # faulted_channels "exclude" (else "trip")
    since_s: float | None = None
    #: of the latest :meth:`count`: how many channels were in fault, and which (bit j:
    #: channel j of the trip), so the faults are tallied without allocating per cycle
    faulted: int = 0
    faulted_mask: int = 0
    #: the mask the last fault event reported
    reported_mask: int = 0
    #: (SCP index, mask bit) per channel, so one loop reads both without allocating
    _channel_bits: tuple[tuple[int, int], ...] = field(default=(), init=False, repr=False)

    def __post_init__(self) -> None:
        self._channel_bits = tuple((k, 1 << j) for j, k in enumerate(self.indices))

    def holds(self, readings: Sequence[float], status: Sequence[int]) -> bool:
        """Armed and the vote met: at least ``vote`` channels beyond the threshold, the
        channels in fault counted as ``faulted_channels`` says."""
        beyond = self.count(readings, status)  # first: the faults are tallied disarmed too
        if self.arm_index >= 0 and not readings[self.arm_index] > self.arm_above:
            return False
        faulted = self.faulted
        if faulted == 0:
            return beyond >= self.params.vote
        if self.exclude_faulted:
            healthy = len(self.indices) - faulted
            return healthy == 0 or beyond >= min(self.params.vote, healthy)
        return beyond + faulted >= self.params.vote

    def count(self, readings: Sequence[float], status: Sequence[int]) -> int:
        """How many healthy channels read beyond the threshold (NaN: none); sets
        :attr:`faulted` and :attr:`faulted_mask` to the channels in NE43 fault."""
        threshold = self.threshold
        is_above = self.is_above
        n = 0
        faulted = 0
        mask = 0
        for k, bit in self._channel_bits:
            if status[k] & FAULT_BITS:
                faulted += 1
                mask |= bit
            elif (readings[k] > threshold) if is_above else (readings[k] < threshold):
                n += 1
        self.faulted = faulted
        self.faulted_mask = mask
        return n

    def vote_text(self) -> str:
        """The vote in force with the channels now in fault, e.g. ``2oo3`` or ``2oo2 (1
        excluded)`` or ``1oo2 (1 in fault votes trip)``."""
        vote, n, faulted = self.params.vote, len(self.indices), self.faulted
        if faulted == 0:
            return f"{vote}oo{n}"
        healthy = n - faulted
        if self.exclude_faulted:
            if healthy == 0:
                return f"no healthy channel of {n}: trips"
            return f"{min(vote, healthy)}oo{healthy} ({faulted} in fault excluded)"
        if faulted >= vote:
            return f"{faulted} of {n} in fault vote trip: trips"
        verb = "votes" if faulted == 1 else "vote"
        return f"{vote - faulted}oo{healthy} ({faulted} in fault {verb} trip)"


Emit = Callable[[str, str, float], None]


class Protection:
    """Evaluates the trips every cycle and drives the shutdown while tripped."""

    def __init__(
        self,
        params: ProtectionParams,
        registry: ChannelRegistry,
        bench: Bench,
        emit: Emit | None = None,
    ) -> None:
        self.params = params
        self.bench = bench
        self.emit = emit
        self.registry = registry
        scp = registry.group("scp", "discrete")
        self._position = {spec.name: k for k, spec in enumerate(scp)}
        self._units = {spec.name: spec.unit for spec in scp}
        self.trips: list[_Trip] = []
        if params.enabled:
            for k, trip in enumerate(params.trips):
                if trip.enabled:
                    self.trips.append(self._resolve(trip, f"protection.trips.{k}"))
        self._standstill = [
            (self._index(name, f"protection.standstill_rpm.{name}"), limit)
            for name, limit in params.standstill_rpm.items()
        ]
        self._torque_loop = bench.torque_loop
        if emit is not None:
            bench.sequence.emit = lambda text, t_s: emit("sequence", text, t_s)
        #: the flame-detector channels the start sequence sees the flame through
        self._scanners = tuple(
            self._index(name, f"protection.flame_scanners.{j}")
            for j, name in enumerate(params.flame_scanners)
        )
        if self._scanners:
            bench.sequence.flame_scanner = self.flame_seen
        #: called after a reset is accepted (the gateway re-applies the controller's commands)
        self.on_reset: Callable[[], None] | None = None
        #: the newest protection events, (bench time, text), each also handed to ``emit``
        self.events: deque[tuple[float, str]] = deque(maxlen=EVENTS_KEPT)
        self.tripped = False
        self.cause = ""  # the first-out trip
        self.causes: list[str] = []  # every trip that fired since the latch, in order
        self.tripped_at_s: float | None = None
        self.shutdown_complete = False
        self.shutdown_complete_at_s: float | None = None
        self._readings: Sequence[float] = [math.nan] * len(scp)
        self._status: Sequence[int] = [STATUS_OK] * len(scp)
        self._reset_level = False
        #: an overspeed trip with a limit_rpm that fired: its peak reading is followed
        #: until the speed is back below its threshold, then logged against the limit
        self._peak: tuple[_Trip, float, float, float] | None = None

    def _index(self, name: str, field: str) -> int:
        if name in self._position:
            return self._position[name]
        if name in self.registry:
            group = self.registry[name].group
            raise ConfigError(f"'{name}' is a {group} channel, not an SCP channel", field=field)
        raise ConfigError(f"'{name}' is no SCP channel of the registry", field=field)

    def _resolve(self, trip: TripParams, field: str) -> _Trip:
        indices = tuple(
            self._index(name, f"{field}.channels.{j}") for j, name in enumerate(trip.channels)
        )
        arm = trip.armed_when
        arm_index = self._index(arm.channel, f"{field}.armed_when.channel") if arm else -1
        is_above = trip.above is not None
        threshold = trip.above if trip.above is not None else trip.below
        return _Trip(
            trip,
            indices,
            float(threshold if threshold is not None else 0.0),
            is_above,
            arm_index,
            arm.above if arm else 0.0,
            (trip.faulted_channels or self.params.faulted_channels) == "exclude",
        )

    def flame_seen(self) -> float:
        """The flame scanners' verdict for the start sequence: 1.0 while one of them sees
        flame (light-off is a 1ooN), 0.0 while all read dark (a flame loss is all of them
        dark, as the flame trips vote), NaN while one has no reading (none yet, a dropout)
        and none sees flame: the sequence then falls back on the plant's flame."""
        readings = self._readings
        dark = 0
        for k in self._scanners:
            reading = readings[k]
            if reading > 0.5:
                return 1.0
            if reading < 0.5:
                dark += 1
        return 0.0 if dark == len(self._scanners) else math.nan

    # -- every cycle --

    def update(
        self,
        t_s: float,
        readings: Sequence[float],
        status: Sequence[int],
        reset_request: bool = False,
    ) -> None:
        """Evaluate every trip on the SCP ``readings`` and their ``status`` bits (both
        indexed like the registry's SCP and discrete channels: the process image);
        ``reset_request`` is the level of the ``trip_reset`` command."""
        self._readings = readings
        self._status = status
        for trip in self.trips:
            if self.tripped and not trip.params.while_tripped:
                trip.since_s = None
                continue
            held = trip.holds(readings, status)
            if trip.faulted_mask != trip.reported_mask:
                self._report_faults(trip, t_s)
            if not held:
                trip.since_s = None
                continue
            if trip.since_s is None:
                trip.since_s = t_s
            if t_s - trip.since_s >= trip.params.delay_s - 1e-9:
                self._fire(trip, t_s)
        if self._peak is not None:
            self._follow_peak(t_s, readings, self._peak)
        if self.tripped and not self.shutdown_complete:
            self._check_standstill(t_s)
        if reset_request and not self._reset_level:
            self.reset(t_s)
        self._reset_level = reset_request

    def enforce(self) -> None:
        """While tripped, override the controllers: fuel off, brake the rotor to standstill."""
        if not self.tripped:
            return
        bench = self.bench
        bench.plant.fuel_shutoff_open = False
        governor = bench.governor
        if governor.mode != "off":
            governor.set_mode("off", 0.0)
        dyno = bench.dyno
        rate = self.params.stop_rate_rpm_s
        if dyno.mode != "speed" or dyno.speed_rpm != 0.0 or dyno.speed_ref.rate_per_s != rate:
            dyno.set_mode("speed", speed_rpm=0.0, speed_rate_rpm_s=rate)
        if bench.torque_loop is None and self._torque_loop is not None:
            bench.torque_loop = self._torque_loop  # loading mode "valves" is overridden too

    # -- latch and reset --

    def active(self) -> list[str]:
        """The trips whose condition holds on the latest readings (delays aside)."""
        readings, status, tripped = self._readings, self._status, self.tripped
        return [
            trip.params.name
            for trip in self.trips
            if (trip.params.while_tripped or not tripped) and trip.holds(readings, status)
        ]

    def trip(self, cause: str, t_s: float, detail: str = "") -> None:
        """Latch a trip named ``cause`` (the first one is the first-out cause)."""
        if cause in self.causes:
            return
        self.causes.append(cause)
        if self.tripped:
            self._event(t_s, f"{cause} also tripped{detail}")
            return
        self.tripped = True
        self.cause = cause
        self.tripped_at_s = t_s
        self.shutdown_complete = False
        self.shutdown_complete_at_s = None
        self._event(t_s, f"TRIP {cause}{detail}: fuel shut off, braking to standstill")
        sequence = self.bench.sequence
        sequence.inhibited = True
        sequence.abort(t_s, f"trip {cause}")
        self.enforce()

    def reset(self, t_s: float | None = None) -> bool:
        """Clear the latch if no trip condition holds any more; True when it is clear."""
        when = self.bench.time_s if t_s is None else t_s
        if not self.tripped:
            return True
        persisting = self.active()
        if persisting:
            self._event(when, f"trip reset rejected: {', '.join(persisting)} still beyond limits")
            return False
        self._event(when, f"trip reset ({self.cause})")
        self.tripped = False
        self.cause = ""
        self.causes.clear()
        self.tripped_at_s = None
        for trip in self.trips:
            trip.since_s = None
        self.bench.plant.fuel_shutoff_open = True
        self.bench.sequence.inhibited = False  # a start is possible again (no relight)
        if self.on_reset is not None:
            self.on_reset()
        return True

    def _fire(self, trip: _Trip, t_s: float) -> None:
        if trip.params.name in self.causes:
            return
        p = trip.params
        unit = self._units[p.channels[0]]
        sense = "above" if trip.is_above else "below"
        readings, status = self._readings, self._status
        values = ", ".join(
            f"{name} {readings[k]:.6g}{' (fault)' if status[k] & FAULT_BITS else ''}"
            for name, k in zip(p.channels, trip.indices, strict=True)
        )
        beyond = trip.count(readings, status)
        detail = (
            f": {beyond} of {len(p.channels)} {sense} {trip.threshold:g} "
            f"{unit} (vote {trip.vote_text()}, {values})"
        )
        self.trip(p.name, t_s, detail)
        if p.limit_rpm is not None and self._peak is None:
            self._peak = (trip, t_s, self._healthy_max(trip, readings, status), t_s)

    @staticmethod
    def _healthy_max(trip: _Trip, readings: Sequence[float], status: Sequence[int]) -> float:
        """The highest reading of the trip's channels not in fault (-inf: none): a
        shorted loop's over-range value is no peak speed."""
        peak = -math.inf
        for k in trip.indices:
            if not status[k] & FAULT_BITS and readings[k] > peak:
                peak = readings[k]
        return peak

    def _report_faults(self, trip: _Trip, t_s: float) -> None:
        """An event for a trip whose channels in fault changed: which entered or left
        fault, and the vote in force from now on (IEC 61508's degraded mode, stated)."""
        names = trip.params.channels
        new, old = trip.faulted_mask, trip.reported_mask
        trip.reported_mask = new
        entered = [names[j] for j in range(len(names)) if new >> j & 1 and not old >> j & 1]
        left = [names[j] for j in range(len(names)) if old >> j & 1 and not new >> j & 1]
        parts = []
        if entered:
            parts.append(f"{', '.join(entered)} in fault (NE43)")
        if left:
            parts.append(f"{', '.join(left)} healthy again")
        policy = "excluded from the vote" if trip.exclude_faulted else "voting trip"
        self._event(
            t_s,
            f"{trip.params.name}: {'; '.join(parts)}; faulted channels {policy}, "
            f"vote {trip.vote_text()}",
        )

    def _follow_peak(
        self, t_s: float, readings: Sequence[float], followed: tuple[_Trip, float, float, float]
    ) -> None:
        """Log an overspeed trip's peak and when it came, once the speed is back below
        the threshold: the margin to the never-exceed speed, measured."""
        trip, at_s, peak, peak_s = followed
        now = self._healthy_max(trip, readings, self._status)
        if now > peak:
            self._peak = (trip, at_s, now, t_s)
            return
        if now < trip.threshold:
            self._peak = None
            limit = trip.params.limit_rpm or 0.0
            verdict = "below" if peak < limit else "OVER"
            self._event(
                t_s,
                f"{trip.params.name}: peak {peak:.0f} rpm {peak_s - at_s:.3f} s after the "
                f"trip at {at_s:.3f} s, {verdict} the {limit:.0f} rpm limit",
            )

    def _check_standstill(self, t_s: float) -> None:
        readings = self._readings
        if all(readings[k] < limit for k, limit in self._standstill):
            self.shutdown_complete = True
            self.shutdown_complete_at_s = t_s
            started = self.tripped_at_s if self.tripped_at_s is not None else t_s
            self._event(t_s, f"shutdown complete {t_s - started:.1f} s after the trip")

    def _event(self, t_s: float, text: str) -> None:
        self.events.append((t_s, text))
        if self.emit is not None:
            self.emit("protection", text, t_s)
