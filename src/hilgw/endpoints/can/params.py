"""CAN settings of a profile, the socketcand relay's listener among them.

socketcand has no authentication of its own: bound beyond loopback it needs
``allowed_clients`` named in the profile (:func:`hilgw.endpoints.listeners.check_bind`),
and it may be put behind TLS (stunnel-style: TLS around the same line protocol) with the
hall's certificates, a client certificate of the hall's CA required by default.
``hilgw profile check`` warns about a socketcand listener beyond loopback without client
certificates (:func:`can_exposure`).
"""

from __future__ import annotations

from pathlib import Path

from pydantic import Field, IPvAnyNetwork, model_validator

from hilgw.endpoints.listeners import (
    allow_list_warnings,
    check_bind,
    is_loopback_host,
    loopback_networks,
)
from hilgw.endpoints.registry import EndpointParams
from hilgw.schema import PositiveFloat, StrictModel

#: the socketcand relay's TCP port unless the profile or ``--socketcand-port`` says otherwise
DEFAULT_SOCKETCAND_PORT = 29536


class SocketcandTls(StrictModel):
    """TLS around the socketcand protocol (PEM files; relative paths from the working
    directory). With ``require_client_certificate`` a client must present a certificate
    signed by ``ca``; its common name is the client's identity in the audit log, and
    ``senders`` (when given) names the identities that may put frames on the bus: any
    other client only watches (its ``< send >`` refused, ``rejected_not_sender``)."""

    certificate: Path = Field(description="the server's certificate (PEM, chain allowed)")
    private_key: Path = Field(description="the server certificate's private key (PEM)")
    ca: Path | None = Field(None, description="the CA client certificates must be signed by")
    require_client_certificate: bool = Field(
        True, description="refuse clients without a certificate of ca (counted refused_tls)"
    )
    senders: list[str] | None = Field(
        None,
        description="certificate common names that may send frames (e.g. the bench's "
        "controller-<id>); the others only watch. null: every client may send",
    )

    @model_validator(mode="after")
    def _ca_for_clients(self) -> SocketcandTls:
        if self.require_client_certificate and self.ca is None:
            raise ValueError(
                "require_client_certificate needs ca (the CA the client certificates are "
                "checked against); name ca or set require_client_certificate: false"
            )
        if self.senders is not None and not self.require_client_certificate:
            raise ValueError(
                "senders needs require_client_certificate: true (without a certificate "
                "a client has no name to be allowed by)"
            )
        return self


class SocketcandParams(StrictModel):
    """The socketcand relay's listener: where, who may connect, TLS."""

    host: str = Field(
        "127.0.0.1",
        description="bind address (loopback by default; any other needs allowed_clients)",
    )
    port: int = Field(
        DEFAULT_SOCKETCAND_PORT,
        ge=0,
        le=65535,
        description="TCP port (0: no relay; --socketcand-port overrides it)",
    )
    allowed_clients: list[IPvAnyNetwork] = Field(
        default_factory=loopback_networks,
        description="client addresses or networks that may connect; others are closed at "
        "accept (counted refused_address)",
    )
    max_clients: int = Field(16, ge=1, le=1024, description="connected clients at once")
    handshake_timeout_s: PositiveFloat = Field(
        10.0, le=3600.0, description="from connecting (TLS included) to raw mode"
    )
    tls: SocketcandTls | None = None

    @model_validator(mode="after")
    def _check_bind(self) -> SocketcandParams:
        check_bind(self, "the socketcand server")
        return self


class CanParams(EndpointParams):
    """Bus, identifiers and layout rules of the CAN endpoint."""

    interface: str = "socketcan"
    channel: str = "vcan0"
    bitrate: int = Field(500_000, ge=10_000, le=1_000_000)
    extended_ids: bool = False
    command_base_id: int = Field(0x100, ge=0)
    measurement_base_id: int = Field(0x200, ge=0)
    command_cycle_ms: PositiveFloat = Field(10.0, description="the controller's send period")
    max_bus_load: float = Field(0.7, gt=0.0, le=1.0, description="share of the bit rate")
    gateway_node: str = Field("HILGW", pattern=r"^[A-Za-z_][A-Za-z0-9_]*$")
    controller_node: str = Field("CONTROLLER", pattern=r"^[A-Za-z_][A-Za-z0-9_]*$")
    command_checksum: bool = Field(True, description="CRC-8 in every command frame")
    max_counter_step: int = Field(
        7,
        ge=1,
        le=15,
        description="largest forward step of a command frame's 4-bit rolling counter "
        "accepted from one frame to the next (E2E P01's MaxDeltaCounterInit): 1 = no frame "
        "may be lost, 15 = only a repeat is refused",
    )
    sync_id: int = Field(0x080, ge=0, description="lockstep: uint16 LE = cycles to advance")
    sync_done_id: int = Field(
        0x081,
        ge=0,
        description="lockstep: sent once a SYNC's cycles have all run and their measurement "
        "frames are sent; uint16 LE cycles granted, uint32 LE bench cycle (mod 2**32)",
    )
    socketcand: SocketcandParams = Field(default_factory=SocketcandParams)


def can_exposure(params: CanParams) -> list[tuple[str, str]]:
    """``profile check``'s warnings for the socketcand listener (fields within the section)."""
    relay = params.socketcand
    if not relay.port or is_loopback_host(relay.host):
        return []
    warnings: list[tuple[str, str]] = []
    tls = relay.tls
    if tls is None or not tls.require_client_certificate:
        how = "without TLS" if tls is None else "with TLS but no client certificates"
        warnings.append(
            (
                "socketcand.tls" if tls is not None else "socketcand.host",
                f"the socketcand server listens on {relay.host} {how}: socketcand has no "
                "authentication, so anyone at an address in allowed_clients can put frames "
                "on the bench's bus; set socketcand.tls with ca and "
                "require_client_certificate: true",
            )
        )
    elif tls.senders is None:
        warnings.append(
            (
                "socketcand.tls",
                f"the socketcand server listens on {relay.host} and takes frames from every "
                "certificate of its CA (observers' and other benches' controllers' too); name "
                "the bench's controller in socketcand.tls.senders",
            )
        )
    return warnings + allow_list_warnings(
        relay.allowed_clients, "socketcand.allowed_clients", "the socketcand server"
    )
