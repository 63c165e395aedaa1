"""The gateway's OPC UA endpoint: a server process fed from the runtime every cycle.

``publish`` copies the process image (and a completed RCP block, and the status record
at its period) into the shared block under its sequence lock; ``poll`` takes accepted
writes from the block's ring, at most
:data:`~hilgw.endpoints.opcua.shared.MAX_WRITES_PER_POLL` per poll, and turns a
``TripReset`` call (counted by the server) into the ``trip_reset`` command for one cycle:
1 at one poll, 0 at the next, as a controller's pulse on the other fieldbuses. asyncua is
imported only in the server process, so the cycle thread never runs it and a gateway
without OPC UA never loads it. Refusals (out of range, access denied) are answered by the
server and only counted here, by reason, from the server's counters.
"""

from __future__ import annotations

import json
import logging
import subprocess
import time
from collections.abc import Callable
from multiprocessing.connection import Connection
from typing import TYPE_CHECKING, Any

from hilgw.endpoints import server_process
from hilgw.endpoints.base import CommandUpdate, Endpoint
from hilgw.endpoints.faults import BusFaultKind
from hilgw.endpoints.opcua.shared import (
    MAX_WRITES_PER_POLL,
    STAT_INDEX,
    STATS,
    BlockLayout,
    SharedBlock,
)
from hilgw.endpoints.opcua.space import AddressSpace, build_address_space
from hilgw.endpoints.server_process import START_TIMEOUT_S
from hilgw.errors import CommandRejectedError, EndpointError

if TYPE_CHECKING:
    from hilgw.channels.acquisition import Acquisition
    from hilgw.channels.process_image import ProcessImage
    from hilgw.endpoints.registry import EndpointContext

log = logging.getLogger(__name__)
#: the server's refusal counters and the endpoint's reasons for them
REFUSALS = {
    "rejected_out_of_range": "out_of_range",
    "rejected_access_denied": "access_denied",
    "rejected_type": "type_mismatch",
}
TRIP_RESETS = STAT_INDEX["trip_resets"]


class OpcUaEndpoint(Endpoint):
    """An OPC UA server for one bench, served from its own process."""

    kind = "opcua"
    fault_kinds: frozenset[BusFaultKind] = frozenset()  # bus faults on OPC UA: not yet

    def __init__(
        self,
        space: AddressSpace,
        image: ProcessImage,
        acquisition: Acquisition | None = None,
        status_record: Callable[[], dict[str, Any]] | None = None,
        bench_name: str = "",
    ) -> None:
        super().__init__()
        if space.problems:
            raise EndpointError(
                "OPC UA address space: " + "; ".join(f"{f}: {r}" for f, r in space.problems)
            )
        self.space = space
        self.image = image
        self.acquisition = acquisition
        self.status_record = status_record
        self.bench_name = bench_name
        #: the status record's period (the profile's ``status_period_s``)
        self.status_period_s = space.params.status_period_s
        n_rcp = len(acquisition.rcp.specs) if acquisition is not None else 0
        block_samples = acquisition.block_samples if acquisition is not None else 0
        self.layout = BlockLayout(len(image), n_rcp, block_samples, space.commands)
        self.block: SharedBlock | None = None
        self.process: subprocess.Popen[bytes] | None = None
        self.conn: Connection | None = None
        self.port = space.params.port
        self._rcp_seen = 0
        self._epoch_unset = True
        self._next_status_s = 0.0
        self._trip_resets_seen = 0
        self._trip_pulse = False  # trip_reset was 1 at the last poll: 0 at this one
        self._refusals_seen = dict.fromkeys(REFUSALS, 0)
        self._last_stats = dict.fromkeys(STATS, 0)

    @classmethod
    def from_context(cls, context: EndpointContext) -> OpcUaEndpoint:
        """The endpoint the registry's factory builds (the RCP arrays sized to the blocks)."""
        space = build_address_space(
            context.registry,
            context.params,
            context.bench_id,
            context.acquisition.block_samples,
        )
        return cls(
            space,
            context.image,
            context.acquisition,
            context.services.status_record,
            context.bench_name,
        )

    @property
    def url(self) -> str:
        return f"opc.tcp://{self.space.params.host}:{self.port}"

    # -- start and stop --

    def _start(self) -> None:
        from hilgw.endpoints.opcua.server import ServerConfig

        params = self.space.params
        self.block = SharedBlock.create(self.layout)
        self._rcp_seen, self._trip_resets_seen, self._trip_pulse = 0, 0, False
        self._epoch_unset = True
        self._refusals_seen = dict.fromkeys(REFUSALS, 0)
        try:
            self._publish_internal(0.0)
            config = ServerConfig(self.space, self.block.name, self.layout, self.bench_name)
            self.process, self.conn = server_process.spawn("hilgw.endpoints.opcua.serve", config)
            where = f"OPC UA server on opc.tcp://{params.host}:{params.port}"
            port = server_process.wait_ready(self.conn, self.process, where, START_TIMEOUT_S)
        except BaseException:
            self._stop()
            raise
        self.port = port
        log.info("OPC UA server on opc.tcp://%s:%d", params.host, port)

    def _stop(self) -> None:
        server_process.end(self.conn, self.process)
        if self.block is not None:
            self._sync_refusals(self.block)
            self._last_stats = self.server_stats()
            self.block.close()
        self.process, self.conn, self.block = None, None, None

    # -- the cycle --

    def _poll_internal(self, timeout_s: float) -> list[CommandUpdate | CommandRejectedError]:
        """Bounded: a trip-reset pulse, at most MAX_WRITES_PER_POLL write records, and
        the refusal counters (four integers read)."""
        block = self.block
        if block is None:
            return []
        items: list[CommandUpdate | CommandRejectedError] = []
        if self._trip_pulse:
            items.append(CommandUpdate("opcua", {"trip_reset": 0.0}))
            self._trip_pulse = False
        resets = int(block.stats[TRIP_RESETS])
        if resets != self._trip_resets_seen and not items:
            self._trip_resets_seen = resets
            items.append(CommandUpdate("opcua", {"trip_reset": 1.0}))
            self._trip_pulse = True
        writes = block.writes
        items.extend(CommandUpdate("opcua", v) for v in writes.take(MAX_WRITES_PER_POLL))
        if len(items) >= MAX_WRITES_PER_POLL and writes.waiting():
            self.counters["writes_deferred"] += 1
        self._sync_refusals(block)
        return items

    def _sync_refusals(self, block: SharedBlock) -> None:
        stats = block.stats
        for stat, reason in REFUSALS.items():
            count = int(stats[STAT_INDEX[stat]])
            delta = count - self._refusals_seen[stat]
            if delta > 0:
                self._refusals_seen[stat] = count
                self.counters[f"rejected_{reason}"] += delta
                self.counters["rejected"] += delta
                self.last_rejection = f"opcua refusals: {reason} x{delta}"

    def _publish_internal(self, t_s: float) -> int:
        block = self.block
        if block is None:
            return 0
        if self._epoch_unset and t_s > 0.0:
            # source timestamps: wall time at bench time 0 (taken at the first cycle, so
            # in real time a sample's timestamp is the wall time it was taken) + bench time
            block.epoch[0] = time.time() - t_s
            self._epoch_unset = False
        image = self.image
        block.write_image(image.values, image.counts, image.status, image.sample_time_s)
        block.write_samples(image.last_sampled, image.values, image.status, t_s)
        acquisition = self.acquisition
        if acquisition is not None and acquisition.blocks_completed != self._rcp_seen:
            latest = acquisition.latest_block
            if latest is not None and latest.shape == block.rcp.shape:
                block.write_rcp(
                    latest, acquisition.blocks_completed, acquisition.latest_block_start_s
                )
            self._rcp_seen = acquisition.blocks_completed
        if self.status_record is not None and t_s >= self._next_status_s:
            self._next_status_s = t_s + self.status_period_s
            text = json.dumps(self.status_record(), default=str).encode()
            if not block.write_status(text):
                block.count("status_truncated")
        return 0  # OPC UA clients are served by the server process: nothing sent here

    def stats(self) -> dict[str, int]:
        server = {f"server_{name}": value for name, value in self.server_stats().items()}
        return {**self.counters, **server}

    def server_stats(self) -> dict[str, int]:
        """The server process's counters (writes queued, refusals, sessions ...)."""
        if self.block is None:
            return dict(self._last_stats)
        return {name: int(v) for name, v in zip(STATS, self.block.stats, strict=True)}
