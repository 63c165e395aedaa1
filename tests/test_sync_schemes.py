"""The synchronous-machine benches: the generator on load resistors (paper §2.1.3, Fig. 3)
and the machine on an electric power drive back to the 10 kV network (§2.1.4, Fig. 4):
steady states against hand calculations, the regenerated share, the drive's torque lag,
the breaker and drive-enable settings, the exported interfaces, Table 2 and the trips."""

from __future__ import annotations

import csv
import math
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import cantools
import pytest

from hilgw.cli import main
from hilgw.plant.loads.base import RPM_TO_RAD_S
from hilgw.plant.loads.synchronous_drive import SynchronousDrive
from hilgw.plant.loads.synchronous_generator import SynchronousGenerator
from hilgw.profile.artifacts import build_artifacts
from hilgw.profile.loader import load_profile
from hilgw.runtime.bench import Bench
from hilgw.runtime.commands import CommandState
from hilgw.runtime.gateway import Gateway

DRIVE = "gpu12-syncdrive"
GENERATOR = "gpu12-syncgen"
#: Table 1's points and the maximum mode: (n_FR rpm, N kW)
POINTS = [(4500.0, 3790.0), (6500.0, 12000.0), (6730.0, 13332.0)]


def _drive_bench(speed_rpm: float, power_kw: float) -> tuple[Bench, SynchronousDrive]:
    bench = Bench(load_profile(DRIVE))
    bench.set_steady(speed_rpm=speed_rpm, power_kw=power_kw)
    assert isinstance(bench.device, SynchronousDrive)
    return bench, bench.device


def _generator_bench(speed_rpm: float, power_kw: float) -> tuple[Bench, SynchronousGenerator]:
    bench = Bench(load_profile(GENERATOR))
    bench.set_steady(speed_rpm=speed_rpm, power_kw=power_kw)
    assert isinstance(bench.device, SynchronousGenerator)
    return bench, bench.device


# --- steady states against the hand calculation ----------------------------------------


@pytest.mark.parametrize(("speed_rpm", "power_kw"), POINTS)
def test_drive_steady_state_is_the_hand_calculation(speed_rpm: float, power_kw: float) -> None:
    bench, drive = _drive_bench(speed_rpm, power_kw)
    p = drive.params
    m = bench.plant.snapshot()
    # the free-turbine shaft: torque = P/w
    omega_fr = speed_rpm * math.pi / 30.0
    shaft_w = power_kw * 1000.0
    torque_nm = shaft_w / omega_fr
    assert m["torque_knm"] * 1000.0 == pytest.approx(torque_nm, rel=1e-9)
    # behind the reducer: n_G = n_FR/i, f = n_G*p/60
    n_g = speed_rpm / p.reducer.ratio
    omega_g = n_g * math.pi / 30.0
    assert m["generator_speed_rpm"] == pytest.approx(n_g)
    assert m["frequency_hz"] == pytest.approx(n_g * p.pole_pairs / 60.0)
    # friction off the shaft, the reducer's loss, then the machine's shaft torque
    friction_w = p.friction_nm * omega_fr
    transmitted_w = shaft_w - friction_w
    reducer_w = (1.0 - p.reducer.efficiency) * transmitted_w
    machine_w = transmitted_w - reducer_w
    # iron and excitation: P_core,rated*(n_G/n_rated)^2; what is left crosses the air gap
    core_w = p.core_loss_kw * 1000.0 * (n_g / p.rated_speed_rpm) ** 2
    airgap_w = machine_w - core_w
    assert m["airgap_torque_knm"] * 1000.0 == pytest.approx(airgap_w / omega_g, rel=1e-9)
    # I in phase with E = k_E*n_G: P_ag = 3*E*I; copper 3*I^2*R_S; converter (1-eta_C)
    emf_v = p.emf_v_per_rpm * n_g
    current_a = airgap_w / (3.0 * emf_v)
    assert m["stator_current_a"] == pytest.approx(current_a, rel=1e-9)
    copper_w = 3.0 * current_a**2 * p.stator_resistance_ohm
    stator_w = airgap_w - copper_w
    converter_w = (1.0 - p.converter_efficiency) * stator_w
    network_w = stator_w - converter_w
    assert m["electrical_power_kw"] * 1000.0 == pytest.approx(stator_w, rel=1e-9)
    assert m["converter_loss_kw"] * 1000.0 == pytest.approx(converter_w, rel=1e-9)
    assert m["network_power_kw"] * 1000.0 == pytest.approx(network_w, rel=1e-9)
    # the power balance: the shaft's power is the network's plus every loss
    losses_w = converter_w + copper_w + core_w + reducer_w + friction_w
    assert network_w + losses_w == pytest.approx(shaft_w, rel=1e-12)
    assert m["regenerated_share"] == pytest.approx(network_w / shaft_w, rel=1e-9)
    # the network side: S = hypot(P, Q_0) at U_net
    apparent = math.hypot(network_w, p.network_reactive_kvar * 1000.0)
    assert m["network_current_a"] == pytest.approx(apparent / (math.sqrt(3.0) * 10000.0))
    assert m["network_power_factor"] == pytest.approx(network_w / apparent)
    # steady temperatures: coolant + loss/G
    assert m["winding_c"] == pytest.approx(
        p.winding.coolant_c + copper_w / p.winding.conductance_w_per_k
    )
    assert m["converter_c"] == pytest.approx(
        p.converter.coolant_c + converter_w / p.converter.conductance_w_per_k
    )
    oil = p.reducer.oil
    assert m["reducer_oil_c"] == pytest.approx(oil.coolant_c + reducer_w / oil.conductance_w_per_k)
    # and it is a steady state: no rate of any device state
    x = bench.plant.state
    rates = [0.0] * len(x)
    drive.evaluate(x, bench.plant.device_offset, speed_rpm, rates)
    assert max(abs(r) for r in rates[bench.plant.device_offset :]) < 1e-6


@pytest.mark.parametrize(("speed_rpm", "power_kw"), POINTS)
def test_generator_steady_state_is_the_hand_calculation(speed_rpm: float, power_kw: float) -> None:
    bench, generator = _generator_bench(speed_rpm, power_kw)
    p = generator.params
    m = bench.plant.snapshot()
    omega_fr = speed_rpm * math.pi / 30.0
    shaft_w = power_kw * 1000.0
    assert m["torque_knm"] * 1000.0 == pytest.approx(shaft_w / omega_fr, rel=1e-9)
    n_g = speed_rpm / p.reducer.ratio
    f_hz = n_g * p.pole_pairs / 60.0
    assert m["frequency_hz"] == pytest.approx(f_hz)
    # eq. 5 for a star: E = k*flux*n_G, I = E/|R_L + R_S + jX_S|, N = 3*I^2*R_L
    r_load = p.section_resistance_ohm / p.sections_total
    x_s = 2.0 * math.pi * f_hz * p.synchronous_inductance_h
    emf_v = p.emf_v_per_rpm * m["flux_rel"] * n_g
    current_a = emf_v / math.hypot(r_load + p.stator_resistance_ohm, x_s)
    assert m["phase_current_a"] == pytest.approx(current_a, rel=1e-9)
    assert m["phase_voltage_v"] == pytest.approx(current_a * r_load, rel=1e-9)
    assert m["line_voltage_v"] == pytest.approx(math.sqrt(3.0) * current_a * r_load, rel=1e-9)
    load_w = 3.0 * current_a**2 * r_load
    copper_w = 3.0 * current_a**2 * p.stator_resistance_ohm
    assert m["electrical_power_kw"] * 1000.0 == pytest.approx(load_w, rel=1e-9)
    # a resistive star: no reactive power at the terminals, unity power factor; the
    # machine's reactance consumes 3*I^2*X_S inside it
    assert m["reactive_power_kvar"] == 0.0
    assert m["power_factor"] == 1.0
    assert m["machine_reactive_kvar"] * 1000.0 == pytest.approx(3.0 * current_a**2 * x_s)
    # the balance: eq. 6 referred through the reducer, friction on the shaft
    electromagnetic_w = (load_w + copper_w) / p.reducer.efficiency
    reducer_w = (1.0 - p.reducer.efficiency) * electromagnetic_w
    friction_w = p.friction_nm * omega_fr
    assert load_w + copper_w + reducer_w + friction_w == pytest.approx(shaft_w, rel=1e-9)
    efficiency = load_w / shaft_w
    assert 0.95 < efficiency < p.reducer.efficiency  # every loss is a loss
    # temperatures: coolant + loss/G, the resistors carry the whole electrical power
    winding, bank = p.stator_winding, p.resistor_bank
    assert m["stator_winding_c"] == pytest.approx(
        winding.coolant_c + copper_w / winding.conductance_w_per_k
    )
    assert m["resistor_c"] == pytest.approx(bank.coolant_c + load_w / bank.conductance_w_per_k)
    assert m["breaker_closed"] == 1.0
    x = bench.plant.state
    rates = [0.0] * len(x)
    generator.evaluate(x, bench.plant.device_offset, speed_rpm, rates)
    assert max(abs(r) for r in rates[bench.plant.device_offset :]) < 1e-6


def test_the_drive_returns_the_product_of_its_efficiencies_the_resistors_nothing() -> None:
    bench, drive = _drive_bench(6500.0, 12000.0)
    p = drive.params
    m = bench.plant.snapshot()
    # the stages' efficiencies at this point: friction, reducer, machine, converter
    shaft_w = 12000e3
    friction_share = 1.0 - p.friction_nm * 6500.0 * RPM_TO_RAD_S / shaft_w
    machine_in_w = shaft_w * friction_share * p.reducer.efficiency
    machine_efficiency = m["electrical_power_kw"] * 1000.0 / machine_in_w
    expected = friction_share * p.reducer.efficiency * machine_efficiency
    expected *= p.converter_efficiency
    assert m["regenerated_share"] == pytest.approx(expected, rel=1e-9)
    assert 0.9 < m["regenerated_share"] < p.converter_efficiency
    # the resistor scheme: the whole electrical power heats the bank, no network quantity
    g_bench, generator = _generator_bench(6500.0, 12000.0)
    g = g_bench.plant.snapshot()
    assert "network_power_kw" not in g and "regenerated_share" not in g
    bank = generator.params.resistor_bank
    heat_w = (g["resistor_c"] - bank.coolant_c) * bank.conductance_w_per_k
    assert heat_w == pytest.approx(g["electrical_power_kw"] * 1000.0, rel=1e-9)


# --- the drive's lag, the breaker and the drive enable (through CommandState) ---------


def _commands(bench: Bench, profile_name: str) -> CommandState:
    registry = build_artifacts(load_profile(profile_name)).registry
    return CommandState(registry, bench, "trip", idle_power_kw=1000.0)


def _send(state: CommandState, bench: Bench, **values: float) -> None:
    state.receive({"heartbeat": float(bench.steps % 256 + 1), **values}, bench.time_s)
    state.apply(bench.time_s)


def test_a_torque_reference_step_reaches_the_drives_lag() -> None:
    """At the live runs' plant step (1 ms: 30 steps per lag, explicit Euler's error 1.7 %
    of the step at one time constant) the air-gap torque is the first-order response."""
    profile = load_profile(DRIVE)
    bench = Bench(profile, solver_step_s=profile.runtime.plant_step_s)
    bench.set_steady(speed_rpm=6500.0, power_kw=12000.0)
    drive = bench.device
    assert isinstance(drive, SynchronousDrive)
    state = _commands(bench, DRIVE)
    start_knm = drive.commands.torque_reference_knm
    step_knm = 5.0
    nominal = {"governor_mode": 3.0, "power_setpoint_kw": 12000.0, "loading_mode": 5.0}
    _send(state, bench, **nominal, drive_torque_ref_knm=start_knm)
    assert bench.torque_loop is None  # valves mode: the reference is the controller's
    i = bench.plant.device_offset
    assert bench.plant.state[i] == pytest.approx(start_knm * 1000.0)
    _send(state, bench, **nominal, drive_torque_ref_knm=start_knm + step_knm)
    assert drive.commands.torque_reference_knm == start_knm + step_knm
    lag_s = drive.params.torque_time_constant_s
    bench.run_for(lag_s)
    reached = (bench.plant.state[i] / 1000.0 - start_knm) / step_knm
    assert reached == pytest.approx(1.0 - math.exp(-1.0), abs=0.01)
    bench.run_for(4.0 * lag_s)
    reached = (bench.plant.state[i] / 1000.0 - start_knm) / step_knm
    assert reached == pytest.approx(1.0 - math.exp(-5.0), abs=0.01)
    # the shaft sees it through the reducer: (M_ag + core)/(i*eta) + friction
    m = bench.plant.snapshot()
    assert m["torque_knm"] * 1000.0 == pytest.approx(
        drive.shaft_torque_nm(bench.plant.state[i], bench.plant.n_fr_rpm)
    )


def test_the_drive_limits_its_reference_by_torque_and_power() -> None:
    bench, drive = _drive_bench(6500.0, 12000.0)
    state = _commands(bench, DRIVE)
    _send(state, bench, governor_mode=3.0, power_setpoint_kw=12000.0, loading_mode=5.0,
          drive_torque_ref_knm=65.0)  # fmt: skip
    n_g = bench.plant.n_fr_rpm / drive.params.reducer.ratio
    limit_knm = min(drive.params.max_torque_knm, drive.params.max_power_kw / (n_g * RPM_TO_RAD_S))
    assert limit_knm < 60.0  # at 3,000 rpm the power limit binds
    snapshot = bench.plant.snapshot()
    assert snapshot["torque_reference_knm"] == pytest.approx(limit_knm)


def test_disabling_the_drive_unloads_the_machine_to_its_friction() -> None:
    bench, drive = _drive_bench(6500.0, 12000.0)
    state = _commands(bench, DRIVE)
    _send(state, bench, governor_mode=3.0, power_setpoint_kw=12000.0, loading_mode=1.0,
          speed_setpoint_rpm=6500.0)  # fmt: skip
    assert drive.commands.drive_enabled  # the profile's default: enabled
    bench.run_for(0.5)
    assert bench.plant.load_torque_nm > 15000.0
    _send(state, bench, governor_mode=3.0, power_setpoint_kw=12000.0, loading_mode=1.0,
          speed_setpoint_rpm=6500.0, drive_enable=0.0)  # fmt: skip
    assert drive.commands.drive_enabled is False
    bench.run_for(10.0 * drive.params.torque_time_constant_s)
    friction = drive.friction_nm(bench.plant.n_fr_rpm)
    assert bench.plant.load_torque_nm == pytest.approx(friction, rel=0.01)
    m = bench.plant.snapshot()
    assert m["drive_enabled"] == 0.0 and m["network_power_kw"] < 1.0
    assert m["network_current_a"] < 1.0  # no magnetising either: the breaker is open


def test_opening_the_breaker_unloads_the_generator_to_its_friction() -> None:
    bench, generator = _generator_bench(6500.0, 12000.0)
    state = _commands(bench, GENERATOR)
    speed = {"governor_mode": 3.0, "power_setpoint_kw": 12000.0, "loading_mode": 1.0,
             "speed_setpoint_rpm": 6500.0}  # fmt: skip
    _send(state, bench, **speed)
    bench.run_for(0.5)
    assert generator.commands.breaker_closed
    assert bench.plant.load_torque_nm > 15000.0
    _send(state, bench, **speed, breaker_close_cmd=0.0)
    assert generator.commands.breaker_closed is False
    bench.run_for(0.01)
    friction = generator.friction_nm(bench.plant.n_fr_rpm)
    assert bench.plant.load_torque_nm == pytest.approx(friction)
    m = bench.plant.snapshot()
    assert m["phase_current_a"] == 0.0 and m["electrical_power_kw"] == 0.0
    assert m["breaker_closed"] == 0.0
    assert m["phase_voltage_v"] > 1000.0  # the stator still excited: its open-circuit EMF
    # closing it again with fewer sections: a setting keeps its int type
    _send(state, bench, **speed, breaker_close_cmd=1.0, resistor_sections_cmd=6.0)
    assert generator.commands.breaker_closed is True
    assert generator.commands.sections_connected == 6
    assert isinstance(generator.commands.sections_connected, int)


# --- the profiles and what is generated from them ---------------------------------------

NEW_CHANNELS = {
    DRIVE: (
        ["i_stator_a", "p_network_kw", "pf_network", "regenerated_share", "t_stator_winding_1_c",
         "torque_ref_fb_knm", "t_converter_c", "t_reducer_oil_c"],
        ["drive_torque_ref_knm", "drive_enable"],
    ),
    GENERATOR: (
        ["u_phase_l1_v", "u_phase_l3_v", "i_phase_l2_a", "q_reactive_kvar", "pf_generator",
         "i_field_a", "t_stator_winding_2_c", "t_resistor_1_c", "t_reducer_bearing_c"],
        ["excitation_control_cmd_v", "breaker_close_cmd", "resistor_sections_cmd"],
    ),
}  # fmt: skip


@pytest.mark.parametrize("name", [DRIVE, GENERATOR])
def test_profile_check_is_clean_and_every_bus_carries_the_new_channels(
    name: str, tmp_path: Path
) -> None:
    done = subprocess.run(
        [sys.executable, "-m", "hilgw.cli", "profile", "check", name],
        capture_output=True,
        text=True,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    assert "OK" in done.stdout
    assert build_artifacts(load_profile(name)).problems == []
    channels, commands = NEW_CHANNELS[name]
    dbc = tmp_path / "bench.dbc"
    assert main(["profile", "export-dbc", name, "-o", str(dbc)]) == 0
    database = cantools.database.load_file(str(dbc), encoding="cp1252")
    signals = {s.name for message in database.messages for s in message.signals}
    assert set(channels) <= signals and set(commands) <= signals
    modbus = tmp_path / "map.csv"
    assert main(["profile", "export-modbus-map", name, "-o", str(modbus)]) == 0
    with modbus.open(newline="") as f:
        rows = {row["name"]: row for row in csv.DictReader(f)}
    assert set(channels) <= set(rows)
    assert all(rows[c]["rw"] == "RW" for c in commands)
    keys = tmp_path / "keys.txt"
    assert main(["profile", "export-zenoh-keys", name, "-o", str(keys), "--format", "text"]) == 0
    listed = {line.split("\t")[0] for line in keys.read_text().splitlines()}
    bench_id = load_profile(name).bench.id
    assert {f"hilgw/{bench_id}/scp/{c}" for c in channels} <= listed
    assert {f"hilgw/{bench_id}/cmd/{c}" for c in commands} <= listed


@pytest.mark.parametrize("name", [DRIVE, GENERATOR])
def test_table2_passes_offline(name: str, tmp_path: Path) -> None:
    done = subprocess.run(
        [sys.executable, "-m", "hilgw.cli", "simulate", name, "--no-plot", "--out", str(tmp_path)],
        capture_output=True,
        text=True,
        check=False,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    assert "all checks passed" in done.stdout
    with (tmp_path / "run.csv").open(newline="") as f:
        rows = list(csv.DictReader(f))
    current = "stator_current_a" if name == DRIVE else "phase_current_a"
    trip_a = 1700.0 if name == DRIVE else 1650.0
    assert max(float(row[current]) for row in rows) < trip_a  # no overcurrent in the program
    assert max(float(row["generator_speed_rpm"]) for row in rows) < 3360.0


# --- the trips, each from an injected cause (a running gateway, fast time) -------------

NOMINAL = {"governor_mode": 3.0, "power_setpoint_kw": 12000.0, "loading_mode": 1.0,
           "speed_setpoint_rpm": 6500.0}  # fmt: skip


def _gateway(name: str) -> Gateway:
    gateway = Gateway(load_profile(name), controller="external", time_mode="fast")
    gateway.bench.set_steady(speed_rpm=6500.0, power_kw=12000.0)
    return gateway


def _control(
    gateway: Gateway, duration_s: float, until: Callable[[], bool] | None = None, **values: float
) -> None:
    """An external controller: heartbeats and ``values`` every 10 ms for ``duration_s``."""
    for _ in range(round(duration_s / 0.01)):
        beat = float((gateway.clock.cycle // 10) % 256)
        gateway.commands.receive(
            {**NOMINAL, **values, "heartbeat": beat}, gateway.clock.bench_time_s
        )
        end_s = gateway.clock.bench_time_s + 0.01
        while gateway.clock.bench_time_s < end_s - 1e-9:
            gateway.clock.wait(gateway.stop_event)
            gateway.cycle()
        if until is not None and until():
            return


def _offset(gateway: Gateway, channel: str, offset: float) -> None:
    """A test double of a failed transducer: its reading offset."""
    scp = gateway.acquisition.scp
    k = [spec.name for spec in scp.specs].index(channel)
    scp.chains[k].offset += offset  # type: ignore[union-attr]


def _tripped(gateway: Gateway) -> Callable[[], bool]:
    return lambda: gateway.protection.tripped


@pytest.mark.parametrize(
    ("name", "command", "value", "trip"),
    [
        (DRIVE, "drive_torque_ref_knm", 60.0, "drive_overcurrent"),
        (GENERATOR, "excitation_control_cmd_v", 10.0, "stator_overcurrent"),
    ],
)
def test_a_too_high_valves_mode_command_trips_on_overcurrent(
    name: str, command: str, value: float, trip: str
) -> None:
    gateway = _gateway(name)
    _control(gateway, 0.5)
    assert not gateway.protection.tripped
    _control(gateway, 15.0, _tripped(gateway), loading_mode=5.0, **{command: value})
    assert gateway.protection.tripped and gateway.protection.cause == trip
    assert gateway.bench.torque_loop is not None  # the shutdown took the loop back


@pytest.mark.parametrize("name", [DRIVE, GENERATOR])
def test_a_speed_transducer_reading_high_trips_the_generator_overspeed(name: str) -> None:
    gateway = _gateway(name)
    _control(gateway, 0.5)
    assert not gateway.protection.tripped
    _offset(gateway, "n_generator_rpm", 400.0)  # 3,000 rpm reads 3,400
    _control(gateway, 1.0, _tripped(gateway))
    assert gateway.protection.cause == "generator_overspeed"
    assert gateway.bench.plant.n_fr_rpm < 6600.0  # the shaft itself was not overspeeding


@pytest.mark.parametrize(
    ("name", "command"), [(DRIVE, "drive_torque_ref_knm"), (GENERATOR, "excitation_control_cmd_v")]
)
def test_the_generator_overspeed_backs_up_the_free_turbines_on_a_load_rejection(
    name: str, command: str
) -> None:
    """The load drops to nothing at nominal (valves mode, zero command) with the free
    turbine's own overspeed trips out of service: the machine's trip catches the rotor
    before the 7,500 rpm never-exceed speed."""
    profile = load_profile(name)
    trips = profile.protection.trips
    for k, trip in enumerate(trips):
        if trip.name.startswith("ft_overspeed"):
            trips[k] = trip.model_copy(update={"enabled": False})
    gateway = Gateway(profile, controller="external", time_mode="fast")
    gateway.bench.set_steady(speed_rpm=6500.0, power_kw=12000.0)
    _control(gateway, 0.5)
    _control(gateway, 10.0, _tripped(gateway), loading_mode=5.0, **{command: 0.0})
    assert gateway.protection.cause == "generator_overspeed"
    ratio = gateway.bench.plant.n_fr_rpm / gateway.bench.plant.snapshot()["generator_speed_rpm"]
    assert gateway.bench.plant.n_fr_rpm > 3360.0 * ratio  # a real overspeed, read late
    peak = gateway.bench.plant.n_fr_rpm
    for _ in range(100):
        _control(gateway, 0.01, loading_mode=5.0, **{command: 0.0})
        peak = max(peak, gateway.bench.plant.n_fr_rpm)
    assert peak < 7500.0


@pytest.mark.parametrize(
    ("name", "state", "hot_c", "trip"),
    [
        (DRIVE, "winding_c", 180.0, "winding_overtemp"),
        (GENERATOR, "stator_winding_c", 180.0, "winding_overtemp"),
        (GENERATOR, "resistor_c", 520.0, "resistor_overtemp"),
    ],
)
def test_an_overheated_node_trips_after_its_sensors_lag(
    name: str, state: str, hot_c: float, trip: str
) -> None:
    gateway = _gateway(name)
    _control(gateway, 0.5)
    assert not gateway.protection.tripped
    device = gateway.bench.device
    assert device is not None
    plant = gateway.bench.plant
    k = plant.device_offset + device.state_names.index(state)
    plant.state[k] = hot_c  # a cooling failure's end point (blocked air, fans stopped)
    _control(gateway, 1.0)
    assert not gateway.protection.tripped  # the RTDs and thermocouples lag, the trip persists
    _control(gateway, 20.0, _tripped(gateway))
    assert gateway.protection.cause == trip
