"""Running a scenario: offline on a fast clock, or attached to a live gateway.

Offline, the gateway runs without endpoints on the ``fast`` clock. A scenario that
injects faults or reads a measured channel (or a quantity of the lower level) runs with
the whole lower level, its runtime cycle set to the solver step: the measuring chain,
the protection system and every fault act exactly as they do live, only faster than
real time (tens of times). A scenario that reads only plant quantities (a test program
such as Table 2) runs the plant alone, one runtime cycle per save step: the paper's
offline model, over a thousand times faster than real time.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from hilgw.profile.schema import Profile
from hilgw.scenarios.assertions import AssertionResult
from hilgw.scenarios.driver import ScenarioDriver, TimelineEntry
from hilgw.scenarios.injector import FaultWindow
from hilgw.scenarios.record import RunRecord
from hilgw.scenarios.schema import Scenario, Step

if TYPE_CHECKING:
    from hilgw.runtime.gateway import Gateway


@dataclass(slots=True)
class ScenarioResult:
    """Everything a report needs: verdicts, timeline, fault windows and the saved rows."""

    scenario: Scenario
    passed: bool
    aborted: str | None
    assertions: list[AssertionResult]
    timeline: list[TimelineEntry]
    fault_windows: list[FaultWindow]
    record: RunRecord
    counters: dict[str, Any] = field(default_factory=dict)

    @property
    def failures(self) -> list[AssertionResult]:
        return [a for a in self.assertions if not a.passed]


def result_of(driver: ScenarioDriver) -> ScenarioResult:
    """The result of a driver's run (complete or stopped)."""
    gateway = driver.gateway
    counters = {
        "cycles": gateway.clock.cycle,
        "overruns": gateway.clock.stats.overruns,
        "endpoints": {e.kind: e.stats() for e in gateway.endpoints},
    }
    return ScenarioResult(
        scenario=driver.scenario,
        passed=driver.passed,
        aborted=driver.aborted,
        assertions=list(driver.results),
        timeline=sorted(driver.timeline, key=lambda entry: entry.t_s),
        fault_windows=list(driver.injector.windows),
        record=driver.record,
        counters=counters,
    )


def offline_gateway(
    profile: Profile,
    solver_step_s: float | None = None,
    *,
    lower_level: bool = True,
    save_step_s: float | None = None,
    record_dir: Path | None = None,
    record_rotate_s: float | None = None,
    record_rotate_mb: float | None = None,
) -> Gateway:
    """A gateway for offline runs on the fast clock, without fieldbus endpoints: with the
    lower level one cycle per solver step, without it one cycle per save step. With
    ``record_dir`` its only endpoint is the recorder (the lower level is then always on:
    a plant-only run has no channels to record)."""
    from hilgw.runtime.gateway import Gateway

    step = solver_step_s or profile.simulation.solver_step_s
    cycle = step
    if not lower_level:
        save = save_step_s or profile.simulation.save_step_s
        per_save = round(save / step)
        cycle = per_save * step if per_save >= 1 and abs(per_save * step - save) < 1e-9 else step
    runtime = profile.runtime.model_copy(update={"cycle_s": cycle, "plant_step_s": step})
    gateway = Gateway(
        profile.model_copy(update={"runtime": runtime}), time_mode="fast", lower_level=lower_level
    )
    if record_dir is not None:
        from hilgw.errors import ConfigError
        from hilgw.recording.endpoint import recorder_for
        from hilgw.recording.params import RecordParams

        if not lower_level:
            raise ConfigError("recording needs the lower level (lower_level=True)")
        params = RecordParams(record_dir, rotate_s=record_rotate_s, rotate_mb=record_rotate_mb)
        gateway.endpoints.append(recorder_for(gateway, params))
    return gateway


def needs_lower_level(profile: Profile, scenario: Scenario) -> bool:
    """True when the scenario injects a fault or reads anything but plant quantities."""
    from hilgw.profile.artifacts import build_registry
    from hilgw.runtime.bench import build_plant

    if scenario.faults or any(step.inject for step in scenario.steps):
        return True
    channels = {spec.name for spec in build_registry(profile)}
    # the plant's quantities only: a bench would check the profile's own solver step,
    # which a run's --solver-step may replace
    plant = set(build_plant(profile).snapshot())
    for name in scenario_value_names(scenario):
        if name.startswith("scp.") or (name in channels and not name.startswith("plant.")):
            return True
        if name.removeprefix("plant.") not in plant:
            return True
    return False


def scenario_value_names(scenario: Scenario) -> list[str]:
    """Every value name a scenario's waits, triggers and assertions read."""
    names: list[str] = []
    for spec in [*scenario.faults, *(s for step in scenario.steps for s in step.inject)]:
        if spec.start.when is not None:
            names += spec.start.when.names()
    for step in scenario.steps:
        names += [expect.value for expect in step.expect]
        names += step.until.names() if step.until is not None else []
        names += [f"plant.{name}" for name in (step.check.at_most if step.check else ())]
    return names


def planned_assertions(step: Step) -> int:
    """How many assertions (JUnit cases) ``step`` makes when it runs: one per ``expect``,
    one for its ``until`` wait, one per band and limit of its ``check`` (as the driver
    makes them); a run that ends early says how many it did not reach."""
    count = len(step.expect) + (step.until is not None)
    check = step.check
    if check is not None:
        bands = (check.speed_rpm, check.torque_knm, check.power_kw)
        count += sum(band is not None for band in bands) + len(check.at_most)
    return count


def run_offline(
    profile: Profile,
    scenario: Scenario,
    *,
    solver_step_s: float | None = None,
    save_step_s: float | None = None,
    progress: Callable[[float], None] | None = None,
    lower_level: bool | None = None,
    record_dir: Path | None = None,
    record_rotate_s: float | None = None,
    record_rotate_mb: float | None = None,
) -> ScenarioResult:
    """Run ``scenario`` from start to end as fast as possible; ``lower_level`` None
    decides by what the scenario needs (:func:`needs_lower_level`). ``record_dir``
    records the run there (:mod:`hilgw.recording`) and turns the lower level on."""
    from hilgw.runtime.settings import SimulationSettings

    save = save_step_s or profile.simulation.save_step_s
    SimulationSettings(  # the paper's rule, checked before anything runs
        solver_step_s or profile.simulation.solver_step_s, save, scenario.duration_s or save
    )
    if record_dir is not None:
        lower_level = True  # a plant-only run has no channels to record
    if lower_level is None:
        lower_level = needs_lower_level(profile, scenario)
    gateway = offline_gateway(
        profile,
        solver_step_s,
        lower_level=lower_level,
        save_step_s=save_step_s,
        record_dir=record_dir,
        record_rotate_s=record_rotate_s,
        record_rotate_mb=record_rotate_mb,
    )
    driver = ScenarioDriver(gateway, scenario, save_step_s=save_step_s)
    gateway.program = driver
    if progress is not None:
        gateway.on_status = lambda _status: progress(driver.progress())
    gateway.run()
    if not driver.done:
        driver.stop(gateway.clock.bench_time_s)
    if progress is not None:
        progress(1.0)
    return result_of(driver)
