"""The pytest plugin: a user's own controller tests get a running bench, scenario steps
and fault injection as functions."""

from __future__ import annotations

import subprocess
import sys

import pytest

from hilgw.errors import ScenarioError
from hilgw.testing import LiveBench

USER_TESTS = """
import pytest


@pytest.mark.hilgw(controller="internal", time_mode="fast",
                   start_speed_rpm=6500, start_power_kw=12000)
def test_nominal_holds(hilgw_bench):
    verdict = hilgw_bench.expect(3.0, value="plant.n_fr_rpm", within=(6400, 6600))
    assert verdict.passed, verdict.message


@pytest.mark.hilgw(controller="internal", time_mode="fast",
                   start_speed_rpm=6500, start_power_kw=12000)
def test_stuck_pickup_is_seen(hilgw_bench):
    hilgw_bench.inject(id="stuck", kind="stuck_at", channels=["n_fr_pickup_2_rpm"], value=50)
    hilgw_bench.wait_until(2.0, value="n_fr_pickup_2_rpm", below=100)
    verdict = hilgw_bench.expect(1.0, value="n_fr_pickup_2_rpm", within=(6400, 6600))
    assert not verdict.passed
    assert "left in [6400, 6600]" in verdict.message
    hilgw_bench.clear("stuck")
    hilgw_bench.wait_until(2.0, value="n_fr_pickup_2_rpm", above=6400)
"""


def test_a_users_test_file_gets_the_fixture(pytester: pytest.Pytester) -> None:
    pytester.makepyfile(test_user=USER_TESTS)
    result = pytester.runpytest_subprocess("-q", "-p", "no:cacheprovider", timeout=240)
    result.assert_outcomes(passed=2)


@pytest.mark.hilgw(start_speed_rpm=6500, start_power_kw=12000)
def test_external_controller_through_the_fixture(hilgw_bench: LiveBench) -> None:
    """The fixture's default: an external controller (here the reference controller in its
    own process over the fixture's socketcand port) closes the loop; the test steers."""
    port = hilgw_bench.port("socketcand")
    controller = subprocess.Popen(
        [sys.executable, "-m", "hilgw.cli", "controller", "--interface", "socketcand",
         "--port", str(port), "--schedule", "0:nominal", "--duration", "25"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )  # fmt: skip
    try:
        hilgw_bench.wait_for_controller(30.0)
        hilgw_bench.wait_until(5.0, value="plant.gateway_watchdog_fired", below=0.5, for_s=1)
        held = hilgw_bench.expect(3.0, value="plant.n_g_kw", within=(11760, 12240))
        assert held.passed, held.message
        hilgw_bench.inject(id="nt", kind="stuck_at", channels=["n_t_pickup_1_rpm"], value=9000)
        lost = hilgw_bench.expect(6.0, value="plant.n_g_kw", within=(11760, 12240))
        assert not lost.passed  # the controller chases a speed it cannot see
        assert "left in [11760, 12240]" in lost.message
    finally:
        controller.kill()
        controller.wait(10)


@pytest.mark.hilgw(controller="internal", time_mode="fast")
def test_bad_fault_is_a_clear_error(hilgw_bench: LiveBench) -> None:
    with pytest.raises(ScenarioError, match="no channel matches 'nope'"):
        hilgw_bench.inject(kind="offset", channels=["nope"], delta=1.0)
    with pytest.raises(ValueError, match="needs delta"):
        hilgw_bench.inject(kind="offset", channels=["n_fr_pickup_1_rpm"])
    assert hilgw_bench.value("plant.n_fr_rpm") == 0.0
    assert hilgw_bench.port("modbus") > 0
