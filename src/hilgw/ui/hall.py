"""What the operator station knows about every bench it sees: the Zenoh side of ``hilgw ui``.

One client session subscribes to ``<prefix>/*/status``, ``.../events`` and
``.../scp/overview`` of every bench (so a bench that appears behind the router shows up
by itself), asks a new bench's ``meta/channels`` and ``meta/profile`` once, and keeps per
bench: the newest status record, the newest values, a decimated history for the trends
and the newest events. Everything is bounded: the history is a ring of HISTORY_ROWS rows
at HISTORY_PERIOD_S (10 minutes at 50 Hz), the events a ring of EVENTS_KEPT, and the RCP
blocks are subscribed to only while a spectrum view asks for them (one block per channel
kept). The overview is the all-SCP snapshot at 50 Hz (the rate the history keeps): the
1 kHz ``scp/snapshot`` would cost the station 8 % of a core in Zenoh alone, for 19 of
every 20 snapshots thrown away, and the gateway as much again to send them. It is decoded
on Zenoh's threads here, in the UI process.

A bench whose status stops arriving for LOST_AFTER_S is "lost"; when its records come
back it is live again (a restarted gateway, with a lower cycle count, is asked for its
channels afresh).
"""

from __future__ import annotations

import itertools
import json
import logging
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from hilgw.endpoints.zenoh.codec import PayloadError, RcpBlock, Snapshot, decode

log = logging.getLogger(__name__)

#: the gateway's all-SCP snapshot every overview_period_s (50 Hz by default)
OVERVIEW_KEY = "scp/overview"
#: a bench is shown "lost" once no status record came for this long (records: 10/s)
LOST_AFTER_S = 1.0
#: the trends' history: one row every HISTORY_PERIOD_S of bench time, HISTORY_ROWS rows
HISTORY_PERIOD_S = 0.02
HISTORY_ROWS = 30_000  # 10 minutes
EVENTS_KEPT = 2_000
META_TIMEOUT_S = 3.0
#: the health record's event backlog is asked once more this long after joining: a bench
#: refreshes the record on its own period, so an event logged just before the station
#: joined may be in neither the first answer nor the live stream it subscribed to after
BACKLOG_RECHECK_S = 3.0
CONNECT_RETRY_S = 1.0
#: a spectrum subscription no view asked about for this long is dropped
SPECTRUM_IDLE_S = 10.0
#: samples a spectrum is taken over (1.28 s at 25.6 kS/s, 0.32 s at 102.4 kS/s)
SPECTRUM_SAMPLES = 32_768
ALARM_KINDS = frozenset({"watchdog", "protection", "fault", "assertion", "sequence"})


@dataclass(frozen=True, slots=True)
class ChannelInfo:
    """One channel of a bench, as its ``meta/channels`` queryable describes it."""

    name: str
    key: str
    group: str
    unit: str
    low: float | None
    high: float | None
    rate_hz: float | None
    description: str
    snapshot_index: int | None

    @classmethod
    def from_meta(cls, row: dict[str, Any]) -> ChannelInfo:
        index = row.get("snapshot_index")
        return cls(
            name=str(row["name"]),
            key=str(row["key"]),
            group=str(row["group"]),
            unit=str(row.get("unit") or ""),
            low=_number(row.get("low")),
            high=_number(row.get("high")),
            rate_hz=_number(row.get("rate_hz")),
            description=str(row.get("description") or ""),
            snapshot_index=int(index) if index is not None else None,
        )

    def as_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "group": self.group,
            "unit": self.unit,
            "low": self.low,
            "high": self.high,
            "rate_hz": self.rate_hz,
            "description": self.description,
            "index": self.snapshot_index,
        }


def _number(value: object) -> float | None:
    if isinstance(value, int | float) and not isinstance(value, bool):
        return float(value)
    return None


@dataclass(slots=True)
class Event:
    """One event of a bench, numbered in the order this station received it."""

    seq: int
    time_s: float
    kind: str
    text: str
    acknowledged_by: str = ""

    @property
    def alarm(self) -> bool:
        """Events an operator must see and acknowledge (passes and infos are not)."""
        if self.kind == "assertion":
            return self.text.startswith("FAIL")
        return self.kind in ALARM_KINDS

    def as_dict(self) -> dict[str, Any]:
        return {
            "seq": self.seq,
            "time_s": self.time_s,
            "kind": self.kind,
            "text": self.text,
            "alarm": self.alarm,
            "ack": self.acknowledged_by,
        }


class History:
    """A ring of decimated snapshots: bench times and values (float32) of every channel."""

    def __init__(self, channels: int, rows: int = HISTORY_ROWS) -> None:
        self.times_s: NDArray[np.float64] = np.full(rows, np.nan)
        self.values: NDArray[np.float32] = np.full((rows, channels), np.nan, dtype=np.float32)
        #: rows written since the start (the next row's number); row n is at n % rows
        self.written = 0

    @property
    def rows(self) -> int:
        return len(self.times_s)

    def add(self, time_s: float, values: NDArray[np.float64]) -> None:
        k = self.written % self.rows
        self.times_s[k] = time_s
        n = min(len(values), self.values.shape[1])
        self.values[k, :n] = values[:n]
        self.written += 1

    def since(
        self, first: int, columns: list[int]
    ) -> tuple[int, NDArray[np.float64], NDArray[Any]]:
        """Rows ``first`` onward (at most the ring's length), for ``columns``:
        (the row number after the last one, times, values[rows, columns])."""
        first = max(first, self.written - self.rows, 0)
        index = np.arange(first, self.written) % self.rows
        return (
            self.written,
            self.times_s[index],
            self.values[np.ix_(index, np.asarray(columns, dtype=np.intp))],
        )

    def window(
        self, span_s: float, columns: list[int], points: int
    ) -> tuple[NDArray[np.float64], NDArray[Any]]:
        """The last ``span_s`` of bench time, reduced to at most ``points`` rows by keeping
        each bucket's min and max (so a spike survives the decimation)."""
        _, times, values = self.since(0, columns)
        if len(times) == 0:
            return times, values
        keep = times >= times[-1] - span_s
        times, values = times[keep], values[keep]
        buckets = max(1, points // 2)
        if len(times) <= points:
            return times, values
        edges = np.linspace(0, len(times), buckets + 1).astype(int)
        out_t: list[float] = []
        out_v: list[NDArray[Any]] = []
        for a, b in itertools.pairwise(edges.tolist()):
            if b <= a:
                continue
            chunk = values[a:b]
            with np.errstate(invalid="ignore"):
                out_t += [float(times[a]), float(times[b - 1])]
                out_v += [np.nanmin(chunk, axis=0), np.nanmax(chunk, axis=0)]
        return np.asarray(out_t), np.vstack(out_v)


@dataclass(slots=True)
class Spectrum:
    """The newest contiguous RCP blocks of one channel (at most SPECTRUM_SAMPLES samples),
    while a view asks for them: one 10 ms block resolves only 100 Hz, the shafts' orders
    need ~1 Hz, so the spectrum is taken over about a second of consecutive blocks."""

    subscriber: Any
    blocks: deque[RcpBlock] = field(default_factory=deque)
    samples: int = 0
    asked_s: float = 0.0

    def add(self, block: RcpBlock) -> None:
        last = self.blocks[-1] if self.blocks else None
        if last is not None and block.sequence != last.sequence + 1:
            self.blocks.clear()  # a lost block: the record is not contiguous any more
            self.samples = 0
        self.blocks.append(block)
        self.samples += len(block.samples)
        while self.samples - len(self.blocks[0].samples) >= SPECTRUM_SAMPLES:
            self.samples -= len(self.blocks.popleft().samples)

    def record(self) -> RcpBlock | None:
        """The blocks held, as one block."""
        if not self.blocks:
            return None
        first = self.blocks[0]
        samples = np.concatenate([b.samples for b in self.blocks])
        return RcpBlock(
            first.sequence, first.start_time_s, first.sample_period_s, first.unit, samples
        )


@dataclass(slots=True)
class BenchView:
    """Everything the station holds about one bench."""

    bench_id: str
    root: str
    channels: list[ChannelInfo] = field(default_factory=list)
    profile_json: str = ""
    status: dict[str, Any] = field(default_factory=dict)
    status_received_s: float = 0.0  # monotonic
    snapshot_time_s: float = float("nan")
    values: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    status_bits: NDArray[np.uint16] = field(default_factory=lambda: np.zeros(0, np.uint16))
    history: History | None = None
    next_history_s: float = float("-inf")
    events: deque[Event] = field(default_factory=lambda: deque(maxlen=EVENTS_KEPT))
    snapshots: int = 0
    meta_pending: bool = False
    #: when (monotonic) to merge the health record's backlog once more (inf: never)
    backlog_recheck_s: float = float("inf")
    spectra: dict[str, Spectrum] = field(default_factory=dict)

    def state(self, now_s: float) -> str:
        """lost, tripped, waiting (for the controller), running or starting."""
        if not self.status or now_s - self.status_received_s > LOST_AFTER_S:
            return "lost"
        s = self.status
        # the gateway's own state where it sends one: a watchdog that reacts hold or idle
        # fires without tripping the bench
        tripped = s.get("protection_tripped") or s.get("watchdog_fired")
        if s.get("bench_state", "tripped" if tripped else "") == "tripped":
            return "tripped"
        if s.get("waiting_for_controller"):
            return "waiting"
        return "running"

    def scp_channels(self) -> list[ChannelInfo]:
        return [c for c in self.channels if c.snapshot_index is not None]

    def column(self, name: str) -> int | None:
        for channel in self.channels:
            if channel.name == name:
                return channel.snapshot_index
        return None


class Hall:
    """Every bench seen under ``<prefix>/*`` over one Zenoh client session.

    ``connect`` opens the session (``hilgw.endpoints.zenoh.session.client_session``). A
    client (not a peer) because behind a router only clients see peers they have no
    direct link to; a client session cannot open while its router or gateway is down, so
    ``start`` returns at once and a thread retries every CONNECT_RETRY_S until it opens
    (once open, Zenoh itself reconnects after the far end restarts). The station serves
    its pages meanwhile, with an empty hall. All state is guarded by one lock: Zenoh's
    threads write, the web server's loop reads.
    """

    def __init__(self, connect: Callable[[], Any] | None, prefix: str = "hilgw") -> None:
        self.connect = connect
        self.session: Any = None
        self.prefix = prefix
        self.lock = threading.Lock()
        self.benches: dict[str, BenchView] = {}
        self.counters: dict[str, int] = {"malformed": 0, "samples": 0, "events": 0}
        self._event_seq = 0
        self._subscribers: list[Any] = []
        self._meta_queue: deque[str] = deque()
        self._meta_wake = threading.Event()
        self._closed = threading.Event()
        self._meta_thread: threading.Thread | None = None
        self._connect_failed = False
        #: called (from Zenoh's threads) with (bench_id, event) for every new event
        self.on_event: Callable[[str, Event], None] | None = None
        #: called (from Zenoh's threads, outside the lock) when a history row was added
        self.on_rows: Callable[[], None] | None = None

    # -- lifecycle --

    def start(self) -> None:
        if self.connect is None:
            return
        self._meta_thread = threading.Thread(target=self._meta_loop, name="ui-meta", daemon=True)
        self._meta_thread.start()

    def _open(self) -> bool:
        """Open the session and subscribe (on the station's thread); False: not yet."""
        if self.connect is None:
            return False
        try:
            session = self.connect()
        except Exception as exc:  # zenoh.ZError: nothing listens there yet
            if not self._connect_failed:
                log.info("Zenoh: %s; retrying every %.0f s", exc, CONNECT_RETRY_S)
            self._connect_failed = True
            return False
        p = self.prefix
        self._subscribers = [
            session.declare_subscriber(f"{p}/*/status", self._on_status),
            session.declare_subscriber(f"{p}/*/events", self._on_event),
            session.declare_subscriber(f"{p}/*/{OVERVIEW_KEY}", self._on_snapshot),
        ]
        self.session = session
        log.info("Zenoh: connected")
        return True

    def close(self) -> None:
        self._closed.set()
        self._meta_wake.set()
        if self._meta_thread is not None:
            self._meta_thread.join(timeout=META_TIMEOUT_S + 2.0)
        for subscriber in self._subscribers:
            subscriber.undeclare()
        with self.lock:
            for bench in self.benches.values():
                for spectrum in bench.spectra.values():
                    spectrum.subscriber.undeclare()
                bench.spectra.clear()
        if self.session is not None:
            self.session.close()

    # -- from Zenoh's threads --

    def _bench_of(self, key: str, suffix: str) -> BenchView | None:
        """The bench a key belongs to (made when first seen); None for a foreign key."""
        head = f"{self.prefix}/"
        if not key.startswith(head) or not key.endswith(suffix):
            return None
        bench_id = key[len(head) : len(key) - len(suffix)]
        if not bench_id or "/" in bench_id:
            return None
        bench = self.benches.get(bench_id)
        if bench is None:
            bench = BenchView(bench_id, f"{self.prefix}/{bench_id}")
            self.benches[bench_id] = bench
        return bench

    def _on_status(self, sample: Any) -> None:
        try:
            record = json.loads(sample.payload.to_bytes())
        except ValueError:
            self.counters["malformed"] += 1
            return
        if not isinstance(record, dict):
            self.counters["malformed"] += 1
            return
        with self.lock:
            bench = self._bench_of(str(sample.key_expr), "/status")
            if bench is None:
                return
            restarted = int(record.get("cycle", 0)) < int(bench.status.get("cycle", 0))
            bench.status = record
            bench.status_received_s = time.monotonic()
            if (restarted or not bench.channels) and not bench.meta_pending:
                bench.meta_pending = True
                self._meta_queue.append(bench.bench_id)
                self._meta_wake.set()

    def _on_event(self, sample: Any) -> None:
        try:
            record = json.loads(sample.payload.to_bytes())
            event_time = float(record["time_s"])
            kind, text = str(record["kind"]), str(record["text"])
        except (ValueError, KeyError, TypeError):
            self.counters["malformed"] += 1
            return
        with self.lock:
            bench = self._bench_of(str(sample.key_expr), "/events")
            if bench is None:
                return
            event = self._add_event(bench, event_time, kind, text)
        if self.on_event is not None:
            self.on_event(bench.bench_id, event)

    def _add_event(self, bench: BenchView, time_s: float, kind: str, text: str) -> Event:
        self._event_seq += 1
        event = Event(self._event_seq, time_s, kind, text)
        bench.events.append(event)
        self.counters["events"] += 1
        return event

    def _on_snapshot(self, sample: Any) -> None:
        try:
            snapshot = decode(sample.payload.to_bytes())
        except PayloadError:
            self.counters["malformed"] += 1
            return
        if not isinstance(snapshot, Snapshot):
            self.counters["malformed"] += 1
            return
        with self.lock:
            bench = self._bench_of(str(sample.key_expr), f"/{OVERVIEW_KEY}")
            if bench is None:
                return
            self.counters["samples"] += 1
            bench.snapshots += 1
            bench.snapshot_time_s = snapshot.time_s
            bench.values = snapshot.values
            bench.status_bits = snapshot.status
            if bench.history is None or bench.history.values.shape[1] != len(snapshot.values):
                bench.history = History(len(snapshot.values))
                bench.next_history_s = float("-inf")
            if snapshot.time_s < bench.next_history_s - 1.0:  # bench time restarted
                bench.next_history_s = float("-inf")
            added = snapshot.time_s >= bench.next_history_s - 1e-9
            if added:
                bench.history.add(snapshot.time_s, snapshot.values)
                bench.next_history_s = max(bench.next_history_s + HISTORY_PERIOD_S, snapshot.time_s)
        if added and self.on_rows is not None:
            self.on_rows()

    # -- metadata, on the station's own thread (a query blocks) --

    def _meta_loop(self) -> None:
        while self.session is None and not self._closed.is_set():
            if not self._open():
                self._closed.wait(CONNECT_RETRY_S)
        while not self._closed.is_set():
            self._meta_wake.wait(1.0)
            self._meta_wake.clear()
            self._recheck_backlogs()
            while self._meta_queue and not self._closed.is_set():
                bench_id = self._meta_queue.popleft()
                try:
                    self._load_meta(bench_id)
                except Exception as exc:  # a bench that went away mid-query: asked again
                    log.warning("bench %s: metadata not loaded: %s", bench_id, exc)
                finally:
                    with self.lock:
                        self.benches[bench_id].meta_pending = False

    def _load_meta(self, bench_id: str) -> None:
        root = f"{self.prefix}/{bench_id}"
        rows = self._query_json(f"{root}/meta/channels")
        profile = self._query_text(f"{root}/meta/profile")
        health = self._query_json(f"{root}/meta/health")
        if not isinstance(rows, list):
            return
        channels = [ChannelInfo.from_meta(row) for row in rows if isinstance(row, dict)]
        backlog = _backlog(health)
        with self.lock:
            bench = self.benches[bench_id]
            bench.channels = channels
            bench.profile_json = profile or ""
            bench.history = None  # the channel set may differ after a restart
            self._merge_backlog(bench, backlog)
            bench.backlog_recheck_s = time.monotonic() + BACKLOG_RECHECK_S

    def _recheck_backlogs(self) -> None:
        """The backlog of each bench that joined a while ago, merged once more (each event
        once: the merge skips what it has)."""
        now = time.monotonic()
        with self.lock:
            due = [b.bench_id for b in self.benches.values() if b.backlog_recheck_s <= now]
            for bench_id in due:
                self.benches[bench_id].backlog_recheck_s = float("inf")
        for bench_id in due:
            try:
                health = self._query_json(f"{self.prefix}/{bench_id}/meta/health")
            except Exception as exc:  # a bench that went away: its next join asks again
                log.warning("bench %s: event backlog not loaded: %s", bench_id, exc)
                continue
            with self.lock:
                if bench_id in self.benches:
                    self._merge_backlog(self.benches[bench_id], _backlog(health))

    def _merge_backlog(self, bench: BenchView, backlog: list[Any]) -> None:
        """The events the bench logged before this station joined (its health record's
        newest): a fault injected or a scenario started at the run's start happened
        before any station was there to hear it. Merged with those heard since, in bench
        time, each once; numbered afresh so the pages' push brings them."""
        heard = {(e.time_s, e.kind, e.text): e for e in bench.events}
        missed: list[Event] = []
        for row in backlog:
            try:
                key = (float(row["t_s"]), str(row["kind"]), str(row["text"]))
            except (KeyError, TypeError, ValueError):
                self.counters["malformed"] += 1
                continue
            if key not in heard:
                heard[key] = Event(0, *key)
                missed.append(heard[key])
        if not missed:
            return
        merged = sorted(heard.values(), key=lambda e: e.time_s)
        bench.events.clear()
        for event in merged[-EVENTS_KEPT:]:
            self._event_seq += 1
            event.seq = self._event_seq
            bench.events.append(event)
        self.counters["events"] += len(missed)

    def _query_text(self, selector: str) -> str | None:
        for reply in self.session.get(selector, timeout=META_TIMEOUT_S):
            if reply.ok is not None:
                return str(reply.ok.payload.to_string())
        return None

    def _query_json(self, selector: str) -> Any:
        text = self._query_text(selector)
        return json.loads(text) if text is not None else None

    def query(self, selector: str, payload: str, timeout_s: float = 3.0) -> str | None:
        """One request to a bench (an operator request): the first reply's text."""
        if self.session is None:
            return None
        for reply in self.session.get(selector, payload=payload, timeout=timeout_s):
            if reply.ok is not None:
                return str(reply.ok.payload.to_string())
            return json.dumps({"accepted": False, "reason": str(reply.err.payload.to_string())})
        return None

    # -- spectra (RCP), subscribed on demand --

    def spectrum_block(self, bench_id: str, channel: str) -> RcpBlock | None:
        """The newest block of an RCP channel; the first call subscribes to it."""
        now = time.monotonic()
        with self.lock:
            bench = self.benches.get(bench_id)
            if bench is None:
                return None
            info = next((c for c in bench.channels if c.name == channel), None)
            if info is None or info.group != "rcp":
                return None
            spectrum = bench.spectra.get(channel)
            if spectrum is None and self.session is not None:

                def on_block(sample: Any, bench: BenchView = bench, name: str = channel) -> None:
                    try:
                        block = decode(sample.payload.to_bytes())
                    except PayloadError:
                        self.counters["malformed"] += 1
                        return
                    if isinstance(block, RcpBlock):
                        with self.lock:
                            held = bench.spectra.get(name)
                            if held is not None:
                                held.add(block)

                spectrum = Spectrum(self.session.declare_subscriber(info.key, on_block))
                bench.spectra[channel] = spectrum
            if spectrum is None:
                return None
            spectrum.asked_s = now
            for name, other in list(bench.spectra.items()):
                if now - other.asked_s > SPECTRUM_IDLE_S:
                    other.subscriber.undeclare()
                    del bench.spectra[name]
            return spectrum.record()

    # -- acknowledgement --

    def acknowledge(self, bench_id: str, seq: int, operator: str) -> bool:
        with self.lock:
            bench = self.benches.get(bench_id)
            if bench is None:
                return False
            for event in bench.events:
                if event.seq == seq:
                    event.acknowledged_by = operator
                    return True
        return False


def _backlog(health: Any) -> list[Any]:
    """The event rows of a bench's health record (none when it is not one)."""
    events = health.get("events") if isinstance(health, dict) else None
    return events if isinstance(events, list) else []
