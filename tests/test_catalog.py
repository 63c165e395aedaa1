"""The run catalog (issue 20, item 1): the same tests on SQLite and on a real PostgreSQL
server started for the session (initdb in a temporary folder, a free loopback port)."""

from __future__ import annotations

import json
import os
import random
import socket
import subprocess
import sys
import textwrap
import time
from dataclasses import replace

import pytest
import sqlalchemy as sa

from catalog_fixtures import postgres, url
from hilgw.catalog import schema
from hilgw.catalog.records import (
    ENDED_WITHOUT_STOP,
    STALE_S,
    Comparison,
    ModeSummary,
    RunEnd,
    RunFile,
    RunQuery,
    RunStart,
    TheilResult,
    Verdict,
)
from hilgw.catalog.store import Catalog, engine_url
from hilgw.errors import ConfigError

__all__ = ["postgres", "url"]  # the fixtures, used by name

DAY_S = 86_400.0
T0 = 1_790_000_000.0  # 2026-09-21: the generated runs start from here


def start_record(**changes: object) -> RunStart:
    run = RunStart(
        command="simulate",
        bench_id="hall-1",
        bench_name="bench one",
        profile_hash="ab" * 32,
        profile={"bench": {"id": "hall-1"}},
        scenario="quick-tour",
        parameters={"p": 1.0},
        ambient_c=15.0,
        controller="internal",
        transports=("can", "modbus"),
        host="testhost",
        pid=1,
        started_wall_s=T0,
        folders=(),
    )
    return replace(run, **changes)  # type: ignore[arg-type]


def end_record(passed: bool | None = True, **changes: object) -> RunEnd:
    verdicts = (
        Verdict(name="speed", step="nominal", passed=True, message="ok"),
        Verdict(name="power", step="nominal", passed=bool(passed), message="mean 12000"),
    )
    end = RunEnd(
        ended_how="completed" if passed else "failed",
        ended_wall_s=T0 + 60.0,
        bench_end_s=45.0,
        passed=passed,
        verdicts=verdicts if passed is not None else (),
        modes=(ModeSummary(name="nominal", checked=True, passed=bool(passed), detail={"n": 1}),),
        summary={"passed": passed},
        timing={"overruns": 0, "lateness_p99_s": 0.0001},
        files=(RunFile(path="/x/run.csv", bytes=10),),
    )
    return replace(end, **changes)  # type: ignore[arg-type]


def test_a_run_reads_back_as_registered(url: str) -> None:
    with Catalog(url) as catalog:
        # this process on this host, just started: running
        me = start_record(host=socket.gethostname(), pid=os.getpid(), started_wall_s=time.time())
        run_id = catalog.start(me)
        assert catalog.runs()[0].status == "running"
        catalog.finish(run_id, end_record())
        theil = TheilResult("n_t_rpm", "rpm", 0.03, 0.1, 0.2, 0.7, 5.0, 1.2)
        catalog.add_comparison(run_id, Comparison("measured", "a.csv", "b.csv", T0, (theil,)))
        record = catalog.get(run_id[:8])
    assert record.id == run_id
    assert record.summary.status == "completed"
    assert record.summary.passed is True
    assert (record.summary.assertions, record.summary.failed_assertions) == (2, 0)
    assert record.verdicts == end_record().verdicts
    assert record.modes == end_record().modes
    assert record.files == (RunFile(path="/x/run.csv", bytes=10),)
    assert record.transports == ("can", "modbus")
    assert record.parameters == {"p": 1.0}
    assert record.timing == {"overruns": 0, "lateness_p99_s": 0.0001}
    assert record.comparisons[0].channels == (theil,)
    exported = record.as_json()
    assert exported["id"] == run_id and exported["verdicts"][1]["message"] == "mean 12000"
    json.dumps(exported)  # JSON-ready as it is


def test_run_ids_resolve_by_unique_prefix(url: str) -> None:
    with Catalog(url) as catalog:
        first = catalog.start(start_record(), run_id="abc111" + "0" * 26)
        catalog.start(start_record(), run_id="abc222" + "0" * 26)
        assert catalog.resolve("abc1") == first
        with pytest.raises(ConfigError, match="several runs"):
            catalog.resolve("abc")
        with pytest.raises(ConfigError, match="no run fff"):
            catalog.resolve("fff")
        with pytest.raises(ConfigError, match="not a run id"):
            catalog.resolve("x'; drop")


def test_a_version_1_catalog_is_upgraded(url: str) -> None:
    engine = sa.create_engine(engine_url(url))
    v1 = schema.tables_at(1)
    assert "comparisons" not in v1.tables
    assert "heartbeat_wall_s" not in v1.tables["runs"].columns
    with engine.begin() as connection:
        schema.migrate(connection, up_to=1)
        row = {c.name: getattr(start_record(), c.name, None) for c in v1.tables["runs"].columns}
        row.update(
            id="1" * 32,
            profile_json="{}",
            parameters_json="{}",
            transports="can",
            folders_json="[]",
            state="ended",
            ended_how="completed",
            end_detail="",
            passed=True,
        )
        connection.execute(sa.insert(v1.tables["runs"]).values(**row))
    with engine.connect() as connection:
        assert schema.current_version(connection) == 1
    engine.dispose()
    with Catalog(url) as catalog:
        assert catalog.version() == schema.SCHEMA_VERSION == 2
        old = catalog.get("1111")
        assert old.summary.status == "completed" and old.heartbeat_wall_s is None
        theil = TheilResult("n_fr_rpm", "rpm", 0.01, 0.0, 0.0, 1.0, 1.0, 0.5)
        catalog.add_comparison(old.id, Comparison("simulated", "m", "s", T0, (theil,)))
        assert catalog.get(old.id).comparisons[0].channels == (theil,)
    with Catalog(url) as again:  # opening an up-to-date catalog changes nothing
        assert again.version() == 2 and len(again.runs()) == 1


def generated(n: int, seed: int = 20) -> list[tuple[RunStart, RunEnd | None]]:
    """``n`` runs with known fields: three benches, three scenarios, some still running."""
    rng = random.Random(seed)
    runs: list[tuple[RunStart, RunEnd | None]] = []
    for _ in range(n):
        start = start_record(
            bench_id=rng.choice(("hall-1", "hall-2", "field")),
            scenario=rng.choice(("quick-tour", "table2-acceptance", None)),
            ambient_c=rng.choice((None, round(rng.uniform(-55.0, 45.0), 1), -40.0)),
            started_wall_s=T0 + rng.uniform(0.0, 30 * DAY_S),
            host="elsewhere",
        )
        fate = rng.random()
        end = None if fate < 0.1 else end_record(passed=fate < 0.6)
        runs.append((start, end))
    return runs


def matches(query: RunQuery, start: RunStart, end: RunEnd | None) -> bool:
    passed = None if end is None else end.passed
    ambient = start.ambient_c
    low, high = query.ambient_min_c, query.ambient_max_c
    return (
        (query.bench is None or start.bench_id == query.bench)
        and (query.scenario is None or start.scenario == query.scenario)
        and (query.passed is None or passed == query.passed)
        and (low is None or (ambient is not None and ambient >= low))
        and (high is None or (ambient is not None and ambient <= high))
        and (query.since_wall_s is None or start.started_wall_s >= query.since_wall_s)
        and (query.until_wall_s is None or start.started_wall_s < query.until_wall_s)
    )


QUERIES = (
    RunQuery(),
    RunQuery(bench="hall-2"),
    RunQuery(scenario="table2-acceptance", passed=True),
    RunQuery(passed=False),
    RunQuery(bench="hall-1", passed=True, ambient_max_c=-40.0),  # the question
    RunQuery(ambient_min_c=-10.0, ambient_max_c=10.0),
    RunQuery(since_wall_s=T0 + 10 * DAY_S, until_wall_s=T0 + 12 * DAY_S),
    RunQuery(bench="field", scenario="quick-tour", since_wall_s=T0 + 15 * DAY_S, passed=False),
    RunQuery(bench="nobody"),
)


def test_queries_return_exactly_the_matching_runs(url: str) -> None:
    runs = generated(300)
    with Catalog(url) as catalog:
        ids = []
        for start, end in runs:
            ids.append(catalog.start(start))
            if end is not None:
                catalog.finish(ids[-1], end)
        for query in QUERIES:
            found = catalog.runs(query)
            expected = {ids[k] for k, (s, e) in enumerate(runs) if matches(query, s, e)}
            assert {r.id for r in found} == expected, query
            assert [r.started_wall_s for r in found] == sorted(
                (r.started_wall_s for r in found), reverse=True
            )
        assert len(catalog.runs(RunQuery(limit=7))) == 7
        # the question has an answer in this sample
        assert catalog.runs(QUERIES[4])
        statuses = {r.status for r in catalog.runs()}
        # host "elsewhere", heartbeat at T0 (months old): the unended ones ended without stop
        assert statuses == {"completed", "failed", ENDED_WITHOUT_STOP}


def test_the_cli_filters_as_the_catalog_does(url: str, capsys: pytest.CaptureFixture[str]) -> None:
    from hilgw.cli import main

    runs = generated(120, seed=3)
    with Catalog(url) as catalog:
        ids = [catalog.start(start) for start, _ in runs]
        for run_id, (_, end) in zip(ids, runs, strict=True):
            if end is not None:
                catalog.finish(run_id, end)
    since = time.strftime("%Y-%m-%d", time.localtime(T0 + 5 * DAY_S))
    until = time.strftime("%Y-%m-%d", time.localtime(T0 + 20 * DAY_S))
    argv = ["runs", "list", "--catalog", url, "--json", "--bench", "hall-1", "--verdict"]
    argv += ["passed", "--ambient-min", "-50", "--since", since, "--until", until]
    assert main(argv) == 0
    listed = json.loads(capsys.readouterr().out)
    query = RunQuery(
        bench="hall-1",
        passed=True,
        ambient_min_c=-50.0,
        since_wall_s=time.mktime(time.strptime(since, "%Y-%m-%d")),
        until_wall_s=time.mktime(time.strptime(until, "%Y-%m-%d")),
    )
    expected = {ids[k] for k, (s, e) in enumerate(runs) if matches(query, s, e)}
    assert expected and {run["id"] for run in listed} == expected
    assert all(run["passed"] is True and run["bench_id"] == "hall-1" for run in listed)


def test_a_stale_heartbeat_on_another_host_is_ended_without_stop(url: str) -> None:
    now = time.time()
    with Catalog(url) as catalog:
        fresh = catalog.start(start_record(host="elsewhere", started_wall_s=now))
        stale = catalog.start(start_record(host="elsewhere", started_wall_s=now - 2 * STALE_S))
        catalog.heartbeat(stale, now - STALE_S - 5.0)
        status = {r.id: r.status for r in catalog.runs()}
    assert status == {fresh: "running", stale: ENDED_WITHOUT_STOP}


WRITER = textwrap.dedent(
    """
    import sys, time
    from hilgw.catalog.records import RunEnd, RunStart, Verdict
    from hilgw.catalog.store import Catalog
    url, name, count, go = sys.argv[1], sys.argv[2], int(sys.argv[3]), float(sys.argv[4])
    catalog = Catalog(url)
    while time.time() < go:
        time.sleep(0.001)
    for k in range(count):
        run = RunStart("simulate", name, name, "0" * 64, {}, "s", {}, 1.0, "internal", (),
                       "h", 1, time.time(), ())
        run_id = catalog.start(run)
        verdicts = tuple(Verdict(f"v{j}", "step", True, "ok") for j in range(5))
        catalog.finish(run_id, RunEnd("completed", time.time(), 1.0, True, verdicts=verdicts))
    catalog.close()
    """
)


def run_writers(url: str, benches: tuple[str, ...], count: int) -> None:
    """One process per bench id, each registering and finishing ``count`` runs, all
    starting at the same instant (1.5 s from now: after every interpreter is up)."""
    go = time.time() + 1.5
    writers = [
        subprocess.Popen(
            [sys.executable, "-c", WRITER, url, bench, str(count), str(go)],
            stderr=subprocess.PIPE,
            text=True,
        )
        for bench in benches
    ]
    for writer in writers:
        _, err = writer.communicate(timeout=120)
        assert writer.returncode == 0, err


def test_concurrent_writers_lose_nothing(url: str) -> None:
    with Catalog(url):
        pass  # created (and migrated) once; the writers also open it at once below
    run_writers(url, ("writer-0", "writer-1"), 25)
    with Catalog(url) as catalog:
        for k in range(2):
            runs = catalog.runs(RunQuery(bench=f"writer-{k}"))
            assert len(runs) == 25
            assert all(r.status == "completed" and r.assertions == 5 for r in runs)


def test_a_catalog_opened_by_two_processes_at_once_is_created_once(url: str) -> None:
    # both open the empty catalog (and migrate it) at about the same time
    run_writers(url, ("w0", "w1"), 3)
    with Catalog(url) as catalog:
        assert catalog.version() == 2 and len(catalog.runs()) == 6
