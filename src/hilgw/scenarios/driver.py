"""The scenario driver: runs a scenario's steps on a gateway, one call per runtime cycle.

It is the bench control system of the paper (§4.1) grown into a test sequencer: at each
step it converts the step's +15 °C setpoints to the run's ambient and hands them to the
internal controllers (with an external controller, setpoints are the controller's own
business and only faults, waits, marks and assertions act), arms and clears faults,
waits, and checks assertions while the step runs. The same driver runs offline (a fast
clock, no endpoints) and live (real time, against an external controller).

Each verdict is logged as it is made (event kind ``assertion``: ``PASS <name>: <detail>``
or ``FAIL <name>: <detail>``, once per assertion), so a live operator station sees them
during the run, not only in the report. An operator may stop the program without ending
the run (:meth:`ScenarioDriver.stop` with ``end_run=False``), and start another on the
running bench (``stop_when_done=False``: its end does not end the run); the new driver
takes the bench's control step over from a finished one still hooked into it.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from itertools import repeat
from typing import TYPE_CHECKING, Any

from hilgw.errors import ScenarioError
from hilgw.scenarios.assertions import AssertionResult, BandAssertion, fixed
from hilgw.scenarios.conditions import CompiledCondition, Condition, Reader
from hilgw.scenarios.injector import FaultInjector
from hilgw.scenarios.record import RECORD_EXTRA, RunRecord, StepWindow
from hilgw.scenarios.schema import SETPOINTS, Ramp, Scenario, Step
from hilgw.scenarios.setpoints import Conversion, apply_setpoints
from hilgw.scenarios.values import BenchValues

if TYPE_CHECKING:
    from hilgw.runtime.gateway import Gateway

RAMP_UPDATE_S = 0.02  # setpoint ramps move in steps of this (the controllers ramp too)
#: Table-2 check fields -> the plant quantity each judges
CHECKED_QUANTITIES = (
    ("speed_rpm", "n_fr_rpm"),
    ("torque_knm", "torque_knm"),
    ("power_kw", "n_g_kw"),
)


@dataclass(slots=True)
class TimelineEntry:
    """One line of the report's timeline."""

    t_s: float
    kind: str  # step, mark, fault, event, abort
    text: str


class ActiveRamp:
    """A setpoint moving from its value at step start to its target."""

    def __init__(self, ramp: Ramp, start_s: float, start_value: float, target: float) -> None:
        self.ramp = ramp
        self.start_s = start_s
        self.start_value = start_value
        self.target = target
        self.next_update_s = start_s

    def value(self, t_s: float) -> float:
        share = min(max((t_s - self.start_s) / self.ramp.over_s, 0.0), 1.0)
        return self.start_value + share * (self.target - self.start_value)


class ScenarioDriver:
    """Runs ``scenario`` on ``gateway``; ``done`` after its last step (or an abort)."""

    def __init__(
        self,
        gateway: Gateway,
        scenario: Scenario,
        *,
        save_step_s: float | None = None,
        stop_when_done: bool = True,
        max_rows: int | None = None,
    ) -> None:
        """``max_rows`` bounds the rows kept in :attr:`record` (live runs; None: all)."""
        self.gateway = gateway
        self.scenario = scenario
        self.stop_when_done = stop_when_done
        bench = gateway.bench
        ambient = scenario.ambient(bench.ambient)
        bench.set_ambient(ambient)
        self.conversion = Conversion(scenario.reference, ambient)
        self.internal = gateway.controller == "internal"
        profile = gateway.profile
        self.values = BenchValues(gateway)
        self.injector = FaultInjector(gateway, self.resolve)
        self._check()
        if scenario.start is not None:
            start = scenario.start
            bench.set_steady(
                speed_rpm=start.speed_rpm, power_kw=start.power_kw, a_diz_deg=start.a_diz_deg
            )
        self.index = -1
        self.step_start_s = 0.0
        self.done = False
        self.aborted: str | None = None
        self.results: list[AssertionResult] = []
        #: assertions of the step a stop cut short whose windows had not opened yet: not
        #: judged (they saw nothing, which is no failure of the bench), reported as not
        #: reached with the steps that did not run
        self.not_reached: list[str] = []
        self.timeline: list[TimelineEntry] = []
        self._open: list[BandAssertion] = []
        self._until: CompiledCondition | None = None
        self._ramps: list[ActiveRamp] = []
        self._last_t_s = 0.0
        self._events_seen = 0
        self.started_wall = time.perf_counter()
        save = save_step_s or profile.simulation.save_step_s
        self._save_every = max(1, round(save / gateway.clock.period_s))
        self.recorded_channels = self._named_channels()
        self._row_quantities = list(bench.plant.snapshot())
        self._row_channels = [self.values.channel_index[n] for n in self.recorded_channels]
        self.record = RunRecord.bounded(
            scenario.name,
            ambient.temperature_c,
            [
                *RECORD_EXTRA,
                *bench.plant.snapshot().keys(),
                *(f"scp.{name}" for name in self.recorded_channels),
            ],
            max_rows,
        )
        self._a_diz_column = self.record.columns.index("a_diz_deg")
        # the row saved last, whose commands the next control step completes (_save_row)
        self._pending_row: list[float] | None = None
        # a program that ended this cycle, its last row still waiting for the next control
        # step: that row keeps the commands before it
        bench.after_next_control = [
            hook for hook in bench.after_next_control if not _of_a_finished_program(hook)
        ]

    # -- names --

    def resolve(self, name: str) -> Reader:
        """A reader of a value (see :mod:`hilgw.scenarios.values`)."""
        return self.values.resolve(name)

    def _named_channels(self) -> list[str]:
        names: list[str] = []
        conditions: list[Condition] = []
        for spec in self._fault_specs():
            names += self.injector.channels_of(spec) if spec.layer == "sensor" else []
            if spec.start.when is not None:
                conditions.append(spec.start.when)
        for step in self.scenario.steps:
            names += [expect.value for expect in step.expect]
            if step.until is not None:
                conditions.append(step.until)
        for condition in conditions:
            names += condition.names()
        out: list[str] = []
        for name in names:
            channel = self.values.channel(name)
            if channel is not None and channel not in out:
                out.append(channel)
        return out

    def _fault_specs(self) -> list[Any]:
        return [*self.scenario.faults, *(s for step in self.scenario.steps for s in step.inject)]

    def _check(self) -> None:
        """Every name, fault and setpoint must fit this gateway before the run starts."""
        for k, spec in enumerate(self.scenario.faults):
            self.injector.check(spec, f"faults.{k}")
        for k, step in enumerate(self.scenario.steps):
            for j, spec in enumerate(step.inject):
                self.injector.check(spec, f"steps.{k}.inject.{j}")
            where = f"steps.{k}"
            conditions: list[Condition] = [step.until] if step.until is not None else []
            conditions += [s.start.when for s in step.inject if s.start.when is not None]
            try:
                for condition in conditions:
                    for name in condition.names():
                        self.resolve(name)
                for expect in step.expect:
                    self.resolve(expect.value)
            except ScenarioError as exc:
                raise ScenarioError(exc.reason, field=f"{where}: {exc.field}") from exc
            for name in step.check.at_most if step.check else ():
                try:
                    self.resolve(f"plant.{name}")
                except ScenarioError as exc:
                    raise ScenarioError(exc.reason, field=f"{where}.check.at_most") from exc
        for spec in self.scenario.faults:
            if spec.start.when is not None:
                for name in spec.start.when.names():
                    self.resolve(name)

    # -- the cycle --

    def update(self, cycle_t_s: float) -> None:
        """Advance the scenario; called at the start of the cycle at ``cycle_t_s``, when the
        latest measurements are those of the cycle before (the state at t - one cycle)."""
        if self.done:
            return
        t_s = max(cycle_t_s - self.gateway.clock.period_s, 0.0)
        dt_s = t_s - self._last_t_s
        self._last_t_s = t_s
        if self.index < 0:
            for spec in self.scenario.faults:
                self.injector.arm(spec, t_s)
            self._start_step(0, t_s)
        self.injector.update(t_s, dt_s)
        self._follow_ramps(t_s)
        if self.gateway.acquisition.quantities:  # nothing is measured before the 1st cycle
            for assertion in self._open:
                assertion.sample(t_s)
        self._log_events()
        while self._step_over(t_s) and self._next_step(t_s):
            pass
        if (self.gateway.clock.cycle - 1) % self._save_every == 0 or self.done:
            self._save_row(t_s)

    def _next_step(self, t_s: float) -> bool:
        """End the current step and start the next; False when the scenario is over."""
        self._end_step(t_s)
        if self.done:
            return False
        self._start_step(self.index + 1, t_s)
        return True

    def _step_over(self, t_s: float) -> bool:
        step = self.scenario.steps[self.index]
        elapsed = t_s - self.step_start_s
        if step.until is not None and self._until is not None:
            if self._until.holds(t_s):
                self._judged(
                    fixed(
                        f"{step.name}: until {step.until.describe()}",
                        step.name,
                        True,
                        f"reached after {elapsed:.3f} s (timeout {step.until.timeout_s:g} s)",
                        reached_after_s=elapsed,
                    ),
                    t_s,
                )
                return True
            if elapsed + 1e-9 >= step.until.timeout_s:
                self._judged(
                    fixed(
                        f"{step.name}: until {step.until.describe()}",
                        step.name,
                        False,
                        f"not reached within {step.until.timeout_s:g} s",
                    ),
                    t_s,
                )
                if step.until.on_timeout == "abort":
                    self.aborted = (
                        f"step '{step.name}' timed out waiting for {step.until.describe()}"
                    )
                    self.timeline.append(TimelineEntry(t_s, "abort", self.aborted))
                return True
            return False
        return elapsed + 1e-9 >= (step.duration_s or 0.0)

    def _start_step(self, index: int, t_s: float) -> None:
        self.index = index
        self.step_start_s = t_s
        step = self.scenario.steps[index]
        self.timeline.append(TimelineEntry(t_s, "step", f"step {index + 1}: {step.name}"))
        self.gateway.emit("step", step.name, t_s)
        if self.internal:
            bench = self.gateway.bench
            apply_setpoints(bench, step.governor, step.dynamometer, self.conversion)
            if step.sequence == "start":
                bench.sequence.start(bench.time_s)
            elif step.sequence == "stop":
                bench.sequence.stop(bench.time_s)
            ramps = [self._begin_ramp(ramp, step, t_s) for ramp in step.ramp]
            self._ramps = [r for r in ramps if r is not None]
        elif step.governor or step.dynamometer or step.ramp or step.sequence:
            self.timeline.append(
                TimelineEntry(t_s, "note", "setpoints left to the external controller")
            )
        for fault_id in step.clear:
            self.injector.clear(fault_id, t_s)
        for spec in step.inject:
            self.injector.arm(spec, t_s)
        if step.mark:
            self.timeline.append(TimelineEntry(t_s, "mark", step.mark))
            self.gateway.emit("mark", step.mark, t_s)
        self._until = CompiledCondition(step.until, self.resolve) if step.until else None
        self._open = self._assertions(step, t_s)
        self.injector.update(t_s, 0.0)  # a fault armed without delay acts from this cycle

    def _end_step(self, t_s: float) -> None:
        step = self.scenario.steps[self.index]
        for assertion in self._open:
            self._judged(assertion.result(end_s=t_s), t_s)
        self._open = []
        self._ramps = []
        self.record.windows.append(self._window(step, self.step_start_s, t_s))
        if self.aborted or self.index + 1 >= len(self.scenario.steps):
            self._finish(t_s)

    def _finish(self, t_s: float, *, end_run: bool = True) -> None:
        self.injector.finish(t_s)
        self._log_events()
        self.done = True
        self.record.wall_s = time.perf_counter() - self.started_wall
        self.record.solver_steps = self.gateway.bench.steps
        if self.stop_when_done and end_run:
            self.gateway.stop_event.set()

    def stop(self, t_s: float, why: str | None = None, *, end_run: bool = True) -> None:
        """End the program early (Ctrl-C, a duration limit, an operator): open assertions
        are judged on what they saw, and the rest of the program is reported as not run.
        ``end_run`` False leaves the run going (an operator stopped the program; the
        internal controllers hold their last setpoints)."""
        if self.done:
            return
        if why is None:
            steps = self.scenario.steps
            where = (
                f"in step '{steps[self.index].name}' ({self.index + 1} of {len(steps)})"
                if 0 <= self.index < len(steps)
                else "before its first step"
            )
            why = f"run ended at {t_s:.1f} s {where}; the rest of the scenario did not run"
        if self.index >= 0:
            for assertion in self._open:
                if assertion.count == 0 and t_s + 1e-9 < assertion.start_s:
                    self.not_reached.append(assertion.name)
                    self.gateway.emit(
                        "assertion",
                        f"NOT REACHED {assertion.name}: its window opens at "
                        f"{assertion.start_s:.1f} s, the run ended at {t_s:.1f} s",
                        t_s,
                    )
                    continue
                self._judged(assertion.result(end_s=t_s), t_s)
            self._open = []
        self.aborted = why
        self.timeline.append(TimelineEntry(t_s, "abort", why))
        self._save_row(t_s)
        self._finish(t_s, end_run=end_run)

    # -- pieces --

    def _judged(self, result: AssertionResult, t_s: float) -> None:
        """Keep a verdict and log it (kind ``assertion``) as it is made."""
        self.results.append(result)
        verdict = "PASS" if result.passed else "FAIL"
        self.gateway.emit("assertion", f"{verdict} {result.name}: {result.message}", t_s)

    def _assertions(self, step: Step, t_s: float) -> list[BandAssertion]:
        out: list[BandAssertion] = []
        end_s = t_s + (step.duration_s if step.duration_s is not None else math.inf)
        for expect in step.expect:
            name = expect.name or f"{step.name}: {expect.value} {expect.how} {expect.band_text()}"
            assertion = BandAssertion(
                name,
                step.name,
                expect.value,
                self.resolve(expect.value),
                above=expect.above,
                below=expect.below,
                within=expect.within,
                how=expect.how,
                band_text=expect.band_text(),
            )
            start = t_s + expect.after_s
            assertion.open(start, min(end_s, start + (expect.for_s or math.inf)))
            out.append(assertion)
        check = step.check
        if check is None:
            return out
        window = self._window(step, t_s, end_s)
        settled = t_s + check.settle_s
        for label, quantity in CHECKED_QUANTITIES:
            band = getattr(window, label)
            if band is None:
                continue
            text = f"in [{band[0]:.6g}, {band[1]:.6g}]"
            assertion = BandAssertion(
                f"{step.name}: {label} mean {text}",
                step.name,
                quantity,
                self.resolve(f"plant.{quantity}"),
                within=band,
                how="mean",
                band_text=text,
            )
            assertion.open(settled, end_s)
            out.append(assertion)
        for quantity, limit in check.at_most.items():
            assertion = BandAssertion(
                f"{step.name}: {quantity} at most {limit:g}",
                step.name,
                quantity,
                self.resolve(f"plant.{quantity}"),
                below=limit,
                how="at_most",
                band_text=f"at most {limit:g}",
            )
            assertion.open(settled, end_s)
            out.append(assertion)
        return out

    def _window(self, step: Step, start_s: float, end_s: float) -> StepWindow:
        check = step.check
        c = self.conversion
        return StepWindow(
            index=self.index,
            name=step.name,
            start_s=start_s,
            end_s=end_s,
            settle_s=check.settle_s if check else None,
            speed_rpm=c.speed_band(check.speed_rpm) if check and check.speed_rpm else None,
            torque_knm=check.torque_knm if check else None,
            power_kw=c.power_band(check.power_kw) if check and check.power_kw else None,
            at_most=dict(check.at_most) if check else {},
        )

    def _begin_ramp(self, ramp: Ramp, step: Step, t_s: float) -> ActiveRamp | None:
        bench = self.gateway.bench
        controller, _, field = ramp.setpoint.partition(".")
        mode = SETPOINTS[ramp.setpoint]
        current = bench.governor.mode if controller == "governor" else bench.dyno.mode
        if current != mode:
            self._judged(
                fixed(
                    f"{step.name}: ramp {ramp.setpoint}",
                    step.name,
                    False,
                    f"the {controller} is in mode '{current}', not '{mode}'",
                ),
                t_s,
            )
            return None
        scale = {"rpm": self.conversion.speed, "kw": self.conversion.power}
        target = ramp.to * scale.get(field.rsplit("_", 1)[-1], 1.0)
        if controller == "governor":
            start = bench.governor.setpoint
        else:
            start = {
                "speed": bench.dyno.speed_rpm,
                "torque": bench.dyno.torque_nm / 1000.0,
                "power": bench.dyno.power_w / 1000.0,
            }[mode]
        return ActiveRamp(ramp, t_s, start, target)

    def _follow_ramps(self, t_s: float) -> None:
        bench = self.gateway.bench
        for active in self._ramps:
            if t_s + 1e-9 < active.next_update_s:
                continue
            active.next_update_s = t_s + RAMP_UPDATE_S
            value = active.value(t_s)
            controller, _, _ = active.ramp.setpoint.partition(".")
            mode = SETPOINTS[active.ramp.setpoint]
            if controller == "governor":
                governor = bench.governor
                governor.set_mode(governor.mode, value, governor.n_t_rate_rpm_s)
            elif mode == "speed":
                bench.dyno.speed_rpm = value
            elif mode == "torque":
                bench.dyno.torque_nm = value * 1000.0
            else:
                bench.dyno.power_w = value * 1000.0

    def _log_events(self) -> None:
        events, self._events_seen = self.gateway.events.since(self._events_seen)
        for event in events:
            if event.kind not in ("step", "mark", "assertion"):  # the report has those
                self.timeline.append(TimelineEntry(event.t_s, event.kind, event.text))

    def _save_row(self, t_s: float) -> None:
        """Save the row of instant ``t_s``: the plant's state then and the inputs in effect
        from then on.

        A row holds values of one instant, inputs included, as a DAQ samples them: the
        state (and the SCP readings) at ``t_s``, and the commands the plant integrates from
        ``t_s`` on (A_DIZ, the speed and n_T references, the torque demand), i.e. the
        ones the controllers compute from the state at ``t_s``. They do not exist yet
        when the row is saved (this runs at the start of the cycle, before its solver
        steps), so the row first takes the commands of the step before and
        :meth:`_complete_row` puts in the new ones right after the next control step. Held
        until the next row (:func:`hilgw.identification.replay.replay` holds A_DIZ the
        same way), they reproduce the run exactly wherever the commands change only at
        save instants; the commands of the step before, as saved until issue 14, made
        every input one solver step (plant-only offline: a whole save step) late.
        """
        bench = self.gateway.bench
        quantities = self.gateway.acquisition.quantities or bench.plant.snapshot()
        row = [t_s, float(max(self.index, 0)), 0.0, 0.0, 0.0]
        # quantities.get(name, NaN) for every column, as one map (a row per cycle offline)
        row.extend(map(quantities.get, self._row_quantities, repeat(math.nan)))
        values = self.gateway.acquisition.scp.values
        row += [values[k] for k in self._row_channels]
        self._put_commands(row)
        self.record.add(row)
        if self._pending_row is None:  # one completion per control step, however many rows
            bench.after_next_control.append(self._complete_row)
        self._pending_row = row

    def _put_commands(self, row: list[float]) -> None:
        """The commands in effect now into ``row`` (the columns after time and step)."""
        bench = self.gateway.bench
        governor = bench.governor
        row[2] = bench.dyno.speed_ref.value
        row[3] = bench.torque_demand_nm / 1000.0
        row[4] = governor.n_t_ref.value if governor.mode in ("n_t", "power") else 0.0
        row[self._a_diz_column] = bench.plant.a_diz_deg

    def _complete_row(self) -> None:
        """The commands the control step just computed into the row saved last (they are
        that row's inputs: see :meth:`_save_row`)."""
        row = self._pending_row
        if row is not None:
            self._pending_row = None
            self._put_commands(row)

    # -- results --

    @property
    def passed(self) -> bool:
        return self.aborted is None and all(result.passed for result in self.results)

    def progress(self) -> float:
        """Share of the planned scenario time done (waits count at their timeouts)."""
        total = self.scenario.duration_s
        return 1.0 if self.done or total <= 0 else min(self._last_t_s / total, 1.0)


def _of_a_finished_program(hook: Callable[[], None]) -> bool:
    """True for a finished program's row completion (:meth:`ScenarioDriver._complete_row`)."""
    owner = getattr(hook, "__self__", None)
    return isinstance(owner, ScenarioDriver) and owner.done
