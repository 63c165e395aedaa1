"""The gateway's Zenoh endpoint: channels for subscribers elsewhere, commands, queryables.

Every cycle ``publish`` puts the SCP channels sampled in that cycle on their own keys,
the all-SCP snapshot, the blocks of RCP channels that completed (a few channels per
cycle, so a block never lands in one cycle), the status record at its period and any new
events. ``poll`` takes commands (validated like on every endpoint) and answers the
queryables (channel metadata, the profile, health, latest values). Subscribers and
queryables use FIFO handlers read from the cycle thread: no Python callbacks run on
Zenoh's threads, so they never take the GIL from the 1 kHz loop. Payloads: :mod:`codec`.
"""

from __future__ import annotations

import json
import logging
from collections import deque
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from hilgw.channels.acquisition import Acquisition
from hilgw.channels.command_check import check_command
from hilgw.channels.registry import ChannelSpec
from hilgw.endpoints.base import CommandUpdate, Endpoint
from hilgw.endpoints.zenoh.codec import (
    decode_command_object,
    decode_command_value,
    encode_rcp,
    encode_scp,
    encode_snapshot,
)
from hilgw.endpoints.zenoh.keys import KeyEntry
from hilgw.endpoints.zenoh.params import ZenohParams
from hilgw.errors import CommandRejectedError, EndpointError

log = logging.getLogger(__name__)
QUEUE = 4096
RCP_QUEUE_BLOCKS = 4
MAX_COMMANDS_PER_POLL = 1000


class ZenohEndpoint(Endpoint):
    """One bench on Zenoh, under ``<prefix>/<bench>``."""

    kind = "zenoh"

    def __init__(
        self,
        params: ZenohParams,
        root: str,
        keys: list[KeyEntry],
        acquisition: Acquisition,
        *,
        status_record: Callable[[], dict[str, Any]],
        health: Callable[[], dict[str, Any]],
        profile_json: str,
    ) -> None:
        super().__init__()
        self.params = params
        self.root = root
        self.acquisition = acquisition
        self.status_record = status_record
        self.health = health
        self.profile_json = profile_json
        scp = acquisition.scp
        self.scp_keys: list[str | None] = [None] * len(scp.specs)
        position = {spec.name: k for k, spec in enumerate(scp.specs)}
        self.rcp_keys: list[str | None] = [None] * len(acquisition.rcp.specs)
        rcp_position = {spec.name: k for k, spec in enumerate(acquisition.rcp.specs)}
        self.commands: dict[str, ChannelSpec] = {}
        for entry in keys:
            spec = entry.channel
            if spec is None:
                continue
            if spec.group in ("scp", "discrete"):
                self.scp_keys[position[spec.name]] = entry.key
            elif spec.group == "rcp":
                self.rcp_keys[rcp_position[spec.name]] = entry.key
            elif spec.group == "command":
                self.commands[entry.key.rsplit("/", 1)[-1]] = spec
        self.metadata = json.dumps(self._metadata(keys)).encode()
        self.session: Any = None
        self._publishers: list[Any] = []
        self._rcp_publishers: list[Any] = []
        self._snapshot: Any = None
        self._status: Any = None
        self._events: Any = None
        self._commands_sub: Any = None
        self._queryables: list[tuple[str, Any]] = []
        self._rcp_pending: deque[tuple[int, NDArray[np.float32], int, float]] = deque()
        self._rcp_seen = 0
        # enough puts per cycle to keep up while the RCP system catches up after a stall
        # (two cycle shares of samples per cycle: a block every block/(2*chunk) cycles)
        catch_up = -(
            -2
            * len(acquisition.rcp.specs)
            * acquisition.chunk_samples
            // max(1, acquisition.block_samples)
        )
        self._rcp_puts_per_cycle = max(params.rcp_puts_per_cycle, catch_up)
        self._next_snapshot_s = 0.0
        self._next_status_s = 0.0
        self._pending_events: list[dict[str, Any]] = []

    def _metadata(self, keys: list[KeyEntry]) -> list[dict[str, Any]]:
        scp_index = {spec.name: k for k, spec in enumerate(self.acquisition.scp.specs)}
        rows = []
        for entry in keys:
            spec = entry.channel
            if spec is None:
                continue
            rows.append(
                {
                    "name": spec.name,
                    "key": entry.key,
                    "group": spec.group,
                    "kind": entry.kind,
                    "unit": spec.unit,
                    "low": spec.low,
                    "high": spec.high,
                    "rate_hz": spec.rate_hz,
                    "description": spec.description,
                    "snapshot_index": scp_index.get(spec.name),
                }
            )
        return rows

    # -- lifecycle --

    def _start(self) -> None:
        import zenoh

        from hilgw.endpoints.zenoh.session import open_session

        try:
            self.session = open_session(self.params)
        except zenoh.ZError as exc:
            raise EndpointError(
                f"Zenoh session ({self.params.mode}, listen {self.params.listen}): {exc}"
            ) from exc
        session = self.session
        log.info(
            "Zenoh %s on %s under %s/ (scouting %s)",
            self.params.mode,
            ", ".join(self.params.listen or self.params.connect),
            self.root,
            "on" if self.params.multicast_scouting or self.params.gossip_scouting else "off",
        )
        self._publishers = [
            session.declare_publisher(key) if key else None for key in self.scp_keys
        ]
        self._rcp_publishers = [
            session.declare_publisher(key) if key else None for key in self.rcp_keys
        ]
        self._snapshot = session.declare_publisher(f"{self.root}/scp/snapshot")
        self._status = session.declare_publisher(f"{self.root}/status")
        self._events = session.declare_publisher(f"{self.root}/events")
        self._commands_sub = session.declare_subscriber(
            f"{self.root}/cmd/**", zenoh.handlers.FifoChannel(QUEUE)
        )
        for name in ("meta/channels", "meta/profile", "meta/health", "latest/**"):
            queryable = session.declare_queryable(
                f"{self.root}/{name}", zenoh.handlers.FifoChannel(256)
            )
            self._queryables.append((name, queryable))

    def _stop(self) -> None:
        if self.session is not None:
            self.session.close()
        self.session = None
        self._publishers, self._rcp_publishers, self._queryables = [], [], []

    def event(self, kind: str, text: str, t_s: float) -> None:
        """Published on ``.../events`` in the next cycle."""
        self._pending_events.append({"time_s": t_s, "kind": kind, "text": text})

    # -- commands and queries --

    def _poll_internal(self, timeout_s: float) -> list[CommandUpdate | CommandRejectedError]:
        items: list[CommandUpdate | CommandRejectedError] = []
        sub = self._commands_sub
        if sub is None:
            return items
        for _ in range(MAX_COMMANDS_PER_POLL):
            sample = sub.handler.try_recv()
            if sample is None:
                break
            try:
                items.append(CommandUpdate("zenoh", self._command(sample)))
            except CommandRejectedError as rejected:
                items.append(rejected)
        for name, queryable in self._queryables:
            query = queryable.handler.try_recv()
            while query is not None:
                self._answer(name, query)
                query = queryable.handler.try_recv()
        return items

    def _command(self, sample: Any) -> dict[str, float]:
        key = str(sample.key_expr)
        payload = sample.payload.to_bytes()
        suffix = key[len(self.root) + 1 :]
        if suffix == "cmd":
            raw = decode_command_object(payload)
        elif suffix.startswith("cmd/") and "/" not in suffix[4:]:
            raw = {suffix[4:]: decode_command_value(payload)}
        else:
            raise CommandRejectedError("unknown_command", f"'{key}' is not a command key")
        values: dict[str, float] = {}
        for name, value in raw.items():
            spec = self.commands.get(name)
            if spec is None:
                raise CommandRejectedError("unknown_command", f"'{name}' is not a Zenoh command")
            values[spec.name] = check_command(spec, value, slack=1e-9 * max(abs(spec.high), 1.0))
        return values

    def _answer(self, name: str, query: Any) -> None:
        key = f"{self.root}/{name}"
        if name == "meta/channels":
            query.reply(key, self.metadata)
        elif name == "meta/profile":
            query.reply(key, self.profile_json)
        elif name == "meta/health":
            query.reply(key, json.dumps(self.health()))
        else:  # latest/**: the newest sample of every SCP channel the selector matches
            import zenoh

            wanted = zenoh.KeyExpr(str(query.key_expr))
            scp = self.acquisition.scp
            for k, channel_key in enumerate(self.scp_keys):
                if channel_key is None:
                    continue
                if channel_key.startswith(f"{self.root}/"):
                    latest = f"{self.root}/latest/{channel_key[len(self.root) + 1 :]}"
                else:  # a channel with its own key elsewhere: under latest/scp by its name
                    latest = f"{self.root}/latest/scp/{scp.specs[k].name}"
                if wanted.intersects(zenoh.KeyExpr(latest)):
                    payload = encode_scp(
                        scp.sample_time_s[k], scp.values[k], scp.counts[k], scp.status[k]
                    )
                    query.reply(latest, payload)
        query.drop()

    # -- publications --

    def _publish_internal(self, t_s: float) -> int:
        if self.session is None:
            return 0
        sent = 0
        scp = self.acquisition.scp
        publishers = self._publishers
        for k in scp.last_sampled:
            publisher = publishers[k]
            if publisher is not None:
                publisher.put(encode_scp(t_s, scp.values[k], scp.counts[k], scp.status[k]))
                sent += 1
        if t_s + 1e-9 >= self._next_snapshot_s:
            values = np.asarray(scp.values, dtype=np.float64)
            status = np.asarray(scp.status, dtype=np.uint16)
            self._snapshot.put(encode_snapshot(t_s, values, status))
            self._next_snapshot_s = max(self._next_snapshot_s + self.params.snapshot_period_s, t_s)
            sent += 1
        sent += self._publish_rcp()
        if t_s + 1e-9 >= self._next_status_s:
            self._status.put(json.dumps(self.status_record()))
            self._next_status_s = max(self._next_status_s + self.params.status_period_s, t_s)
            sent += 1
        for event in self._pending_events:
            self._events.put(json.dumps(event))
            sent += 1
        self._pending_events.clear()
        return sent

    def _publish_rcp(self) -> int:
        """Queue each completed block's channels; put a few per cycle (oldest first).

        A block completes at most once per cycle (even while the RCP system catches up
        after a stall), so the queue drains; should it hold more than RCP_QUEUE_BLOCKS
        blocks, the oldest are dropped and counted (``rcp_blocks_skipped``)."""
        acquisition = self.acquisition
        block = acquisition.latest_block
        if block is not None and acquisition.blocks_completed != self._rcp_seen:
            self._rcp_seen = acquisition.blocks_completed
            sequence, start = acquisition.blocks_completed - 1, acquisition.latest_block_start_s
            self._rcp_pending.extend(
                (k, block, sequence, start)
                for k, publisher in enumerate(self._rcp_publishers)
                if publisher is not None
            )
            excess = len(self._rcp_pending) - RCP_QUEUE_BLOCKS * len(self._rcp_publishers)
            if excess > 0:
                self.counters["rcp_blocks_skipped"] += excess
                for _ in range(excess):
                    self._rcp_pending.popleft()
        sent = 0
        period = 1.0 / acquisition.params.rcp_sample_rate_hz
        specs = acquisition.rcp.specs
        puts = self._rcp_puts_per_cycle
        if len(self._rcp_pending) > len(self._rcp_publishers):  # a backlog: drain it faster
            puts *= 2
        for _ in range(min(puts, len(self._rcp_pending))):
            k, samples, sequence, start = self._rcp_pending.popleft()
            self._rcp_publishers[k].put(
                encode_rcp(sequence, start, period, specs[k].unit, samples[k])
            )
            sent += 1
        return sent
