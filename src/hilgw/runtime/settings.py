"""Simulation settings of the paper §4.3: solver step <= save step <= simulation time."""

from __future__ import annotations

import math
from dataclasses import dataclass

from hilgw.errors import SimulationSettingsError


@dataclass(frozen=True, slots=True)
class SimulationSettings:
    """Validated on construction; violations raise :class:`SimulationSettingsError`."""

    solver_step_s: float
    save_step_s: float
    duration_s: float

    def __post_init__(self) -> None:
        for name in ("solver_step_s", "save_step_s", "duration_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise SimulationSettingsError(
                    f"must be a positive number, got {value!r}", field=name, source="<settings>"
                )
        if self.solver_step_s > self.save_step_s:
            raise SimulationSettingsError(
                f"solver step {self.solver_step_s} s is longer than the save step "
                f"{self.save_step_s} s (need solver step <= save step <= simulation time)",
                field="solver_step_s",
                source="<settings>",
            )
        if self.save_step_s > self.duration_s:
            raise SimulationSettingsError(
                f"save step {self.save_step_s} s is longer than the simulation time "
                f"{self.duration_s} s (need solver step <= save step <= simulation time)",
                field="save_step_s",
                source="<settings>",
            )
        ratio = self.save_step_s / self.solver_step_s
        if abs(ratio - round(ratio)) > 1e-9 * ratio:
            raise SimulationSettingsError(
                f"save step {self.save_step_s} s is not a whole multiple of the solver step "
                f"{self.solver_step_s} s",
                field="save_step_s",
                source="<settings>",
            )

    @property
    def save_every(self) -> int:
        """Solver steps per saved row."""
        return round(self.save_step_s / self.solver_step_s)
