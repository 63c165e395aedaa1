"""The bench control system of a live run: hands a timeline's steps to the internal
controllers when bench time reaches them (the offline runner does the same in bulk)."""

from __future__ import annotations

from hilgw.runtime.bench import Bench
from hilgw.runtime.offline import apply_step
from hilgw.scenarios.timeline import Conversion, Timeline


class ProgramDriver:
    """Applies each step of ``timeline`` at its start time; ``done`` after the last."""

    def __init__(self, bench: Bench, timeline: Timeline) -> None:
        self.bench = bench
        self.timeline = timeline
        ambient = timeline.ambient(bench.ambient)
        bench.set_ambient(ambient)
        self.conversion = Conversion(timeline.reference, ambient)
        starts = []
        t = 0.0
        for step in timeline.steps:
            starts.append(t)
            t += step.duration_s
        self.starts = starts
        self.end_s = t
        self.next_index = 0

    @property
    def done(self) -> bool:
        return self.next_index >= len(self.timeline.steps)

    def current_step(self) -> str:
        index = max(self.next_index - 1, 0)
        return self.timeline.steps[index].name

    def update(self, t_s: float) -> None:
        """Apply every step whose start has come."""
        while not self.done and t_s + 1e-9 >= self.starts[self.next_index]:
            apply_step(self.bench, self.timeline.steps[self.next_index], self.conversion)
            self.next_index += 1
