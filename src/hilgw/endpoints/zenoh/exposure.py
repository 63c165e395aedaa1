"""What of a bench's Zenoh session the network can reach without authentication, for
``hilgw profile check``'s warnings (:mod:`hilgw.profile.exposure`).

A Zenoh listener on an address other than loopback lets anyone who reaches it open a
session; without TLS with client certificates (``enable_mtls``) Zenoh does not know who
that is, and without ``access_control`` everyone who got a session may put
``cmd/**``. ``hilgw run --security DIR`` sets all of it; a profile that carries its own
``tls`` and ``access_control`` is judged here as written.
"""

from __future__ import annotations

from hilgw.endpoints.listeners import is_loopback_host
from hilgw.endpoints.zenoh.params import ZenohParams


def locator_host(endpoint: str) -> str:
    """The host of a Zenoh endpoint (``tcp/0.0.0.0:7447``, ``tls/[::1]:7447#iface=eth0``)."""
    address = endpoint.partition("/")[2].split("#", 1)[0].split("?", 1)[0]
    host = address.rpartition(":")[0] or address
    return host.strip("[]")


def zenoh_exposure(params: ZenohParams) -> list[tuple[str, str]]:
    """(field within ``endpoints.zenoh``, message) for each exposure of the session."""
    exposed = [e for e in params.listen if not is_loopback_host(locator_host(e))]
    if not exposed or params.mode == "client":  # a client listens on nothing
        return []
    where = ", ".join(exposed)
    tls = params.tls or {}
    plain = [e for e in exposed if not e.startswith(("tls/", "quic/"))]
    if plain:
        return [
            (
                "listen",
                f"Zenoh listens on {', '.join(plain)} without TLS: anyone who reaches it may "
                "put cmd/** and drive the bench (hilgw run --security DIR: mutual TLS and "
                "access control)",
            )
        ]
    if not tls.get("enable_mtls"):
        return [
            (
                "tls",
                f"Zenoh listens on {where} with TLS but without client certificates "
                "(enable_mtls): it cannot tell a controller from anyone else",
            )
        ]
    if not (params.access_control or {}).get("enabled"):
        return [
            (
                "access_control",
                f"Zenoh on {where} checks client certificates but has no access control: "
                "every certificate of the CA may put cmd/**",
            )
        ]
    return []
