"""How ``hilgw run``, ``simulate`` and ``compare`` register in the catalog.

Where: ``--catalog URL``, else ``$HILGW_CATALOG``, else
``$XDG_DATA_HOME/hilgw/runs.sqlite`` (``~/.local/share/hilgw/runs.sqlite``); ``none``
registers nothing. A catalog that cannot be opened or written (a bad URL, the server
down) never stops a run: the first failure is one warning on stderr, every failure is
counted (:attr:`Registration.failures`) and the run goes on unregistered. SQLAlchemy is
imported only when a catalog is used.
"""

from __future__ import annotations

import argparse
import os
import socket
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from hilgw.catalog.records import (
    HEARTBEAT_S,
    EndedHow,
    ModeSummary,
    RunEnd,
    RunFile,
    RunStart,
    Verdict,
)
from hilgw.profile.fingerprint import profile_hash

if TYPE_CHECKING:
    from hilgw.catalog.store import Catalog

ENVIRONMENT = "HILGW_CATALOG"
NONE = "none"


def default_catalog_url() -> str:
    """``$HILGW_CATALOG``, else the SQLite file in the user's data folder."""
    chosen = os.environ.get(ENVIRONMENT)
    if chosen:
        return chosen
    data = os.environ.get("XDG_DATA_HOME") or str(Path.home() / ".local" / "share")
    return str(Path(data) / "hilgw" / "runs.sqlite")


def catalog_url(value: str | None) -> str | None:
    """The catalog a command uses (``--catalog``'s value or the default); None: none."""
    url = value if value is not None else default_catalog_url()
    return None if url.strip().lower() == NONE else url


def shown_url(url: str) -> str:
    """The URL with its password masked: warnings and errors go to logs and terminals."""
    import re

    return re.sub(r"(://[^:/@]+):[^@]*@", r"\1:***@", url)


def add_catalog_argument(parser: argparse.ArgumentParser) -> None:
    """``--catalog URL``, shared by every command that writes or reads the catalog."""
    parser.add_argument(
        "--catalog",
        default=None,
        metavar="URL",
        help="the run catalog: a SQLite path or sqlite:///FILE, or postgresql://... "
        f"(default: ${ENVIRONMENT}, else $XDG_DATA_HOME/hilgw/runs.sqlite; none: no catalog)",
    )


def run_start(
    *,
    command: str,
    profile: Any,
    bench_id: str | None,
    scenario: str | None,
    parameters: dict[str, Any],
    ambient_c: float | None,
    controller: str,
    transports: tuple[str, ...],
    folders: tuple[Path | None, ...],
) -> RunStart:
    """The start record of a run from its profile (a pydantic model) and options."""
    resolved = profile.model_dump(mode="json")
    return RunStart(
        command=command,
        bench_id=bench_id or profile.bench.id,
        bench_name=profile.bench.name,
        profile_hash=profile_hash(resolved),
        profile=resolved,
        scenario=scenario,
        parameters=parameters,
        ambient_c=ambient_c,
        controller=controller,
        transports=transports,
        host=socket.gethostname(),
        pid=os.getpid(),
        started_wall_s=time.time(),
        folders=tuple(str(f.resolve()) for f in folders if f is not None),
    )


def start_ambient_c(ambient_c: float | None, scenario: Any, profile: Any) -> float:
    """The ambient a run starts at: the option's, else the scenario's, else the profile's
    (the order the scenario driver applies)."""
    if ambient_c is not None:
        return float(ambient_c)
    if scenario is not None and scenario.ambient_c is not None:
        return float(scenario.ambient_c)
    return float(profile.ambient.temperature_c)


def scenario_end(
    result: Any, how: EndedHow, bench_end_s: float, timing: dict[str, Any] | None
) -> RunEnd:
    """The end record of a run that ran a scenario: its verdicts and per-mode summary."""
    from hilgw.results.summary import summarise

    summary = summarise(result.record)
    summary["passed"] = result.passed
    return RunEnd(
        ended_how=how,
        ended_wall_s=time.time(),
        bench_end_s=bench_end_s,
        passed=result.passed,
        detail=result.aborted or "",
        ambient_c=result.record.ambient_c,
        verdicts=tuple(
            Verdict(name=a.name, step=a.step, passed=a.passed, message=a.message)
            for a in result.assertions
        ),
        modes=tuple(
            ModeSummary(name=m["name"], checked=m["checked"], passed=m["passed"], detail=m)
            for m in summary["modes"]
        ),
        summary=summary,
        timing=timing,
    )


def run_end(final: Any, result: Any, *, ended_early: bool, timing: dict[str, Any] | None) -> RunEnd:
    """The end record of a ``hilgw run`` from its final status and scenario result (None
    without a scenario): tripped when the protection latched or the watchdog tripped the
    bench, stopped when it ended before its end (a signal, a --duration shorter than the
    scenario), failed when an assertion failed, else completed."""
    how: EndedHow
    if final.protection_tripped or final.bench_state == "tripped":
        how = "tripped"
    elif ended_early:
        how = "stopped"
    elif result is not None and result.failures:
        how = "failed"
    else:
        how = "completed"
    if result is None:
        return RunEnd(
            ended_how=how,
            ended_wall_s=time.time(),
            bench_end_s=final.bench_time_s,
            detail=final.trip_cause or "",
            timing=timing,
        )
    end = scenario_end(result, how, final.bench_time_s, timing)
    if final.trip_cause:
        from dataclasses import replace

        end = replace(end, detail=f"{end.detail} trip: {final.trip_cause}".strip())
    return end


class Registration:
    """One run's entry: opened at the start, completed at the end, never in the way."""

    def __init__(self, url: str | None, command: str) -> None:
        self.command = command
        self.url = url
        self.failures = 0
        self.run_id: str | None = None
        self.catalog: Catalog | None = None
        self._folders: tuple[str, ...] = ()
        self._stop = threading.Event()
        self._beat: threading.Thread | None = None
        if url is not None:
            self.attempt(self._open, "open")

    def _open(self) -> None:
        from hilgw.catalog.store import Catalog

        self.catalog = Catalog(self.url or "")

    def attempt(self, action: Callable[[], object], what: str) -> bool:
        try:
            action()
        except Exception as exc:  # any failure of the catalog: the run goes on
            self.failures += 1
            if self.failures == 1:
                reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
                print(
                    f"hilgw {self.command}: warning: run catalog {shown_url(self.url or '')}: "
                    f"cannot {what} "
                    f"({reason}); the run goes on without it",
                    file=sys.stderr,
                )
            return False
        return True

    def start(self, run: RunStart, heartbeat_s: float | None = HEARTBEAT_S) -> None:
        """Register the run (state running) and beat its heartbeat on a thread."""
        catalog = self.catalog
        if catalog is None:
            return
        self._folders = run.folders

        def register() -> None:
            self.run_id = catalog.start(run)

        if self.attempt(register, "register the run") and heartbeat_s is not None:
            self._beat = threading.Thread(
                target=self._heartbeat, args=(heartbeat_s,), name="catalog-heartbeat", daemon=True
            )
            self._beat.start()

    def _heartbeat(self, period_s: float) -> None:
        catalog, run_id = self.catalog, self.run_id
        assert catalog is not None and run_id is not None
        while not self._stop.wait(period_s):
            self.attempt(lambda: catalog.heartbeat(run_id), "write the heartbeat")

    def finish(self, end: RunEnd) -> None:
        """Complete the entry with how the run ended and the files it wrote."""
        self._stop.set()
        if self._beat is not None:
            self._beat.join(5.0)
        catalog, run_id = self.catalog, self.run_id
        if catalog is None or run_id is None:
            return
        from dataclasses import replace

        from hilgw.catalog.store import scan_files

        files: tuple[RunFile, ...] = scan_files(self._folders)
        self.attempt(lambda: catalog.finish(run_id, replace(end, files=files)), "complete the run")
        catalog.close()
        if self.failures:
            print(
                f"hilgw {self.command}: {self.failures} catalog operation"
                f"{'s' if self.failures != 1 else ''} failed",
                file=sys.stderr,
            )

    def failed(self, exc: BaseException, bench_end_s: float) -> None:
        """The run ended by an exception (or Ctrl-C before its end was recorded)."""
        how: EndedHow = "stopped" if isinstance(exc, KeyboardInterrupt) else "failed"
        self.finish(
            RunEnd(
                ended_how=how,
                ended_wall_s=time.time(),
                bench_end_s=bench_end_s,
                detail=f"{type(exc).__name__}: {exc}",
            )
        )


def register_comparison(
    catalog: str | None, measured: Path, simulated: Path, data: dict[str, Any]
) -> list[str]:
    """Attach a comparison (``hilgw compare``'s JSON) to every run whose folder holds the
    measured or the simulated CSV; returns their ids (none when the catalog is off or
    cannot be opened: a warning, as for a run)."""
    from hilgw.catalog.records import Comparison, TheilResult

    registration = Registration(catalog_url(catalog), "compare")
    store = registration.catalog
    if store is None:
        return []
    channels = tuple(
        TheilResult(
            channel=c["channel"],
            unit=c["unit"],
            theil_u_pct=c["theil_u_pct"],
            bias_proportion=c["bias_proportion"],
            variance_proportion=c["variance_proportion"],
            covariance_proportion=c["covariance_proportion"],
            rmse=c["rmse"],
            deviation_theil_u_pct=c["deviation_theil_u_pct"],
        )
        for c in data["channels"]
    )
    done: list[str] = []
    for role, path in (("measured", measured), ("simulated", simulated)):
        found: list[str] = []

        def look_up(found: list[str] = found, folder: Path = path.parent) -> None:
            found.extend(store.runs_in_folder(folder))

        if not registration.attempt(look_up, "look up runs"):
            break
        entry = Comparison(
            role=role,
            measured=str(measured),
            simulated=str(simulated),
            wall_s=time.time(),
            channels=channels,
        )
        for run_id in found:

            def add(run_id: str = run_id, entry: Comparison = entry) -> None:
                store.add_comparison(run_id, entry)

            if registration.attempt(add, "register the comparison"):
                done.append(run_id)
    store.close()
    return done
