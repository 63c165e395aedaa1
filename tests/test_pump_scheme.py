"""The pump scheme of the paper's Fig. 5 (§2.2.1): reducer, water pumps in parallel, control
valve, recycled water supply (hilgw.plant.loads.water_pump, device_profiles/gpu12-pumps)."""

from __future__ import annotations

import csv
import io
import math
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import cantools
import pytest

from hilgw.cli import main
from hilgw.errors import OperatingPointError
from hilgw.plant.loads.water_pump import WaterPumpSet
from hilgw.profile.artifacts import build_artifacts, build_registry
from hilgw.profile.loader import load_profile
from hilgw.profile.schema import Profile
from hilgw.runtime.bench import Bench
from hilgw.runtime.commands import CommandState
from hilgw.runtime.gateway import Gateway

PROFILE = "gpu12-pumps"
RHO_KG_M3 = 998.0
G_M_S2 = 9.81
# the profile's sizing, written out for the hand calculations
RATIO, ETA_REDUCER, FRICTION_NM = 4.4, 0.98, 60.0
N0_RPM, H0_M, K_S2_M5, Q_BEP_M3_S, ETA_MAX = 1480.0, 320.0, 50.0, 1.0, 0.85
H_STATIC_M, K_PIPE, C_OPEN, RANGEABILITY, C_BYPASS = 10.0, 1.0, 0.38, 30.0, 0.045
BASIN_J_PER_K, TOWER_W_PER_K, COOLANT_C = 5.013e8, 8.0e5, 20.0
NEW_CHANNELS = (
    "t_pump_supply_1_c",
    "t_pump_return_2_c",
    "t_basin_c",
    "p_pump_suction_1_kpa",
    "p_pump_discharge_2_kpa",
    "q_pump_water_m3_s",
    "n_pump_rpm",
    "pump_valve_pos",
    "pump_valve_cmd_echo",
    "cavitation_margin_m",
    "pumps_in_service",
)
NEW_COMMANDS = ("pump_valve_cmd", "pumps_in_service_cmd")


@pytest.fixture(scope="module")
def profile() -> Profile:
    return load_profile(PROFILE)


def _pumps(bench: Bench | Gateway) -> WaterPumpSet:
    device = bench.bench.device if isinstance(bench, Gateway) else bench.device
    assert isinstance(device, WaterPumpSet)
    return device


def _system_resistance(valve: float) -> float:
    """K_pipe + 1/C^2, the equal-percentage valve beside the bypass."""
    conductance = C_OPEN * (RANGEABILITY**valve - 1.0) / (RANGEABILITY - 1.0) + C_BYPASS
    return K_PIPE + 1.0 / conductance**2


def _parallel_flow(valve: float, pumps: int, n_fr_rpm: float) -> float:
    """Where the set's curve H0*r^2 - k*(Q/N)^2 meets H_st + K(u)*Q^2."""
    r = n_fr_rpm / RATIO / N0_RPM
    return math.sqrt((H0_M * r * r - H_STATIC_M) / (K_S2_M5 / pumps**2 + _system_resistance(valve)))


def test_steady_state_matches_the_hand_calculation(profile: Profile) -> None:
    n_fr, valve = 6500.0, 0.8
    # the operating point: four pumps, affinity-scaled, on the system curve at 80 % opening
    r = n_fr / RATIO / N0_RPM  # 0.998
    flow = _parallel_flow(valve, 4, n_fr)
    q_pump = flow / 4
    head = H0_M * r * r - K_S2_M5 * q_pump**2
    hydraulic_w = RHO_KG_M3 * G_M_S2 * flow * head
    q = q_pump / (Q_BEP_M3_S * r)  # relative to the best point at this speed
    efficiency = ETA_MAX * q * (2 - q)
    shaft_w = hydraulic_w / efficiency  # the pumps' shaft power: all of it heats the water
    omega = n_fr * math.pi / 30
    torque_nm = shaft_w / (omega * ETA_REDUCER) + FRICTION_NM  # on the free-turbine shaft
    basin_c = COOLANT_C + shaft_w / TOWER_W_PER_K  # absorbed = rejected by the tower
    assert 3.5 < flow < 4.5 and 260 < head < 290 and 0.8 < efficiency <= ETA_MAX  # sane point
    assert 12e6 < torque_nm * omega < 14e6

    bench = Bench(profile)
    bench.set_steady(speed_rpm=n_fr, power_kw=torque_nm * omega / 1000)
    pumps = _pumps(bench)
    i = bench.plant.device_offset
    x = bench.plant.state
    assert pumps.commands.valve == pytest.approx(valve, abs=1e-6)
    assert x[i + 1] == pytest.approx(flow, rel=1e-6)
    assert x[i + 2] == pytest.approx(basin_c, rel=1e-6)
    m = pumps.measurements(x, i, n_fr)
    assert m["pump_head_m"] == pytest.approx(head, rel=1e-6)
    assert m["hydraulic_power_kw"] == pytest.approx(hydraulic_w / 1000, rel=1e-6)
    assert m["pump_shaft_power_kw"] == pytest.approx(shaft_w / 1000, rel=1e-6)
    assert m["cavitation_factor"] == 1.0 and m["cavitation_margin_m"] > 3.0
    assert m["pump_speed_rpm"] == pytest.approx(n_fr / RATIO)
    # and the dynamics hold it: the plant stays where the static mode put it
    bench.run_for(20.0)
    assert bench.plant.load_torque_nm == pytest.approx(torque_nm, rel=2e-3)
    assert bench.plant.state[i + 1] == pytest.approx(flow, rel=2e-3)


def test_the_static_mode_refuses_what_the_pumps_cannot_absorb(profile: Profile) -> None:
    pumps = _pumps(Bench(profile))
    r = 6500.0 / RATIO / N0_RPM
    q_shut = _parallel_flow(0.0, 4, 6500.0) / 4 / r
    shut_w = 4 * RHO_KG_M3 * G_M_S2 * Q_BEP_M3_S * r * (H0_M * r * r - K_S2_M5 * (q_shut * r) ** 2)
    shut_w /= ETA_MAX * (2 - q_shut)  # the shut valve's shaft power (the bypass's flow)
    omega = 6500.0 * math.pi / 30
    with pytest.raises(OperatingPointError, match="valve shut"):
        pumps.steady_state(6500.0, 0.95 * shut_w / (omega * ETA_REDUCER))
    pumps.steady_state(6500.0, 1.05 * shut_w / (omega * ETA_REDUCER))  # just above: fine
    with pytest.raises(OperatingPointError):
        pumps.steady_state(6500.0, 28_000.0)
    pumps.commands.pumps_in_service = 0
    with pytest.raises(OperatingPointError, match="no pump"):
        pumps.steady_state(6500.0, 10_000.0)


def _send(state: CommandState, t_s: float, **values: float) -> None:
    state.receive({"heartbeat": float(round(t_s * 100) % 256), **values}, t_s)
    state.apply(t_s)


@pytest.mark.parametrize("pumps_in_service", [3, 2])
def test_switching_pumps_out_changes_the_flow_as_the_parallel_curves_say(
    profile: Profile, pumps_in_service: int
) -> None:
    bench = Bench(profile)
    bench.set_steady(speed_rpm=6000.0, power_kw=6800.0)
    state = CommandState(build_registry(profile), bench, "trip", idle_power_kw=1000.0)
    assert state.values["pumps_in_service_cmd"] == 4.0  # the profile's default
    pumps = _pumps(bench)
    i = bench.plant.device_offset
    before = bench.plant.state[i + 1]
    valve_before = bench.plant.state[i]
    assert before == pytest.approx(_parallel_flow(valve_before, 4, 6000.0), rel=1e-6)
    modes = {"governor_mode": 3.0, "power_setpoint_kw": 6800.0, "loading_mode": 1.0}
    commands = {**modes, "speed_setpoint_rpm": 6000.0}
    commands["pumps_in_service_cmd"] = float(pumps_in_service)
    # the pumps change over through their discharge valves (20 s a pump): the load ramps,
    # the speed loop holds 6,000 rpm and the control valve re-opens
    while bench.time_s < 100.0:
        _send(state, bench.time_s, **commands)
        bench.step()
        assert abs(bench.plant.n_fr_rpm - 6000.0) < 100.0
        if abs(bench.time_s - 10.0) < 1e-9:
            assert bench.plant.state[i + 3] == pytest.approx(3.5, abs=0.01)  # half a pump out
    assert pumps.commands.pumps_in_service == pumps_in_service  # an int, as the device has it
    x = bench.plant.state
    n_fr = bench.plant.n_fr_rpm
    assert n_fr == pytest.approx(6000.0, abs=5.0)
    assert bench.plant.shaft_power_w == pytest.approx(6.8e6, rel=0.01)
    valve = x[i]
    flow = x[i + 1]
    # the set's curve with N pumps meets the system curve at the valve's new opening
    assert flow == pytest.approx(_parallel_flow(valve, pumps_in_service, n_fr), rel=2e-3)
    assert flow == pytest.approx(_parallel_flow(valve, pumps_in_service, 6000.0), rel=2e-3)
    # the same opening with all four in would pass more (parallel pumps add flow), so the
    # loop has opened the valve to absorb the same power with fewer
    assert _parallel_flow(valve, 4, n_fr) > flow * 1.02
    assert valve > valve_before + 0.02
    assert x[i + 3] == pytest.approx(pumps_in_service, abs=1e-9)  # the changeover is over
    m = pumps.measurements(x, i, n_fr)
    assert m["pumps_in_service"] == pumps_in_service
    assert m["pumps_engaged"] == pytest.approx(pumps_in_service, abs=1e-9)


def test_loading_mode_valves_hands_the_control_valve_to_the_controller(profile: Profile) -> None:
    bench = Bench(profile)
    bench.set_steady(speed_rpm=6500.0, power_kw=12000.0)
    state = CommandState(build_registry(profile), bench, "trip", idle_power_kw=1000.0)
    i = bench.plant.device_offset
    commands = {"governor_mode": 3.0, "power_setpoint_kw": 12000.0, "loading_mode": 5.0}
    commands |= {"pump_valve_cmd": 0.85, "speed_setpoint_rpm": 6500.0}
    while bench.time_s < 5.0:
        _send(state, bench.time_s, **commands)
        bench.step()
    assert bench.torque_loop is None  # bypassed: the controller positions the valve
    assert _pumps(bench).commands.valve == 0.85
    # the actuator strokes at 0.1/s from 0.796: there after ~0.6 s and its lag
    assert bench.plant.state[i] == pytest.approx(0.85, abs=1e-3)
    assert bench.plant.load_torque_nm > 12e6 / (6500 * math.pi / 30)  # more open, more torque
    _send(state, bench.time_s, **{**commands, "loading_mode": 1.0})
    assert bench.torque_loop is not None  # speed mode: the loop has the valve back


def test_the_basin_follows_a_load_step_with_its_time_constant(profile: Profile) -> None:
    tau_s = BASIN_J_PER_K / TOWER_W_PER_K  # C/G = 627 s
    bench = Bench(profile)
    bench.set_steady(speed_rpm=6500.0, power_kw=9000.0)
    pumps = _pumps(bench)
    i = bench.plant.device_offset
    start_c = bench.plant.state[i + 2]
    bench.governor.set_mode("power", 12000.0)  # the load step: the speed loop holds 6,500 rpm
    times: list[float] = []
    temps: list[float] = []
    while bench.time_s < 1.5 * tau_s:
        bench.run_for(1.0)
        times.append(bench.time_s)
        temps.append(bench.plant.state[i + 2])
    m = pumps.measurements(bench.plant.state, i, bench.plant.n_fr_rpm)
    final_c = COOLANT_C + m["pump_shaft_power_kw"] * 1000 / TOWER_W_PER_K
    assert final_c - start_c > 3.0
    reached = next(
        t for t, c in zip(times, temps, strict=True) if c - start_c >= 0.632 * (final_c - start_c)
    )
    # the power settles in seconds, then the basin is a first-order lag of C/G
    assert reached == pytest.approx(tau_s, rel=0.10)
    # the suction side reads it: the supply temperature is the basin's
    assert m["supply_water_c"] == temps[-1]


def _run(gateway: Gateway, duration_s: float, until: Callable[[], bool]) -> None:
    end_s = gateway.clock.bench_time_s + duration_s
    while gateway.clock.bench_time_s < end_s - 1e-9:
        gateway.clock.wait(gateway.stop_event)
        gateway.cycle()
        if until():
            return


def _nominal_gateway(profile: Profile) -> Gateway:
    gateway = Gateway(profile, time_mode="fast")
    gateway.bench.set_steady(speed_rpm=6500.0, power_kw=12000.0)
    return gateway


def test_losing_the_cooling_tower_heats_the_water_to_the_over_temperature_trip(
    profile: Profile,
) -> None:
    gateway = _nominal_gateway(profile)
    plant = gateway.bench.plant
    i = plant.device_offset
    # a basin already near the limit (a long run on a hot day): the healthy tower cools it
    plant.state[i + 2] = 47.5
    _run(gateway, 1.0, lambda: False)
    assert plant.state[i + 2] < 47.5
    plant.set_fault("cooling_tower_lost", True)
    lost_s, lost_c = gateway.clock.bench_time_s, plant.state[i + 2]
    _run(gateway, 120.0, lambda: gateway.protection.tripped)
    protection = gateway.protection
    assert protection.tripped and protection.cause == "pump_return_water_hot"
    assert protection.tripped_at_s is not None
    heated_s = protection.tripped_at_s - lost_s
    # without the tower the basin rises at P/C: 12 MW / 5.0e8 J/K = 0.024 K/s
    m = _pumps(gateway).measurements(plant.state, i, plant.n_fr_rpm)
    rate = (plant.state[i + 2] - lost_c) / heated_s
    assert rate == pytest.approx(m["pump_shaft_power_kw"] * 1000 / BASIN_J_PER_K, rel=0.05)
    assert m["return_water_c"] > 50.0
    assert 20.0 < heated_s < 120.0


def test_a_low_basin_level_trips_on_the_cavitation_margin(profile: Profile) -> None:
    gateway = _nominal_gateway(profile)
    plant = gateway.bench.plant
    pumps = _pumps(gateway)
    i = plant.device_offset
    _run(gateway, 1.0, lambda: False)
    healthy = pumps.measurements(plant.state, i, plant.n_fr_rpm)
    assert healthy["cavitation_margin_m"] > 5.0 and not gateway.protection.tripped
    level_loss_m = pumps.fault_level("basin_level_loss_m", 1.0)  # the basin emptied ...
    assert level_loss_m == 8.0
    drain_m_s = 0.2  # ... at 0.2 m/s (the caller ramps the level, a basin drains)
    lost_s = gateway.clock.bench_time_s

    def drained() -> bool:
        loss_m = min(drain_m_s * (gateway.clock.bench_time_s - lost_s), level_loss_m)
        plant.set_fault("basin_level_loss_m", loss_m)
        return gateway.protection.tripped

    _run(gateway, 60.0, drained)
    protection = gateway.protection
    assert protection.tripped and protection.cause == "pump_cavitation"
    m = pumps.measurements(plant.state, i, plant.n_fr_rpm)
    loss_m = pumps.faults.basin_level_loss_m
    # the suction head fell by the level lost, the margin with it, past the 1 m trip (1 s)
    assert m["npsh_available_m"] == pytest.approx(healthy["npsh_available_m"] - loss_m, abs=0.3)
    assert m["cavitation_margin_m"] < 1.0
    expected_s = (healthy["cavitation_margin_m"] - 1.0) / drain_m_s + 1.0
    assert protection.tripped_at_s is not None
    assert protection.tripped_at_s - lost_s == pytest.approx(expected_s, abs=1.5)
    # before the head broke down (the margin was still above zero): no torque lost, no
    # overspeed
    assert m["cavitation_factor"] == 1.0
    assert plant.n_fr_rpm < 6600.0


def test_a_stuck_valve_actuator_holds_its_position(profile: Profile) -> None:
    bench = Bench(profile)
    bench.set_steady(speed_rpm=6500.0, power_kw=12000.0)
    i = bench.plant.device_offset
    held = bench.plant.state[i]
    bench.plant.set_fault("valve_stuck", True)
    bench.governor.set_mode("power", 9000.0)  # the loop would close the valve
    bench.run_for(10.0)
    assert bench.plant.state[i] == held
    assert _pumps(bench).commands.valve < held - 0.02


def test_profile_check_is_clean() -> None:
    done = subprocess.run(
        [sys.executable, "-m", "hilgw.cli", "profile", "check", PROFILE],
        capture_output=True,
        text=True,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    assert "OK" in done.stdout and "gpu12-pump" in done.stdout
    assert "problem" not in done.stdout.lower()


def test_the_fieldbuses_carry_the_new_channels_and_commands(
    profile: Profile, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    artifacts = build_artifacts(profile)
    assert artifacts.problems == []
    names = {spec.name for spec in artifacts.registry.group("scp", "discrete", "command")}
    assert set(NEW_CHANNELS) | set(NEW_COMMANDS) <= names
    assert "brake_outlet_valve_cmd" not in names  # the brake's commands are not the pumps'
    dbc = tmp_path / "pumps.dbc"
    assert main(["profile", "export-dbc", PROFILE, "-o", str(dbc)]) == 0
    db = cantools.database.load_file(str(dbc))
    signals = {s.name: s for m in db.messages for s in m.signals}
    assert set(NEW_CHANNELS) | set(NEW_COMMANDS) <= set(signals)
    service = signals["pumps_in_service_cmd"]
    assert service.maximum == 4 and {str(v) for v in service.choices.values()} >= {"four"}
    modbus = tmp_path / "pumps.csv"
    assert main(["profile", "export-modbus-map", PROFILE, "-o", str(modbus)]) == 0
    rows = {row["name"]: row for row in csv.DictReader(io.StringIO(modbus.read_text()))}
    assert set(NEW_CHANNELS) <= set(rows)
    assert rows["pump_valve_cmd"]["rw"] == "RW" and rows["pumps_in_service_cmd"]["rw"] == "RW"
    capsys.readouterr()
    assert main(["profile", "export-zenoh-keys", PROFILE]) == 0
    keys = {line.split("\t")[0] for line in capsys.readouterr().out.splitlines()}
    assert "hilgw/gpu12-pump/scp/cavitation_margin_m" in keys
    assert "hilgw/gpu12-pump/cmd/pump_valve_cmd" in keys
    assert "hilgw/gpu12-pump/cmd/pumps_in_service_cmd" in keys


def test_the_table_2_program_passes_offline(tmp_path: Path) -> None:
    started = time.perf_counter()
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "hilgw.cli",
            "simulate",
            PROFILE,
            "--no-plot",
            "--out",
            str(tmp_path),
        ],
        capture_output=True,
        text=True,
        check=False,
    )
    wall_s = time.perf_counter() - started
    assert done.returncode == 0, done.stdout + done.stderr
    assert "all checks passed" in done.stdout
    assert (tmp_path / "summary.json").exists()
    assert wall_s < 300.0  # 2,820 s of bench time
