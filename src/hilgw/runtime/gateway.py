"""The gateway: one bench with its lower level and endpoints, driven by one clock.

One runtime cycle (1 ms by default) at bench time t:
1. poll every endpoint; accepted commands wait in :class:`CommandState`;
2. apply them at the cycle boundary, and the heartbeat watchdog's verdict (a tripped
   protection system then overrides the controllers: fuel off, brake to standstill);
3. step the plant and its internal controllers when a solver step is due (after a stall,
   as many solver steps as the skipped time needs: physics only);
4. update the channels (SCP due, RCP blocks) from the plant's snapshot, and let the
   protection system (:mod:`hilgw.runtime.protection`) judge the SCP readings;
5. publish what is due on every endpoint.
A status record (cycle, mode, timing, rejected commands, watchdog) is offered as gateway
quantities, so status channels in the profile reach every fieldbus like any other.
"""

from __future__ import annotations

import gc
import logging
import os
import signal
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any, Literal, Protocol

from hilgw.channels.acquisition import Acquisition
from hilgw.endpoints.base import Endpoint
from hilgw.profile.artifacts import ProfileArtifacts, build_artifacts, plant_quantities
from hilgw.profile.schema import Profile
from hilgw.runtime.bench import Bench
from hilgw.runtime.clock import Clock, LockstepClock, RealtimeClock, make_clock
from hilgw.runtime.commands import CommandState
from hilgw.runtime.protection import Protection
from hilgw.runtime.scheduling import CpuPlacement, set_fifo_priority

log = logging.getLogger(__name__)
ControllerKind = Literal["internal", "external"]
MODE_CODES = {"fast": 0, "realtime": 1, "lockstep": 2}


class Driver(Protocol):
    """What steers a running bench each cycle: a test program or a scenario."""

    def update(self, t_s: float) -> None: ...


@dataclass(frozen=True, slots=True)
class GatewayEvent:
    """One entry of the gateway's event log (watchdog, mode, fault, protection, mark)."""

    t_s: float
    kind: str
    text: str


@dataclass(slots=True)
class GatewayStatus:
    """What the status line, the status channels and the Zenoh status record show."""

    cycle: int
    bench_time_s: float
    time_mode: str
    controller: str
    waiting_for_controller: bool
    overruns: int
    rejected_commands: int
    watchdog_fired: bool
    protection_tripped: bool
    trip_cause: str
    active_faults: list[str]
    n_fr_rpm: float
    n_t_rpm: float
    torque_knm: float
    power_kw: float

    def line(self) -> str:
        wait = " waiting for controller heartbeat" if self.waiting_for_controller else ""
        trip = " WATCHDOG" if self.watchdog_fired else ""
        trip += f" TRIP {self.trip_cause}" if self.protection_tripped else ""
        trip += f" faults={','.join(self.active_faults)}" if self.active_faults else ""
        return (
            f"t={self.bench_time_s:8.1f}s {self.time_mode} n_FR={self.n_fr_rpm:7.1f} "
            f"n_T={self.n_t_rpm:7.1f} rpm M={self.torque_knm:6.2f} kN*m "
            f"N={self.power_kw:8.1f} kW misses={self.overruns} "
            f"rejected={self.rejected_commands}{trip}{wait}"
        )


class Gateway:
    """One bench in one process: plant, channels, endpoints, clock."""

    def __init__(
        self,
        profile: Profile,
        *,
        controller: ControllerKind = "internal",
        time_mode: str | None = None,
        endpoints: list[Endpoint] | None = None,
        artifacts: ProfileArtifacts | None = None,
        lower_level: bool = True,
    ) -> None:
        self.profile = profile
        #: False: the plant alone, no measuring chain and no protection system (offline
        #: runs of scenarios that read no channel: the paper's offline model, at full speed)
        self.lower_level = lower_level
        self.artifacts = artifacts or build_artifacts(profile)
        self.artifacts.raise_problems()
        self.bench = Bench(profile, solver_step_s=profile.runtime.plant_step_s)
        self.controller = controller
        runtime = profile.runtime
        self.clock: Clock = make_clock(time_mode or runtime.time_mode, runtime.cycle_s)
        self.acquisition = Acquisition(
            profile.acquisition,
            self.artifacts.registry,
            plant_quantities(profile),
            stagger_s=runtime.cycle_s,
        )
        self.commands = CommandState(
            self.artifacts.registry, self.bench, runtime.watchdog_reaction, runtime.idle_power_kw
        )
        self.endpoints: list[Endpoint] = list(endpoints or [])
        self.stop_event = threading.Event()
        # solver steps per runtime cycle: 1 live (1 ms each), 10 in plant-only offline runs
        self._solver_steps_per_cycle = runtime.cycle_s / self.bench.dt_s
        self.on_status: Callable[[GatewayStatus], None] | None = None
        #: the test program or scenario that steers the bench, called every cycle
        self.program: Driver | None = None
        #: every event of the run, in order; endpoints that publish events get each once
        self.event_log: list[GatewayEvent] = []
        #: active faults by id -> what they do (kept by the scenario layer's injector)
        self.active_faults: dict[str, str] = {}
        self._calls: deque[Callable[[], None]] = deque()
        #: the bench's protection system: trips on the SCP readings, overrides when tripped
        self.protection = Protection(
            profile.protection, self.artifacts.registry, self.bench, emit=self.emit
        )
        self.protection.on_reset = self.commands.reapply
        self._events_sent = 0
        self._modes: tuple[str, str] | None = None
        if isinstance(self.clock, LockstepClock):
            self.clock.idle = self._idle

    # -- the cycle --

    def _poll(self, timeout_s: float = 0.0) -> None:
        t_s = self.clock.bench_time_s
        for endpoint in self.endpoints:
            for update in endpoint.poll(timeout_s):
                self.commands.receive(update.values, t_s)
            timeout_s = 0.0

    def _idle(self, timeout_s: float) -> None:
        """Lockstep, between grants: receive (a SYNC grants cycles) and flush queued output."""
        self._poll(timeout_s)
        for endpoint in self.endpoints:
            endpoint.flush()

    def call_soon(self, call: Callable[[], None]) -> None:
        """Run ``call`` on the cycle thread at the next cycle boundary (thread-safe), so
        another thread (a test, a scenario fixture) changes the bench between cycles only."""
        self._calls.append(call)

    def run_on_cycle(self, call: Callable[[], object], timeout_s: float) -> bool:
        """Run ``call`` at the next cycle boundary and wait for it (from another thread);
        an exception it raises is raised here, not on the cycle thread. False: the cycle
        did not take it within ``timeout_s``."""
        done = threading.Event()
        errors: list[BaseException] = []

        def run() -> None:
            try:
                call()
            except BaseException as exc:  # handed to the caller's thread
                errors.append(exc)
            finally:
                done.set()

        self.call_soon(run)
        if not done.wait(timeout_s):
            return False
        if errors:
            raise errors[0]
        return True

    def emit(self, kind: str, text: str, t_s: float | None = None) -> None:
        """Log an event and hand it to every endpoint (Zenoh publishes it)."""
        when = self.clock.bench_time_s if t_s is None else t_s
        self.event_log.append(GatewayEvent(when, kind, text))
        for endpoint in self.endpoints:
            endpoint.event(kind, text, when)

    def cycle(self, periods: int = 1) -> None:
        """One runtime cycle that advances bench time by ``periods`` cycle periods."""
        self._poll()
        t_s = self.clock.bench_time_s
        calls = self._calls
        while calls:
            calls.popleft()()
        if self.controller == "external":
            self.commands.apply(t_s)
        if self.program is not None:
            self.program.update(t_s)
        self._events(t_s)
        self.protection.enforce()
        target_steps = int(self.clock.cycle * self._solver_steps_per_cycle + 1e-6)
        while self.bench.steps < target_steps:
            self.bench.step()
        snapshot = self.bench.plant.snapshot()
        if not self.lower_level:
            self.acquisition.quantities = snapshot
            return
        snapshot.update(self.status_quantities())
        self.acquisition.update(t_s, self.clock.period_s * periods, snapshot)
        reset = self.commands.values.get("trip_reset", 0.0) >= 0.5
        self.protection.update(t_s, self.acquisition.scp.values, reset)
        for endpoint in self.endpoints:
            endpoint.publish(t_s)

    def _events(self, t_s: float) -> None:
        """New watchdog events and mode changes, to every endpoint (Zenoh publishes them)."""
        events = self.commands.watchdog.events
        for text in events[self._events_sent :]:
            self.emit("watchdog", text, t_s)
        self._events_sent = len(events)
        modes = (self.bench.governor.mode, self.bench.dyno.mode)
        if modes != self._modes:
            self._modes = modes
            self.emit("mode", f"governor {modes[0]}, dynamometer {modes[1]}", t_s)

    def status(self) -> GatewayStatus:
        plant = self.bench.plant
        return GatewayStatus(
            cycle=self.clock.cycle,
            bench_time_s=self.clock.bench_time_s,
            time_mode=self.clock.mode,
            controller=self.controller,
            waiting_for_controller=self.controller == "external"
            and not self.commands.controller_seen,
            overruns=self.clock.stats.overruns,
            rejected_commands=sum(e.counters["rejected"] for e in self.endpoints),
            watchdog_fired=self.commands.watchdog.fired,
            protection_tripped=self.protection.tripped,
            trip_cause=self.protection.cause,
            active_faults=sorted(self.active_faults),
            n_fr_rpm=plant.n_fr_rpm,
            n_t_rpm=plant.n_t_rpm,
            torque_knm=plant.load_torque_nm / 1000.0,
            power_kw=plant.shaft_power_w / 1000.0,
        )

    def health(self) -> dict[str, Any]:
        """Status, timing and every endpoint's state and counters (the health queryable)."""
        return {
            "status": asdict(self.status()),
            "timing": self.clock.stats.summary(),
            "endpoints": {
                e.kind: {"running": e.running, "counters": e.stats()} for e in self.endpoints
            },
            "events": [asdict(event) for event in self.event_log[-100:]],
            "active_faults": dict(self.active_faults),
        }

    def status_quantities(self) -> dict[str, float]:
        """The status record as quantities that status channels may read."""
        return {
            "gateway_cycle": float(self.clock.cycle % 2**32),
            "gateway_time_mode": float(MODE_CODES[self.clock.mode]),
            "gateway_overruns": float(min(self.clock.stats.overruns, 65535)),
            "gateway_rejected_commands": float(
                min(sum(e.counters["rejected"] for e in self.endpoints), 65535)
            ),
            "gateway_watchdog_fired": 1.0 if self.commands.watchdog.fired else 0.0,
            "gateway_controller_seen": 1.0 if self.commands.controller_seen else 0.0,
            "gateway_active_faults": float(len(self.active_faults)),
            "gateway_protection_tripped": 1.0 if self.protection.tripped else 0.0,
        }

    # -- running --

    def run(self, duration_s: float | None = None, handle_signals: bool = False) -> GatewayStatus:
        """Run until ``duration_s`` of bench time, a stop request or SIGINT/SIGTERM."""
        previous: dict[signal.Signals, Any] = {}
        if handle_signals:
            for sig in (signal.SIGINT, signal.SIGTERM):
                previous[sig] = signal.signal(sig, lambda *_: self.stop_event.set())
        for endpoint in self.endpoints:
            endpoint.start()
        next_status = 0.0
        # The cyclic garbage collector pauses for milliseconds at random; the cycle's
        # garbage is freed by reference counting, so in real time it runs only between
        # status lines, where a pause costs the least.
        realtime = isinstance(self.clock, RealtimeClock)
        restore_policy = None
        placement = None
        if realtime and self.profile.runtime.cycle_cpu is not None:
            placement = CpuPlacement(self.profile.runtime.cycle_cpu)
            placement.apply()
        if realtime and self.profile.runtime.realtime_priority is not None:
            restore_policy = set_fifo_priority(self.profile.runtime.realtime_priority)
        if realtime:
            gc.collect()
            gc.freeze()
            gc.disable()
        try:
            while not self.stop_event.is_set():
                if duration_s is not None and self.clock.bench_time_s >= duration_s - 1e-9:
                    break
                periods = self.clock.wait(self.stop_event)
                if periods == 0:
                    break
                self.cycle(periods)
                if time.monotonic() >= next_status:
                    next_status = time.monotonic() + self.profile.runtime.status_line_s
                    if realtime:
                        gc.collect(0)
                    if placement is not None:
                        placement.refresh()
                    if self.on_status is not None:
                        self.on_status(self.status())
        finally:
            if restore_policy is not None:
                os.sched_setscheduler(0, *restore_policy)
            if placement is not None:
                placement.restore()
            if realtime:
                gc.enable()
                gc.unfreeze()
            for endpoint in self.endpoints:
                endpoint.stop()
            for sig, handler in previous.items():
                signal.signal(sig, handler)
        return self.status()

    def drift_s(self) -> float:
        return self.clock.drift_s() if isinstance(self.clock, RealtimeClock) else 0.0
