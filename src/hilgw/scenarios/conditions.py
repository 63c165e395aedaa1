"""Conditions on the bench's values: waits, fault triggers and assertions use them.

A condition names a value (an SCP channel as the bench measures it, e.g.
``n_fr_pickup_1_rpm``, or a plant or gateway quantity, e.g. ``n_fr_rpm``) and a band:
``above``, ``below`` or ``within [low, high]``; ``for_s`` asks that it hold that long
without a break. ``all``/``any`` combine conditions.
"""

from __future__ import annotations

from collections.abc import Callable

from pydantic import Field, model_validator

from hilgw.schema import NonNegativeFloat, StrictModel

Reader = Callable[[], float]
Resolver = Callable[[str], Reader]


class Condition(StrictModel):
    """A value against a band, or a combination of conditions."""

    value: str | None = Field(None, description="channel or quantity name")
    above: float | None = None
    below: float | None = None
    within: tuple[float, float] | None = None
    for_s: NonNegativeFloat = 0.0
    all: list[Condition] | None = None
    any: list[Condition] | None = None

    @model_validator(mode="after")
    def _check_form(self) -> Condition:
        combined = self.all is not None or self.any is not None
        if combined:
            if self.value is not None or (self.all is not None and self.any is not None):
                raise ValueError("give one of value, all and any")
            return self
        if self.value is None:
            raise ValueError("a condition names a value (or combines others with all/any)")
        bands = [b for b in (self.above, self.below, self.within) if b is not None]
        if len(bands) == 0:
            raise ValueError(f"the condition on '{self.value}' needs above, below or within")
        if self.within is not None and self.within[0] > self.within[1]:
            raise ValueError(f"within: lower limit {self.within[0]} above {self.within[1]}")
        return self

    def names(self) -> list[str]:
        """Every value name the condition reads."""
        if self.value is not None:
            return [self.value]
        return [name for part in (self.all or self.any or []) for name in part.names()]

    def describe(self) -> str:
        """A short human reading, for reports and failure messages."""
        if self.all is not None:
            return " and ".join(f"({c.describe()})" for c in self.all)
        if self.any is not None:
            return " or ".join(f"({c.describe()})" for c in self.any)
        text = f"{self.value} {band_text(self.above, self.below, self.within)}"
        return f"{text} for {self.for_s:g} s" if self.for_s else text


def band_text(above: float | None, below: float | None, within: tuple[float, float] | None) -> str:
    """A band as people write it: ``> 5``, ``< 9``, ``in [1, 2]``, joined by ``and``."""
    parts = []
    if above is not None:
        parts.append(f"> {above:g}")
    if below is not None:
        parts.append(f"< {below:g}")
    if within is not None:
        parts.append(f"in [{within[0]:g}, {within[1]:g}]")
    return " and ".join(parts)


def inside(value: float, above: float | None, below: float | None, within: object) -> bool:
    """True when ``value`` keeps every given limit (NaN keeps none)."""
    if value != value:  # NaN: a dropped-out channel satisfies no band
        return False
    if above is not None and not value > above:
        return False
    if below is not None and not value < below:
        return False
    return not (isinstance(within, tuple) and not within[0] <= value <= within[1])


class CompiledCondition:
    """A condition bound to the bench's values, evaluated once per cycle."""

    def __init__(self, condition: Condition, resolve: Resolver) -> None:
        self.condition = condition
        self.parts = [CompiledCondition(c, resolve) for c in condition.all or condition.any or []]
        self.read: Reader | None = resolve(condition.value) if condition.value else None
        self.since_s: float | None = None  # when the band started holding

    def holds(self, t_s: float) -> bool:
        """Evaluate at bench time ``t_s`` (call every cycle: ``for_s`` counts from here)."""
        c = self.condition
        if self.read is not None:
            now = inside(self.read(), c.above, c.below, c.within)
        elif c.all is not None:
            now = all([part.holds(t_s) for part in self.parts])  # every part keeps its timer
        else:
            now = any([part.holds(t_s) for part in self.parts])
        if not now:
            self.since_s = None
            return False
        if self.since_s is None:
            self.since_s = t_s
        return t_s - self.since_s + 1e-9 >= c.for_s
