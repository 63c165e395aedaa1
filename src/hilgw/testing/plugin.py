"""The pytest plugin: the fixture ``hilgw_bench`` gives a test a running bench.

Registered through the ``pytest11`` entry point, so a user's controller tests only ask for
the fixture. Options: ``--hilgw-profile``, ``--hilgw-controller internal|external``,
``--hilgw-time-mode``. Endpoints listen on loopback: CAN on a private ``virtual`` channel
and a socketcand server, Modbus and Zenoh on free ports (``bench.port(kind)`` says where).
hilgw itself is imported only when a test asks for the fixture.
"""

from __future__ import annotations

import os
import socket
from collections.abc import Iterator
from typing import TYPE_CHECKING

import pytest

if TYPE_CHECKING:
    from hilgw.testing.bench import LiveBench


def pytest_addoption(parser: pytest.Parser) -> None:
    group = parser.getgroup("hilgw", "hilgw test bench")
    group.addoption("--hilgw-profile", default=None, help="device profile of hilgw_bench")
    group.addoption(
        "--hilgw-controller",
        default="external",
        choices=("internal", "external"),
        help="who controls hilgw_bench (default: external, your controller)",
    )
    group.addoption(
        "--hilgw-time-mode",
        default="realtime",
        choices=("realtime", "fast", "lockstep"),
        help="hilgw_bench's clock (default: realtime)",
    )


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        probe.bind(("127.0.0.1", 0))
        port: int = probe.getsockname()[1]
    return port


@pytest.fixture
def hilgw_bench(request: pytest.FixtureRequest) -> Iterator[LiveBench]:
    """A bench running for one test, stopped afterwards; start it at an operating point
    with ``@pytest.mark.hilgw(start_speed_rpm=..., start_power_kw=...)``."""
    from hilgw.launch import build_gateway
    from hilgw.testing.bench import LiveBench

    config = request.config
    marker = request.node.get_closest_marker("hilgw")
    options = dict(marker.kwargs) if marker else {}
    gateway = build_gateway(
        config.getoption("--hilgw-profile"),
        controller=options.pop("controller", config.getoption("--hilgw-controller")),
        time_mode=options.pop("time_mode", config.getoption("--hilgw-time-mode")),
        can_interface="virtual",
        can_channel=f"hilgw-bench-{os.getpid()}-{id(request)}",
        socketcand_port=options.pop("socketcand_port", _free_port()),
        modbus_port=options.pop("modbus_port", 0),
        zenoh_listen=options.pop("zenoh_listen", f"tcp/127.0.0.1:{_free_port()}"),
        opcua_port=options.pop("opcua_port", -1),
        **options,
    )
    with LiveBench(gateway) as bench:
        yield bench


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line(
        "markers", "hilgw(**options): build_gateway options for the hilgw_bench fixture"
    )
