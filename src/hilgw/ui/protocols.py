"""Finished runs for the protocol pages: the result folders that ``--out`` wrote.

A run folder holds ``report.json`` (verdicts), ``summary.json`` (the Table-2 summary),
``run.png`` (the plot) and, where ``hilgw compare --json compare.json`` was run into it,
the Theil table. ``hilgw ui --results DIR`` takes run folders or folders of them; they
are looked up again on each listing, so a run that finishes while the station is open
appears by itself. Files are read only by these fixed names, never by a path the browser
sends.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

REPORT = "report.json"
SUMMARY = "summary.json"
PLOT = "run.png"
COMPARE = "compare.json"
MAX_RUNS = 500
MAX_JSON_BYTES = 20 * 1024 * 1024


class ProtocolStore:
    def __init__(self, roots: list[Path]) -> None:
        self.roots = roots

    def _folders(self) -> dict[str, Path]:
        found: dict[str, Path] = {}
        for root in self.roots:
            candidates = [root] if (root / REPORT).is_file() else sorted(root.glob(f"*/{REPORT}"))
            for candidate in candidates[:MAX_RUNS]:
                folder = candidate if candidate.is_dir() else candidate.parent
                name = folder.name or "run"
                key, n = name, 2
                while key in found:
                    key, n = f"{name}-{n}", n + 1
                found[key] = folder
        return found

    def runs(self) -> list[dict[str, Any]]:
        rows = []
        for key, folder in self._folders().items():
            report = _read_json(folder / REPORT) or {}
            rows.append(
                {
                    "id": key,
                    "scenario": report.get("scenario", key),
                    "passed": report.get("passed"),
                    "ambient_c": report.get("ambient_c"),
                    "simulated_s": report.get("simulated_s"),
                }
            )
        return rows

    def get(self, key: str) -> dict[str, Any] | None:
        folder = self._folders().get(key)
        if folder is None:
            return None
        return {
            "id": key,
            "folder": str(folder),
            "report": _read_json(folder / REPORT),
            "summary": _read_json(folder / SUMMARY),
            "compare": _read_json(folder / COMPARE),
            "plot": (folder / PLOT).is_file(),
        }

    def plot(self, key: str) -> bytes | None:
        folder = self._folders().get(key)
        if folder is None or not (folder / PLOT).is_file():
            return None
        return (folder / PLOT).read_bytes()


def _read_json(path: Path) -> Any:
    """The file's JSON, or None when it is missing, too large or not JSON (a run still
    being written): the page shows what is there."""
    try:
        if path.stat().st_size > MAX_JSON_BYTES:
            return None
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
