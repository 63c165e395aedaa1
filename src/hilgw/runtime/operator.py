"""Operator requests: what the gateway does with a checked request of an operator station.

An endpoint (the Zenoh ``op`` queryable) checks a request and hands it over as an
:class:`~hilgw.endpoints.base.OperatorRequest`; :class:`Operators` acts on it at once, on
the cycle thread (between cycles), logs it (event kind ``operator``, text
``<operator>: ...``) and says what happens in an :class:`~hilgw.endpoints.base.OperatorReply`.

``command``
    With an external controller the values go into the command state like a fieldbus
    command's (the controller's next frames overwrite them; nothing applies before its
    heartbeat). With the internal controllers the first command takes manual control: a
    running scenario program stops (judged as a run stopped early; the run goes on), the
    command state is seeded with the bench's current modes and setpoints
    (:func:`bench_commands`, so a request that changes only the loading keeps the
    governor where it was) and from then on drives the bench every cycle, without the
    heartbeat watchdog. Fieldbus commands no longer reach it: the operator alone steers.
``trip_reset``
    One reset pulse (never held): a protection trip is cleared unless a trip condition
    still holds, a fired watchdog unless the heartbeat is still lost (refused then).
``scenario_stop``
    The scenario program stops (judged as a run stopped early); the bench keeps
    running, the internal controllers holding their last setpoints.
``scenario_start``
    A bundled scenario (by name: the endpoint refused paths) becomes the gateway's
    program, as ``hilgw run --scenario`` starts one: its ``start:`` steady point (if it
    has one) is set, its steps follow. :meth:`Operators.prepare` reads and validates the
    file on the endpoint's worker thread (``table2-acceptance``: ~13 ms, so never on the
    cycle), at the bench's current ambient (as ``hilgw run --ambient-c`` passes it to the
    loader: a variant's own ``ambient_c`` gives way to the bench's, and the reply says
    so). At the cycle boundary :meth:`Operators.request` builds the driver (its check of
    every name and bus fault against this gateway, and the steady point: ~1 ms, a few ms
    the first time) and hands it the bench. Refused while a program still runs (stop it
    first). With the internal controllers a manual control ends (the command state stops
    driving the bench: :meth:`~hilgw.runtime.commands.CommandState.release_operator`) and
    the scenario steers; with an external controller its faults and assertions run
    against that controller, its setpoints are left to it. A program an operator started
    never ends the run when it ends (the bench was running before it); it keeps as many
    rows as the program before it did (none without one).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

from hilgw.endpoints.base import OperatorReply, OperatorRequest
from hilgw.errors import CommandRejectedError, ConfigError, OperatingPointError
from hilgw.profile.loader import bundled_dir
from hilgw.runtime.commands import DYNO_MODES, GOVERNOR_MODES
from hilgw.scenarios.driver import ScenarioDriver
from hilgw.scenarios.loader import load_scenario
from hilgw.scenarios.schema import Scenario

if TYPE_CHECKING:
    from hilgw.runtime.bench import Bench
    from hilgw.runtime.gateway import Gateway

EVENT = "operator"


@dataclass(frozen=True, slots=True)
class LoadedScenario:
    """What :meth:`Operators.prepare` makes of a ``scenario_start``."""

    scenario: Scenario
    #: the scenario file's own ambient_c (None: it sets none)
    own_ambient_c: float | None


def bench_commands(bench: Bench) -> dict[str, float]:
    """The bench's current governor and loading modes and setpoints as command values.

    The active mode's setpoint is the controller's; the others are what the bench does
    now (so a later switch of mode starts near the operating point, not at zero)."""
    governor, dyno, plant = bench.governor, bench.dyno, bench.plant
    g_mode, d_mode = governor.mode, dyno.mode
    power_kw = plant.shaft_power_w / 1000.0
    speed_rpm = plant.n_fr_rpm
    if d_mode == "speed":
        speed_rpm = dyno.speed_rpm
    elif d_mode == "cubic":
        speed_rpm = dyno.cubic_ref_speed_rpm
    return {
        "governor_mode": float(GOVERNOR_MODES.index(g_mode)),
        "a_diz_deg": governor.setpoint if g_mode == "angle" else plant.a_diz_deg,
        "n_t_setpoint_rpm": governor.setpoint if g_mode == "n_t" else plant.n_t_rpm,
        "power_setpoint_kw": governor.setpoint if g_mode == "power" else power_kw,
        "loading_mode": float(DYNO_MODES.index(d_mode)),
        "speed_setpoint_rpm": speed_rpm,
        "torque_setpoint_knm": (dyno.torque_nm if d_mode == "torque" else plant.load_torque_nm)
        / 1000.0,
        "load_power_setpoint_kw": (
            dyno.power_w / 1000.0 if d_mode in ("power", "cubic") else power_kw
        ),
        "start": 0.0,
        "stop": 0.0,
        "trip_reset": 0.0,
    }


def describe_values(values: Mapping[str, float]) -> str:
    return " ".join(f"{name}={value:g}" for name, value in values.items())


def running_program(gateway: Gateway) -> ScenarioDriver | None:
    """The gateway's scenario program while it runs (None: none, or it is over)."""
    program = gateway.program
    if isinstance(program, ScenarioDriver) and not program.done:
        return program
    return None


def program_status(gateway: Gateway) -> tuple[str, int, int, str, bool]:
    """(scenario name, step 1-based or 0, steps, step name, done) of the gateway's
    program; ("", 0, 0, "", False) without a scenario program."""
    program = gateway.program
    if not isinstance(program, ScenarioDriver):
        return "", 0, 0, "", False
    steps = program.scenario.steps
    index = program.index
    name = steps[index].name if 0 <= index < len(steps) else ""
    return program.scenario.name, max(index + 1, 0), len(steps), name, program.done


def bundled_scenarios() -> list[str]:
    """The names of the bundled scenarios (their files' stems), sorted."""
    return sorted(path.stem for path in bundled_dir("scenarios").glob("*.yaml"))


def where(driver: ScenarioDriver) -> str:
    steps = driver.scenario.steps
    if not 0 <= driver.index < len(steps):
        return "before its first step"
    return f"at step {driver.index + 1} of {len(steps)} ({steps[driver.index].name})"


class Operators:
    """The gateway's operator desk (:class:`hilgw.endpoints.base.OperatorDesk`)."""

    def __init__(self, gateway: Gateway) -> None:
        self.gateway = gateway
        #: who holds manual control of the internal controllers ("" if nobody)
        self.manual = ""

    # -- the desk --

    def request(self, request: OperatorRequest) -> OperatorReply:
        if request.action == "command":
            reply = self._command(request)
        elif request.action == "trip_reset":
            reply = self._trip_reset(request.operator)
        elif request.action == "scenario_start":
            reply = self._scenario_start(request)
        else:
            reply = self._scenario_stop(request.operator)
        gateway = self.gateway
        what = request.scenario or ""
        gateway.audit.operator(
            gateway.clock.bench_time_s,
            request.operator,
            request.action,
            request.values,
            accepted=reply.accepted,
            text=f"{what}: {reply.text}" if what else reply.text,
            reason="" if reply.accepted else f"{request.action}: {reply.reason}",
        )
        if not reply.accepted:
            self._log_refused(request.operator, reply.text)
        return reply

    def refused(self, operator: str, reason: str) -> None:
        """A request the endpoint refused before it reached the desk (a malformed one,
        a name not allowed): an event and an audit entry (the name as claimed)."""
        gateway = self.gateway
        gateway.audit.operator(
            gateway.clock.bench_time_s,
            operator,
            "",
            {},
            accepted=False,
            text=reason,
            reason="refused_by_endpoint",
        )
        self._log_refused(operator, reason)

    def _log_refused(self, operator: str, reason: str) -> None:
        self.gateway.emit(EVENT, f"{operator or '(no operator)'}: refused: {reason}")

    def prepare(self, request: OperatorRequest) -> OperatorRequest:
        """``scenario_start``: the bundled scenario loaded at the bench's ambient, on the
        endpoint's worker thread (it only reads the gateway). CommandRejectedError
        ``program_running`` (a program runs: nothing is read), ``unknown_scenario`` (no
        bundled scenario of that name) or ``scenario_invalid`` (it does not load)."""
        if request.action != "scenario_start":
            return request
        driver = running_program(self.gateway)
        if driver is not None:
            raise CommandRejectedError("program_running", self._running_text(driver))
        name = request.scenario
        bundled = bundled_scenarios()
        if name not in bundled:
            raise CommandRejectedError(
                "unknown_scenario",
                f"scenario: no bundled scenario '{name}' (bundled: {', '.join(bundled)})",
            )
        path = bundled_dir("scenarios") / f"{name}.yaml"  # never a path of the station's
        ambient_c = self.gateway.bench.ambient.temperature_c
        try:
            own = load_scenario(path)
            scenario = own
            if own.ambient_c is not None and own.ambient_c != ambient_c:
                scenario = load_scenario(path, ambient_c=ambient_c)
        except ConfigError as exc:  # ScenarioError too
            raise CommandRejectedError(
                "scenario_invalid", f"scenario '{name}' does not load: {exc}"
            ) from exc
        return dataclasses.replace(request, prepared=LoadedScenario(scenario, own.ambient_c))

    @staticmethod
    def _running_text(driver: ScenarioDriver) -> str:
        return (
            f"scenario '{driver.scenario.name}' is still running {where(driver)}: stop it "
            "first (action scenario_stop)"
        )

    # -- actions --

    def _command(self, request: OperatorRequest) -> OperatorReply:
        gateway = self.gateway
        operator, values = request.operator, request.values
        t_s = gateway.clock.bench_time_s
        notes: list[str] = []
        if gateway.controller == "internal" and operator != self.manual:
            notes.append(self._take_manual(operator, t_s))
        gateway.emit(EVENT, f"{operator}: {describe_values(values)}", t_s)
        gateway.commands.receive(dict(values), t_s)
        if gateway.controller == "external":
            text = f"{describe_values(values)} go to the command state like a fieldbus command"
            if not gateway.commands.controller_seen:
                text += "; nothing applies before the external controller's heartbeat"
            else:
                text += "; the external controller's next commands overwrite them"
        else:
            text = f"manual control: {describe_values(values)} apply at the next cycle"
        protection = gateway.protection
        if protection.tripped:
            notes.append(
                f"the protection is tripped ({protection.cause}): its shutdown overrides "
                "the commands until a trip reset"
            )
        return OperatorReply(True, "; ".join([text, *notes]))

    def _take_manual(self, operator: str, t_s: float) -> str:
        """Manual control of the internal controllers for ``operator``; what happened."""
        gateway = self.gateway
        previous, self.manual = self.manual, operator
        if previous:
            note = f"{operator} took manual control from {previous}"
        else:
            driver = running_program(gateway)
            if driver is not None:
                stopped = where(driver)
                driver.stop(
                    t_s,
                    f"stopped at {t_s:.1f} s {stopped}: {operator} took manual control",
                    end_run=False,
                )
                note = (
                    f"{operator} took manual control; scenario '{driver.scenario.name}' "
                    f"stopped {stopped}"
                )
            else:
                note = f"{operator} took manual control from the internal controllers"
            gateway.commands.hand_to_operator(bench_commands(gateway.bench))
        gateway.emit(EVENT, note, t_s)
        return note

    def _trip_reset(self, operator: str) -> OperatorReply:
        gateway = self.gateway
        t_s = gateway.clock.bench_time_s
        protection, watchdog = gateway.protection, gateway.commands.watchdog
        gateway.emit(EVENT, f"{operator}: trip reset", t_s)
        if not protection.tripped and not watchdog.fired:
            return OperatorReply(True, "nothing to reset: no protection trip, watchdog not fired")
        done: list[str] = []
        if protection.tripped:
            cause, persisting = protection.cause, protection.active()
            if not protection.reset(t_s):
                return OperatorReply(
                    False,
                    f"trip reset refused: {', '.join(persisting)} still beyond limits "
                    f"(the {cause} trip stays latched)",
                )
            done.append(f"protection trip {cause} cleared")
        if watchdog.fired:
            if not gateway.commands.reset_watchdog_once(t_s):
                return OperatorReply(
                    False, "watchdog trip reset refused: the controller's heartbeat is still lost"
                )
            done.append("watchdog trip cleared")
        return OperatorReply(True, "; ".join(done))

    def _scenario_stop(self, operator: str) -> OperatorReply:
        gateway = self.gateway
        t_s = gateway.clock.bench_time_s
        driver = running_program(gateway)
        if driver is None:
            return OperatorReply(False, "no scenario program is running")
        stopped = where(driver)
        driver.stop(t_s, f"stopped at {t_s:.1f} s {stopped} by {operator}", end_run=False)
        gateway.emit(EVENT, f"{operator} stopped scenario '{driver.scenario.name}' {stopped}", t_s)
        return OperatorReply(
            True,
            f"scenario '{driver.scenario.name}' stopped {stopped} (judged as a run stopped "
            "early); the bench keeps running",
        )

    def _scenario_start(self, request: OperatorRequest) -> OperatorReply:
        gateway = self.gateway
        operator = request.operator
        prepared = request.prepared
        if not isinstance(prepared, LoadedScenario):
            return OperatorReply(False, "the scenario was not loaded (not prepared)", "error")
        scenario, own_ambient_c = prepared.scenario, prepared.own_ambient_c
        t_s = gateway.clock.bench_time_s
        driver = running_program(gateway)
        if driver is not None:
            return OperatorReply(False, self._running_text(driver), "program_running")
        previous = gateway.program
        rows = previous.record.rows.maxlen if isinstance(previous, ScenarioDriver) else 0
        try:
            started = ScenarioDriver(gateway, scenario, stop_when_done=False, max_rows=rows)
        except (ConfigError, OperatingPointError) as exc:  # ScenarioError too
            return OperatorReply(
                False,
                f"scenario '{request.scenario}' does not fit this bench: {exc}",
                "scenario_invalid",
            )
        notes: list[str] = []
        if self.manual:
            held, self.manual = self.manual, ""
            gateway.commands.release_operator()
            notes.append(f"{held}'s manual control ended: the scenario steers")
            gateway.emit(EVENT, f"{held}'s manual control ended: {operator} starts a scenario", t_s)
        gateway.program = started
        gateway.emit(EVENT, f"{operator} started scenario '{scenario.name}'", t_s)
        ambient = gateway.bench.ambient.temperature_c
        text = (
            f"scenario '{scenario.name}' ({request.scenario}, {len(scenario.steps)} steps) "
            f"started at the bench's ambient {ambient:+g} °C"
        )
        if own_ambient_c is not None and own_ambient_c != ambient:
            notes.append(f"its own ambient {own_ambient_c:+g} °C gives way to the bench's")
        if gateway.controller == "external":
            notes.append(
                "its setpoints are left to the external controller; its faults and "
                "assertions run against it"
            )
        notes.append("the run goes on when it ends")
        return OperatorReply(True, "; ".join([text, *notes]))
