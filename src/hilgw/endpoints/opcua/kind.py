"""OPC UA as the gateway's registry sees it: the profile's ``endpoints.opcua``, the
address space, ``--opcua-port``, and the endpoint that feeds the server process.

Light on purpose: asyncua is imported only by the server process (never here, never in
the gateway's process)."""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from typing import TYPE_CHECKING

from hilgw.channels.registry import ChannelRegistry
from hilgw.endpoints.opcua.params import OpcUaParams, opcua_exposure
from hilgw.endpoints.opcua.space import AddressSpace, build_address_space
from hilgw.endpoints.registry import EndpointContext, EndpointKind, EndpointOverrides

if TYPE_CHECKING:
    from hilgw.endpoints.base import Endpoint


def _artifact(registry: ChannelRegistry, params: OpcUaParams, bench_id: str) -> AddressSpace:
    return build_address_space(registry, params, bench_id)


def _add_options(parser: argparse.ArgumentParser) -> None:
    from hilgw.argtypes import port

    parser.add_argument(
        "--opcua-port",
        type=port(-1, note=" (0: any free port, -1: no OPC UA)"),
        default=None,
        metavar="PORT",
        help="OPC UA server port on the profile's bind address (default: the profile's, "
        "4840; 0: any free port; -1: no OPC UA)",
    )


def _overrides(args: argparse.Namespace) -> EndpointOverrides:
    port = getattr(args, "opcua_port", None)
    if port is None:
        return EndpointOverrides()
    return EndpointOverrides(params={"enabled": False} if port == -1 else {"port": port})


def _build(context: EndpointContext) -> Sequence[Endpoint]:
    from hilgw.endpoints.opcua.endpoint import OpcUaEndpoint

    return [OpcUaEndpoint.from_context(context)]


KIND = EndpointKind(
    name="opcua",
    params=OpcUaParams,
    build_artifact=_artifact,
    build=_build,
    add_options=_add_options,
    overrides=_overrides,
    description="OPC UA server (asyncua, a server process of its own)",
    exposure=opcua_exposure,
)
