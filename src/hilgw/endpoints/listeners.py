"""The bind policy of the gateway's TCP listeners (Modbus, socketcand), for their params.

A gateway on one machine binds to loopback and nobody else can reach it. A test hall
binds some listeners to its network, and then the fieldbus's own protection is all
there is: Modbus has none (an address allow-list is the only barrier), socketcand has
none unless it is behind TLS with client certificates. So a listener bound to an
address that is not loopback (``0.0.0.0`` and ``::`` among them) must name its
``allowed_clients`` in the profile: the default loopback list is never silently taken
for a hall's network (:func:`check_bind`, an error at profile validation). What is
allowed but risky is a warning of ``hilgw profile check``
(:mod:`hilgw.profile.exposure`, from each kind's ``exposure`` hook).

Light on purpose: the params models call it at their validation.
"""

from __future__ import annotations

import ipaddress
from collections.abc import Sequence
from typing import TYPE_CHECKING

from pydantic import IPvAnyNetwork, ValidationError
from pydantic_core import PydanticCustomError

if TYPE_CHECKING:
    from pydantic import BaseModel

#: host names that are loopback whatever the resolver says
LOOPBACK_NAMES = frozenset({"localhost", "localhost.localdomain", "ip6-localhost"})
AnyNetwork = ipaddress.IPv4Network | ipaddress.IPv6Network


def loopback_networks() -> list[IPvAnyNetwork]:
    """The default allow-list: this machine only."""
    return [ipaddress.IPv4Network("127.0.0.0/8"), ipaddress.IPv6Network("::1/128")]


def is_loopback_host(host: str) -> bool:
    """Whether a bind address reaches this machine only. A host name other than
    ``localhost`` is not loopback (what it resolves to is the resolver's, not the
    profile's), nor are the any-addresses ``0.0.0.0`` and ``::``."""
    if host.lower() in LOOPBACK_NAMES:
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def is_allowed(address: str, networks: Sequence[AnyNetwork]) -> bool:
    """Whether a peer's address is in one of the networks (an IPv4 peer of an IPv6
    listener, ``::ffff:a.b.c.d``, as its IPv4 address); an unparsable one is not."""
    try:
        ip = ipaddress.ip_address(address.split("%", 1)[0])
    except ValueError:
        return False
    if isinstance(ip, ipaddress.IPv6Address) and ip.ipv4_mapped is not None:
        ip = ip.ipv4_mapped
    return any(ip in net for net in networks)


def check_bind(model: BaseModel, what: str) -> None:
    """The bind policy for a params model with ``host`` and ``allowed_clients``: a
    non-loopback ``host`` without ``allowed_clients`` named in the profile is a
    validation error located at ``host``.

    Raised as a pydantic ValidationError from the model's validator, which pydantic
    reports at ``<section>.host``, so the loader names the file, line and field."""
    host = str(getattr(model, "host"))  # noqa: B009 (every caller's model has one)
    if is_loopback_host(host) or "allowed_clients" in model.model_fields_set:
        return
    error = PydanticCustomError(
        "bind_policy",
        "{what} binds to {host}, which is not loopback: name allowed_clients (the client "
        "addresses or networks that may connect) beside host, or bind to 127.0.0.1",
        {"what": what, "host": host},
    )
    raise ValidationError.from_exception_data(
        type(model).__name__, [{"type": error, "loc": ("host",), "input": host}]
    )


def allow_list_warnings(
    networks: Sequence[AnyNetwork], field: str, what: str
) -> list[tuple[str, str]]:
    """A warning (field, message) for an allow-list that lets any address in."""
    wide = [net for net in networks if net.prefixlen == 0]
    if not wide:
        return []
    names = ", ".join(str(net) for net in wide)
    return [
        (
            field,
            f"{what}'s allowed_clients contains {names}: every address may connect; "
            "name the hosts or networks that need to",
        )
    ]
