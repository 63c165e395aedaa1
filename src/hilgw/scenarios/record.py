"""What a run saved: one row per save step, and the windows of its checked steps.

The rows are the plant's quantities (true values) plus the measured SCP channels a
scenario names (as ``scp.<channel>``), so reports can show a fault beside its effect.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from hilgw.scenarios.setpoints import Band

RECORD_EXTRA = ("time_s", "step_index", "n_fr_set_rpm", "torque_demand_knm", "n_t_set_rpm")


@dataclass(frozen=True, slots=True)
class StepWindow:
    """Where a step ran, and its settled-band check converted to the run's ambient."""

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
