"""The endpoint registry: every fieldbus kind the gateway can serve, found in one place.

A fieldbus is one folder under ``hilgw/endpoints/`` whose ``kind`` module exposes an
:class:`EndpointKind`: its name (the profile's ``endpoints.<name>`` section), its params
model, an artifact builder (the DBC's layout, the register map, the key list, the address
space: generated from the channel registry, with every problem found), its command-line
options and a factory for its endpoints. The built-in kinds are listed in
:data:`BUILTIN_KINDS`, one line each; more come from installed packages through the
``hilgw.endpoints`` entry-point group (python-can's ``can.interface`` pattern), so a third
party ships a fieldbus as a package of its own::

    [project.entry-points."hilgw.endpoints"]
    mybus = "mybus_hilgw.kind:KIND"

The ``kind`` modules stay light (params, artifact builders, option parsing): a factory
imports the heavy library (python-can, pymodbus, zenoh, asyncua) only when it builds.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from functools import cache
from importlib import import_module
from importlib.metadata import entry_points
from typing import TYPE_CHECKING, Any, Generic, Protocol, TypeVar

from hilgw.errors import ConfigError
from hilgw.schema import StrictModel

if TYPE_CHECKING:
    from hilgw.channels.acquisition import Acquisition
    from hilgw.channels.process_image import ProcessImage
    from hilgw.channels.registry import ChannelRegistry
    from hilgw.endpoints.base import Endpoint, OperatorDesk

#: the built-in fieldbuses, ``module:attribute`` of each one's :class:`EndpointKind`, in
#: the order they are built and published each cycle
BUILTIN_KINDS: tuple[str, ...] = (
    "hilgw.endpoints.can.kind:KIND",
    "hilgw.endpoints.modbus.kind:KIND",
    "hilgw.endpoints.zenoh.kind:KIND",
    "hilgw.endpoints.opcua.kind:KIND",
)
ENTRY_POINT_GROUP = "hilgw.endpoints"


class EndpointParams(StrictModel):
    """What every fieldbus's profile section has: whether it runs."""

    enabled: bool = True


class Artifact(Protocol):
    """A view generated from the channel registry for one fieldbus (the CAN layout, the
    register map, the key list, the address space), with the problems found building it
    as (profile field, reason) pairs."""

    @property
    def problems(self) -> list[tuple[str, str]]: ...


@dataclass(frozen=True, slots=True)
class GatewayServices:
    """What the gateway offers its endpoints beyond the process image: the status and
    health records (built on the cycle thread, bounded copies), where operator requests
    go, and, in lockstep, the clock's grant (a SYNC frame advances the bench)."""

    status_record: Callable[[], dict[str, Any]]
    health: Callable[[], Any]
    operators: OperatorDesk
    grant: Callable[[int], None] | None = None
    profile_json: str = ""


@dataclass(frozen=True, slots=True)
class EndpointContext:
    """Everything an endpoint factory may use: the profile's bench identity, this kind's
    params (after command-line overrides) and artifact, the channel registry, the process
    image it publishes from, the acquisition (RCP blocks), the cycle period, the
    gateway's services and this kind's command-line options."""

    bench_id: str
    bench_name: str
    params: Any
    artifact: Any
    registry: ChannelRegistry
    image: ProcessImage
    acquisition: Acquisition
    cycle_s: float
    services: GatewayServices
    options: Mapping[str, Any] = field(default_factory=dict)


P = TypeVar("P", bound=EndpointParams)


@dataclass(frozen=True, slots=True)
class EndpointKind(Generic[P]):
    """One fieldbus, as the gateway sees it.

    ``build_artifact(registry, params, bench_id)`` generates the fieldbus's view of the
    channels; ``build(context)`` makes its endpoints (a kind may serve more than one,
    as CAN serves the bus and a socketcand relay). ``add_options`` adds the kind's
    command-line options to ``hilgw run``; ``overrides(namespace)`` turns what was given
    into (a) updates of the params (validated by the params model) and (b) options for
    the factory (``EndpointContext.options``); an empty result changes nothing.
    ``exposure(params)`` lists what of the kind's listeners the network can reach without
    authentication, as (field within the kind's section, message) pairs: ``hilgw profile
    check`` warns about each (:mod:`hilgw.profile.exposure`).
    """

    name: str
    params: type[P]
    build_artifact: Callable[[ChannelRegistry, P, str], Artifact]
    build: Callable[[EndpointContext], Sequence[Endpoint]]
    add_options: Callable[[argparse.ArgumentParser], None] | None = None
    overrides: Callable[[argparse.Namespace], EndpointOverrides] | None = None
    description: str = ""
    exposure: Callable[[P], list[tuple[str, str]]] | None = None


@dataclass(frozen=True, slots=True)
class EndpointOverrides:
    """What the command line changes for one kind: params updates (``{"port": 0}``,
    ``{"enabled": False}``) and factory options (``{"interface": "virtual"}``)."""

    params: Mapping[str, Any] = field(default_factory=dict)
    options: Mapping[str, Any] = field(default_factory=dict)


class EndpointsParamsBase(StrictModel):
    """The profile's ``endpoints`` section: one field per registered kind, named as the
    kind, holding the kind's params (the model is made by :func:`endpoints_model`)."""

    def of(self, name: str) -> EndpointParams:
        """The params of the kind called ``name``."""
        params = getattr(self, name, None)
        if not isinstance(params, EndpointParams):
            raise ConfigError(f"no endpoint kind '{name}' in this profile's endpoints")
        return params

    if TYPE_CHECKING:  # the fields are the registered kinds', known only when it is made

        def __getattr__(self, name: str) -> Any: ...


def endpoints_model(kinds: Sequence[EndpointKind[Any]]) -> type[EndpointsParamsBase]:
    """The ``endpoints`` section's model for these kinds: each kind's params under its
    name, defaulting to the params' defaults (so a profile names only what it changes)."""
    from pydantic import Field, create_model

    fields: dict[str, Any] = {
        kind.name: (kind.params, Field(default_factory=kind.params)) for kind in kinds
    }
    model: type[EndpointsParamsBase] = create_model(
        "EndpointsParams",
        __base__=EndpointsParamsBase,
        __doc__="The fieldbus endpoints; each is generated from the one channel registry.",
        **fields,
    )
    return model


def _load(reference: str, origin: str) -> EndpointKind[Any]:
    module_name, _, attribute = reference.partition(":")
    try:
        kind = getattr(import_module(module_name), attribute or "KIND")
    except (ImportError, AttributeError) as exc:
        raise ConfigError(f"cannot load endpoint kind '{reference}' ({origin}): {exc}") from exc
    if not isinstance(kind, EndpointKind):
        raise ConfigError(f"'{reference}' ({origin}) is not an EndpointKind")
    return kind


@cache
def endpoint_kinds() -> tuple[EndpointKind[Any], ...]:
    """The built-in kinds, then those installed packages register, each name once.

    Discovered once per process (the installed packages do not change while it runs);
    the tuple is immutable, so two gateways in one process share it safely."""
    kinds = [_load(reference, "built in") for reference in BUILTIN_KINDS]
    for point in entry_points(group=ENTRY_POINT_GROUP):
        kinds.append(_load(point.value, f"entry point '{point.name}'"))
    seen: set[str] = set()
    for kind in kinds:
        if kind.name in seen:
            raise ConfigError(f"two endpoint kinds are named '{kind.name}'")
        seen.add(kind.name)
    return tuple(kinds)


def endpoint_kind(name: str) -> EndpointKind[Any]:
    """The kind called ``name`` (ConfigError naming the known ones otherwise)."""
    for kind in endpoint_kinds():
        if kind.name == name:
            return kind
    known = ", ".join(k.name for k in endpoint_kinds())
    raise ConfigError(f"no endpoint kind '{name}' (known: {known})")
