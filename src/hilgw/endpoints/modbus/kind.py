"""Modbus as the gateway's registry sees it: the profile's ``endpoints.modbus``, the
register map, ``--modbus-port``, and the endpoint that feeds the server process."""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from typing import TYPE_CHECKING

from hilgw.channels.registry import ChannelRegistry
from hilgw.endpoints.modbus.params import ModbusParams, modbus_exposure
from hilgw.endpoints.modbus.register_map import RegisterMap, build_register_map
from hilgw.endpoints.registry import EndpointContext, EndpointKind, EndpointOverrides

if TYPE_CHECKING:
    from hilgw.endpoints.base import Endpoint


def _artifact(registry: ChannelRegistry, params: ModbusParams, bench_id: str) -> RegisterMap:
    return build_register_map(registry, params)


def _add_options(parser: argparse.ArgumentParser) -> None:
    from hilgw.argtypes import port

    parser.add_argument(
        "--modbus-port",
        type=port(-1, note=" (0: any free port, -1: no Modbus)"),
        default=None,
        metavar="PORT",
        help="Modbus TCP port on the profile's bind address (default: the profile's, "
        "5020; 0: any free port; -1: no Modbus)",
    )


def _overrides(args: argparse.Namespace) -> EndpointOverrides:
    port = getattr(args, "modbus_port", None)
    if port is None:
        return EndpointOverrides()
    return EndpointOverrides(params={"enabled": False} if port == -1 else {"port": port})


def _build(context: EndpointContext) -> Sequence[Endpoint]:
    from hilgw.endpoints.modbus.endpoint import ModbusEndpoint

    return [ModbusEndpoint(context.artifact, context.image.values, context.bench_name)]


KIND = EndpointKind(
    name="modbus",
    params=ModbusParams,
    build_artifact=_artifact,
    build=_build,
    add_options=_add_options,
    overrides=_overrides,
    description="Modbus TCP and RTU (a server process of its own)",
    exposure=modbus_exposure,
)
