"""What running the cycle asks of the operating system, set up and undone in one place.

:class:`CycleEnvironment` is a context manager around the gateway's loop: it installs the
SIGINT/SIGTERM handlers (a stop request instead of KeyboardInterrupt in the middle of a
cycle), and in real time puts the cycle thread on a CPU of its own
(:class:`~hilgw.runtime.scheduling.CpuPlacement`), under SCHED_FIFO, and takes the
cyclic garbage collector out of the cycle. On exit everything is restored in reverse
order, whatever ended the loop, so a test or a second gateway in the same process finds
the process as it was.

Why the garbage collector: it pauses for milliseconds at random. The cycle's garbage is
freed by reference counting, so in real time the collector runs only between status
lines (:meth:`CycleEnvironment.between_cycles`), where a pause costs the least.
Everything alive at the start is frozen out of it, so a full collection there walks only
what was made since (tens of µs), and a cycle that outlived one collection is still
freed by the next (collecting the youngest generation alone would keep it forever).
"""

from __future__ import annotations

import gc
import os
import signal
import threading
from collections.abc import Callable
from types import TracebackType
from typing import Any

from hilgw.runtime.scheduling import CpuPlacement, set_fifo_priority


class CycleEnvironment:
    """Signals, CPU placement, SCHED_FIFO and the collector for one run of the loop.

    ``stop`` is called from the signal handler (``handle_signals``); ``realtime`` False
    (fast or lockstep time) leaves scheduling and the collector alone."""

    def __init__(
        self,
        *,
        stop: Callable[[], None],
        handle_signals: bool,
        realtime: bool,
        cycle_cpu: int | None,
        realtime_priority: int | None,
    ) -> None:
        self._stop = stop
        self._handle_signals = handle_signals
        self._realtime = realtime
        self._cycle_cpu = cycle_cpu if realtime else None
        self._priority = realtime_priority if realtime else None
        self._previous_handlers: dict[signal.Signals, Any] = {}
        self._placement: CpuPlacement | None = None
        self._restore_policy: tuple[int, os.sched_param] | None = None

    def install_signals(self) -> None:
        """The stop handlers (first, so a signal while endpoints start stops the run)."""
        if self._handle_signals and threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                self._previous_handlers[sig] = signal.signal(sig, lambda *_: self._stop())

    def restore_signals(self) -> None:
        for sig, handler in self._previous_handlers.items():
            signal.signal(sig, handler)
        self._previous_handlers.clear()

    def __enter__(self) -> CycleEnvironment:
        if self._cycle_cpu is not None:
            self._placement = CpuPlacement(self._cycle_cpu)
            self._placement.apply()
        if self._priority is not None:
            self._restore_policy = set_fifo_priority(self._priority)
        if self._realtime:
            gc.collect()
            gc.freeze()
            gc.disable()
        return self

    def between_cycles(self) -> None:
        """Where a pause costs the least (the status line's moment): collect garbage and
        place threads started since (an endpoint's worker) off the cycle's CPU."""
        if self._realtime:
            gc.collect()
        if self._placement is not None:
            self._placement.refresh()

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        if self._restore_policy is not None:
            os.sched_setscheduler(0, *self._restore_policy)
            self._restore_policy = None
        if self._placement is not None:
            self._placement.restore()
            self._placement = None
        if self._realtime:
            gc.enable()
            gc.unfreeze()
