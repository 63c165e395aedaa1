"""The audit log's entry: the record that crosses layers (endpoints hand the gateway's
entries to the recorder and to Zenoh's ``meta/audit``; :mod:`hilgw.runtime.audit` makes
them), kept below both so an endpoint never imports the runtime."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Literal

Outcome = Literal["accepted", "repeated", "refused", "suppressed"]
OUTCOMES: tuple[Outcome, ...] = ("accepted", "repeated", "refused", "suppressed")
#: the columns of audit.csv, in :meth:`AuditEntry.row` order
CSV_HEADER = (
    "time_s",
    "wall_time",
    "source",
    "peer",
    "identity",
    "outcome",
    "commands",
    "reason",
    "detail",
    "repeats",
    "since_s",
)


@dataclass(frozen=True, slots=True)
class AuditEntry:
    """One line of the audit log.

    ``t_s`` is bench time, ``wall_time_s`` the host's clock (``time.time``) when it was
    logged. ``commands`` are the (name, value) pairs of an accepted command (the
    heartbeat left out). ``repeats``: for ``repeated``, the identical commands counted
    since the source's previous entry (from ``since_s`` to ``t_s``); for ``suppressed``,
    the refusals the rate limit did not log (from ``since_s``)."""

    t_s: float
    wall_time_s: float
    source: str
    peer: str
    identity: str
    outcome: Outcome
    commands: tuple[tuple[str, float], ...] = ()
    reason: str = ""
    detail: str = ""
    repeats: int = 0
    since_s: float = math.nan

    @property
    def commands_text(self) -> str:
        return " ".join(f"{name}={value!r}" for name, value in self.commands)

    def row(self) -> list[str]:
        """The entry as audit.csv's columns (wall time in ISO 8601 UTC)."""
        wall = time.strftime("%Y-%m-%dT%H:%M:%S", time.gmtime(self.wall_time_s))
        wall += f".{int(self.wall_time_s % 1.0 * 1000):03d}Z"
        since = "" if math.isnan(self.since_s) else repr(self.since_s)
        return [
            repr(self.t_s),
            wall,
            self.source,
            self.peer,
            self.identity,
            self.outcome,
            self.commands_text,
            self.reason,
            self.detail,
            str(self.repeats),
            since,
        ]

    def as_dict(self) -> dict[str, object]:
        """The entry as JSON values (the Zenoh ``meta/audit`` answer)."""
        return {
            "t_s": self.t_s,
            "wall_time_s": self.wall_time_s,
            "source": self.source,
            "peer": self.peer,
            "identity": self.identity,
            "outcome": self.outcome,
            "commands": dict(self.commands),
            "reason": self.reason,
            "detail": self.detail,
            "repeats": self.repeats,
            "since_s": None if math.isnan(self.since_s) else self.since_s,
        }
