"""The run catalog: one SQLAlchemy Core schema on SQLite (embedded) or PostgreSQL (a hall).

Opened by URL: a path or ``sqlite:///...`` is a SQLite file (created with its folder),
``postgresql://...`` a PostgreSQL database reached through psycopg. Opening migrates the
schema up to the current version, serialised against other processes opening it at once
(SQLite: ``BEGIN IMMEDIATE``; PostgreSQL: an advisory lock). SQLite runs in WAL mode with a
busy timeout, so two runs that finish at once wait for each other instead of failing.

A run still marked running is shown as "ended without stop" when its process is gone:
on this host, when its pid is no longer alive (or a zombie); on any host, when its
heartbeat (written every :data:`HEARTBEAT_S`) is older than :data:`STALE_S`.
"""

from __future__ import annotations

import json
import os
import socket
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import asdict
from pathlib import Path
from typing import Any

import sqlalchemy as sa

from hilgw.catalog import schema
from hilgw.catalog.records import (
    ENDED_WITHOUT_STOP,
    RUNNING,
    STALE_S,
    Comparison,
    ModeSummary,
    RunEnd,
    RunFile,
    RunQuery,
    RunRecord,
    RunStart,
    RunSummary,
    TheilResult,
    Verdict,
)
from hilgw.errors import ConfigError

#: the advisory lock key PostgreSQL openers take while migrating ("hilg")
_PG_LOCK_KEY = 0x68696C67
#: a catalog server that does not answer within this is not there (the run goes on)
CONNECT_TIMEOUT_S = 5


def engine_url(url: str) -> str:
    """The SQLAlchemy URL of a ``--catalog`` value (a path, sqlite:/// or postgresql://)."""
    if url.startswith(("postgresql://", "postgres://")):
        return "postgresql+psycopg://" + url.split("://", 1)[1]
    if url.startswith("postgresql+psycopg://"):
        return url
    if url.startswith("sqlite:///"):
        path = Path(url.removeprefix("sqlite:///"))
    elif "://" in url:
        raise ConfigError(
            f"{url!r}: not a catalog URL (a path, sqlite:///FILE or postgresql://...)",
            source="--catalog",
        )
    else:
        path = Path(url).expanduser()
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"cannot create {path.parent}: {exc}", source="--catalog") from None
    return f"sqlite:///{path.absolute()}"


def _sqlite_engine(url: str) -> sa.Engine:
    engine = sa.create_engine(url, connect_args={"timeout": 30.0})

    @sa.event.listens_for(engine, "connect")
    def _connect(dbapi_connection: Any, _record: Any) -> None:
        dbapi_connection.isolation_level = None  # transactions begin as below, not lazily
        cursor = dbapi_connection.cursor()
        cursor.execute("PRAGMA journal_mode=WAL")
        cursor.execute("PRAGMA synchronous=NORMAL")
        cursor.execute("PRAGMA foreign_keys=ON")
        cursor.close()

    @sa.event.listens_for(engine, "begin")
    def _begin(connection: sa.Connection) -> None:
        # take the write lock first: a reader that upgrades later cannot wait for it
        connection.exec_driver_sql("BEGIN IMMEDIATE")

    return engine


class Catalog:
    """A run catalog; safe for several processes at once, one per process is enough."""

    def __init__(self, url: str) -> None:
        self.url = url
        target = engine_url(url)
        self.dialect = "sqlite" if target.startswith("sqlite") else "postgresql"
        if self.dialect == "sqlite":
            self.engine = _sqlite_engine(target)
        else:
            self.engine = sa.create_engine(
                target, connect_args={"connect_timeout": CONNECT_TIMEOUT_S}, pool_pre_ping=True
            )
        self.host = socket.gethostname()
        with self._write() as connection:
            if self.dialect == "postgresql":
                connection.execute(sa.text(f"SELECT pg_advisory_xact_lock({_PG_LOCK_KEY})"))
            version = schema.current_version(connection)
            if version > schema.SCHEMA_VERSION:
                raise ConfigError(
                    f"the catalog is at schema version {version}, this hilgw knows "
                    f"{schema.SCHEMA_VERSION}: update hilgw",
                    source=url,
                )
            schema.migrate(connection)

    def close(self) -> None:
        self.engine.dispose()

    def __enter__(self) -> Catalog:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()

    @contextmanager
    def _write(self) -> Iterator[sa.Connection]:
        with self.engine.begin() as connection:
            yield connection

    def version(self) -> int:
        with self.engine.connect() as connection:
            return schema.current_version(connection)

    # -- writing --

    def start(self, run: RunStart, run_id: str | None = None) -> str:
        """Register a run at its start (state running); returns its id."""
        import uuid

        new_id = run_id or uuid.uuid4().hex
        with self._write() as connection:
            connection.execute(
                sa.insert(schema.RUNS).values(
                    id=new_id,
                    command=run.command,
                    bench_id=run.bench_id,
                    bench_name=run.bench_name,
                    profile_hash=run.profile_hash,
                    profile_json=_dumps(run.profile),
                    scenario=run.scenario,
                    parameters_json=_dumps(run.parameters),
                    ambient_c=run.ambient_c,
                    controller=run.controller,
                    transports=",".join(run.transports),
                    host=run.host,
                    pid=run.pid,
                    started_wall_s=run.started_wall_s,
                    bench_start_s=run.bench_start_s,
                    state="running",
                    end_detail="",
                    folders_json=_dumps(list(run.folders)),
                    heartbeat_wall_s=run.started_wall_s,
                )
            )
        return new_id

    def heartbeat(self, run_id: str, wall_s: float | None = None) -> None:
        with self._write() as connection:
            connection.execute(
                sa.update(schema.RUNS)
                .where(schema.RUNS.c.id == run_id)
                .values(heartbeat_wall_s=time.time() if wall_s is None else wall_s)
            )

    def finish(self, run_id: str, end: RunEnd) -> None:
        """Complete a run's record at its end: how it ended, verdicts, summary, files."""
        values: dict[str, Any] = {
            "state": "ended",
            "ended_how": end.ended_how,
            "end_detail": end.detail,
            "ended_wall_s": end.ended_wall_s,
            "bench_end_s": end.bench_end_s,
            "passed": end.passed,
            "summary_json": None if end.summary is None else _dumps(end.summary),
            "timing_json": None if end.timing is None else _dumps(end.timing),
            "heartbeat_wall_s": end.ended_wall_s,
        }
        if end.ambient_c is not None:
            values["ambient_c"] = end.ambient_c
        with self._write() as connection:
            connection.execute(
                sa.update(schema.RUNS).where(schema.RUNS.c.id == run_id).values(**values)
            )
            for table in (schema.VERDICTS, schema.MODES, schema.FILES):
                connection.execute(sa.delete(table).where(table.c.run_id == run_id))
            if end.verdicts:
                connection.execute(
                    sa.insert(schema.VERDICTS),
                    [
                        {"run_id": run_id, "seq": k, **asdict(verdict)}
                        for k, verdict in enumerate(end.verdicts)
                    ],
                )
            if end.modes:
                connection.execute(
                    sa.insert(schema.MODES),
                    [
                        {
                            "run_id": run_id,
                            "seq": k,
                            "name": mode.name,
                            "checked": mode.checked,
                            "passed": mode.passed,
                            "detail_json": _dumps(mode.detail),
                        }
                        for k, mode in enumerate(end.modes)
                    ],
                )
            if end.files:
                connection.execute(
                    sa.insert(schema.FILES),
                    [{"run_id": run_id, "path": f.path, "bytes": f.bytes} for f in end.files],
                )

    def add_comparison(self, run_id: str, comparison: Comparison) -> None:
        """Attach a ``hilgw compare``'s Theil results to a run."""
        with self._write() as connection:
            connection.execute(
                sa.insert(schema.COMPARISONS).values(
                    run_id=run_id,
                    role=comparison.role,
                    measured=comparison.measured,
                    simulated=comparison.simulated,
                    wall_s=comparison.wall_s,
                    channels_json=_dumps([asdict(c) for c in comparison.channels]),
                )
            )

    # -- reading --

    def runs(self, query: RunQuery | None = None) -> list[RunSummary]:
        """The runs that match, newest first."""
        query = query or RunQuery()
        runs = schema.RUNS
        verdicts = schema.VERDICTS
        # per matching run, an index lookup on verdicts' key (run_id, seq): aggregating
        # every verdict first and joining cost 200 ms over 10,000 runs on PostgreSQL
        counted = (
            sa.select(sa.func.count())
            .where(verdicts.c.run_id == runs.c.id)
            .scalar_subquery()
            .label("n")
        )
        failed = (
            sa.select(sa.func.count())
            .where(verdicts.c.run_id == runs.c.id, verdicts.c.passed == sa.false())
            .scalar_subquery()
            .label("failed")
        )
        select = sa.select(*_summary_columns(), counted, failed)
        conditions: list[sa.ColumnElement[bool]] = []
        if query.bench is not None:
            conditions.append(runs.c.bench_id == query.bench)
        if query.scenario is not None:
            conditions.append(runs.c.scenario == query.scenario)
        if query.passed is not None:
            conditions.append(runs.c.passed == query.passed)
        if query.ambient_min_c is not None:
            conditions.append(runs.c.ambient_c >= query.ambient_min_c)
        if query.ambient_max_c is not None:
            conditions.append(runs.c.ambient_c <= query.ambient_max_c)
        if query.since_wall_s is not None:
            conditions.append(runs.c.started_wall_s >= query.since_wall_s)
        if query.until_wall_s is not None:
            conditions.append(runs.c.started_wall_s < query.until_wall_s)
        select = select.where(*conditions).order_by(runs.c.started_wall_s.desc(), runs.c.id.desc())
        if query.limit is not None:
            select = select.limit(query.limit)
        with self.engine.connect() as connection:
            rows = connection.execute(select).all()
        return [self._summary(row._mapping) for row in rows]

    def resolve(self, prefix: str) -> str:
        """The id a (short) prefix names; raises ConfigError when none or several do."""
        if not prefix or any(c not in "0123456789abcdef" for c in prefix.lower()):
            raise ConfigError(f"{prefix!r} is not a run id (hexadecimal)", source="RUN")
        runs = schema.RUNS
        with self.engine.connect() as connection:
            ids = (
                connection.execute(
                    sa.select(runs.c.id).where(runs.c.id.startswith(prefix.lower())).limit(5)
                )
                .scalars()
                .all()
            )
        if not ids:
            raise ConfigError(f"no run {prefix} in the catalog {self.url}", source="RUN")
        if len(ids) > 1:
            raise ConfigError(
                f"{prefix} is the start of several runs ({', '.join(ids)}...): give more of it",
                source="RUN",
            )
        return str(ids[0])

    def get(self, run: str) -> RunRecord:
        """A whole run's record by id or unique prefix; files are scanned again while
        the run is not ended (a killed run's files are only on disk)."""
        run_id = self.resolve(run)
        with self.engine.connect() as connection:
            row = (
                connection.execute(sa.select(schema.RUNS).where(schema.RUNS.c.id == run_id))
                .one()
                ._mapping
            )
            verdicts = tuple(
                Verdict(name=r.name, step=r.step, passed=bool(r.passed), message=r.message)
                for r in connection.execute(
                    sa.select(schema.VERDICTS)
                    .where(schema.VERDICTS.c.run_id == run_id)
                    .order_by(schema.VERDICTS.c.seq)
                )
            )
            modes = tuple(
                ModeSummary(
                    name=r.name,
                    checked=bool(r.checked),
                    passed=bool(r.passed),
                    detail=json.loads(r.detail_json),
                )
                for r in connection.execute(
                    sa.select(schema.MODES)
                    .where(schema.MODES.c.run_id == run_id)
                    .order_by(schema.MODES.c.seq)
                )
            )
            files = tuple(
                RunFile(path=r.path, bytes=int(r.bytes))
                for r in connection.execute(
                    sa.select(schema.FILES)
                    .where(schema.FILES.c.run_id == run_id)
                    .order_by(schema.FILES.c.path)
                )
            )
            comparisons = tuple(
                Comparison(
                    role=r.role,
                    measured=r.measured,
                    simulated=r.simulated,
                    wall_s=float(r.wall_s),
                    channels=tuple(TheilResult(**c) for c in json.loads(r.channels_json)),
                )
                for r in connection.execute(
                    sa.select(schema.COMPARISONS)
                    .where(schema.COMPARISONS.c.run_id == run_id)
                    .order_by(schema.COMPARISONS.c.id)
                )
            )
            failed = sum(not v.passed for v in verdicts)
        folders = tuple(json.loads(row["folders_json"]))
        if row["state"] != "ended":
            files = scan_files(folders)
        summary = self._summary({**row, "n": len(verdicts), "failed": failed})
        return RunRecord(
            summary=summary,
            profile_hash=row["profile_hash"],
            profile=json.loads(row["profile_json"]),
            parameters=json.loads(row["parameters_json"]),
            transports=tuple(t for t in row["transports"].split(",") if t),
            host=row["host"],
            pid=int(row["pid"]),
            bench_start_s=float(row["bench_start_s"]),
            bench_end_s=row["bench_end_s"],
            heartbeat_wall_s=row["heartbeat_wall_s"],
            end_detail=row["end_detail"],
            folders=folders,
            verdicts=verdicts,
            modes=modes,
            timing=None if row["timing_json"] is None else json.loads(row["timing_json"]),
            run_summary=None if row["summary_json"] is None else json.loads(row["summary_json"]),
            files=files,
            comparisons=comparisons,
        )

    def runs_in_folder(self, folder: Path) -> list[str]:
        """The ids of runs that wrote into ``folder`` (how a compare finds its run)."""
        wanted = str(folder.resolve())
        runs = schema.RUNS
        with self.engine.connect() as connection:
            rows = connection.execute(
                sa.select(runs.c.id, runs.c.folders_json).where(
                    runs.c.folders_json.contains(json.dumps(wanted)[1:-1])
                )
            ).all()
        return [r.id for r in rows if wanted in json.loads(r.folders_json)]

    def _summary(self, row: Any) -> RunSummary:
        return RunSummary(
            id=row["id"],
            command=row["command"],
            bench_id=row["bench_id"],
            bench_name=row["bench_name"],
            scenario=row["scenario"],
            ambient_c=row["ambient_c"],
            controller=row["controller"],
            started_wall_s=float(row["started_wall_s"]),
            ended_wall_s=row["ended_wall_s"],
            status=self._status(row),
            passed=None if row["passed"] is None else bool(row["passed"]),
            assertions=int(row["n"] or 0),
            failed_assertions=int(row["failed"] or 0),
        )

    def _status(self, row: Any) -> str:
        if row["state"] == "ended":
            return str(row["ended_how"])
        beat = row["heartbeat_wall_s"]
        if beat is not None and time.time() - float(beat) > STALE_S:
            return ENDED_WITHOUT_STOP
        if row["host"] == self.host and not pid_alive(int(row["pid"])):
            return ENDED_WITHOUT_STOP
        return RUNNING


def _summary_columns() -> list[sa.Column[Any]]:
    c = schema.RUNS.c
    return [
        c.id,
        c.command,
        c.bench_id,
        c.bench_name,
        c.scenario,
        c.ambient_c,
        c.controller,
        c.started_wall_s,
        c.ended_wall_s,
        c.state,
        c.ended_how,
        c.passed,
        c.host,
        c.pid,
        c.heartbeat_wall_s,
    ]


def pid_alive(pid: int) -> bool:
    """Whether process ``pid`` runs on this host (a zombie, killed but not reaped, does not)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return True  # no /proc: the signal said it exists
    return stat.rpartition(")")[2].split()[0] != "Z"


def scan_files(folders: tuple[str, ...] | list[str]) -> tuple[RunFile, ...]:
    """Every file under the run's folders, with its size now."""
    found: dict[str, RunFile] = {}
    for folder in folders:
        root = Path(folder)
        if not root.is_dir():
            continue
        for path in sorted(root.rglob("*")):
            try:
                if path.is_file():
                    found[str(path)] = RunFile(path=str(path), bytes=path.stat().st_size)
            except OSError:
                continue
    return tuple(found[k] for k in sorted(found))


def _dumps(value: Any) -> str:
    from hilgw.results.json_values import without_nan

    return json.dumps(without_nan(value), sort_keys=True, default=str)
