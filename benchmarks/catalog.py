"""Run catalog benchmark (issue 20): registering a run and a filtered query over 10,000.

For SQLite (a file in a temporary folder) and PostgreSQL (a server started here as the
tests start theirs: initdb in a temporary folder, a free loopback port), each measured
beside the bare driver (sqlite3, psycopg) doing the same work in the same run:

- register: a run's start (one row) and its finish (the row updated, 11 verdicts, 3
  modes, 5 files), two transactions, as ``hilgw simulate`` does; goal <= 50 ms.
- query: ``hilgw runs list --bench hall-1 --verdict passed --ambient-max -40`` over a
  catalog of 10,000 runs with 5 verdicts each (the list's verdict counts joined in);
  goal <= 100 ms.

Median and 95th percentile of the repetitions. Run: ``python benchmarks/catalog.py
[--runs 10000] [--repeat 50]``.
"""

from __future__ import annotations

import argparse
import json
import random
import sqlite3
import statistics
import tempfile
import time
import uuid
from collections.abc import Callable
from pathlib import Path
from typing import Any

import sqlalchemy as sa

from hilgw.catalog import schema
from hilgw.catalog.pgserver import PostgresServer
from hilgw.catalog.records import ModeSummary, RunEnd, RunFile, RunQuery, RunStart, Verdict
from hilgw.catalog.store import Catalog

QUERY = RunQuery(bench="hall-1", passed=True, ambient_max_c=-40.0)
T0 = 1_790_000_000.0


def start_record(rng: random.Random) -> RunStart:
    return RunStart(
        command="simulate",
        bench_id=rng.choice(("hall-1", "hall-2", "hall-3", "field")),
        bench_name="bench",
        profile_hash="ab" * 32,
        profile={"bench": {"id": "hall-1"}, "engine": {"rated_kw": 12000.0}},
        scenario=rng.choice(("quick-tour", "table2-acceptance")),
        parameters={},
        ambient_c=round(rng.uniform(-55.0, 45.0), 1),
        controller="internal",
        transports=("can", "modbus", "zenoh"),
        host="bench-host",
        pid=1234,
        started_wall_s=T0 + rng.uniform(0.0, 365 * 86_400.0),
        folders=("/data/runs/x",),
    )


def end_record(rng: random.Random) -> RunEnd:
    passed = rng.random() < 0.7
    return RunEnd(
        ended_how="completed" if passed else "failed",
        ended_wall_s=time.time(),
        bench_end_s=45.0,
        passed=passed,
        verdicts=tuple(
            Verdict(f"mode {k}: speed_rpm mean", f"mode {k}", True, "mean of n_fr_rpm 6500")
            for k in range(11)
        ),
        modes=tuple(
            ModeSummary(f"mode {k}", True, True, {"speed_rpm": {"mean": 6500.0}}) for k in range(3)
        ),
        summary={"passed": passed},
        timing={"overruns": 0},
        files=tuple(RunFile(f"/data/runs/x/f{k}", 1000) for k in range(5)),
    )


def fill(catalog: Catalog, count: int, rng: random.Random) -> None:
    """``count`` ended runs with 5 verdicts each, in bulk (the fill is not measured)."""
    runs, verdicts = [], []
    for _ in range(count):
        start = start_record(rng)
        run_id = uuid.uuid4().hex
        passed = rng.random() < 0.7
        runs.append(
            {
                "id": run_id,
                "command": "simulate",
                "bench_id": start.bench_id,
                "bench_name": "bench",
                "profile_hash": "ab" * 32,
                "profile_json": "{}",
                "scenario": start.scenario,
                "parameters_json": "{}",
                "ambient_c": start.ambient_c,
                "controller": "internal",
                "transports": "can",
                "host": "h",
                "pid": 1,
                "started_wall_s": start.started_wall_s,
                "ended_wall_s": start.started_wall_s + 60.0,
                "bench_start_s": 0.0,
                "bench_end_s": 45.0,
                "state": "ended",
                "ended_how": "completed" if passed else "failed",
                "end_detail": "",
                "passed": passed,
                "folders_json": "[]",
                "summary_json": None,
                "timing_json": None,
                "heartbeat_wall_s": start.started_wall_s + 60.0,
            }
        )
        verdicts += [
            {
                "run_id": run_id,
                "seq": k,
                "name": f"v{k}",
                "step": "s",
                "passed": True,
                "message": "ok",
            }
            for k in range(5)
        ]
    with catalog.engine.begin() as connection:
        connection.execute(sa.insert(schema.RUNS), runs)
        connection.execute(sa.insert(schema.VERDICTS), verdicts)


def timed(action: Callable[[], object], repeat: int) -> tuple[float, float]:
    """Median and 95th percentile of ``action``'s wall time, in ms."""
    samples = []
    for _ in range(repeat):
        started = time.perf_counter()
        action()
        samples.append(1000.0 * (time.perf_counter() - started))
    samples.sort()
    return statistics.median(samples), samples[min(len(samples) - 1, int(0.95 * len(samples)))]


INSERT_RUN = (
    "INSERT INTO runs (id, command, bench_id, bench_name, profile_hash, profile_json, "
    "scenario, parameters_json, ambient_c, controller, transports, host, pid, "
    "started_wall_s, bench_start_s, state, end_detail, folders_json, heartbeat_wall_s) "
    "VALUES ({p}, {p}, {p}, {p}, {p}, {p}, {p}, {p}, {p}, {p}, {p}, {p}, {p}, {p}, {p}, "
    "{p}, {p}, {p}, {p})"
)
FINISH_RUN = (
    "UPDATE runs SET state={p}, ended_how={p}, end_detail={p}, ended_wall_s={p}, "
    "bench_end_s={p}, passed={p}, summary_json={p}, timing_json={p}, heartbeat_wall_s={p} "
    "WHERE id={p}"
)
SELECT = (
    "SELECT runs.id, runs.command, runs.bench_id, runs.bench_name, runs.scenario, "
    "runs.ambient_c, runs.controller, runs.started_wall_s, runs.ended_wall_s, runs.state, "
    "runs.ended_how, runs.passed, runs.host, runs.pid, runs.heartbeat_wall_s, "
    "(SELECT count(*) FROM verdicts WHERE verdicts.run_id = runs.id) AS n, "
    "(SELECT count(*) FROM verdicts WHERE verdicts.run_id = runs.id AND NOT verdicts.passed) "
    "AS failed FROM runs WHERE runs.bench_id = {p} AND runs.passed = {p} "
    "AND runs.ambient_c <= {p} ORDER BY runs.started_wall_s DESC, runs.id DESC"
)


def transaction(connection: Any) -> Any:
    """One transaction, committed on leaving: psycopg's block, sqlite3's connection."""
    return connection.transaction() if hasattr(connection, "transaction") else connection


def bare_register(connection: Any, p: str, rng: random.Random) -> Callable[[], None]:
    """The same two transactions through the bare driver, on an open connection."""

    def register() -> None:
        start, end = start_record(rng), end_record(rng)
        run_id = uuid.uuid4().hex
        with transaction(connection):
            connection.execute(
                INSERT_RUN.format(p=p),
                (
                    run_id,
                    start.command,
                    start.bench_id,
                    start.bench_name,
                    start.profile_hash,
                    json.dumps(start.profile),
                    start.scenario,
                    json.dumps(start.parameters),
                    start.ambient_c,
                    start.controller,
                    ",".join(start.transports),
                    start.host,
                    start.pid,
                    start.started_wall_s,
                    0.0,
                    "running",
                    "",
                    json.dumps(list(start.folders)),
                    start.started_wall_s,
                ),
            )
        with transaction(connection):
            connection.execute(
                FINISH_RUN.format(p=p),
                (
                    "ended",
                    end.ended_how,
                    "",
                    end.ended_wall_s,
                    end.bench_end_s,
                    end.passed,
                    json.dumps(end.summary),
                    json.dumps(end.timing),
                    end.ended_wall_s,
                    run_id,
                ),
            )
            cursor = connection.cursor()
            cursor.executemany(
                f"INSERT INTO verdicts VALUES ({p}, {p}, {p}, {p}, {p}, {p})",
                [
                    (run_id, k, v.name, v.step, v.passed, v.message)
                    for k, v in enumerate(end.verdicts)
                ],
            )
            cursor.executemany(
                f"INSERT INTO modes VALUES ({p}, {p}, {p}, {p}, {p}, {p})",
                [
                    (run_id, k, m.name, m.checked, m.passed, json.dumps(m.detail))
                    for k, m in enumerate(end.modes)
                ],
            )
            cursor.executemany(
                f"INSERT INTO files VALUES ({p}, {p}, {p})",
                [(run_id, f.path, f.bytes) for f in end.files],
            )

    return register


def measure(name: str, url: str, connect: Callable[[], Any], p: str, args: Any) -> list[str]:
    rng = random.Random(20)
    with Catalog(url) as catalog:
        fill(catalog, args.runs, rng)

    rows = []
    opened = timed(lambda: Catalog(url).close(), args.repeat)  # what a run pays once
    with Catalog(url) as catalog:  # a run opens the catalog once, as hilgw does

        def register() -> None:
            catalog.finish(catalog.start(start_record(rng)), end_record(rng))

        ours = timed(register, args.repeat)
    connection = connect()
    bare = timed(bare_register(connection, p, rng), args.repeat)
    connection.close()
    bare_open = timed(lambda: connect().close(), args.repeat)
    rows.append(_row(name, "open the catalog", opened, bare_open, None))
    rows.append(_row(name, "register (start + finish)", ours, bare, 50.0))
    with Catalog(url) as catalog:
        found = len(catalog.runs(QUERY))
        ours = timed(lambda: catalog.runs(QUERY), args.repeat)
    connection = connect()
    bare_found = len(connection.execute(SELECT.format(p=p), ("hall-1", True, -40.0)).fetchall())
    bare = timed(
        lambda: connection.execute(SELECT.format(p=p), ("hall-1", True, -40.0)).fetchall(),
        args.repeat,
    )
    connection.close()
    assert found == bare_found, (found, bare_found)
    rows.append(_row(name, f"query {args.runs} runs ({found} found)", ours, bare, 100.0))
    return rows


def _row(
    name: str,
    what: str,
    ours: tuple[float, float],
    bare: tuple[float, float],
    goal_ms: float | None,
) -> str:
    goal = (
        "" if goal_ms is None else f"{goal_ms:6.0f}  " + ("ok" if ours[0] <= goal_ms else "MISSED")
    )
    return (
        f"{name:11s} {what:34s} {ours[0]:8.2f} {ours[1]:8.2f} {bare[0]:8.2f} {bare[1]:8.2f} {goal}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=10_000)
    parser.add_argument("--repeat", type=int, default=50)
    args = parser.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "runs.sqlite"
        rows += measure("SQLite", str(path), lambda: sqlite3.connect(path, timeout=30.0), "?", args)
    import psycopg

    server = PostgresServer()
    try:
        url = server.create_database("bench")
        rows += measure(
            "PostgreSQL", url, lambda: psycopg.connect(url, autocommit=True), "%s", args
        )
    finally:
        server.stop()
    print(
        f"{'catalog':11s} {'what':34s} {'ours ms':>8s} {'p95':>8s} {'bare ms':>8s} {'p95':>8s} "
        f"{'goal':>6s}"
    )
    for row in rows:
        print(row)


if __name__ == "__main__":
    main()
