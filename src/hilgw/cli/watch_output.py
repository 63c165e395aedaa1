"""``hilgw watch --output``: what was received, as CSV or JSON Lines (by the file's suffix).

``.csv``: one row per SCP sample (``time_s,key,value,unit,status``; ``time_s`` is the
gateway's sample time) and one per RCP block (``time_s`` its first sample's time,
``value`` the block's mean, plus ``sequence``, ``rms``, ``samples`` and
``sample_rate_hz``). Snapshots, status, events and commands are not written to CSV:
every snapshot channel has its own key with the same values.

``.jsonl``: one object per message with ``received_unix_s``, ``key``, ``kind`` and the
decoded fields; snapshots with their ``values`` and ``status`` lists (in
``snapshot_index`` order), RCP blocks with their statistics but without the samples,
status and events as ``record``, undecodable payloads as ``kind: "bad"`` with ``error``.
Non-finite numbers are written as ``null``.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any, Protocol, TextIO

import numpy as np

from hilgw.cli.watch_view import Message, block_mean_rms
from hilgw.endpoints.zenoh.codec import RcpBlock, ScpSample, Snapshot
from hilgw.results.json_values import finite, without_nan

SUFFIXES = (".csv", ".jsonl")
CSV_COLUMNS = (
    "time_s",
    "key",
    "value",
    "unit",
    "status",
    "sequence",
    "rms",
    "samples",
    "sample_rate_hz",
)


class Recorder(Protocol):
    """Where ``--output`` goes: one call per message, flushed and closed by the caller."""

    def write(self, message: Message, unit: str, received_unix_s: float) -> None: ...
    def flush(self) -> None: ...
    def close(self) -> None: ...


def finite_list(values: np.ndarray[Any, Any]) -> list[float | None]:
    """An array as a JSON-ready list (non-finite values as None)."""
    listed: list[float | None] = values.tolist()
    if not np.isfinite(values).all():
        listed = [finite(v) for v in values.tolist()]
    return listed


def block_fields(block: RcpBlock) -> dict[str, Any]:
    """An RCP block's header and statistics (not its samples)."""
    samples = block.samples
    empty = len(samples) == 0
    period_s = block.sample_period_s
    mean, rms = block_mean_rms(samples)
    return {
        "sequence": block.sequence,
        "start_time_s": block.start_time_s,
        "sample_period_s": period_s,
        "sample_rate_hz": 1.0 / period_s if period_s > 0 else None,
        "samples": len(samples),
        "mean": finite(mean),
        "rms": finite(rms),
        "min": None if empty else finite(float(samples.min())),
        "max": None if empty else finite(float(samples.max())),
    }


def json_fields(message: Message, unit: str) -> dict[str, Any]:
    """The decoded fields of one message for its JSON line."""
    data = message.data
    if isinstance(data, ScpSample):
        return {
            "time_s": data.time_s,
            "value": finite(data.value),
            "unit": unit,
            "counts": data.counts,
            "status": data.status,
        }
    if isinstance(data, Snapshot):
        return {
            "time_s": data.time_s,
            "values": finite_list(data.values),
            "status": data.status.tolist(),
        }
    if isinstance(data, RcpBlock):
        return {"unit": data.unit or unit, **block_fields(data)}
    if message.kind == "bad":
        return {"error": message.text, "size_bytes": message.size_bytes}
    if message.record is not None:
        return {"record": message.record}
    return {"text": message.text}


class JsonlRecorder:
    """One JSON object per line."""

    def __init__(self, stream: TextIO) -> None:
        self.stream = stream

    def write(self, message: Message, unit: str, received_unix_s: float) -> None:
        line = {
            "received_unix_s": received_unix_s,
            "key": message.key,
            "kind": message.kind,
            **json_fields(message, unit),
        }
        try:
            text = json.dumps(line, allow_nan=False)
        except ValueError:  # NaN or infinity in a status or event record
            text = json.dumps(without_nan(line), allow_nan=False)
        self.stream.write(text + "\n")

    def flush(self) -> None:
        self.stream.flush()

    def close(self) -> None:
        self.stream.close()


class CsvRecorder:
    """SCP samples and RCP blocks, one row each."""

    def __init__(self, stream: TextIO) -> None:
        self.stream = stream
        self.writer = csv.writer(stream, lineterminator="\n")
        self.writer.writerow(CSV_COLUMNS)

    def write(self, message: Message, unit: str, received_unix_s: float) -> None:
        data = message.data
        if isinstance(data, ScpSample):
            row = (data.time_s, message.key, data.value, unit, data.status, "", "", "", "")
            self.writer.writerow(row)
        elif isinstance(data, RcpBlock):
            fields = block_fields(data)
            self.writer.writerow(
                (
                    data.start_time_s,
                    message.key,
                    _cell(fields["mean"]),
                    data.unit or unit,
                    "",
                    data.sequence,
                    _cell(fields["rms"]),
                    fields["samples"],
                    _cell(fields["sample_rate_hz"]),
                )
            )

    def flush(self) -> None:
        self.stream.flush()

    def close(self) -> None:
        self.stream.close()


def _cell(value: float | None) -> str | float:
    return "" if value is None else value


def open_recorder(path: Path) -> Recorder:
    """A recorder for ``path`` by its suffix (``.csv`` or ``.jsonl``), the file truncated."""
    suffix = path.suffix.lower()
    if suffix not in SUFFIXES:
        raise ValueError(f"{path}: --output must end in .csv or .jsonl")
    stream = path.open("w", encoding="utf-8", newline="")
    return CsvRecorder(stream) if suffix == ".csv" else JsonlRecorder(stream)
