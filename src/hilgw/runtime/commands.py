"""Commands from an external controller, applied to the bench at cycle boundaries, and the
controller heartbeat watchdog.

The accepted values of every command channel are kept here. At each cycle boundary the
newest complete frames are applied at once, so a controller never sees half a command.
The governor and loading modes are enums of the profile's ``governor_mode`` and
``loading_mode`` commands; ``loading_mode`` 5 (``valves``) bypasses the torque loop and
drives the brake valves directly. ``start`` (a rising edge) starts the engine through the
bench's start sequence (:mod:`hilgw.control.start_sequence`: crank, purge, light-off,
acceleration, idle, then the governor in the commanded mode); ``stop`` shuts the engine
down normally (fuel off, run-down; while held, the governor stays off), ``trip_reset``
clears a watchdog trip once its cause has cleared: a reset while the heartbeat is still
missing is refused (one event per reset request), so a reset held at 1 cannot make the
watchdog fire and reset every cycle.

An operator may take manual control of a bench whose internal controllers ran
(:meth:`CommandState.hand_to_operator`): the values are seeded from what the bench runs,
and from then on they drive it like an external controller's, without the heartbeat
watchdog (an operator sends no heartbeat). :meth:`CommandState.release_operator` ends it
(a scenario an operator started steers again): the command state stops driving the bench,
as before the takeover.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from typing import get_args

from hilgw.channels.command_record import ControllerCommands
from hilgw.channels.registry import ChannelRegistry
from hilgw.control.dynamometer import DynoMode
from hilgw.control.governor import GovernorMode
from hilgw.control.torque_loops import TorqueLoop
from hilgw.runtime.bench import Bench

GOVERNOR_MODES: tuple[GovernorMode, ...] = get_args(GovernorMode)  # off, angle, n_t, power
DYNO_MODES: tuple[DynoMode, ...] = get_args(DynoMode)  # off, speed, torque, power, cubic
VALVES = len(DYNO_MODES)  # loading_mode 5: the controller drives the brake valves itself
WATCHDOG_EVENTS_KEPT = 100


@dataclass(slots=True)
class WatchdogState:
    """Heartbeat supervision: ``fired`` latches until a trip reset after the heartbeat
    is back."""

    timeout_s: float | None
    last_beat_s: float | None = None
    last_value: float | None = None
    fired: bool = False
    fired_at_s: float | None = None
    #: the newest events (the gateway logs each once, by ``events_total``)
    events: deque[str] = field(default_factory=lambda: deque(maxlen=WATCHDOG_EVENTS_KEPT))
    events_total: int = 0
    #: a reset request was refused and is still held (its event is not repeated)
    reset_refused: bool = False

    def note(self, text: str) -> None:
        self.events.append(text)
        self.events_total += 1

    def stalled(self, skipped_s: float) -> None:
        """The bench stood still for ``skipped_s`` (the gateway's clock skipped cycles after
        a stall). The heartbeat's silence counts only time the bench ran: after a stall of
        the whole machine the controller had no chance to be heard, and the first cycle
        after it must not trip the engine for that."""
        if self.last_beat_s is not None:
            self.last_beat_s += skipped_s

    def beating(self, t_s: float) -> bool:
        """A heartbeat arrived within the timeout."""
        if self.timeout_s is None:
            return True
        return self.last_beat_s is not None and t_s - self.last_beat_s <= self.timeout_s


class CommandState:
    """The latest accepted command values and how they drive one bench."""

    def __init__(
        self, registry: ChannelRegistry, bench: Bench, reaction: str, idle_power_kw: float
    ) -> None:
        self.bench = bench
        self.reaction = reaction
        self.idle_power_kw = idle_power_kw
        commands = registry.group("command")
        #: every command channel's newest accepted value, by name (what recording and the
        #: loading device's direct drive read)
        self.values: dict[str, float] = {c.name: _default(c.params) for c in commands}
        #: the commands the runtime itself reads, typed (declared once there)
        self.record = ControllerCommands()
        self.record.update(self.values)
        heartbeat = next((c for c in commands if c.name == "heartbeat"), None)
        timeout = getattr(heartbeat.params, "timeout_s", None) if heartbeat else None
        self.watchdog = WatchdogState(timeout)
        self.pending: dict[str, float] = {}
        self._applied: tuple[object, ...] = ()
        self._saved_loop: TorqueLoop | None = None  # set aside while the valves are direct
        self._start_level = False
        self._stop_level = False
        self.controller_seen = False
        #: False once an operator holds manual control: no heartbeat is supervised
        self.supervised = True
        #: ``controller_seen`` before an operator's takeover (restored at the release)
        self._seen_before_operator = False

    def receive(self, values: dict[str, float], t_s: float) -> None:
        """Take accepted values; they are applied at the next cycle boundary."""
        self.pending.update(values)
        beat = values.get("heartbeat")
        if beat is not None and beat != self.watchdog.last_value:
            self.watchdog.last_value = beat
            self.watchdog.last_beat_s = t_s
            self.controller_seen = True

    def apply(self, t_s: float) -> None:
        """Apply the pending values and the watchdog's verdict to the bench."""
        if self.pending:
            self.values.update(self.pending)
            self.record.update(self.pending)
            self.pending.clear()
        if self.supervised:
            self._reset_watchdog(t_s, self.record.trip_reset_on)
            self._check_watchdog(t_s)
        if not self.controller_seen:
            return
        if self.watchdog.fired and self.reaction != "hold":
            self._apply_reaction()
            return
        self._apply_modes()

    def reapply(self) -> None:
        """Apply the controller's latest modes afresh at the next cycle boundary (after a
        protection trip reset, which leaves the controllers in their shutdown modes)."""
        self._applied = ()

    def hand_to_operator(self, values: dict[str, float]) -> None:
        """Manual control: ``values`` (the bench's modes and setpoints as commands) replace
        the held ones, anything pending is dropped, and from the next :meth:`apply` they
        drive the bench, unsupervised (the start and stop levels follow them: no edge)."""
        self.pending.clear()
        self.values.update({name: value for name, value in values.items() if name in self.values})
        self.record.update(self.values)
        if self.supervised:  # the first takeover (not one operator after another)
            self._seen_before_operator = self.controller_seen
        self.controller_seen = True
        self.supervised = False
        self.watchdog.fired = False
        self._applied = ()
        self._start_level = self.record.start_on
        self._stop_level = self.record.stop_on

    def release_operator(self) -> None:
        """End manual control (undo :meth:`hand_to_operator`): anything pending is
        dropped, the valves go back to the torque loop if the operator drove them, and
        :meth:`apply` stops driving the bench as before the takeover (the modes and
        setpoints stay what they are until the internal controllers' next setpoints)."""
        if self.supervised:
            return
        self.pending.clear()
        self.controller_seen = self._seen_before_operator
        self.supervised = True
        self._applied = ()
        self._restore_torque_loop()

    def reset_watchdog_once(self, t_s: float) -> bool:
        """One trip-reset pulse for the watchdog (an operator's request, never held);
        True unless it stays fired (the heartbeat is still lost: an event says so)."""
        w = self.watchdog
        if not w.fired:
            return True
        w.reset_refused = False  # a pulse: its refusal is noted every time
        self._reset_watchdog(t_s, True)
        return not w.fired

    def _reset_watchdog(self, t_s: float, requested: bool) -> None:
        """A trip reset clears a fired watchdog only while the heartbeat is back."""
        w = self.watchdog
        if not requested:
            w.reset_refused = False
            return
        if not w.fired:
            return
        if w.beating(t_s):
            w.fired = False
            w.reset_refused = False
            w.note(f"{t_s:.3f} s: watchdog trip reset")
        elif not w.reset_refused:
            w.reset_refused = True
            w.note(f"{t_s:.3f} s: watchdog trip reset refused: the heartbeat is still lost")

    def _check_watchdog(self, t_s: float) -> None:
        w = self.watchdog
        if w.timeout_s is None or w.fired or w.last_beat_s is None:
            return
        if t_s - w.last_beat_s > w.timeout_s:
            w.fired = True
            w.fired_at_s = t_s
            w.note(
                f"{t_s:.3f} s: controller heartbeat lost for more than "
                f"{w.timeout_s} s, reaction '{self.reaction}'"
            )

    def _apply_reaction(self) -> None:
        bench = self.bench
        key: tuple[object, ...] = ("reaction", self.reaction)
        if key == self._applied:
            return
        self._applied = key
        if self.reaction == "idle":
            bench.governor.set_mode("power", self.idle_power_kw)
            bench.dyno.set_mode("speed", speed_rpm=bench.dyno.speed_ref.value)
        else:  # trip: fuel off, brake the rotor to standstill
            bench.governor.set_mode("off", 0.0)
            bench.dyno.set_mode("speed", speed_rpm=0.0)
        self._restore_torque_loop()

    def _sequence_requests(self, stopping: bool) -> None:
        """Rising edges of ``start`` and ``stop`` go to the start sequence."""
        bench = self.bench
        starting = self.record.start_on
        if stopping and not self._stop_level:
            bench.sequence.stop(bench.time_s)
        elif starting and not self._start_level and not stopping:
            bench.sequence.start(bench.time_s)
        self._start_level = starting
        self._stop_level = stopping

    def _apply_modes(self) -> None:
        c = self.record
        bench = self.bench
        stopping = c.stop_on
        self._sequence_requests(stopping)
        g_mode: GovernorMode = "off"
        loading_code = 1  # speed
        if not stopping:
            g_mode = GOVERNOR_MODES[int(min(max(c.governor_mode, 0), 3))]
            loading_code = int(min(max(c.loading_mode, 0), VALVES))
        setpoint = {
            "off": 0.0,
            "angle": c.a_diz_deg,
            "n_t": c.n_t_setpoint_rpm,
            "power": c.power_setpoint_kw,
        }[g_mode]
        speed = 0.0 if stopping else c.speed_setpoint_rpm
        torque_nm = c.torque_setpoint_knm * 1000.0
        power_w = c.load_power_setpoint_kw * 1000.0
        if g_mode == "angle":  # the angle follows every frame: it is the control output
            bench.governor.set_mode("angle", setpoint)
        key = (
            g_mode,
            0.0 if g_mode == "angle" else setpoint,
            loading_code,
            speed,
            torque_nm,
            power_w,
        )
        if key != self._applied:
            self._applied = key
            if g_mode != "angle":
                bench.governor.set_mode(g_mode, setpoint)
            if loading_code == VALVES:
                bench.dyno.set_mode("off")
            else:
                bench.dyno.set_mode(
                    DYNO_MODES[loading_code], speed_rpm=speed, torque_nm=torque_nm, power_w=power_w
                )
                self._restore_torque_loop()
        if loading_code == VALVES:
            self._drive_valves()
        device = bench.device
        if device is not None and device.setting_commands:
            device.drive_settings(self.values)

    def _drive_valves(self) -> None:
        """Loading mode ``valves``: the controller's direct-drive commands (the brake's valve
        positions) reach the device, which declares them; a device without any keeps its
        torque loop."""
        bench = self.bench
        device = bench.device
        if device is None or not device.direct_commands:
            return
        if bench.torque_loop is not None:
            self._saved_loop = bench.torque_loop
            bench.torque_loop = None
        device.drive_direct(self.values)

    def _restore_torque_loop(self) -> None:
        if self.bench.torque_loop is None and self._saved_loop is not None:
            self.bench.torque_loop = self._saved_loop


def _default(params: object) -> float:
    return float(getattr(params, "default", 0.0))
