"""The plant's shared schema pieces: static characteristics as tables of points."""

from __future__ import annotations

from pydantic import Field, model_validator

from hilgw.plant.characteristic import Characteristic
from hilgw.schema import StrictModel


class TableParams(StrictModel):
    """A static characteristic as a table of points (x strictly increasing)."""

    x: list[float] = Field(min_length=2)
    y: list[float] = Field(min_length=2)

    @model_validator(mode="after")
    def _check_table(self) -> TableParams:
        Characteristic(self.x, self.y)  # raises ConfigError with the precise reason
        return self

    def build(self, name: str, x_unit: str = "", y_unit: str = "") -> Characteristic:
        """The interpolating characteristic for this table."""
        return Characteristic(self.x, self.y, name=name, x_unit=x_unit, y_unit=y_unit)


class RisingTableParams(TableParams):
    """A table whose y values never fall and rise overall, so the static mode can invert it."""

    @model_validator(mode="after")
    def _check_rising(self) -> RisingTableParams:
        if not self.build("table").is_rising:
            raise ValueError("y values must never fall and must rise overall (it is inverted)")
        return self
