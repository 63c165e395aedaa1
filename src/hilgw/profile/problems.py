"""A located profile problem and the error that carries every one of them.

Below the loader (which reports schema errors with their lines) and the validation pass
(:mod:`hilgw.validation`, which adds the generated views' and the steps' problems).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from hilgw.errors import ConfigError


@dataclass(frozen=True, slots=True)
class Problem:
    """One problem: where (file, 1-based line if known, dotted field) and what."""

    source: str
    line: int | None
    field: str
    message: str

    def __str__(self) -> str:
        where = self.source if self.line is None else f"{self.source}:{self.line}"
        return f"{where}: {self.field or '<root>'}: {self.message}"


class ProfileError(ConfigError):
    """A profile refused, with every :class:`Problem` found, one a line.

    A :class:`ConfigError` like every refusal (``source``, ``field``, ``problems`` as
    (field, message) pairs, as callers and tests read them), whose text gives each
    problem's file and line too.
    """

    def __init__(self, source: str, found: Sequence[Problem]) -> None:
        if not found:
            raise ValueError("ProfileError needs at least one problem")
        self.located = list(found)
        first = self.located[0]
        super().__init__(
            first.message,
            source=source,
            field=first.field,
            problems=[(p.field, p.message) for p in self.located],
        )
        self.line = first.line
        self.args = (self.report(),)

    def report(self) -> str:
        """The problems as text: one line, or a count and then one line each."""
        if len(self.located) == 1:
            return str(self.located[0])
        lines = [f"{self.source}: {len(self.located)} problems"]
        lines += [f"  {problem}" for problem in self.located]
        return "\n".join(lines)
