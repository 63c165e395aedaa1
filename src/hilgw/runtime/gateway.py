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

Operator requests (an operator station's, through the Zenoh ``op`` queryable) are acted on
as they are polled, by :class:`hilgw.runtime.operator.Operators`: with the internal
controllers an operator's command takes manual control, and the command state then drives
the bench every cycle as for an external controller (fieldbus commands no longer reach it).

The cycle's budget: whatever clients send and however long the bench has run, one cycle
does bounded work. Each endpoint takes at most a fixed number of commands or queries per
poll (the rest wait in its bounded queue, and overflow is counted), payloads are
size-capped before they are parsed, statistics are fixed-size histograms
(:mod:`hilgw.runtime.timing`), the event log is a rate-limited ring
(:mod:`hilgw.runtime.events`), and a health query costs the cycle one bounded copy
(:mod:`hilgw.runtime.health`): formatting it happens on the endpoint's worker thread.
The cycle's own work (from its start to the end of publishing) is measured every cycle
(``work``, in the health record's timing) so the budget is checked, not assumed.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import deque
from collections.abc import Callable
from typing import Any, Literal, Protocol

from hilgw.channels.acquisition import Acquisition
from hilgw.channels.value_tables import (
    BENCH_STATES,
    NO_TRIP,
    SEQUENCE_CODES,
    TIME_MODE_CODES,
    trip_cause_codes,
)
from hilgw.endpoints.audit_entry import AuditEntry
from hilgw.endpoints.base import Endpoint
from hilgw.profile.artifacts import ProfileArtifacts, build_artifacts, plant_quantities
from hilgw.profile.schema import Profile
from hilgw.runtime.audit import AuditLog
from hilgw.runtime.bench import Bench
from hilgw.runtime.clock import (
    Clock,
    LockstepClock,
    RealtimeClock,
    make_clock,
)
from hilgw.runtime.commands import CommandState
from hilgw.runtime.events import EventLog, GatewayEvent
from hilgw.runtime.health import EVENTS_IN_HEALTH, GatewayStatus, HealthSnapshot
from hilgw.runtime.operator import Operators, program_status
from hilgw.runtime.os_setup import CycleEnvironment
from hilgw.runtime.protection import Protection
from hilgw.runtime.timing import DurationStats

__all__ = ["Driver", "Gateway", "GatewayEvent", "GatewayStatus"]

log = logging.getLogger(__name__)
ControllerKind = Literal["internal", "external"]
MODE_CODES = TIME_MODE_CODES
BENCH_STATE_CODES = {state: code for code, state in enumerate(BENCH_STATES)}


class Driver(Protocol):
    """What steers a running bench each cycle: a test program or a scenario."""

    def update(self, t_s: float) -> None: ...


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
        #: the run's events, newest kept, rate-limited; endpoints get each logged one once
        self.events = EventLog()
        #: every accepted and refused command with its source (bounded, rate-limited:
        #: :mod:`hilgw.runtime.audit`); endpoints get each entry once (the recorder)
        self.audit = AuditLog()
        self.audit.on_entry = self._hand_out_audit
        #: how long each cycle's own work took (its start to the end of publishing), in
        #: wall time and in the cycle thread's CPU time: where the first is much longer,
        #: the machine (or another thread holding the GIL) took the core, not the work
        self.work = DurationStats()
        self.work_cpu = DurationStats()
        #: active faults by id -> what they do (kept by the scenario layer's injector)
        self.active_faults: dict[str, str] = {}
        self._calls: deque[Callable[[], None]] = deque()
        #: the bench's protection system: trips on the SCP readings, overrides when tripped
        self.protection = Protection(
            profile.protection, self.artifacts.registry, self.bench, emit=self.emit
        )
        self.protection.on_reset = self.commands.reapply
        #: the trip-cause channel's codes (the status record's trip_cause names, 0 none)
        self._trip_codes = trip_cause_codes([trip.name for trip in profile.protection.trips])
        #: acts on operator requests (endpoints hand them over); who holds manual control
        self.operators = Operators(self)
        self._events_sent = 0
        self._modes: tuple[str, str] | None = None
        if isinstance(self.clock, LockstepClock):
            self.clock.idle = self._idle
            self.clock.on_grant_done = self._grant_done

    # -- the cycle --

    def _poll(self, timeout_s: float = 0.0) -> None:
        t_s = self.clock.bench_time_s
        # under manual control the operator alone steers the internal controllers
        receive = self.controller == "external" or not self.operators.manual
        audit = self.audit
        for endpoint in self.endpoints:
            for update in endpoint.poll(timeout_s):
                audit.command(t_s, update.source, update.peer, update.identity, update.values)
                if receive:
                    self.commands.receive(update.values, t_s)
            refusals, lost = endpoint.take_refusals()
            for refused in refusals:
                audit.refusal(t_s, endpoint.kind, refused.peer, refused.reason, refused.detail)
            if lost:
                audit.refusals_lost(lost)
            timeout_s = 0.0

    def _idle(self, timeout_s: float) -> None:
        """Lockstep, between grants: receive (a SYNC grants cycles) and flush queued output."""
        self._poll(timeout_s)
        for endpoint in self.endpoints:
            endpoint.flush()

    def _grant_done(self, cycles: int, cycle: int) -> None:
        """Lockstep: a SYNC's cycles have all run and their outputs are published; the
        endpoints that acknowledge grants (CAN: ``SYNC_DONE``) say so, then queued output
        (the socketcand relay's) goes out, the acknowledgement after the frames."""
        for endpoint in self.endpoints:
            endpoint.grant_done(cycles, cycle)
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

    @property
    def event_log(self) -> list[GatewayEvent]:
        """The events the log still holds, oldest first (a copy)."""
        return list(self.events)

    def emit(self, kind: str, text: str, t_s: float | None = None) -> None:
        """Log an event and hand it to every endpoint (Zenoh publishes it), unless the
        kind's rate limit suppressed it (then a summary follows when its window closes)."""
        when = self.clock.bench_time_s if t_s is None else t_s
        event = self.events.add(when, kind, text)
        if event is not None:
            self._hand_out(event)

    def _hand_out(self, event: GatewayEvent) -> None:
        for endpoint in self.endpoints:
            endpoint.event(event.kind, event.text, event.t_s)

    def _hand_out_audit(self, entry: AuditEntry) -> None:
        for endpoint in self.endpoints:
            endpoint.audit(entry)

    def cycle(self, periods: int = 1) -> None:
        """One runtime cycle that advances bench time by ``periods`` cycle periods."""
        if periods > 1:  # skipped cycles: the bench stood still, the controller was not silent
            self.commands.watchdog.stalled((periods - 1) * self.clock.period_s)
        self._poll()
        t_s = self.clock.bench_time_s
        calls = self._calls
        while calls:
            calls.popleft()()
        if self.controller == "external" or self.operators.manual:
            self.commands.apply(t_s)
        if self.program is not None:
            self.program.update(t_s)
        self._events(t_s)
        self.protection.enforce()
        target_steps = int(self.clock.cycle * self._solver_steps_per_cycle + 1e-6)
        self.bench.step_to(target_steps)
        snapshot = self.bench.plant.snapshot()
        if not self.lower_level:
            self.acquisition.quantities = snapshot
            return
        snapshot.update(self.status_quantities())
        self.acquisition.update(t_s, self.clock.period_s * periods, snapshot)
        reset = self.commands.record.trip_reset_on
        self.protection.update(t_s, self.acquisition.scp.values, self.acquisition.scp.status, reset)
        for endpoint in self.endpoints:
            endpoint.publish(t_s)

    def _events(self, t_s: float) -> None:
        """New watchdog events and mode changes, to every endpoint (Zenoh publishes them),
        and the summaries of rate windows that closed with events suppressed."""
        watchdog = self.commands.watchdog
        new = watchdog.events_total - self._events_sent
        if new > 0:
            kept = watchdog.events
            for k in range(max(0, len(kept) - new), len(kept)):
                self.emit("watchdog", kept[k], t_s)
            self._events_sent = watchdog.events_total
        for summary in self.events.due_summaries(t_s):
            self._hand_out(summary)
        self.audit.due(t_s)
        modes = (self.bench.governor.mode, self.bench.dyno.mode)
        if modes != self._modes:
            self._modes = modes
            self.emit("mode", f"governor {modes[0]}, dynamometer {modes[1]}", t_s)

    def status(self) -> GatewayStatus:
        bench = self.bench
        plant = bench.plant
        program, step, steps, step_name, done = program_status(self)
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
            governor_mode=bench.governor.mode,
            dyno_mode=bench.dyno.mode,
            manual_operator=self.operators.manual,
            bench_state=self.bench_state(),
            program=program,
            program_step=step,
            program_steps=steps,
            program_step_name=step_name,
            program_done=done,
            wall_time_s=time.time(),
        )

    def health_snapshot(self) -> HealthSnapshot:
        """Status, timing, every endpoint's state and counters and the newest events, as
        copies (a bounded cost on the cycle thread); format it with ``to_json``."""
        events = self.events
        return HealthSnapshot(
            status=self.status(),
            lateness=self.clock.stats.copy(),
            work=self.work.copy(),
            work_cpu=self.work_cpu.copy(),
            max_drift_s=self.max_drift_s(),
            endpoints={e.kind: (e.running, e.stats()) for e in self.endpoints},
            events=events.tail(EVENTS_IN_HEALTH),
            events_total=events.total,
            events_suppressed=events.suppressed,
            events_evicted=events.evicted,
            active_faults=dict(self.active_faults),
            acquisition=self.acquisition.stats(),
            audit=self.audit.counts(),
        )

    def health(self) -> dict[str, Any]:
        """The health record (the health queryable's answer) as a dict."""
        return self.health_snapshot().as_dict()

    def bench_state(self) -> str:
        """The ICD's state (:data:`hilgw.channels.value_tables.BENCH_STATES`): tripped
        (the protection latched, or the watchdog fired with reaction 'trip'), waiting (an
        external controller expected, no heartbeat yet), running (the start sequence is
        in 'running': the engine lit and the governor's) or controlled."""
        commands = self.commands
        if self.protection.tripped or (commands.watchdog.fired and commands.reaction == "trip"):
            return "tripped"
        if self.controller == "external" and not commands.controller_seen:
            return "waiting"
        return "running" if self.bench.sequence.state == "running" else "controlled"

    def status_quantities(self) -> dict[str, float]:
        """The status record as quantities that status channels may read.

        The counters wrap, none saturates: each counts modulo the span of the narrowest
        channel reading it (``high + 1``; 2**32 with none), so every channel carries every
        value and a reader takes differences modulo that span. With the default profile:
        ``gateway_cycle`` modulo 2**32, ``gateway_overruns`` and
        ``gateway_rejected_commands`` modulo 65,536 (16-bit channels: 65,535 + 1 is 0).
        The status record (:meth:`status`) keeps the full counts."""
        try:
            cycle_wrap, overrun_wrap, rejected_wrap = self._counter_wraps
        except AttributeError:  # the first call: the spans, from the registry, once
            spans: dict[str, int] = {}
            for spec in self.artifacts.registry:
                if spec.quantity is not None and spec.high >= 1.0:
                    span = int(spec.high) + 1
                    spans[spec.quantity] = min(span, spans.get(spec.quantity, span))
            cycle_wrap, overrun_wrap, rejected_wrap = (
                spans.get(name, 2**32)
                for name in ("gateway_cycle", "gateway_overruns", "gateway_rejected_commands")
            )
            self._counter_wraps: tuple[int, int, int] = (cycle_wrap, overrun_wrap, rejected_wrap)
        return {
            "gateway_cycle": float(self.clock.cycle % cycle_wrap),
            "gateway_time_mode": float(MODE_CODES[self.clock.mode]),
            "gateway_overruns": float(self.clock.stats.overruns % overrun_wrap),
            "gateway_rejected_commands": float(
                sum(e.counters["rejected"] for e in self.endpoints) % rejected_wrap
            ),
            "gateway_watchdog_fired": 1.0 if self.commands.watchdog.fired else 0.0,
            "gateway_controller_seen": 1.0 if self.commands.controller_seen else 0.0,
            "gateway_active_faults": float(len(self.active_faults)),
            "gateway_protection_tripped": 1.0 if self.protection.tripped else 0.0,
            "gateway_bench_state": float(BENCH_STATE_CODES[self.bench_state()]),
            "gateway_sequence_state": float(SEQUENCE_CODES[self.bench.sequence.state]),
            "gateway_trip_cause": float(self._trip_codes[self.protection.cause or NO_TRIP]),
        }

    # -- running --

    def run(self, duration_s: float | None = None, handle_signals: bool = False) -> GatewayStatus:
        """Run until ``duration_s`` of bench time, a stop request or SIGINT/SIGTERM.

        What the loop asks of the operating system (signal handlers, CPU placement,
        SCHED_FIFO, the garbage collector) is set up and undone by
        :class:`~hilgw.runtime.os_setup.CycleEnvironment`; this method is the loop."""
        runtime = self.profile.runtime
        environment = CycleEnvironment(
            stop=self.stop_event.set,
            handle_signals=handle_signals,
            realtime=isinstance(self.clock, RealtimeClock),
            cycle_cpu=runtime.cycle_cpu,
            realtime_priority=runtime.realtime_priority,
        )
        environment.install_signals()
        try:
            self._start_endpoints()
            try:
                with environment:  # after the endpoints: their processes keep normal scheduling
                    self._loop(duration_s, environment)
            finally:
                self.close_audit()
                for endpoint in self.endpoints:
                    endpoint.stop()
        finally:
            environment.restore_signals()
        return self.status()

    def close_audit(self) -> None:
        """The audit log's open counts (repeats, suppressed refusals) as entries, before
        the recorder stops, and its totals logged (the end of a run shows them)."""
        audit = self.audit
        audit.close(self.clock.bench_time_s)
        counts = audit.counts()
        if counts["accepted"] or counts["refused"]:
            log.info(
                "audit: %d entries (%d accepted, %d refused commands; %d repeats counted, "
                "%d refusals suppressed by the rate limit, %d not handed over, %d entries "
                "fell out of the in-memory log)",
                counts["entries"],
                counts["accepted"],
                counts["refused"],
                counts["repeats"],
                counts["suppressed"],
                counts["overflow"],
                counts["dropped"],
            )

    def _start_endpoints(self) -> None:
        try:
            for endpoint in self.endpoints:
                endpoint.start()
        except BaseException:  # one could not start (a port in use): close those that did
            for endpoint in self.endpoints:
                endpoint.stop()
            raise

    def _loop(self, duration_s: float | None, environment: CycleEnvironment) -> None:
        next_status = 0.0
        status_line_s = self.profile.runtime.status_line_s
        while not self.stop_event.is_set():
            if duration_s is not None and self.clock.bench_time_s >= duration_s - 1e-9:
                break
            periods = self.clock.wait(self.stop_event)
            if periods == 0:
                break
            started, started_cpu = time.perf_counter(), time.thread_time()
            self.cycle(periods)
            self.work.add(time.perf_counter() - started)
            self.work_cpu.add(time.thread_time() - started_cpu)
            if time.monotonic() >= next_status:
                next_status = time.monotonic() + status_line_s
                environment.between_cycles()
                if self.on_status is not None:
                    self.on_status(self.status())

    def drift_s(self) -> float:
        """Bench minus wall time at the newest cycle's start (0 off the real-time clock)."""
        return self.clock.drift_s() if isinstance(self.clock, RealtimeClock) else 0.0

    def max_drift_s(self) -> float:
        """The largest |bench - wall time| at any cycle start (0 off the real-time clock)."""
        return self.clock.max_drift_s if isinstance(self.clock, RealtimeClock) else 0.0
