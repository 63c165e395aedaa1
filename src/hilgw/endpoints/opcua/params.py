"""OPC UA settings of a profile.

Kept free of asyncua (the gateway process never imports it: the server runs in its own
process). Security follows OPC UA Part 2 and Part 4 §7.36/§7.41: the ``none`` policy
serves anonymous clients, read-only unless they connect over loopback; the
``Basic256Sha256_SignAndEncrypt`` policy needs the server's application instance
certificate and its private key (PEM or DER files), and users listed here log in with a
user name and password over it (an authenticated user may write commands).
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from pydantic import Field, model_validator

from hilgw.endpoints.registry import EndpointParams
from hilgw.schema import StrictModel

SecurityPolicyName = Literal["none", "Basic256Sha256_SignAndEncrypt"]


def _anonymous_only() -> list[SecurityPolicyName]:
    return ["none"]


class OpcUaUser(StrictModel):
    """A user who may log in with a user name and password (and then write commands)."""

    username: str = Field(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_.@-]+$")
    password: str = Field(min_length=1, max_length=256)


class OpcUaSecurity(StrictModel):
    """Which security policies the server's endpoints offer, its certificate and users."""

    policies: list[SecurityPolicyName] = Field(
        default_factory=_anonymous_only,
        min_length=1,
        description="none: anonymous, read-only except over loopback; "
        "Basic256Sha256_SignAndEncrypt: needs certificate and private_key",
    )
    certificate: Path | None = Field(None, description="server certificate file (PEM or DER)")
    private_key: Path | None = Field(None, description="its private key file (PEM)")
    users: list[OpcUaUser] = Field(
        default_factory=list, description="user name / password logins (they may write)"
    )

    @model_validator(mode="after")
    def _check(self) -> OpcUaSecurity:
        if len(set(self.policies)) != len(self.policies):
            raise ValueError("a security policy is listed twice")
        signs = "Basic256Sha256_SignAndEncrypt" in self.policies
        if signs and (self.certificate is None or self.private_key is None):
            raise ValueError(
                "policy Basic256Sha256_SignAndEncrypt needs certificate and private_key"
            )
        if self.users and not signs:
            raise ValueError(
                "users log in with passwords: offer Basic256Sha256_SignAndEncrypt too, "
                "so no password crosses the network in clear"
            )
        names = [user.username for user in self.users]
        if len(set(names)) != len(names):
            raise ValueError("a user name is listed twice")
        return self


class OpcUaParams(EndpointParams):
    """Server address, namespace, security and whether remote clients may write."""

    enabled: bool = True
    host: str = Field("127.0.0.1", description="bind address (loopback by default)")
    port: int = Field(4840, ge=0, le=65535, description="TCP port (0: any free port)")
    namespace_uri: str = Field(
        "",
        max_length=256,
        description='the namespace of the bench\'s nodes ("": urn:hilgw:<bench id>)',
    )
    security: OpcUaSecurity = Field(default_factory=OpcUaSecurity)
    writable_from_remote: bool = Field(
        False,
        description="anonymous clients from other hosts may write commands too "
        "(off: only loopback or authenticated clients write)",
    )
    status_period_s: float = Field(
        0.05, gt=0.0, le=10.0, description="how often the status record is copied to the server"
    )

    def namespace_for(self, bench_id: str) -> str:
        """The namespace URI: the configured one, or ``urn:hilgw:<bench id>``."""
        return self.namespace_uri or f"urn:hilgw:{bench_id}"

    @property
    def url(self) -> str:
        """The endpoint URL clients connect to (with the configured port)."""
        return f"opc.tcp://{self.host}:{self.port}"


def opcua_exposure(params: OpcUaParams) -> list[tuple[str, str]]:
    """``hilgw profile check``'s warnings (:mod:`hilgw.profile.exposure`): a server the
    network reaches that lets anonymous clients in (to read; with ``writable_from_remote``
    to write commands too)."""
    from hilgw.endpoints.listeners import is_loopback_host

    if is_loopback_host(params.host):
        return []
    found: list[tuple[str, str]] = []
    if params.writable_from_remote:
        found.append(
            (
                "writable_from_remote",
                f"OPC UA on {params.host}: anonymous clients from the network may write "
                "commands (users over Basic256Sha256_SignAndEncrypt authenticate them)",
            )
        )
    if "none" in params.security.policies:
        found.append(
            (
                "security.policies",
                f"OPC UA on {params.host} offers the none policy: anyone on the network "
                "reads every channel unauthenticated and unencrypted",
            )
        )
    return found
