"""Names of the bench's values, as scenarios, conditions and tests use them.

``scp.X`` is SCP channel X as the bench measures it (after sensor, ADC and any sensor
fault), ``plant.X`` the true plant or gateway quantity X; a bare name is the channel when
there is one, else the quantity. Readers are bound once and then cost one lookup.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from hilgw.errors import ScenarioError
from hilgw.profile.artifacts import plant_quantities
from hilgw.scenarios.conditions import Reader

if TYPE_CHECKING:
    from hilgw.runtime.gateway import Gateway


class BenchValues:
    """Resolves value names to readers on one gateway."""

    def __init__(self, gateway: Gateway) -> None:
        self.acquisition = gateway.acquisition
        self.channel_index = {spec.name: k for k, spec in enumerate(self.acquisition.scp.specs)}
        profile = gateway.profile
        self.quantities = plant_quantities(profile) | set(profile.acquisition.quantities)

    def channel(self, name: str) -> str | None:
        """The SCP channel a name reads, if it reads one."""
        channel = name[len("scp.") :] if name.startswith("scp.") else name
        return channel if channel in self.channel_index and not name.startswith("plant.") else None

    def resolve(self, name: str) -> Reader:
        """A reader of ``name``; ScenarioError (with similar names) when there is none."""
        acquisition = self.acquisition
        if name.startswith("plant."):
            quantity = name[len("plant.") :]
            if quantity not in self.quantities:
                close = sorted(n for n in self.quantities if quantity[:4] in n)[:8]
                hint = f" (similar: {', '.join(close)})" if close else ""
                raise ScenarioError(f"no plant or gateway quantity '{quantity}'{hint}", field=name)
            return lambda: acquisition.quantities.get(quantity, math.nan)
        channel = self.channel(name)
        if channel is not None:
            values = acquisition.scp.values
            k = self.channel_index[channel]
            return lambda: values[k]
        if not name.startswith("scp.") and name in self.quantities:
            return lambda: acquisition.quantities.get(name, math.nan)
        stem = name.removeprefix("scp.")[:5]
        close = sorted(n for n in (*self.channel_index, *self.quantities) if stem in n)
        hint = f" (similar: {', '.join(close[:8])})" if close else ""
        raise ScenarioError(f"no channel or quantity '{name}'{hint}", field=name)
