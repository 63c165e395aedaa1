"""Auxiliary physical quantities at the sensor locations of the bench.

The engine model of the paper yields A_DI, G_F, n_T, N_E and n_FR; a bench measures much
more (compressor-discharge and exhaust temperatures, oil pressures, bearing temperatures).
These are static maps of plant quantities with an optional first-order lag, stated in the
profile: ``value = base + f(source)`` with ``f`` a PCHIP table, lagged by ``lag_s``. They are
plausible shapes for an engine of this class, not identified data; each is documented
where the profile defines it.
"""

from __future__ import annotations

import math

from pydantic import Field

from hilgw.errors import ConfigError
from hilgw.plant.params import TableParams
from hilgw.schema import NonNegativeFloat, StrictModel


class AuxiliaryQuantityParams(StrictModel):
    """``value = base + f(source)``, lagged by ``lag_s`` (0: no lag)."""

    source: str = Field(description="plant quantity (snapshot key) the table reads")
    table: TableParams
    base: str | None = Field(None, description="plant quantity added to the table's value")
    lag_s: NonNegativeFloat = 0.0
    unit: str = ""
    description: str = ""


class AuxiliaryQuantities:
    """Evaluates every auxiliary quantity from a plant snapshot; keeps the lag states."""

    def __init__(self, params: dict[str, AuxiliaryQuantityParams], known: set[str]) -> None:
        self.params = params
        for name, spec in params.items():
            for ref in (spec.source, spec.base):
                if ref is not None and ref not in known and ref not in params:
                    raise ConfigError(
                        f"unknown quantity '{ref}'", field=f"acquisition.quantities.{name}"
                    )
        self._tables = {name: spec.table.build(name) for name, spec in params.items()}
        self._state: dict[str, float] = {}

    def update(self, values: dict[str, float], dt_s: float) -> None:
        """Add every auxiliary quantity to ``values`` (in place), advancing lags by dt_s."""
        for name, spec in self.params.items():
            target = self._tables[name](values[spec.source])
            if spec.base is not None:
                target += values[spec.base]
            if spec.lag_s > 0.0 and name in self._state:
                alpha = 1.0 - math.exp(-dt_s / spec.lag_s)
                value = self._state[name] + alpha * (target - self._state[name])
            else:
                value = target
            self._state[name] = value
            values[name] = value
