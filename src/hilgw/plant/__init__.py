"""The plant: pure physics of the two-shaft gas turbine and its loading device.

No I/O and no clock: every model exposes ``evaluate(state, ...)`` returning state rates,
and the runtime integrates them with its own fixed step (or scipy does, in benchmarks).
"""
