"""A gateway running live in a test: its ``run`` in a daemon thread, stopped on exit.

Shared by the tests that talk to a running gateway over CAN, Modbus or Zenoh.
"""

from __future__ import annotations

import socket
import threading
import time
from collections.abc import Callable

import pytest

from hilgw.runtime.gateway import Gateway


def free_port() -> int:
    """A loopback TCP port that was free a moment ago."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        probe.bind(("127.0.0.1", 0))
        port: int = probe.getsockname()[1]
    return port


def wait_for(predicate: Callable[[], bool], timeout_s: float, step_s: float = 0.01) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(step_s)
    return predicate()


class Running:
    """A gateway's ``run`` in a daemon thread until every endpoint is up; stopped on exit."""

    def __init__(self, gateway: Gateway, start_timeout_s: float = 30.0) -> None:
        self.gateway = gateway
        self.start_timeout_s = start_timeout_s
        self.thread = threading.Thread(target=gateway.run, daemon=True)

    def __enter__(self) -> Running:
        return self.start()

    def start(self) -> Running:
        """Start the run and wait until every endpoint is up (or fail the test)."""
        self.thread.start()
        up = wait_for(
            lambda: all(e.running for e in self.gateway.endpoints) or not self.thread.is_alive(),
            self.start_timeout_s,
        )
        if not (up and self.thread.is_alive()):
            self.stop()
            pytest.fail("the gateway's endpoints did not start")
        return self

    def stop(self) -> None:
        self.gateway.stop_event.set()
        self.thread.join(10.0)
        assert not self.thread.is_alive(), "the gateway thread did not stop"

    def __exit__(self, *exc: object) -> None:
        self.stop()
