"""Modbus settings of a profile."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from hilgw.plant.params import StrictModel


class ModbusParams(StrictModel):
    """Server, device id, value format and where each table's allocation starts."""

    enabled: bool = True
    host: str = "127.0.0.1"
    port: int = Field(5020, ge=1, le=65535)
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
