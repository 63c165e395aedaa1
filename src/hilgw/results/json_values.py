"""JSON has no NaN or infinity: the one place where they become null for every writer
(the scenario report, ``hilgw compare --json``, ``hilgw watch`` JSONL)."""

from __future__ import annotations

import math
from typing import Any


def finite(value: float) -> float | None:
    """``value``, or None when it is NaN or infinite (JSON has neither)."""
    return value if math.isfinite(value) else None


def without_nan(value: Any) -> Any:
    """``value`` with every non-finite float, however deep, replaced by None."""
    if isinstance(value, float):
        return finite(value)
    if isinstance(value, dict):
        return {k: without_nan(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [without_nan(v) for v in value]
    return value
