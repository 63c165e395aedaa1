"""Modbus settings of a profile.

Connection management follows the Modbus Messaging on TCP/IP Implementation Guide
V1.0b (§4.2.1): a server keeps a client's connection open as long as it is used, and
when ``max_connections`` are open and a new client connects it closes the oldest unused
one rather than turn the newcomer away; ``idle_timeout_s`` closes a connection that
has had no traffic for that long, so clients that went away without closing never hold
slots for ever. A connection with a partial frame is closed sooner
(``incomplete_frame_timeout_s``), so the idle timeout may not be shorter than that one.

Modbus has no authentication: bound beyond loopback, the address allow-list is all that
protects the bench, so a ``host`` that is not loopback needs ``allowed_clients`` named
in the profile (:func:`hilgw.endpoints.listeners.check_bind`), and ``hilgw profile
check`` warns about every such listener (:func:`modbus_exposure`).
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field, IPvAnyNetwork, model_validator

from hilgw.endpoints.listeners import (
    allow_list_warnings,
    check_bind,
    is_loopback_host,
    loopback_networks,
)
from hilgw.endpoints.registry import EndpointParams
from hilgw.schema import StrictModel


class RtuParams(StrictModel):
    """Modbus RTU on a serial line (the device address is the profile's ``device_id``)."""

    port: str = Field(description="serial device, e.g. /dev/ttyUSB0 (or a pty in tests)")
    baudrate: int = Field(19200, ge=300, le=921600)
    parity: Literal["N", "E", "O"] = "E"
    stopbits: Literal[1, 2] = 1

    @property
    def char_time_s(self) -> float:
        bits = 1 + 8 + (0 if self.parity == "N" else 1) + self.stopbits
        return bits / self.baudrate

    @property
    def frame_gap_s(self) -> float:
        """t3.5: 3.5 characters of silence end a frame (fixed 1.75 ms above 19,200 bit/s)."""
        return 0.00175 if self.baudrate > 19200 else 3.5 * self.char_time_s


class ModbusParams(EndpointParams):
    """Server, device id, value format and where each table's allocation starts."""

    host: str = Field(
        "127.0.0.1",
        description="bind address (loopback by default; any other needs allowed_clients)",
    )
    port: int = Field(5020, ge=0, le=65535, description="TCP port (0: any free port)")
    allowed_clients: list[IPvAnyNetwork] = Field(
        default_factory=loopback_networks,
        description="client addresses or networks that may connect; others are refused "
        "(counted as rejected_refused_address)",
    )
    max_connections: int = Field(
        8,
        ge=1,
        le=1024,
        description="open TCP connections; a new client beyond them closes the oldest unused one",
    )
    incomplete_frame_timeout_s: float = Field(
        5.0,
        gt=0.0,
        le=3600.0,
        description="a connection holding a partial frame this long is closed",
    )
    idle_timeout_s: float | None = Field(
        60.0,
        gt=0.0,
        le=86400.0,
        description="a connection without a request (or an answer taken) this long is closed; "
        "null: never",
    )
    rtu: RtuParams | None = None
    device_id: int = Field(1, ge=0, le=247)
    analog_format: Literal["float32", "int16"] = Field(
        "float32", description="measurements as IEEE float in two registers, or scaled int16"
    )
    word_order: Literal["big", "little"] = Field(
        "big", description="big: high word first (ABCD); little: low word first (CDAB)"
    )
    input_register_base: int = Field(0, ge=0, le=65535)
    discrete_input_base: int = Field(0, ge=0, le=65535)
    holding_register_base: int = Field(0, ge=0, le=65535)
    coil_base: int = Field(0, ge=0, le=65535)

    @model_validator(mode="after")
    def _check_timeouts(self) -> ModbusParams:
        idle, partial = self.idle_timeout_s, self.incomplete_frame_timeout_s
        if idle is not None and idle < partial:
            raise ValueError(
                f"idle_timeout_s ({idle:g} s) is shorter than incomplete_frame_timeout_s "
                f"({partial:g} s): a partial frame would be closed as idle before its own "
                "timeout; raise idle_timeout_s or lower incomplete_frame_timeout_s"
            )
        return self

    @model_validator(mode="after")
    def _check_bind(self) -> ModbusParams:
        check_bind(self, "the Modbus server")
        return self


def modbus_exposure(params: ModbusParams) -> list[tuple[str, str]]:
    """``profile check``'s warnings for the Modbus listener (fields within the section)."""
    if is_loopback_host(params.host):
        return []
    warnings = [
        (
            "host",
            f"the Modbus server listens on {params.host}: Modbus has no authentication, "
            "so anyone at an address in allowed_clients can read and command the bench "
            "(the allow-list is its only protection)",
        )
    ]
    return warnings + allow_list_warnings(
        params.allowed_clients, "allowed_clients", "the Modbus server"
    )
