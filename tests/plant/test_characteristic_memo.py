"""The characteristic's last-lookup memo (a per-step cost saving) never changes a value."""

from __future__ import annotations

import random

from hilgw.plant.characteristic import Characteristic

XS = [0.0, 5000.0, 6000.0, 7000.0, 8000.0, 9000.0, 10000.0, 10650.0, 11100.0]
YS = [0.0, 0.0, 60.0, 250.0, 596.0, 2055.0, 6200.0, 12000.0, 18535.0]


def test_repeated_and_alternating_lookups_match_a_fresh_table() -> None:
    memo = Characteristic(XS, YS)
    rng = random.Random(7)
    points = [rng.uniform(-500.0, 11500.0) for _ in range(300)]
    # each point twice in a row (the memo answers), then interleaved (it must not)
    sequence = [p for p in points for _ in range(2)] + points + points[::-1]
    for x in sequence:
        fresh = Characteristic(XS, YS)
        assert memo(x) == fresh(x)
        assert memo.value(x) == fresh.value(x)


def test_inverse_and_slope_are_unaffected_by_the_memo() -> None:
    c = Characteristic(XS, YS)
    fresh = Characteristic(XS, YS)
    c(7500.0)  # leave something in the memo
    for y in (30.0, 400.0, 5000.0, 15000.0):
        assert c.inverse(y) == fresh.inverse(y)
        assert c.slope(8500.0) == fresh.slope(8500.0)
    assert c.is_rising and not Characteristic([0, 1, 2], [0, 2, 1]).is_rising
