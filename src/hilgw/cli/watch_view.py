"""What ``hilgw watch`` keeps and shows, pure: decoding, per-key statistics, the table.

No Zenoh here: :func:`decode_message` turns a key and its payload into a
:class:`Message`, :class:`WatchState` keeps per key the latest value, unit, message count,
rate and (for RCP blocks) RMS, sample rate and lost blocks, and :func:`render` formats
it all as text. Times are seconds on any monotonic clock the caller chooses.
"""

from __future__ import annotations

import json
import math
from collections import deque
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from hilgw.channels.status import (
    STATUS_FAULT_HIGH,
    STATUS_FAULT_LOW,
    STATUS_SATURATED,
    STATUS_STALE,
)
from hilgw.endpoints.zenoh.codec import PayloadError, RcpBlock, ScpSample, Snapshot, decode

Kind = Literal["scp", "snapshot", "rcp", "status", "event", "command", "bad"]
RATE_WINDOW_S = 2.0
EVENTS_KEPT = 5
TEXT_WIDTH = 32
STATUS_NAMES = (
    (STATUS_FAULT_LOW, "fault_low"),
    (STATUS_FAULT_HIGH, "fault_high"),
    (STATUS_SATURATED, "saturated"),
    (STATUS_STALE, "stale"),
)
HEADERS = ("key", "kind", "value", "unit", "flags", "rate Hz", "count", "rms", "fs Hz", "lost")
HEADERS_BAD = (*HEADERS, "bad")
INFO = "info"  # the last column: text (status, events, commands, snapshots, errors)
RIGHT_ALIGNED = frozenset(("value", "rate Hz", "count", "rms", "fs Hz", "lost", "bad"))


@dataclass(frozen=True, slots=True)
class Message:
    """One received publication, decoded; for ``kind == "bad"`` ``text`` says why."""

    key: str
    kind: Kind
    data: ScpSample | Snapshot | RcpBlock | None = None
    record: dict[str, Any] | None = None
    text: str = ""
    size_bytes: int = 0


@dataclass(frozen=True, slots=True)
class ChannelMeta:
    """One row of a gateway's ``meta/channels`` answer."""

    name: str
    key: str
    group: str
    kind: str
    unit: str
    rate_hz: float
    snapshot_index: int | None


def meta_selector(keyexpr: str) -> str:
    """The ``meta/channels`` query for a subscription: ``hilgw/**`` → ``hilgw/*/meta/channels``."""
    first = keyexpr.split("/", 1)[0]
    if "*" in first or "$" in first:
        return "**/meta/channels"
    return f"{first}/*/meta/channels"


def parse_meta(payload: bytes) -> list[ChannelMeta]:
    """The channel rows of a ``meta/channels`` reply (ValueError when it is not one)."""
    rows = json.loads(payload.decode("utf-8"))
    if not isinstance(rows, list) or not all(isinstance(row, dict) for row in rows):
        raise ValueError("meta/channels is not a JSON list of objects")
    try:
        return [
            ChannelMeta(
                name=str(row["name"]),
                key=str(row["key"]),
                group=str(row.get("group", "")),
                kind=str(row.get("kind", "")),
                unit=str(row.get("unit", "")),
                rate_hz=float(row.get("rate_hz", 0.0)),
                snapshot_index=None
                if row.get("snapshot_index") is None
                else int(row["snapshot_index"]),
            )
            for row in rows
        ]
    except (KeyError, TypeError) as exc:
        raise ValueError(f"meta/channels row without {exc}") from None


def decode_message(key: str, payload: bytes) -> Message:
    """Any payload on any key: JSON on status/events, text on ``cmd``, else binary."""
    size = len(payload)
    last = key.rsplit("/", 1)[-1]
    if last in ("status", "events"):
        try:
            record = json.loads(payload.decode("utf-8"))
        except (UnicodeDecodeError, ValueError) as exc:
            return Message(key, "bad", text=f"not JSON: {exc}", size_bytes=size)
        if not isinstance(record, dict):
            return Message(key, "bad", text="JSON that is not an object", size_bytes=size)
        kind: Kind = "status" if last == "status" else "event"
        return Message(key, kind, record=record, size_bytes=size)
    if "cmd" in key.split("/"):
        try:
            return Message(key, "command", text=payload.decode("utf-8").strip(), size_bytes=size)
        except UnicodeDecodeError:
            return Message(key, "bad", text="command that is not UTF-8", size_bytes=size)
    try:
        data = decode(payload)
    except PayloadError as exc:
        return Message(key, "bad", text=exc.detail, size_bytes=size)
    if isinstance(data, ScpSample):
        return Message(key, "scp", data=data, size_bytes=size)
    if isinstance(data, Snapshot):
        return Message(key, "snapshot", data=data, size_bytes=size)
    return Message(key, "rcp", data=data, size_bytes=size)


def block_mean_rms(samples: np.ndarray[Any, Any]) -> tuple[float, float]:
    """Mean and root mean square (DC included) of a block; NaN for an empty block."""
    n = len(samples)
    if n == 0:
        return math.nan, math.nan
    wide = samples.astype(np.float64)
    return float(wide.sum()) / n, math.sqrt(float(wide.dot(wide)) / n)


class RateWindow:
    """Messages per second over the last ``window_s``: (n − 1) / span of the arrivals.

    Once the newest arrival is older than one mean interval, the span runs to ``now``
    less that interval, so a stream that stopped decays to 0 instead of keeping its rate.
    """

    def __init__(self, window_s: float = RATE_WINDOW_S) -> None:
        self.window_s = window_s
        self._times_s: deque[float] = deque()

    def add(self, t_s: float) -> None:
        """One arrival at ``t_s`` (not before the previous one)."""
        self._times_s.append(t_s)
        self._prune(t_s)

    def _prune(self, now_s: float) -> None:
        times = self._times_s
        while times and times[0] < now_s - self.window_s:
            times.popleft()

    def rate_hz(self, now_s: float) -> float:
        """Messages per second as of ``now_s``."""
        self._prune(now_s)
        n = len(self._times_s)
        if n < 2:
            return 0.0
        first_s, last_s = self._times_s[0], self._times_s[-1]
        span_s = last_s - first_s
        span_s = max(span_s, now_s - first_s - span_s / (n - 1))
        return (n - 1) / span_s if span_s > 0 else 0.0


@dataclass(slots=True)
class KeyStats:
    """Everything ``watch`` keeps about one key."""

    key: str
    kind: Kind
    rate: RateWindow
    unit: str = ""
    count: int = 0
    bad: int = 0
    value: float | None = None
    text: str = ""  # the info column
    status_bits: int = 0
    rms: float | None = None
    sample_rate_hz: float | None = None
    lost_blocks: int = 0
    last_sequence: int | None = None

    def update(self, message: Message, now_s: float) -> None:
        """Count one message and take its values."""
        self.count += 1
        self.rate.add(now_s)
        if message.kind == "bad":
            self.bad += 1
            self.text = clip(message.text)
            return
        self.kind = message.kind
        data = message.data
        if isinstance(data, ScpSample):
            self.value, self.status_bits = data.value, data.status
        elif isinstance(data, Snapshot):
            self.text = f"{len(data.values)} values"
        elif isinstance(data, RcpBlock):
            self._block(data)
        elif message.kind == "status" and message.record is not None:
            bench_time_s = message.record.get("bench_time_s")
            self.text = f"t={bench_time_s:.1f} s" if isinstance(bench_time_s, int | float) else ""
        elif message.kind == "event" and message.record is not None:
            self.text = clip(f"{message.record.get('kind', '')}: {message.record.get('text', '')}")
        else:
            self.text = clip(message.text)

    def _block(self, block: RcpBlock) -> None:
        self.value, self.rms = block_mean_rms(block.samples)
        self.unit = block.unit or self.unit
        if block.sample_period_s > 0:
            self.sample_rate_hz = 1.0 / block.sample_period_s
        previous = self.last_sequence
        if previous is not None and block.sequence > previous + 1:
            self.lost_blocks += block.sequence - previous - 1
        self.last_sequence = block.sequence  # a smaller one: the gateway restarted


class WatchState:
    """Per-key statistics, the latest status records, the last events and the totals."""

    def __init__(self, window_s: float = RATE_WINDOW_S, events_kept: int = EVENTS_KEPT) -> None:
        self.window_s = window_s
        self.keys: dict[str, KeyStats] = {}
        self.meta: dict[str, ChannelMeta] = {}
        self.status: dict[str, dict[str, Any]] = {}
        self.events: deque[str] = deque(maxlen=events_kept)
        self.expected: set[str] = set()
        self.messages = 0
        self.bad = 0
        self.total_rate = RateWindow(window_s)

    def add_meta(self, channels: list[ChannelMeta]) -> None:
        """Take a gateway's channel list; keys seen before it get their units now."""
        for channel in channels:
            self.meta[channel.key] = channel
            stats = self.keys.get(channel.key)
            if stats is not None and not stats.unit:
                stats.unit = channel.unit

    def record(self, message: Message, now_s: float) -> KeyStats:
        """Count and keep one message; its key's statistics after it."""
        stats = self.keys.get(message.key)
        if stats is None:
            meta = self.meta.get(message.key)
            stats = KeyStats(
                message.key, message.kind, RateWindow(self.window_s), meta.unit if meta else ""
            )
            self.keys[message.key] = stats
        stats.update(message, now_s)
        self.messages += 1
        self.total_rate.add(now_s)
        if message.kind == "bad":
            self.bad += 1
        elif message.kind == "status" and message.record is not None:
            self.status[message.key] = message.record
        elif message.kind == "event" and message.record is not None:
            self.events.append(format_event(message.key, message.record))
        return stats

    def all_expected_seen(self) -> bool:
        """Every expected key (``--once``) has had a message."""
        return all(key in self.keys for key in self.expected)

    def needs_meta(self) -> bool:
        """A channel key (``scp``/``rcp``) without ``meta/channels`` row was seen."""
        return any(s.kind in ("scp", "rcp") and s.key not in self.meta for s in self.keys.values())


def clip(text: str, width: int = TEXT_WIDTH) -> str:
    """``text`` on one line, at most ``width`` characters (an ellipsis when cut)."""
    line = " ".join(text.split())
    return line if len(line) <= width else line[: width - 1] + "…"


def format_number(value: float | None, spec: str = ".6g") -> str:
    """``value`` in ``spec`` (``""`` for None)."""
    return "" if value is None else format(value, spec)


def format_status_bits(bits: int) -> str:
    """Channel status bits by name (``""`` when good)."""
    names = [name for bit, name in STATUS_NAMES if bits & bit]
    unknown = bits & ~sum(bit for bit, _ in STATUS_NAMES)
    if unknown:
        names.append(f"0x{unknown:X}")
    return ",".join(names)


def format_scalar(value: object) -> str:
    """A JSON value for a ``name=value`` list (floats to 6 significant digits)."""
    if isinstance(value, float):
        return format(value, ".6g")
    return str(value)


def format_record(record: dict[str, Any]) -> str:
    """A status record as ``name=value`` pairs."""
    return " ".join(f"{name}={format_scalar(value)}" for name, value in record.items())


def format_event(key: str, record: dict[str, Any]) -> str:
    """One event line: ``event KEY: t=12.345 s kind: text``."""
    time_s = record.get("time_s")
    if isinstance(time_s, int | float) and "text" in record:
        return f"event {key}: t={time_s:.3f} s {record.get('kind', '')}: {record['text']}"
    return f"event {key}: {json.dumps(record)}"


def table_row(stats: KeyStats, now_s: float, with_bad: bool) -> tuple[str, ...]:
    """One key's cells, in the order of ``HEADERS`` (+ ``bad``) and ``info``."""
    rcp = stats.kind == "rcp"
    row = (
        stats.key,
        stats.kind,
        format_number(stats.value),
        stats.unit,
        format_status_bits(stats.status_bits),
        f"{stats.rate.rate_hz(now_s):.1f}",
        str(stats.count),
        format_number(stats.rms, ".4g") if rcp else "",
        format_number(stats.sample_rate_hz, ".0f") if rcp else "",
        str(stats.lost_blocks) if rcp else "",
    )
    return (*row, str(stats.bad), stats.text) if with_bad else (*row, stats.text)


def format_columns(headers: tuple[str, ...], rows: list[tuple[str, ...]]) -> str:
    """An aligned text table: numbers to the right, text to the left, two spaces apart."""
    widths = [max([len(h), *(len(r[k]) for r in rows)]) for k, h in enumerate(headers)]

    def line(cells: tuple[str, ...]) -> str:
        parts = [
            cell.rjust(w) if h in RIGHT_ALIGNED else cell.ljust(w)
            for cell, w, h in zip(cells, widths, headers, strict=True)
        ]
        return "  ".join(parts).rstrip()

    return "\n".join([line(headers), *(line(r) for r in rows)])


def render(
    state: WatchState, now_s: float, elapsed_s: float, title: str, max_rows: int | None = None
) -> str:
    """The whole view: a summary line, the table by key, status records and last events."""
    stats = sorted(state.keys.values(), key=lambda s: s.key)
    with_bad = state.bad > 0
    rows = [table_row(s, now_s, with_bad) for s in stats]
    shown = rows if max_rows is None else rows[: max(max_rows, 0)]
    lines = [
        f"{title}: {len(stats)} keys, {state.messages} messages "
        f"({state.total_rate.rate_hz(now_s):.1f}/s), {state.bad} bad, {elapsed_s:.1f} s",
        format_columns((*(HEADERS_BAD if with_bad else HEADERS), INFO), shown),
    ]
    if len(shown) < len(rows):
        lines.append(f"… {len(rows) - len(shown)} more keys")
    for key, record in sorted(state.status.items()):
        lines.append(f"status {key}: {format_record(record)}")
    if state.events:
        lines.append(f"last {len(state.events)} events:")
        lines.extend(f"  {event}" for event in state.events)
    return "\n".join(lines)
