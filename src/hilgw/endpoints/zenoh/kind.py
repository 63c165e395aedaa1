"""Zenoh as the gateway's registry sees it: the profile's ``endpoints.zenoh``, the key
list, ``--zenoh-listen/--zenoh-connect``, and the session endpoint."""

from __future__ import annotations

import argparse
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from hilgw.channels.registry import ChannelRegistry
from hilgw.endpoints.registry import EndpointContext, EndpointKind, EndpointOverrides
from hilgw.endpoints.zenoh.exposure import zenoh_exposure
from hilgw.endpoints.zenoh.keys import KeyEntry, bench_root, build_keys
from hilgw.endpoints.zenoh.params import ZenohParams

if TYPE_CHECKING:
    from hilgw.endpoints.base import Endpoint


@dataclass(frozen=True, slots=True)
class ZenohKeys:
    """Every key of a bench (iterable as its entries), with the problems found."""

    entries: list[KeyEntry]
    problems: list[tuple[str, str]]

    def __iter__(self) -> Iterator[KeyEntry]:
        return iter(self.entries)

    def __len__(self) -> int:
        return len(self.entries)


def _artifact(registry: ChannelRegistry, params: ZenohParams, bench_id: str) -> ZenohKeys:
    return ZenohKeys(*build_keys(registry, params, bench_id))


def _add_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--zenoh-listen",
        default=None,
        metavar="ENDPOINT",
        help="Zenoh listen endpoint (default: the profile's, tcp/127.0.0.1:7447; off: no Zenoh)",
    )
    parser.add_argument(
        "--zenoh-connect",
        action="append",
        default=None,
        metavar="ENDPOINT",
        help="Zenoh endpoint to connect to, repeatable (a test hall's router: hilgw router)",
    )
    parser.add_argument(
        "--security",
        type=Path,
        default=None,
        metavar="DIR",
        help="a secured hall (hilgw security init DIR): mutual TLS on every Zenoh link, "
        "with this bench's certificate and access control",
    )


def _overrides(args: argparse.Namespace) -> EndpointOverrides:
    listen = getattr(args, "zenoh_listen", None)
    connect = getattr(args, "zenoh_connect", None)
    if listen == "off":
        return EndpointOverrides(params={"enabled": False})
    params: dict[str, list[str]] = {}
    if listen is not None:
        params["listen"] = [listen]
    if connect:
        params["connect"] = list(connect)
    security = getattr(args, "security", None)
    return EndpointOverrides(params=params, options={"security": security} if security else {})


def _build(context: EndpointContext) -> Sequence[Endpoint]:
    from hilgw.endpoints.zenoh.endpoint import ZenohEndpoint

    params: ZenohParams = context.params
    security = context.options.get("security")
    if security is not None:
        from hilgw.security.zenoh_access import Hall, secure_bench

        params = secure_bench(params, Hall.open(Path(security)), context.bench_id)
    services = context.services
    return [
        ZenohEndpoint(
            params,
            bench_root(params, context.bench_id),
            context.artifact.entries,
            context.acquisition,
            status_record=services.status_record,
            health=services.health,
            profile_json=services.profile_json,
            operator=services.operators,
        )
    ]


KIND = EndpointKind(
    name="zenoh",
    params=ZenohParams,
    build_artifact=_artifact,
    build=_build,
    add_options=_add_options,
    overrides=_overrides,
    description="Zenoh (zenoh-python): publications, queryables, operator requests",
    exposure=zenoh_exposure,
)
