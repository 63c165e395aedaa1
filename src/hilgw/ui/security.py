"""Who may reach the operator station, and from which page.

The station listens on loopback by default, where the machine's own users are trusted as
they are by every other endpoint of the bench. On any other address it refuses to start
without an access token: a test hall's network is shared, and the commands page moves a
12 MW engine. With a token, a request is authorised by the ``hilgw_token`` cookie (set
once by opening ``/?token=...``) or an ``Authorization: Bearer`` header. Commands and the
WebSocket also check the ``Origin`` header against the station's own address, so another
page open in the operator's browser cannot drive the bench through it (cross-site
WebSocket hijacking). Pure functions: the server applies them.
"""

from __future__ import annotations

import hmac
import ipaddress
from collections.abc import Mapping

from hilgw.errors import ConfigError

COOKIE = "hilgw_token"
MIN_TOKEN_CHARS = 16


def is_loopback(host: str) -> bool:
    """127.0.0.0/8, ::1 or ``localhost``."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


def check_listen(host: str, token: str | None) -> None:
    """ConfigError when the station would serve a shared network without a token."""
    if token is not None and len(token) < MIN_TOKEN_CHARS:
        raise ConfigError(
            f"the access token has {len(token)} characters; use at least {MIN_TOKEN_CHARS}",
            field="--token",
        )
    if not is_loopback(host) and token is None:
        raise ConfigError(
            f"listening on {host} (not loopback) needs an access token: pass --token or set "
            "HILGW_UI_TOKEN (the station can command the bench)",
            field="--listen",
        )


def authorised(token: str | None, cookies: Mapping[str, str], headers: Mapping[str, str]) -> bool:
    """The request carries the token (always true when none is configured)."""
    if token is None:
        return True
    offered = cookies.get(COOKIE, "")
    bearer = headers.get("Authorization", "")
    if bearer.startswith("Bearer "):
        offered = bearer[len("Bearer ") :]
    return hmac.compare_digest(offered.encode(), token.encode())


def origin_allowed(origin: str | None, scheme: str, host_header: str | None) -> bool:
    """A browser request comes from the station's own page (``Origin`` equals its address).

    A request without ``Origin`` is not from a page (a script, curl): allowed, as the
    token (if any) still applies."""
    if origin is None:
        return True
    return host_header is not None and origin == f"{scheme}://{host_header}"
