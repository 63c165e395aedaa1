"""A loading device's own fault switches, injected from a scenario by name (``device_fault``).

A device declares its faults (``LoadingDevice.faults``); the scenario layer has no kind per
device fault, so a new device's faults are reachable without scenario code. Checked on the
pump bench (Fig. 5): the bundled cooling-tower-loss scenario runs to the return-water
trip, and a switch the device lacks, or a severity on an on/off switch, is refused before
the run with the device's switches named.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

SIMULATE = [sys.executable, "-m", "hilgw.cli", "simulate"]


def _simulate(profile: str, scenario: str, out: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [*SIMULATE, profile, "--scenario", scenario, "--no-plot", "--quiet", "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )


def test_the_pump_bench_trips_on_return_water_after_losing_its_cooling_tower(
    tmp_path: Path,
) -> None:
    done = _simulate("gpu12-pumps", "pump-cooling-tower-loss", tmp_path)
    assert done.returncode == 0, done.stdout + done.stderr
    summary = json.loads((tmp_path / "summary.json").read_text("utf-8"))
    assert summary["passed"] is True
    report = (tmp_path / "report.md").read_text("utf-8")
    assert "TRIP pump_return_water_hot" in report
    # the basin's lag: from ~35 degC at 12 MW to the 50 degC trip at P/C ~ 0.024 K/s
    reached = next(line for line in report.splitlines() if "reached after" in line)
    seconds = float(reached.split("reached after ")[1].split(" s")[0])
    assert 450.0 < seconds < 900.0, reached


def _scenario(tmp_path: Path, inject: str) -> Path:
    path = tmp_path / "fault.yaml"
    path.write_text(
        "name: f\nstart: {speed_rpm: 6500, power_kw: 12000}\nsteps:\n"
        "  - name: a\n    duration_s: 2\n"
        "    governor: {mode: power, power_kw: 12000}\n"
        "    dynamometer: {mode: speed, speed_rpm: 6500}\n"
        f"    inject: [{inject}]\n",
        "utf-8",
    )
    return path


@pytest.mark.parametrize(
    ("profile", "inject", "message"),
    [
        (
            "gpu12-hydrobrake",
            "{id: t, kind: device_fault, fault: cooling_tower_lost}",
            "this bench has HydraulicBrake, whose fault switches are: water_supply_lost",
        ),
        (
            "gpu12-pumps",
            "{id: t, kind: device_fault, fault: cooling_tower_lost, severity: 0.5}",
            "the switch 'cooling_tower_lost' takes no severity (it is on or off)",
        ),
        (
            "gpu12-pumps",
            "{id: t, kind: device_fault, fault: basin_level_loss_m}",
            "the switch 'basin_level_loss_m' takes a severity (it is graded)",
        ),
        ("gpu12-pumps", "{id: t, kind: device_fault, fault: Bad-Name}", "should match pattern"),
    ],
)
def test_a_device_fault_the_bench_cannot_take_is_refused_before_the_run(
    tmp_path: Path, profile: str, inject: str, message: str
) -> None:
    done = _simulate(profile, str(_scenario(tmp_path, inject)), tmp_path / "out")
    assert done.returncode == 2, done.stdout + done.stderr
    assert message in done.stderr, done.stderr
    assert "steps.0.inject.0" in done.stderr
    assert "Traceback" not in done.stderr


def test_a_graded_device_fault_takes_the_devices_unit_and_clears() -> None:
    """``basin_level_loss_m`` at severity 0.25 is a quarter of the basin's depth (the
    device's own mapping); the fault's end puts the switch back to healthy."""
    from hilgw.profile.loader import load_profile
    from hilgw.runtime.bench import Bench
    from hilgw.scenarios.fault_specs import DeviceFault
    from hilgw.scenarios.plant_switch import PlantFaultSwitch

    profile = load_profile("gpu12-pumps")
    bench = Bench(profile)
    switch = PlantFaultSwitch(bench)
    spec = DeviceFault(kind="device_fault", id="low", fault="basin_level_loss_m", severity=0.25)
    faults = bench.plant.device_faults
    assert faults is not None
    depth_m = profile.loading_device.water.basin_depth_m  # type: ignore[union-attr]
    switch.turn_on(spec, 1.0)
    assert getattr(faults, "basin_level_loss_m") == pytest.approx(0.25 * depth_m)  # noqa: B009
    switch.turn_off(spec)
    assert faults.healthy
