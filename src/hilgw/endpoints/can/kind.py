"""CAN as the gateway's registry sees it: the profile's ``endpoints.can``, the frame
layout (the DBC's source), ``--can-interface/--can-channel/--socketcand-port``, and the
bus endpoint with its socketcand relay (its listener from ``endpoints.can.socketcand``,
the port overridden by ``--socketcand-port``)."""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from typing import TYPE_CHECKING

from hilgw.channels.registry import ChannelRegistry
from hilgw.endpoints.can.layout import CanLayout, build_layout
from hilgw.endpoints.can.params import DEFAULT_SOCKETCAND_PORT, CanParams, can_exposure
from hilgw.endpoints.registry import EndpointContext, EndpointKind, EndpointOverrides

if TYPE_CHECKING:
    from hilgw.endpoints.base import Endpoint


def _artifact(registry: ChannelRegistry, params: CanParams, bench_id: str) -> CanLayout:
    return build_layout(registry, params)


def _add_options(parser: argparse.ArgumentParser) -> None:
    from hilgw.argtypes import port

    parser.add_argument(
        "--can-interface",
        default=None,
        metavar="I",
        help="python-can interface (default: the profile's)",
    )
    parser.add_argument("--can-channel", default=None, metavar="C")
    parser.add_argument(
        "--socketcand-port",
        type=port(0, note=" (0: off)"),
        default=None,
        metavar="PORT",
        help="serve CAN over TCP (socketcand) on PORT of the profile's "
        f"endpoints.can.socketcand.host (default {DEFAULT_SOCKETCAND_PORT}, 0: off)",
    )


def _overrides(args: argparse.Namespace) -> EndpointOverrides:
    params = {
        field: value
        for field, value in (
            ("interface", getattr(args, "can_interface", None)),
            ("channel", getattr(args, "can_channel", None)),
        )
        if value is not None
    }
    socketcand = getattr(args, "socketcand_port", None)
    options = {"socketcand_port": socketcand} if socketcand is not None else {}
    return EndpointOverrides(params=params, options=options)


def _build(context: EndpointContext) -> Sequence[Endpoint]:
    from hilgw.endpoints.can.endpoint import CanEndpoint
    from hilgw.endpoints.can.setup import choose_interface

    params: CanParams = context.params
    interface, channel = choose_interface(params.interface, params.channel)
    bus = CanEndpoint(
        context.artifact,
        context.image.values,
        interface=interface,
        channel=channel,
        bitrate=params.bitrate,
        on_sync=context.services.grant,
        stagger_s=context.cycle_s,
    )
    relay = params.socketcand
    port = int(context.options.get("socketcand_port", relay.port))
    if not port:
        return [bus]
    from hilgw.endpoints.can.socketcand import SocketcandServer, server_tls_context

    tls = None if relay.tls is None else server_tls_context(relay.tls)
    server = SocketcandServer(
        bus,
        host=relay.host,
        port=port,
        max_clients=relay.max_clients,
        handshake_timeout_s=relay.handshake_timeout_s,
        allowed_clients=relay.allowed_clients,
        tls=tls,
        senders=None if relay.tls is None else relay.tls.senders,
    )
    return [bus, server]


KIND = EndpointKind(
    name="can",
    params=CanParams,
    build_artifact=_artifact,
    build=_build,
    add_options=_add_options,
    overrides=_overrides,
    description="CAN (python-can: SocketCAN, virtual) and a socketcand TCP relay",
    exposure=can_exposure,
)
