"""The reference controller's Zenoh link: the published keys and zenoh-python, only.

Measurements arrive as SCP samples on ``<root>/scp/<channel>``; each period's commands go
out as one JSON object on ``<root>/cmd``, which the gateway applies at one cycle boundary.
The key names come from the ``meta/channels`` queryable, as a third party would find them.
"""

from __future__ import annotations

import json
import threading
from typing import Any

from hilgw.endpoints.zenoh.codec import PayloadError, ScpSample, decode


class ZenohLink:
    """Measurements and commands through a Zenoh session."""

    name = "zenoh"

    def __init__(self, session: Any, root: str, measured: tuple[str, ...]) -> None:
        self.session = session
        self.root = root
        replies = list(session.get(f"{root}/meta/channels", timeout=10.0))
        rows: list[dict[str, Any]] = []
        for reply in replies:
            if reply.ok is not None:
                rows = json.loads(reply.ok.payload.to_bytes())
        if not rows:
            raise ConnectionError(f"no gateway answers {root}/meta/channels")
        self.carries = frozenset(r["name"] for r in rows if r["kind"] == "subscription")
        by_key = {r["key"]: r["name"] for r in rows if r["name"] in measured}
        self.latest: dict[str, float] = {}
        self.sent = 0
        self.errors = 0
        self._lock = threading.Lock()
        self._incoming: dict[str, float] = {}

        def on_sample(sample: Any) -> None:
            name = by_key.get(str(sample.key_expr))
            if name is None:
                return
            try:
                decoded = decode(sample.payload.to_bytes())
            except PayloadError:
                self.errors += 1
                return
            if isinstance(decoded, ScpSample):
                with self._lock:
                    self._incoming[name] = decoded.value

        self._subscribers = [session.declare_subscriber(key, on_sample) for key in by_key]
        self._commands = session.declare_publisher(f"{root}/cmd")

    def receive(self, timeout_s: float = 0.0) -> dict[str, float]:
        with self._lock:
            self.latest.update(self._incoming)
            self._incoming.clear()
        return self.latest

    def send(self, values: dict[str, float]) -> None:
        """All of this period's commands in one message (applied together)."""
        self._commands.put(json.dumps({k: v for k, v in values.items() if k in self.carries}))
        self.sent += 1

    def close(self) -> None:
        for subscriber in self._subscribers:
            subscriber.undeclare()
        self.session.close()
