"""A live bench in a test: the gateway runs in a thread; scenario steps, waits, assertions
and fault injection are plain function calls.

Everything that changes the bench is handed to the cycle thread (``Gateway.call_soon``),
so a test never touches the bench in the middle of a cycle. Waits are in bench time with
a wall-clock guard, so the same test runs in real time, fast or lockstep.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Any

from hilgw.errors import ScenarioError
from hilgw.runtime.gateway import Gateway
from hilgw.scenarios.assertions import AssertionResult
from hilgw.scenarios.driver import ScenarioDriver
from hilgw.scenarios.fault_specs import FaultSpec
from hilgw.scenarios.injector import FaultInjector
from hilgw.scenarios.runner import ScenarioResult, result_of
from hilgw.scenarios.schema import Scenario
from hilgw.scenarios.values import BenchValues

WALL_MARGIN_S = 30.0  # how much longer than its bench time a call may take in wall time


class LiveBench:
    """A gateway running in a background thread, steered from the test's thread."""

    def __init__(self, gateway: Gateway, start_timeout_s: float = 60.0) -> None:
        self.gateway = gateway
        self._driver: ScenarioDriver | None = None
        self._values = BenchValues(gateway)
        self._faults = FaultInjector(gateway, self._values.resolve)
        self._thread = threading.Thread(target=gateway.run, name="hilgw-bench", daemon=True)
        self._last_t_s = 0.0
        gateway.program = self
        self._thread.start()
        deadline = time.monotonic() + start_timeout_s
        # up: every endpoint running and (unless a lockstep bench waits for its first SYNC)
        # one whole cycle done, so a value a test reads at once is the bench's, not the NaN
        # of "nothing yet"
        cycles = gateway.clock.mode != "lockstep"
        while not all(e.running for e in gateway.endpoints) or (cycles and not gateway.work.count):
            if not self._thread.is_alive() or time.monotonic() > deadline:
                self.stop()
                raise RuntimeError("the bench's endpoints did not start")
            time.sleep(0.01)

    # -- the cycle thread --

    def update(self, t_s: float) -> None:
        """Called by the gateway every cycle: faults, then the running steps."""
        self._last_t_s = t_s
        self._faults.update(t_s, self.gateway.clock.period_s)
        if self._driver is not None:
            self._driver.update(t_s)

    # -- the test's thread --

    @property
    def time_s(self) -> float:
        """Bench time now."""
        return self.gateway.clock.bench_time_s

    def value(self, name: str) -> float:
        """The latest value of a channel (as measured) or, as ``plant.X``, a quantity."""
        return self._values.resolve(name)()

    def port(self, kind: str) -> int | str:
        """Where an endpoint listens: ``modbus`` (TCP port), ``socketcand`` (TCP port),
        ``zenoh`` (the listen endpoint) or ``can`` (the python-can channel)."""
        for endpoint in self.gateway.endpoints:
            if endpoint.kind == kind:
                value = getattr(endpoint, "port", None) or getattr(endpoint, "channel", None)
                if kind == "zenoh":
                    value = endpoint.params.listen[0]  # type: ignore[attr-defined]
                if value is not None:
                    return value  # type: ignore[no-any-return]
        raise KeyError(f"this bench has no {kind} endpoint")

    def inject(self, **spec: Any) -> str:
        """Start a fault now (or when its ``start`` trigger fires); returns its id.

        Takes the fields of a scenario's fault (``kind``, ``channels``, ``endpoint``,
        ``targets``, ``value``, ``duration_s``, ...); ``id`` defaults to the kind.
        """
        spec.setdefault("id", f"{spec.get('kind', 'fault')}-{len(self._faults.faults) + 1}")
        fault = FaultSpec.model_validate(spec)
        self._faults.check(fault, fault.id)
        self._on_cycle(lambda: self._faults.arm(fault, self._last_t_s), "inject")
        return fault.id

    def clear(self, fault_id: str) -> None:
        """End a fault started by :meth:`inject`."""
        self._on_cycle(lambda: self._faults.clear(fault_id, self._last_t_s), "clear")

    def run_steps(
        self, *steps: dict[str, Any], name: str = "steps", reference: str = "physical"
    ) -> ScenarioResult:
        """Run scenario steps (the mappings a scenario file lists) and return their result."""
        scenario = Scenario.model_validate({"name": name, "reference": reference, "steps": steps})
        driver = ScenarioDriver(self.gateway, scenario, stop_when_done=False)
        self._on_cycle(lambda: setattr(self, "_driver", driver), "run_steps")
        deadline = time.monotonic() + scenario.duration_s * self._wall_per_bench_s() + WALL_MARGIN_S
        while not driver.done:
            if not self._thread.is_alive():
                raise RuntimeError("the bench stopped while steps were running")
            if time.monotonic() > deadline:
                self.gateway.call_soon(lambda: driver.stop(self._last_t_s, "wall-clock timeout"))
                break
            time.sleep(0.005)
        while not driver.done:
            time.sleep(0.005)
        self._driver = None
        return result_of(driver)

    def wait_until(self, timeout_s: float, **condition: Any) -> float:
        """Wait (in bench time) until a condition holds, e.g.
        ``wait_until(10, value="n_fr_pickup_1_rpm", above=6400)``; returns the bench
        seconds it took. Raises AssertionError with the reason on timeout."""
        result = self.run_steps({"name": "wait", "until": {**condition, "timeout_s": timeout_s}})
        (verdict,) = result.assertions
        if not verdict.passed:
            raise AssertionError(verdict.message)
        return float(verdict.details.get("reached_after_s", 0.0))

    def wait_for_controller(self, timeout_s: float = 30.0) -> None:
        """Wait (wall time) for an external controller's first heartbeat."""
        deadline = time.monotonic() + timeout_s
        while not self.gateway.commands.controller_seen:
            if time.monotonic() > deadline:
                raise AssertionError(f"no controller heartbeat within {timeout_s} s")
            time.sleep(0.01)

    def expect(self, for_s: float, **band: Any) -> AssertionResult:
        """Check that a value stays inside a band for ``for_s`` of bench time, e.g.
        ``expect(5, value="plant.n_fr_rpm", within=(6400, 6600))``."""
        result = self.run_steps({"name": "expect", "duration_s": for_s, "expect": [band]})
        return result.assertions[0]

    def stop(self) -> None:
        """Stop the gateway and wait for its thread."""
        self.gateway.stop_event.set()
        self._thread.join(15.0)

    def __enter__(self) -> LiveBench:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # -- helpers --

    def _wall_per_bench_s(self) -> float:
        return 1.0 if self.gateway.clock.mode == "realtime" else 0.2

    def _on_cycle(self, call: Callable[[], object], what: str) -> None:
        """Run ``call`` on the cycle thread at the next cycle boundary and wait for it."""
        if not self.gateway.run_on_cycle(call, WALL_MARGIN_S):
            raise ScenarioError(f"{what}: the bench did not take it within {WALL_MARGIN_S} s")
