"""The command audit log: who commanded the bench, and who was refused, for runs of any length.

A test hall needs to answer "who set this bench to 8 MW at 14:02?" and "who kept sending
commands it may not?". So every accepted command and every refused one becomes an
:class:`AuditEntry` with its source (the fieldbus: ``can``, ``modbus``, ``zenoh``,
``opcua``, ``operator``), the peer's address where the transport knows it, and the
identity where the transport proves it (a client certificate's name). An operator's name
is claimed by the station, not proven: it is recorded as ``operator:NAME (claimed)``.

Nothing here may grow with uptime or with what clients send, and the cycle thread does a
dictionary lookup and a small comparison per command. A controller sends its command
frames at 100 Hz for hours, a hostile client thousands of refused frames a second:

- **accepted** commands are entries only when they change something: a source (its
  fieldbus, peer and identity) gets an entry for its first command and for every command
  that sets a value its previous commands had not set. Identical repeats (and the
  ``heartbeat``, liveness rather than a command) are only counted; the count becomes a
  ``repeated`` entry (``repeats`` frames, from ``since_s`` to ``t_s``) when the source's
  next change comes, every :data:`REPEATS_PERIOD_S` of bench time while it keeps
  repeating, and at the end of the run (:meth:`AuditLog.close`). At most
  :data:`MAX_SOURCES` sources are tracked (least recently heard dropped first, their
  repeats written out, ``sources_evicted`` counted);
- **refused** commands are entries rate-limited like the event log: per (source, peer,
  reason) at most :data:`REFUSAL_BURST` per :data:`WINDOW_S` of bench time, and at most
  :data:`REFUSALS_PER_WINDOW` over all of them; the rest are counted (``suppressed``)
  and one ``suppressed`` entry per key says how many when its window closes, with the
  last one's detail. At most :data:`MAX_REFUSAL_KEYS` keys are tracked; what a dropped
  key still had suppressed goes into one summary entry of source ``*``;
- operator requests (accepted ones too: a station can be flooded) share the refusals'
  rate limit, keyed by (operator, identity, action).

The newest :data:`CAPACITY` entries stay in memory (``dropped`` counts what fell out);
every entry is handed to ``on_entry`` once as it is logged (the gateway passes it to the
recorder, which writes ``audit.csv`` off the cycle thread).
"""

from __future__ import annotations

import math
import time
from collections import OrderedDict, deque
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass

from hilgw.endpoints.audit_entry import AuditEntry, Outcome

#: entries kept in memory (the newest)
CAPACITY = 10_000
#: sources (fieldbus, peer, identity) whose last commands are remembered
MAX_SOURCES = 256
#: refusal rate windows (source, peer, reason) tracked at once
MAX_REFUSAL_KEYS = 256
#: refused entries per key per window, and over all keys per window
REFUSAL_BURST = 10
REFUSALS_PER_WINDOW = 100
WINDOW_S = 1.0
#: a source that keeps repeating its commands gets a ``repeated`` entry this often
REPEATS_PERIOD_S = 10.0
#: the longest refusal detail kept (a client's payload may be quoted in it)
DETAIL_CHARS = 200
#: liveness, not a command: never a change, never in an entry's commands
HEARTBEAT = "heartbeat"


@dataclass(slots=True)
class _Source:
    """What one source set so far, and its identical commands not yet written."""

    values: dict[str, float]
    repeats: int = 0
    since_s: float = math.nan
    last_s: float = math.nan


@dataclass(slots=True)
class _Window:
    """One refusal key's rate window."""

    start_s: float
    logged: int = 0
    suppressed: int = 0
    last_detail: str = ""


def operator_identity(operator: str) -> str:
    """An operator's name as the audit records it: claimed by the station, not proven."""
    return f"operator:{operator or '(none)'} (claimed)"


class AuditLog:
    """The gateway's command audit log (see the module docstring); cycle thread only."""

    def __init__(
        self,
        capacity: int = CAPACITY,
        *,
        max_sources: int = MAX_SOURCES,
        max_refusal_keys: int = MAX_REFUSAL_KEYS,
        burst: int = REFUSAL_BURST,
        per_window: int = REFUSALS_PER_WINDOW,
        window_s: float = WINDOW_S,
        repeats_period_s: float = REPEATS_PERIOD_S,
        wall_clock: Callable[[], float] = time.time,
    ) -> None:
        self._ring: deque[AuditEntry] = deque(maxlen=capacity)
        self.max_sources = max_sources
        self.max_refusal_keys = max_refusal_keys
        self.burst = burst
        self.per_window = per_window
        self.window_s = window_s
        self.repeats_period_s = repeats_period_s
        self._wall = wall_clock
        #: called with every entry as it is logged (the gateway hands it to the recorder)
        self.on_entry: Callable[[AuditEntry], None] | None = None
        #: entries ever logged; accepted and refused commands seen (logged or not)
        self.total = 0
        self.accepted = 0
        self.refused = 0
        #: accepted commands counted as repeats, refusals the rate limit did not log,
        #: refusals an endpoint could not hand over (its bounded list was full)
        self.repeats = 0
        self.suppressed = 0
        self.overflow = 0
        self.sources_evicted = 0
        self.refusal_keys_evicted = 0
        self._sources: OrderedDict[tuple[str, str, str], _Source] = OrderedDict()
        #: oldest window first (a window that opens anew moves to the end), so the
        #: windows that closed are always at the front
        self._windows: OrderedDict[tuple[str, str, str], _Window] = OrderedDict()
        self._window_start_s = -math.inf  # the window over all keys
        self._window_logged = 0
        #: suppressed counts of keys no longer tracked, for one summary of source "*"
        self._orphaned = 0
        self._orphaned_since_s = math.nan
        self._next_repeats_s = repeats_period_s

    @property
    def dropped(self) -> int:
        """Entries that fell out of the in-memory ring (the oldest first)."""
        return self.total - len(self._ring)

    # -- what the gateway feeds --

    def command(
        self,
        t_s: float,
        source: str,
        peer: str,
        identity: str,
        values: Mapping[str, float],
    ) -> None:
        """An accepted command: an entry when it changes what its source had set, else a
        repeat (counted)."""
        self.accepted += 1
        key = (source, peer, identity)
        sources = self._sources
        state = sources.get(key)
        if state is not None:
            sources.move_to_end(key)
            known = state.values
            changed = False
            for name, value in values.items():
                if name != HEARTBEAT and known.get(name) != value:
                    changed = True
                    break
            if not changed:
                if not state.repeats:
                    state.since_s = t_s
                state.repeats += 1
                state.last_s = t_s
                self.repeats += 1
                return
            self._write_repeats(key, state)
            known.update(values)
        else:
            if len(sources) >= self.max_sources:
                old_key, old = sources.popitem(last=False)
                self._write_repeats(old_key, old)
                self.sources_evicted += 1
            sources[key] = _Source(dict(values))
        commands = tuple((n, float(v)) for n, v in values.items() if n != HEARTBEAT)
        self._log(AuditEntry(t_s, self._wall(), source, peer, identity, "accepted", commands))

    def refusal(self, t_s: float, source: str, peer: str, reason: str, detail: str) -> None:
        """A refused command: an entry within the rate limits, else counted."""
        self.refused += 1
        self._limited(t_s, source, peer, "", "refused", reason, detail, ())

    def refusals_lost(self, count: int) -> None:
        """Refusals an endpoint counted but could not hand over (its list was full)."""
        self.refused += count
        self.overflow += count

    def operator(
        self,
        t_s: float,
        operator: str,
        action: str,
        values: Mapping[str, float],
        *,
        accepted: bool,
        text: str,
        reason: str = "",
    ) -> None:
        """An operator's request, accepted (``reason`` is then the action) or refused
        (``reason``: why, ``text`` the reply's words); rate-limited like refusals."""
        outcome: Outcome = "accepted" if accepted else "refused"
        if accepted:
            self.accepted += 1
        else:
            self.refused += 1
        commands = tuple((n, float(v)) for n, v in values.items())
        why = reason or action
        self._limited(
            t_s, "operator", "", operator_identity(operator), outcome, why, text, commands
        )

    def due(self, t_s: float) -> None:
        """Once per cycle: the refusal windows that closed (a summary for those that
        suppressed some), and every :data:`REPEATS_PERIOD_S` the repeats counted so far.
        A look at the oldest window and a float compare while nothing is due; each
        window is closed once."""
        windows = self._windows
        while windows:
            key, window = next(iter(windows.items()))
            if t_s - window.start_s < self.window_s:
                break
            del windows[key]
            self._close(key, window, t_s)
        if self._orphaned and t_s - self._orphaned_since_s >= self.window_s:
            self._write_orphaned(t_s)
        if t_s >= self._next_repeats_s:
            self._next_repeats_s = t_s + self.repeats_period_s
            for key, state in self._sources.items():
                self._write_repeats(key, state)

    def close(self, t_s: float) -> None:
        """The end of the run: every repeat count and suppressed count still open becomes
        an entry (call before the recorder stops)."""
        for key, state in self._sources.items():
            self._write_repeats(key, state)
        windows, self._windows = self._windows, OrderedDict()
        for key, window in windows.items():
            self._close(key, window, t_s)
        if self._orphaned:
            self._write_orphaned(t_s)

    # -- reading --

    def tail(self, count: int) -> list[AuditEntry]:
        """The newest ``count`` entries, oldest first (a copy: take it on the cycle thread)."""
        ring = self._ring
        return [ring[k] for k in range(max(0, len(ring) - count), len(ring))]

    def counts(self) -> dict[str, int]:
        """The counters for the health record and the end of the run."""
        return {
            "entries": self.total,
            "kept": len(self._ring),
            "dropped": self.dropped,
            "accepted": self.accepted,
            "refused": self.refused,
            "repeats": self.repeats,
            "suppressed": self.suppressed,
            "overflow": self.overflow,
            "sources": len(self._sources),
            "sources_evicted": self.sources_evicted,
            "refusal_keys_evicted": self.refusal_keys_evicted,
        }

    def __iter__(self) -> Iterator[AuditEntry]:
        return iter(list(self._ring))

    def __len__(self) -> int:
        return len(self._ring)

    # -- inside --

    def _limited(
        self,
        t_s: float,
        source: str,
        peer: str,
        identity: str,
        outcome: Outcome,
        reason: str,
        detail: str,
        commands: tuple[tuple[str, float], ...],
    ) -> None:
        key = (source, peer or identity, reason)
        windows = self._windows
        window = windows.get(key)
        if window is None or t_s - window.start_s >= self.window_s:
            if window is not None:
                self._close(key, window, t_s)
                windows.move_to_end(key)
            elif len(windows) >= self.max_refusal_keys:
                _, old = windows.popitem(last=False)
                self.refusal_keys_evicted += 1
                if old.suppressed:
                    if not self._orphaned:
                        self._orphaned_since_s = old.start_s
                    self._orphaned += old.suppressed
            window = windows[key] = _Window(t_s)
        if t_s - self._window_start_s >= self.window_s:
            self._window_start_s, self._window_logged = t_s, 0
        if window.logged >= self.burst or self._window_logged >= self.per_window:
            window.suppressed += 1
            window.last_detail = detail
            self.suppressed += 1
            return
        window.logged += 1
        self._window_logged += 1
        text = detail if len(detail) <= DETAIL_CHARS else detail[: DETAIL_CHARS - 3] + "..."
        wall = self._wall()
        self._log(AuditEntry(t_s, wall, source, peer, identity, outcome, commands, reason, text))

    def _close(self, key: tuple[str, str, str], window: _Window, t_s: float) -> None:
        if not window.suppressed:
            return
        source, who, reason = key
        peer, identity = (who, "") if source != "operator" else ("", who)
        detail = window.last_detail[:DETAIL_CHARS]
        self._log(
            AuditEntry(
                t_s,
                self._wall(),
                source,
                peer,
                identity,
                "suppressed",
                reason=reason,
                detail=f"the last: {detail}",
                repeats=window.suppressed,
                since_s=window.start_s,
            )
        )
        window.suppressed = 0

    def _write_orphaned(self, t_s: float) -> None:
        count, self._orphaned = self._orphaned, 0
        detail = f"from {self.max_refusal_keys}+ sources, peers and reasons at once"
        self._log(
            AuditEntry(
                t_s,
                self._wall(),
                "*",
                "",
                "",
                "suppressed",
                reason="many_sources",
                detail=detail,
                repeats=count,
                since_s=self._orphaned_since_s,
            )
        )

    def _write_repeats(self, key: tuple[str, str, str], state: _Source) -> None:
        if not state.repeats:
            return
        source, peer, identity = key
        values = state.values
        commands = tuple((n, float(v)) for n, v in values.items() if n != HEARTBEAT)
        self._log(
            AuditEntry(
                state.last_s,
                self._wall(),
                source,
                peer,
                identity,
                "repeated",
                commands,
                repeats=state.repeats,
                since_s=state.since_s,
            )
        )
        state.repeats = 0

    def _log(self, entry: AuditEntry) -> None:
        self._ring.append(entry)
        self.total += 1
        on_entry = self.on_entry
        if on_entry is not None:
            on_entry(entry)
