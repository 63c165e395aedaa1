"""The gateway's Modbus endpoint: a server process fed from the runtime every cycle.

``publish`` packs the SCP and discrete readings into the shared register image (under
its sequence lock); ``poll`` takes the server's reports: accepted writes become command
updates (applied at the next cycle boundary), refusals are counted by reason. pymodbus
is imported only in the server process, so a CAN-only gateway never loads it.
"""

from __future__ import annotations

import contextlib
import logging
import pickle
import socket
import subprocess
import sys
import time
from multiprocessing.connection import Connection

from hilgw import __version__
from hilgw.endpoints.base import CommandUpdate, Endpoint
from hilgw.endpoints.modbus.encoding import MeasurementPacker
from hilgw.endpoints.modbus.image import STATS, ImageLayout, RegisterImage
from hilgw.endpoints.modbus.register_map import RegisterMap
from hilgw.errors import CommandRejectedError, EndpointError

log = logging.getLogger(__name__)
START_TIMEOUT_S = 60.0  # the spawned interpreter imports pymodbus: slow in the VM
MAX_REPORTS_PER_POLL = 2000


def device_identity(bench_name: str) -> dict[int, str]:
    """Read Device Identification objects (function 43/14)."""
    return {
        0x00: "hilgw",
        0x01: bench_name,
        0x02: __version__,
        0x03: "https://github.com/hilgw/hilgw",
        0x04: "hilgw gas-turbine bench gateway emulator",
        0x05: bench_name,
    }


class ModbusEndpoint(Endpoint):
    """Modbus TCP (and RTU) for one bench, served from its own process."""

    kind = "modbus"

    def __init__(self, register_map: RegisterMap, readings: list[float], bench_name: str) -> None:
        super().__init__()
        self.register_map = register_map
        self.readings = readings
        self.bench_name = bench_name
        self.packer = MeasurementPacker(register_map)
        self.layout = ImageLayout.of(register_map)
        self.image: RegisterImage | None = None
        self.process: subprocess.Popen[bytes] | None = None
        self.conn: Connection | None = None
        self.port = register_map.params.port
        self._last_stats = dict.fromkeys(STATS, 0)

    def _start(self) -> None:
        from hilgw.endpoints.modbus.server import ServerConfig

        params = self.register_map.params
        self.image = RegisterImage.create(self.layout)
        try:
            self.packer.pack(self.readings, self.image)
            config = ServerConfig(
                self.register_map, self.image.name, self.layout, device_identity(self.bench_name)
            )
            ours, theirs = socket.socketpair()
            with theirs:
                self.process = subprocess.Popen(
                    [sys.executable, "-m", "hilgw.endpoints.modbus.serve", str(theirs.fileno())],
                    stdin=subprocess.PIPE,
                    pass_fds=(theirs.fileno(),),
                )
            self.conn = Connection(ours.detach())
            stdin = self.process.stdin
            if stdin is not None:
                stdin.write(pickle.dumps(config))
                stdin.close()
            port = self._wait_ready()
        except BaseException:
            self._stop()
            raise
        self.port = port
        log.info("Modbus TCP server on %s:%d (device id %d)", params.host, port, params.device_id)

    def _wait_ready(self) -> int:
        params = self.register_map.params
        where = f"Modbus server on {params.host}:{params.port}"
        conn, process = self.conn, self.process
        deadline = time.monotonic() + START_TIMEOUT_S
        while conn is not None and process is not None and time.monotonic() < deadline:
            if conn.poll(0.05):
                try:
                    message = conn.recv()
                except EOFError:
                    break
                if message[0] == "ready":
                    return int(message[1])
                if message[0] == "error":
                    raise EndpointError(f"{where}: {message[1]}")
            if process.poll() is not None:
                break
        raise EndpointError(f"{where} did not start")

    def _stop(self) -> None:
        if self.conn is not None:
            with contextlib.suppress(OSError):
                self.conn.send(("stop",))
        if self.process is not None:
            try:
                self.process.wait(5.0)
            except subprocess.TimeoutExpired:
                self.process.terminate()
                self.process.wait(5.0)
        if self.conn is not None:
            self.conn.close()
        if self.image is not None:
            self._last_stats = self.server_stats()  # still reported after the stop
            self.image.close()
        self.process, self.conn, self.image = None, None, None

    def _poll_internal(self, timeout_s: float) -> list[CommandUpdate | CommandRejectedError]:
        conn = self.conn
        items: list[CommandUpdate | CommandRejectedError] = []
        if conn is None:
            return items
        try:
            if not conn.poll(timeout_s):
                return items
            for _ in range(MAX_REPORTS_PER_POLL):
                message = conn.recv()
                if message[0] == "command":
                    items.append(CommandUpdate("modbus", message[1]))
                elif message[0] == "rejected":
                    items.append(CommandRejectedError(message[1], message[2]))
                if not conn.poll(0.0):
                    break
        except (EOFError, OSError):
            self.counters["server_lost"] += 1
            self.conn = None
        return items

    def _publish_internal(self, t_s: float) -> int:
        if self.image is not None:
            self.packer.pack(self.readings, self.image)
        return 0  # Modbus is polled: nothing is sent unasked

    def stats(self) -> dict[str, int]:
        server = {f"server_{name}": value for name, value in self.server_stats().items()}
        return {**self.counters, **server}

    def server_stats(self) -> dict[str, int]:
        """The server process's counters: requests, exceptions, connections ..."""
        if self.image is None:
            return dict(self._last_stats)
        return {name: int(v) for name, v in zip(STATS, self.image.stats, strict=True)}
