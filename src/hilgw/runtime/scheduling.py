"""Real-time scheduling of the cycle thread, and the bare loop timing is compared with.

``set_fifo_priority`` is used by the gateway (``runtime.realtime_priority``) and by the
benchmarks, which run their bare loop (:func:`bare_loop`: sleep-then-spin to absolute
1 ms deadlines, no work) under the same policy as the gateway they compare it with.
"""

from __future__ import annotations

import logging
import os
import threading
import time

from hilgw.runtime.clock import RealtimeClock
from hilgw.runtime.timing import LatenessStats

log = logging.getLogger(__name__)


def set_fifo_priority(priority: int) -> tuple[int, os.sched_param] | None:
    """Put the calling thread under SCHED_FIFO; returns what to restore (None: refused).

    The gateway calls it after the endpoints started, so their server processes keep the
    normal scheduler and never compete with the cycle at real-time priority.
    """
    previous = (os.sched_getscheduler(0), os.sched_getparam(0))
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except OSError as exc:
        log.warning("SCHED_FIFO priority %d refused (%s): normal scheduling", priority, exc)
        return None
    return previous


def bare_loop(
    seconds: float, priority: int | None = None, period_s: float = 0.001
) -> tuple[LatenessStats, float]:
    """The bare loop for ``seconds``: (its lateness, its CPU in % of one core)."""
    restore = set_fifo_priority(priority) if priority else None
    clock = RealtimeClock(period_s)
    stop = threading.Event()
    cpu0 = time.thread_time()
    try:
        for _ in range(round(seconds / period_s)):
            clock.wait(stop)
    finally:
        if restore is not None:
            os.sched_setscheduler(0, *restore)
    return clock.stats, 100.0 * (time.thread_time() - cpu0) / seconds
