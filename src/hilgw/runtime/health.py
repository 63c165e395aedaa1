"""The gateway's health record, captured on the cycle thread and formatted elsewhere.

A monitoring tool polls health every second, for hours. Building the record (status,
percentiles, every endpoint's counters, the newest events) and encoding it as JSON costs
a few hundred microseconds; done on the cycle thread per query, polling becomes a source
of jitter. So the cycle thread only *captures* a :class:`HealthSnapshot` (copies of
counters and of the two fixed-size timing histograms: a bounded copy whatever the
uptime), and the endpoint that answers the query formats it on its own worker thread
(:meth:`HealthSnapshot.to_json`).
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from typing import Any, TypedDict

from hilgw.results.json_values import finite, without_nan
from hilgw.runtime.events import GatewayEvent
from hilgw.runtime.timing import DurationStats, LatenessStats, work_summary

EVENTS_IN_HEALTH = 100


class TimingRecord(TypedDict):
    """The health record's ``timing``: the cycle counts as ints, the lateness and the
    work in ms as floats (None, JSON's null, before the first cycle). One typed record so
    the end-of-run ``timing:`` line and the status JSON print ``cycles=52814``, a count,
    and not ``52814.000``, and a reader of the JSON gets an integer where it counts."""

    cycles: int
    overruns: int
    lateness_p50_ms: float | None
    lateness_p99_ms: float | None
    lateness_max_ms: float | None
    work_p50_ms: float | None
    work_p99_ms: float | None
    work_max_ms: float | None
    work_cpu_p50_ms: float | None
    work_cpu_p99_ms: float | None
    work_cpu_max_ms: float | None
    max_drift_ms: float | None


@dataclass(slots=True)
class GatewayStatus:
    """What the status line, the status channels and the Zenoh status record show."""

    cycle: int
    bench_time_s: float
    time_mode: str
    controller: str
    waiting_for_controller: bool
    overruns: int
    rejected_commands: int
    watchdog_fired: bool
    protection_tripped: bool
    trip_cause: str
    active_faults: list[str]
    n_fr_rpm: float
    n_t_rpm: float
    torque_knm: float
    power_kw: float
    #: the internal controllers' modes (``off``, ``angle``, ``n_t``, ``power``; ``off``,
    #: ``speed``, ``torque``, ``power``, ``cubic``)
    governor_mode: str = ""
    dyno_mode: str = ""
    #: the operator who holds manual control ("" if none)
    manual_operator: str = ""
    #: the ICD's state (waiting, controlled, running, tripped: Gateway.bench_state); a
    #: watchdog with reaction hold or idle leaves the bench controlled, not tripped
    bench_state: str = ""
    #: the scenario program ("" if none), its step (1-based, 0 before the first) of
    #: ``program_steps``, that step's name, and whether it is over (done, stopped)
    program: str = ""
    program_step: int = 0
    program_steps: int = 0
    program_step_name: str = ""
    program_done: bool = False
    #: time.time() when the record was made: bench time to wall-clock time on one host
    wall_time_s: float = 0.0

    def line(self) -> str:
        wait = " waiting for controller heartbeat" if self.waiting_for_controller else ""
        trip = " WATCHDOG" if self.watchdog_fired else ""
        trip += f" TRIP {self.trip_cause}" if self.protection_tripped else ""
        trip += f" faults={','.join(self.active_faults)}" if self.active_faults else ""
        trip += f" MANUAL {self.manual_operator}" if self.manual_operator else ""
        return (
            f"t={self.bench_time_s:8.1f}s {self.time_mode} n_FR={self.n_fr_rpm:7.1f} "
            f"n_T={self.n_t_rpm:7.1f} rpm M={self.torque_knm:6.2f} kN*m "
            f"N={self.power_kw:8.1f} kW misses={self.overruns} "
            f"rejected={self.rejected_commands}{trip}{wait}"
        )


@dataclass(frozen=True, slots=True)
class HealthSnapshot:
    """Everything the health record shows, as copies taken at one cycle boundary."""

    status: GatewayStatus
    lateness: LatenessStats
    work: DurationStats
    work_cpu: DurationStats
    #: the largest |bench - wall time| at any cycle start so far (0 off the real-time clock)
    max_drift_s: float
    endpoints: dict[str, tuple[bool, dict[str, int]]]
    events: list[GatewayEvent]
    events_total: int
    events_suppressed: int
    events_evicted: int
    active_faults: dict[str, str]
    #: the RCP stream's lag, overruns and skipped samples
    acquisition: dict[str, int]
    #: the command audit log's counts (entries, dropped, suppressed ...:
    #: :meth:`hilgw.runtime.audit.AuditLog.counts`)
    audit: dict[str, int] = field(default_factory=dict)

    def timing(self) -> TimingRecord:
        """The cycle's counts and durations (percentiles computed here, not on the cycle
        thread)."""
        lateness = self.lateness.summary()
        work = work_summary(self.work)
        work_cpu = work_summary(self.work_cpu, "work_cpu")
        return TimingRecord(
            cycles=lateness["cycles"],
            overruns=lateness["overruns"],
            lateness_p50_ms=finite(lateness["lateness_p50_ms"]),
            lateness_p99_ms=finite(lateness["lateness_p99_ms"]),
            lateness_max_ms=finite(lateness["lateness_max_ms"]),
            work_p50_ms=finite(work["work_p50_ms"]),
            work_p99_ms=finite(work["work_p99_ms"]),
            work_max_ms=finite(work["work_max_ms"]),
            work_cpu_p50_ms=finite(work_cpu["work_cpu_p50_ms"]),
            work_cpu_p99_ms=finite(work_cpu["work_cpu_p99_ms"]),
            work_cpu_max_ms=finite(work_cpu["work_cpu_max_ms"]),
            max_drift_ms=finite(1000.0 * self.max_drift_s),
        )

    def as_dict(self) -> dict[str, Any]:
        """The health record (percentiles computed here, not on the cycle thread)."""
        return {
            "status": without_nan(asdict(self.status)),
            "timing": self.timing(),
            "endpoints": {
                kind: {"running": running, "counters": counters}
                for kind, (running, counters) in self.endpoints.items()
            },
            "events": [  # not asdict: it deep-copies, ten times slower
                {"t_s": event.t_s, "kind": event.kind, "text": event.text} for event in self.events
            ],
            "event_log": {
                "total": self.events_total,
                "suppressed": self.events_suppressed,
                "evicted": self.events_evicted,
            },
            "active_faults": self.active_faults,
            "acquisition": self.acquisition,
            "audit": self.audit,
        }

    def to_json(self) -> str:
        return json.dumps(self.as_dict())
