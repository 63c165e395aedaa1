"""``hilgw profile check``'s warnings: every listener reachable from the network without
authentication, and every allow-list that lets any address in.

Warnings, not errors (the exit code stays 0): a hall may mean it. Each endpoint kind
says what of its own listeners is exposed through its ``exposure`` hook
(:attr:`hilgw.endpoints.registry.EndpointKind.exposure`), so a fieldbus added later (or
Zenoh's TLS) reports its own; the bind policy that refuses a profile outright is
:mod:`hilgw.endpoints.listeners`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from hilgw.profile.schema import Profile


def listener_warnings(profile: Profile) -> list[tuple[str, str]]:
    """Every exposure warning of the profile's enabled endpoints, as (dotted field,
    message) pairs, fields from the profile's root (``endpoints.modbus.host``)."""
    from hilgw.endpoints.registry import endpoint_kinds

    warnings: list[tuple[str, str]] = []
    for kind in endpoint_kinds():
        if kind.exposure is None:
            continue
        params = profile.endpoints.of(kind.name)
        if not params.enabled:
            continue
        for field, message in kind.exposure(params):
            warnings.append((f"endpoints.{kind.name}.{field}", message))
    return warnings
