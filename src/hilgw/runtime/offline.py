"""Offline runs: a timeline through the bench as fast as possible ("fast" time mode).

The bench control system of the paper (§4.1) lives here: at each step it converts the
program's +15 °C setpoints to the run's ambient and hands them to the governor and the
loading-system controller. Rows are saved every save step, from start to stop.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

from hilgw.errors import ScenarioError
from hilgw.runtime.bench import Bench
from hilgw.runtime.settings import SimulationSettings
from hilgw.scenarios.timeline import Band, Conversion, Step, Timeline

RECORD_EXTRA = ("time_s", "step_index", "n_fr_set_rpm", "torque_demand_knm", "n_t_set_rpm")


@dataclass(frozen=True, slots=True)
class StepWindow:
    """Where a step ran, and its bands converted to the run's ambient."""

    index: int
    name: str
    start_s: float
    end_s: float
    settle_s: float | None
    speed_rpm: Band | None
    torque_knm: Band | None
    power_kw: Band | None
    at_most: dict[str, float]


@dataclass(slots=True)
class RunRecord:
    """Everything a run saved: one row per save step."""

    timeline_name: str
    ambient_c: float
    columns: list[str]
    rows: list[list[float]] = field(default_factory=list)
    windows: list[StepWindow] = field(default_factory=list)
    solver_steps: int = 0
    wall_s: float = 0.0

    def column(self, name: str) -> list[float]:
        """All saved values of one column."""
        k = self.columns.index(name)
        return [row[k] for row in self.rows]

    @property
    def realtime_factor(self) -> float:
        """Bench seconds per wall second."""
        sim_s = self.rows[-1][0] if self.rows else 0.0
        return sim_s / self.wall_s if self.wall_s > 0 else float("inf")


def apply_step(bench: Bench, step: Step, conversion: Conversion) -> None:
    """Hand one step's setpoints, converted to the run's ambient, to the controllers."""
    gov = step.governor
    if gov is not None:
        value = {
            "off": 0.0,
            "angle": gov.angle_deg or 0.0,
            "n_t": (gov.n_t_rpm or 0.0) * conversion.speed,
            "power": (gov.power_kw or 0.0) * conversion.power,
        }[gov.mode]
        bench.governor.set_mode(gov.mode, value, gov.n_t_rate_rpm_s)
    dyno = step.dynamometer
    if dyno is not None:
        bench.dyno.set_mode(
            dyno.mode,
            speed_rpm=(dyno.speed_rpm or 0.0) * conversion.speed,
            torque_nm=(dyno.torque_knm or 0.0) * 1000.0,
            power_w=(dyno.power_kw or 0.0) * 1000.0 * conversion.power,
            speed_rate_rpm_s=dyno.speed_rate_rpm_s,
        )


def _window(index: int, step: Step, start_s: float, conversion: Conversion) -> StepWindow:
    check = step.check
    return StepWindow(
        index=index,
        name=step.name,
        start_s=start_s,
        end_s=start_s + step.duration_s,
        settle_s=check.settle_s if check else None,
        speed_rpm=conversion.speed_band(check.speed_rpm) if check and check.speed_rpm else None,
        torque_knm=check.torque_knm if check else None,
        power_kw=conversion.power_band(check.power_kw) if check and check.power_kw else None,
        at_most=dict(check.at_most) if check else {},
    )


def run_timeline(
    bench: Bench,
    timeline: Timeline,
    save_step_s: float | None = None,
    progress: Callable[[float], None] | None = None,
) -> RunRecord:
    """Run every step of ``timeline`` on ``bench`` and return the saved rows."""
    settings = SimulationSettings(
        bench.dt_s, save_step_s or bench.profile.simulation.save_step_s, timeline.duration_s
    )
    ambient = timeline.ambient(bench.ambient)
    bench.set_ambient(ambient)
    conversion = Conversion(timeline.reference, ambient)
    plant = bench.plant
    columns = [*RECORD_EXTRA, *plant.snapshot().keys()]
    for index, step in enumerate(timeline.steps):
        for name in step.check.at_most if step.check else ():
            if name not in columns:
                raise ScenarioError(
                    f"unknown column '{name}' (known: {', '.join(columns)})",
                    field=f"steps.{index}.check.at_most",
                )
    record = RunRecord(timeline.name, ambient.temperature_c, columns)
    save_every = settings.save_every
    total_steps = sum(round(step.duration_s / bench.dt_s) for step in timeline.steps)
    started = time.perf_counter()
    done = 0
    for index, step in enumerate(timeline.steps):
        record.windows.append(_window(index, step, bench.time_s, conversion))
        apply_step(bench, step, conversion)
        for _ in range(round(step.duration_s / bench.dt_s)):
            saving = bench.steps % save_every == 0
            bench.step()
            if saving:  # the state the step started from, with the commands it applied
                record.rows.append(_row(bench, index, bench.time_s - bench.dt_s, evaluated=True))
            done += 1
        if progress is not None:
            progress(done / total_steps)
    record.rows.append(_row(bench, len(timeline.steps) - 1, bench.time_s, evaluated=False))
    record.solver_steps = done
    record.wall_s = time.perf_counter() - started
    return record


def _row(bench: Bench, step_index: int, time_s: float, *, evaluated: bool) -> list[float]:
    governor = bench.governor
    extra = [
        time_s,
        float(step_index),
        bench.dyno.speed_ref.value,
        bench.torque_demand_nm / 1000.0,
        governor.n_t_ref.value if governor.mode in ("n_t", "power") else 0.0,
    ]
    plant = bench.plant
    values = plant.snapshot_evaluated() if evaluated else plant.snapshot()
    return extra + list(values.values())
