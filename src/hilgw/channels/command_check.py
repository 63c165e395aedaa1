"""The check every endpoint applies to a received command value (range and choices).

Endpoints differ in how a value arrives (a CAN signal's code, Modbus registers, Zenoh
text) and so in how much rounding they must allow (``slack``), not in what is accepted.
"""

from __future__ import annotations

import math

from hilgw.channels.registry import ChannelSpec
from hilgw.channels.schema import CommandParams
from hilgw.errors import CommandRejectedError


def check_command(spec: ChannelSpec, value: float, slack: float = 0.0) -> float:
    """``value`` clamped into the command's range, or :class:`CommandRejectedError`."""
    if not (math.isfinite(value) and spec.low - slack <= value <= spec.high + slack):
        raise CommandRejectedError(
            "out_of_range",
            f"{spec.name} = {value:g} {spec.unit} outside {spec.low:g}..{spec.high:g}",
        )
    params = spec.params
    if isinstance(params, CommandParams):
        if params.choices and round(value) not in params.choices:
            choices = ", ".join(f"{k}={v}" for k, v in sorted(params.choices.items()))
            raise CommandRejectedError(
                "out_of_range", f"{spec.name} = {value:g} is not one of {choices}"
            )
        if params.kind in ("enum", "counter", "discrete") and value != round(value):
            raise CommandRejectedError(
                "out_of_range", f"{spec.name} = {value:g} is not a whole number"
            )
    return min(max(value, spec.low), spec.high)
