"""A new loading device needs only the base classes: defined here, outside hilgw, it runs in
a Plant and a Bench (static mode, torque loop, direct drive, its own fault switch) without
a change to any hilgw module.

The device is a variable-vane fan: M = k*n^2*(e + (1 - e)*vanes), the vanes a first-order
actuator. The profile's ``loading_device`` union lists the bundled kinds only, so the test
puts the fan's parameters into a validated profile with ``model_copy`` (no validation), the
way a plug-in would hand the bench its own device.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Literal

import pytest

from hilgw.control.pi import PiController
from hilgw.control.torque_loops import TorqueLoop
from hilgw.control.torque_loops_params import TorqueLoopParams
from hilgw.errors import ConfigError, OperatingPointError
from hilgw.plant.faults import FaultSwitches
from hilgw.plant.loads.base import LoadingDevice, first_order
from hilgw.plant.loads.base_params import DeviceParams
from hilgw.plant.plant import Plant
from hilgw.profile.loader import load_profile
from hilgw.profile.schema import Profile
from hilgw.runtime.bench import Bench

SPEED_RPM = 6500.0
POWER_KW = 12000.0


class FanParams(DeviceParams):
    """A fan that absorbs 25 kN*m at 6,500 rpm with its vanes open."""

    kind: Literal["test_fan"] = "test_fan"
    torque_coefficient_nm_per_rpm2: float = 25000.0 / SPEED_RPM**2
    empty_torque_share: float = 0.05
    vane_time_constant_s: float = 0.5
    vane_rate_per_s: float = 0.5
    rotor_inertia_kg_m2: float = 20.0

    def build(self) -> Fan:
        return Fan(self)


@dataclass(slots=True)
class FanCommands:
    vanes: float = 0.0


@dataclass(slots=True)
class FanFaults(FaultSwitches):
    """The fan's one fault: its vanes jam."""

    vanes_jammed: bool = False
    blade_loss: float = 0.0
    fractions: ClassVar[tuple[str, ...]] = ("blade_loss",)


class FanTorqueLoop(TorqueLoop):
    """A PI on the relative torque error sets the vanes."""

    def __init__(self, params: TorqueLoopParams, fan: Fan) -> None:
        super().__init__(params)
        self.fan = fan
        self.pi = PiController(params.kp, params.ti_s, 0.0, 1.0)

    def update(self, dt_s: float, demand_nm: float, torque_nm: float, n_fr_rpm: float) -> None:
        error = self.relative_error(demand_nm, torque_nm)
        self.fan.commands.vanes = self.pi.update(error, dt_s)

    def preset(self) -> None:
        self.pi.preset(self.fan.commands.vanes)


class Fan(LoadingDevice):
    """States: vane position (0 closed .. 1 open)."""

    state_names = ("vanes",)
    command_names = ("vanes",)
    direct_commands = (("fan_vanes_cmd", "vanes"),)
    commands: FanCommands
    faults: FanFaults

    def __init__(self, params: FanParams) -> None:
        self.params = params
        self.commands = FanCommands()
        self.faults = FanFaults()

    @property
    def inertia_kg_m2(self) -> float:
        return self.params.rotor_inertia_kg_m2

    @property
    def min_time_constant_s(self) -> float:
        return self.params.vane_time_constant_s

    def initial_state(self) -> list[float]:
        return [0.0]

    def torque_nm(self, vanes: float, n_fr_rpm: float) -> float:
        p = self.params
        e = p.empty_torque_share
        share = (1.0 - self.faults.blade_loss) * (e + (1.0 - e) * vanes)
        return p.torque_coefficient_nm_per_rpm2 * n_fr_rpm * n_fr_rpm * share

    def evaluate(self, x: list[float], i: int, n_fr_rpm: float, dx: list[float]) -> float:
        p = self.params
        if self.faults.vanes_jammed:
            dx[i] = 0.0
        else:
            dx[i] = first_order(
                self.commands.vanes, x[i], p.vane_time_constant_s, p.vane_rate_per_s
            )
        return self.torque_nm(x[i], n_fr_rpm)

    def clamp(self, x: list[float], i: int) -> None:
        x[i] = min(max(x[i], 0.0), 1.0)

    def measurements(self, x: list[float], i: int, n_fr_rpm: float) -> dict[str, float]:
        return {"fan_vanes_pos": x[i]}

    def steady_state(self, n_fr_rpm: float, torque_nm: float) -> list[float]:
        full_nm = self.torque_nm(1.0, n_fr_rpm)
        empty_nm = self.torque_nm(0.0, n_fr_rpm)
        if not empty_nm <= torque_nm <= full_nm:
            raise OperatingPointError(f"the fan cannot absorb {torque_nm:.0f} N*m here")
        vanes = (torque_nm - empty_nm) / (full_nm - empty_nm)
        self.commands.vanes = vanes
        return [vanes]

    def torque_loop(self, params: TorqueLoopParams) -> TorqueLoop:
        return FanTorqueLoop(params, self)


@pytest.fixture(scope="module")
def profile() -> Profile:
    brake_profile = load_profile("gpu12-hydrobrake")
    return brake_profile.model_copy(update={"loading_device": FanParams()})


def test_a_bench_runs_a_device_defined_outside_hilgw(profile: Profile) -> None:
    bench = Bench(profile)
    assert isinstance(bench.device, Fan) and isinstance(bench.torque_loop, FanTorqueLoop)
    snapshot = bench.set_steady(speed_rpm=SPEED_RPM, power_kw=POWER_KW)
    assert snapshot["shaft_power_kw"] == pytest.approx(POWER_KW, rel=1e-6)
    assert 0.0 < snapshot["fan_vanes_pos"] < 1.0
    bench.run_for(5.0)  # the governor holds the power, the fan's loop the speed
    after = bench.plant.snapshot()
    assert after["n_fr_rpm"] == pytest.approx(SPEED_RPM, abs=5.0)
    assert after["shaft_power_kw"] == pytest.approx(POWER_KW, rel=0.01)


def test_the_torque_loop_follows_a_speed_step(profile: Profile) -> None:
    bench = Bench(profile)
    bench.set_steady(speed_rpm=SPEED_RPM, power_kw=POWER_KW)
    bench.dyno.set_mode("speed", speed_rpm=6000.0)
    bench.run_for(40.0)
    assert bench.plant.n_fr_rpm == pytest.approx(6000.0, abs=30.0)


def test_direct_drive_sets_the_declared_commands(profile: Profile) -> None:
    fan = FanParams().build()
    fan.drive_direct({"fan_vanes_cmd": 0.4, "brake_inlet_valve_cmd": 0.9})
    assert fan.commands.vanes == 0.4
    fan.drive_direct({})
    assert fan.commands.vanes == 0.0  # a command not sent reads 0


@pytest.mark.parametrize(
    ("switch", "value", "vanes_move"),
    [("vanes_jammed", True, False), ("blade_loss", 0.5, True)],
)
def test_the_plant_switches_the_device_own_faults(
    profile: Profile, switch: str, value: bool | float, vanes_move: bool
) -> None:
    fan = Fan(FanParams())
    plant = Plant(profile.engine, fan)
    plant.state = [*plant.state[: plant.device_offset], 0.2]
    fan.commands.vanes = 0.8
    plant.set_fault(switch, value)
    assert plant.device_faults is fan.faults and not fan.faults.healthy
    for _ in range(50):
        plant.step(0.01)
    moved = plant.state[plant.device_offset] > 0.2 + 1e-6
    assert moved == vanes_move
    plant.clear_faults()
    assert fan.faults.healthy


def test_a_device_switch_is_range_checked(profile: Profile) -> None:
    plant = Plant(profile.engine, Fan(FanParams()))
    with pytest.raises(ConfigError, match=r"outside \[0, 1\)"):
        plant.set_fault("blade_loss", 1.5)


class ForgetfulFan(Fan):
    """A fan whose ``__init__`` leaves out one of the attributes every device sets."""

    def __init__(self, params: FanParams, forgets: str) -> None:  # no super().__init__
        self.params = params
        if forgets != "commands":
            self.commands = FanCommands()
        if forgets != "faults":
            self.faults = FanFaults()


@pytest.mark.parametrize("attribute", ["commands", "faults"])
def test_a_device_that_sets_no_commands_or_faults_is_refused_by_name(
    profile: Profile, attribute: str
) -> None:
    with pytest.raises(ConfigError, match=rf"ForgetfulFan sets no self\.{attribute} in "):
        Plant(profile.engine, ForgetfulFan(FanParams(), forgets=attribute))
