"""The hall's state of a bench: the gateway's own ``bench_state`` where the status record
carries it (a watchdog that reacts hold leaves the bench controlled), else its flags."""

from __future__ import annotations

import pytest

from hilgw.ui.hall import LOST_AFTER_S, BenchView


@pytest.mark.parametrize(
    ("status", "state"),
    [
        # the gateway's own state decides: a watchdog reacting hold leaves it controlled
        ({"bench_state": "controlled", "watchdog_fired": True}, "running"),
        ({"bench_state": "tripped", "watchdog_fired": True}, "tripped"),
        ({"bench_state": "tripped", "protection_tripped": True}, "tripped"),
        ({"bench_state": "waiting", "waiting_for_controller": True}, "waiting"),
        ({"bench_state": "running"}, "running"),
        # a gateway that sends no bench_state: its flags
        ({"watchdog_fired": True}, "tripped"),
        ({"protection_tripped": True}, "tripped"),
        ({"waiting_for_controller": True}, "waiting"),
        ({"cycle": 1}, "running"),
    ],
)
def test_hall_state_follows_the_gateways_bench_state(status: dict[str, object], state: str) -> None:
    bench = BenchView("b1", "hilgw/b1", status=dict(status), status_received_s=100.0)
    assert bench.state(100.0 + LOST_AFTER_S / 2) == state
    assert bench.state(100.0 + LOST_AFTER_S * 2) == "lost"
