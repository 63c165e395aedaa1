"""What the catalog stores and gives back, as typed records (never dicts read by key).

A run is registered at its start (:class:`RunStart`) and completed at its end
(:class:`RunEnd`); the catalog returns :class:`RunSummary` rows from a query and a whole
:class:`RunRecord` for one run. JSON parts that keep their producer's layout (the
resolved profile, a mode's ``summary.json`` entry, the timing health) stay plain data in
``detail``/``profile``/``timing`` fields; what the catalog filters and shows is typed.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any, Literal

#: how a run ended, as the code knows it; "ended without stop" is not stored: it is what
#: a run still marked running is shown as once its process is gone (see Catalog)
EndedHow = Literal["completed", "stopped", "failed", "tripped"]
ENDED_HOW: tuple[str, ...] = ("completed", "stopped", "failed", "tripped")
RUNNING = "running"
#: a running run writes its heartbeat this often
HEARTBEAT_S = 30.0
#: a running run whose heartbeat is older than this has ended without stop
STALE_S = 120.0
ENDED_WITHOUT_STOP = "ended without stop"


@dataclass(frozen=True)
class Verdict:
    """One assertion's verdict."""

    name: str
    step: str
    passed: bool
    message: str


@dataclass(frozen=True)
class ModeSummary:
    """One step of the per-mode summary; ``detail`` is its ``summary.json`` entry."""

    name: str
    checked: bool
    passed: bool
    detail: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class TheilResult:
    """One channel of a ``hilgw compare``: Theil's C_T (paper eq. 9) and its shares."""

    channel: str
    unit: str
    theil_u_pct: float | None
    bias_proportion: float | None
    variance_proportion: float | None
    covariance_proportion: float | None
    rmse: float | None
    deviation_theil_u_pct: float | None


@dataclass(frozen=True)
class Comparison:
    """A ``hilgw compare`` that read a CSV of this run (as ``role``)."""

    role: str  # measured, simulated
    measured: str
    simulated: str
    wall_s: float
    channels: tuple[TheilResult, ...]


@dataclass(frozen=True)
class RunFile:
    """A file the run wrote, with its size when it was seen."""

    path: str
    bytes: int


@dataclass(frozen=True)
class RunStart:
    """What is known when a run starts."""

    command: str  # run, simulate
    bench_id: str
    bench_name: str
    profile_hash: str
    profile: dict[str, Any]
    scenario: str | None
    parameters: dict[str, Any]
    ambient_c: float | None
    controller: str  # internal, external
    transports: tuple[str, ...]  # the endpoint kinds the bench serves
    host: str
    pid: int
    started_wall_s: float
    folders: tuple[str, ...]  # where its files go: --out, --record, --junit's folder
    bench_start_s: float = 0.0


@dataclass(frozen=True)
class RunEnd:
    """What is known when a run ends."""

    ended_how: EndedHow
    ended_wall_s: float
    bench_end_s: float
    passed: bool | None = None  # None: no assertion was judged
    detail: str = ""
    ambient_c: float | None = None  # the ambient the run ran at, when known only now
    verdicts: tuple[Verdict, ...] = ()
    modes: tuple[ModeSummary, ...] = ()
    summary: dict[str, Any] | None = None  # the whole summary.json
    timing: dict[str, Any] | None = None  # the timing health
    files: tuple[RunFile, ...] = ()


@dataclass(frozen=True)
class RunSummary:
    """One row of ``hilgw runs list``; ``status`` is running, ended without stop, or how
    it ended."""

    id: str
    command: str
    bench_id: str
    bench_name: str
    scenario: str | None
    ambient_c: float | None
    controller: str
    started_wall_s: float
    ended_wall_s: float | None
    status: str
    passed: bool | None
    assertions: int = 0
    failed_assertions: int = 0

    def as_json(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True)
class RunRecord:
    """Everything the catalog holds about one run."""

    summary: RunSummary
    profile_hash: str
    profile: dict[str, Any]
    parameters: dict[str, Any]
    transports: tuple[str, ...]
    host: str
    pid: int
    bench_start_s: float
    bench_end_s: float | None
    heartbeat_wall_s: float | None
    end_detail: str
    folders: tuple[str, ...]
    verdicts: tuple[Verdict, ...]
    modes: tuple[ModeSummary, ...]
    timing: dict[str, Any] | None
    run_summary: dict[str, Any] | None
    files: tuple[RunFile, ...]
    comparisons: tuple[Comparison, ...]

    @property
    def id(self) -> str:
        return self.summary.id

    def as_json(self) -> dict[str, Any]:
        """The record as JSON-ready data (what ``hilgw runs export`` writes)."""
        data = asdict(self)
        summary = data.pop("summary")
        return {**summary, **data}


@dataclass(frozen=True)
class RunQuery:
    """The filters of ``hilgw runs list``; None: no filter on that field."""

    bench: str | None = None
    scenario: str | None = None
    passed: bool | None = None
    ambient_min_c: float | None = None
    ambient_max_c: float | None = None
    since_wall_s: float | None = None
    until_wall_s: float | None = None
    limit: int | None = None
