"""The base of every schema: strict pydantic models and the float types they share.

It sits beside :mod:`hilgw.errors` at the bottom of the package, so every layer's schema
(plant, channels, endpoints, runtime settings, scenarios) derives from it without
importing another layer.
"""

from __future__ import annotations

from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field

PositiveFloat = Annotated[float, Field(gt=0.0, allow_inf_nan=False)]
NonNegativeFloat = Annotated[float, Field(ge=0.0, allow_inf_nan=False)]
Fraction = Annotated[float, Field(ge=0.0, le=1.0, allow_inf_nan=False)]


class StrictModel(BaseModel):
    """Base of every schema: unknown keys are errors, so a typo never passes silently;
    NaN and infinities are refused in every float field (``.nan`` in YAML is a typo too)."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)
