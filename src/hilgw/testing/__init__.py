"""A running bench for a user's own controller tests: :class:`LiveBench` and the pytest
fixture ``hilgw_bench`` (the plugin registers itself with pytest when hilgw is installed)."""

from hilgw.testing.bench import LiveBench

__all__ = ["LiveBench"]
