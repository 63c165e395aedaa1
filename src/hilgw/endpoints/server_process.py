"""A fieldbus server in a process of its own: spawn it, wait until it listens, end it.

The Modbus and OPC UA endpoints run their servers (pymodbus, asyncua) outside the gateway
process, so their libraries never load there and their per-request cost never lands on the
cycle thread. Both talk to the server the same way: a socket pair becomes a
:class:`~multiprocessing.connection.Connection`, the server's pickled configuration goes
down its stdin, and the server answers ``("ready", port)`` or ``("error", text)``.
"""

from __future__ import annotations

import contextlib
import pickle
import socket
import subprocess
import sys
import time
from multiprocessing.connection import Connection

from hilgw.errors import EndpointError

#: the spawned interpreter imports its library (and OPC UA builds its nodes): slow in a VM
START_TIMEOUT_S = 60.0
STOP_TIMEOUT_S = 5.0


def spawn(module: str, config: object) -> tuple[subprocess.Popen[bytes], Connection]:
    """``python -m module FD`` with one end of a socket pair as FD, its configuration
    written (pickled) to its stdin; the process and our end of the pair."""
    ours, theirs = socket.socketpair()
    with theirs:
        process = subprocess.Popen(
            [sys.executable, "-m", module, str(theirs.fileno())],
            stdin=subprocess.PIPE,
            pass_fds=(theirs.fileno(),),
        )
    conn = Connection(ours.detach())
    stdin = process.stdin
    if stdin is not None:
        stdin.write(pickle.dumps(config))
        stdin.close()
    return process, conn


def wait_ready(
    conn: Connection, process: subprocess.Popen[bytes], where: str, timeout_s: float
) -> int:
    """The port the server listens on, once it says so; EndpointError naming ``where``
    when it reports an error, exits or stays silent for ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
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


def end(conn: Connection | None, process: subprocess.Popen[bytes] | None) -> None:
    """Ask the server to stop, then terminate and at last kill it if it does not; close
    our end of the connection. Safe with either missing (a start that failed half way)."""
    if conn is not None:
        with contextlib.suppress(OSError):
            conn.send(("stop",))
    if process is not None:
        try:
            process.wait(STOP_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            process.terminate()
            try:
                process.wait(STOP_TIMEOUT_S)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()
    if conn is not None:
        conn.close()
