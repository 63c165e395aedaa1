"""The two DC-generator benches (paper §2.1.1 Fig. 1 and §2.1.2 Fig. 2): the steady states
against hand calculations, what each returns to the network, their profiles on every
fieldbus, the Table-2 program, their trips from physical (or sensor) causes and the
settings a controller holds through CommandState."""

from __future__ import annotations

import csv
import math
from collections.abc import Callable
from pathlib import Path

import cantools
import pytest

from hilgw.cli import main
from hilgw.plant.loads.dc_generator import DcGenerator
from hilgw.plant.loads.dc_inverter import DcInverter
from hilgw.profile.artifacts import build_artifacts, build_registry
from hilgw.profile.loader import load_profile
from hilgw.runtime.bench import Bench
from hilgw.runtime.commands import CommandState
from hilgw.runtime.gateway import Gateway
from hilgw.scenarios.loader import load_scenario
from hilgw.scenarios.runner import run_offline

PROFILES = ("gpu12-dcgen", "gpu12-dcinverter")
OMEGA_NOMINAL = 6500.0 * math.pi / 30.0  # rad/s of the free turbine at 6,500 rpm
FRICTION_NM = 60.0
REDUCER_ETA = 0.98
OIL_G, OIL_COOLANT_C = 7500.0, 35.0
BEARING_G, BEARING_COOLANT_C = 900.0, 35.0

#: each profile's device channels and commands that every fieldbus must carry
NEW_CHANNELS = {
    "gpu12-dcgen": (
        "i_field_a",
        "u_excitation_control_v",
        "n_generator_pickup_1_rpm",
        "t_load_resistor_1_c",
        "t_reducer_oil_1_c",
        "t_reducer_bearing_2_c",
        "load_resistor_stages_in",
    ),
    "gpu12-dcinverter": (
        "i_field_a",
        "u_dc_link_v",
        "i_armature_ref_a",
        "p_network_kw",
        "i_network_a",
        "p_converter_loss_kw",
        "regenerated_share",
        "t_winding_1_c",
        "t_reducer_oil_2_c",
        "inverter_running",
    ),
}
NEW_COMMANDS = {
    "gpu12-dcgen": ("excitation_control_cmd_v", "load_resistor_stages"),
    "gpu12-dcinverter": ("inverter_current_cmd_a", "inverter_enable"),
}


def _reducer_and_friction(shaft_w: float) -> tuple[float, float, float]:
    """(reducer loss W, friction loss W, generator's power W) of a shaft power at 6,500 rpm."""
    friction_w = FRICTION_NM * OMEGA_NOMINAL
    reducer_w = (1.0 - REDUCER_ETA) * (shaft_w - friction_w)
    return reducer_w, friction_w, shaft_w - friction_w - reducer_w


def test_dc_generator_steady_state_by_hand(make_bench: Callable[..., Bench]) -> None:
    state = make_bench("gpu12-dcgen").set_steady(speed_rpm=6500, power_kw=12000)
    shaft_w = 12e6
    assert state["torque_knm"] * 1000.0 == pytest.approx(shaft_w / OMEGA_NOMINAL, rel=1e-9)
    reducer_w, friction_w, generator_w = _reducer_and_friction(shaft_w)
    r_load, r_a = 7.2 / 12, 0.02  # 12 of the 7.2 ohm stages in parallel; the armature
    current = math.sqrt(generator_w / (r_load + r_a))  # E*I = I^2*(R_L + R_S), eq. 1-2
    resistor_w, armature_w = current**2 * r_load, current**2 * r_a
    assert state["armature_current_a"] == pytest.approx(current, rel=1e-9)
    assert state["electrical_power_kw"] * 1000.0 == pytest.approx(resistor_w, rel=1e-9)
    assert state["armature_voltage_v"] == pytest.approx(current * r_load, rel=1e-9)
    assert state["load_resistance_ohm"] == pytest.approx(r_load)
    assert state["armature_loss_kw"] * 1000.0 == pytest.approx(armature_w, rel=1e-9)
    # every watt of the shaft is accounted for: resistor + armature + reducer + friction
    losses_kw = state["armature_loss_kw"] + state["reducer_loss_kw"] + state["friction_loss_kw"]
    assert state["electrical_power_kw"] + losses_kw == pytest.approx(12000.0, rel=1e-9)
    assert state["reducer_loss_kw"] * 1000.0 == pytest.approx(reducer_w, rel=1e-9)
    assert state["friction_loss_kw"] * 1000.0 == pytest.approx(friction_w, rel=1e-9)
    efficiency = resistor_w / shaft_w  # ~0.95: what reaches the resistor
    assert state["electrical_power_kw"] / state["n_g_kw"] == pytest.approx(efficiency)
    assert 0.94 < efficiency < 0.96
    # steady temperatures: coolant + loss/G of each node
    assert state["load_resistor_c"] == pytest.approx(25.0 + resistor_w / 50000.0, rel=1e-9)
    assert state["reducer_oil_c"] == pytest.approx(OIL_COOLANT_C + reducer_w / OIL_G, rel=1e-9)
    bearing_c = BEARING_COOLANT_C + friction_w / BEARING_G
    assert state["reducer_bearing_c"] == pytest.approx(bearing_c, rel=1e-9)
    # the field: the current that makes the flux, and the exciter's command fed back
    assert state["excitation_voltage_v"] == pytest.approx(22.0 * state["excitation_control_v"])
    assert 0.0 < state["field_current_a"] < 400.0 and 0.0 < state["flux_rel"] < 1.0
    # a load resistor returns nothing: there is no network side at all
    assert "network_power_kw" not in state and "regenerated_share" not in state


def test_dc_inverter_steady_state_by_hand(make_bench: Callable[..., Bench]) -> None:
    bench = make_bench("gpu12-dcinverter")
    state = bench.set_steady(speed_rpm=6500, power_kw=12000)
    shaft_w = 12e6
    assert state["torque_knm"] * 1000.0 == pytest.approx(shaft_w / OMEGA_NOMINAL, rel=1e-9)
    reducer_w, friction_w, generator_w = _reducer_and_friction(shaft_w)
    emf = 3.0 * 1.0 * 1000.0  # eq. 3 at rated flux and 1,000 generator rpm
    current = generator_w / emf  # E*I: the machine's air-gap power
    u_dc = emf - 0.02 * current
    dc_w = u_dc * current
    network_w = 0.975 * dc_w
    assert state["flux_rel"] == pytest.approx(1.0)
    assert state["armature_current_a"] == pytest.approx(current, rel=1e-9)
    assert state["current_reference_a"] == pytest.approx(current, rel=1e-9)
    assert state["armature_voltage_v"] == pytest.approx(u_dc, rel=1e-9)
    assert state["network_power_kw"] * 1000.0 == pytest.approx(network_w, rel=1e-9)
    assert state["converter_loss_kw"] * 1000.0 == pytest.approx(0.025 * dc_w, rel=1e-9)
    line_a = network_w / (math.sqrt(3.0) * 6000.0 * 0.98)
    assert state["network_current_a"] == pytest.approx(line_a, rel=1e-9)
    # power balance: network + converter + armature + reducer + friction = shaft
    losses_kw = (
        state["converter_loss_kw"]
        + state["armature_loss_kw"]
        + state["reducer_loss_kw"]
        + state["friction_loss_kw"]
    )
    assert state["network_power_kw"] + losses_kw == pytest.approx(12000.0, rel=1e-9)
    # the regenerated share is the product of the stated efficiencies (reducer, armature
    # U/E, converter) less the friction's share
    share = REDUCER_ETA * (u_dc / emf) * 0.975 * (shaft_w - friction_w) / shaft_w
    assert state["regenerated_share"] == pytest.approx(share, rel=1e-9)
    assert state["regenerated_share"] == pytest.approx(network_w / shaft_w, rel=1e-9)
    assert 0.91 < share < 0.93
    winding_c = 40.0 + current**2 * 0.02 / 5000.0
    assert state["winding_c"] == pytest.approx(winding_c, rel=1e-9)
    assert state["reducer_oil_c"] == pytest.approx(OIL_COOLANT_C + reducer_w / OIL_G, rel=1e-9)
    assert state["field_current_a"] == pytest.approx(400.0)  # rated flux, rated field
    before = bench.plant.snapshot()
    bench.run_for(5.0)  # the steady state is steady (the torque loop's trim starts at 0)
    after = bench.plant.snapshot()
    for key in ("n_fr_rpm", "armature_current_a", "network_power_kw", "winding_c"):
        assert after[key] == pytest.approx(before[key], rel=1e-4), key


def test_inverter_current_follows_its_reference_with_the_loop_lag(
    make_bench: Callable[..., Bench],
) -> None:
    bench = make_bench("gpu12-dcinverter", solver_step_s=0.0005)  # 60 steps per T_I
    bench.set_steady(speed_rpm=6500, power_kw=12000)
    device = bench.device
    assert isinstance(device, DcInverter)
    bench.torque_loop = None  # loading mode valves: the reference is the controller's
    start = bench.plant.snapshot()["armature_current_a"]
    device.commands.current_reference_a = start + 500.0
    bench.run_for(0.03)  # T_I
    rise = bench.plant.snapshot()["armature_current_a"] - start
    assert rise / 500.0 == pytest.approx(1.0 - math.exp(-1.0), abs=0.01)
    device.commands.inverter_enabled = False  # blocked, network breaker open
    bench.run_for(0.3)
    snapshot = bench.plant.snapshot()
    assert snapshot["armature_current_a"] < 0.01 * start
    assert snapshot["torque_knm"] * 1000.0 == pytest.approx(FRICTION_NM, rel=0.02)


@pytest.mark.parametrize("name", PROFILES)
def test_profile_check_is_clean_and_the_fieldbuses_carry_the_new_channels(
    name: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    profile = load_profile(name)
    artifacts = build_artifacts(profile)
    assert artifacts.problems == []
    assert main(["profile", "check", name]) == 0
    assert "OK" in capsys.readouterr().out
    wanted = {*NEW_CHANNELS[name], *NEW_COMMANDS[name]}
    dbc = tmp_path / "bench.dbc"
    assert main(["profile", "export-dbc", name, "-o", str(dbc)]) == 0
    db = cantools.database.load_file(str(dbc))
    assert wanted <= {s.name for m in db.messages for s in m.signals}
    modbus = tmp_path / "map.csv"
    assert main(["profile", "export-modbus-map", name, "-o", str(modbus)]) == 0
    with modbus.open() as f:
        assert wanted <= {row["name"] for row in csv.DictReader(f)}
    capsys.readouterr()
    assert main(["profile", "export-zenoh-keys", name]) == 0
    keys = {line.split("\t")[0] for line in capsys.readouterr().out.splitlines()}
    bench_id = profile.bench.id
    assert {f"hilgw/{bench_id}/cmd/{c}" for c in NEW_COMMANDS[name]} <= keys
    assert {k for k in keys if k.rsplit("/", 1)[-1] in NEW_CHANNELS[name]}
    assert len({k.rsplit("/", 1)[-1] for k in keys} & set(NEW_CHANNELS[name])) == len(
        NEW_CHANNELS[name]
    )


@pytest.mark.parametrize("name", PROFILES)
def test_table2_program_passes_offline(name: str) -> None:
    result = run_offline(load_profile(name), load_scenario("table2-acceptance"))
    failed = [a for a in result.assertions if not a.passed]
    assert failed == [] and result.passed


def test_resistor_stages_reach_the_device_in_speed_mode() -> None:
    profile = load_profile("gpu12-dcgen")
    bench = Bench(profile)
    bench.set_steady(speed_rpm=6500, power_kw=12000)
    state = CommandState(build_registry(profile), bench, "trip", idle_power_kw=1000.0)
    device = bench.device
    assert isinstance(device, DcGenerator)
    assert state.values["load_resistor_stages"] == 12.0  # the channel's default
    values = {"heartbeat": 1, "loading_mode": 1, "speed_setpoint_rpm": 6500.0}
    state.receive({**values, "governor_mode": 3, "power_setpoint_kw": 12000.0}, 0.0)
    state.apply(0.0)
    assert device.commands.load_resistor_stages == 12
    state.receive({"heartbeat": 2, "load_resistor_stages": 14}, 0.01)
    state.apply(0.01)
    assert bench.dyno.mode == "speed"  # not valves: the torque loop keeps the exciter
    assert device.commands.load_resistor_stages == 14  # an int, as the device keeps it
    assert isinstance(device.commands.load_resistor_stages, int)
    assert bench.plant.snapshot()["load_resistance_ohm"] == pytest.approx(7.2 / 14)
    bench.run_for(40.0)  # more stages, same power: the exciter lowers the flux
    snapshot = bench.plant.snapshot()
    assert snapshot["n_fr_rpm"] == pytest.approx(6500.0, abs=3.0)
    r_circuit = 7.2 / 14 + 0.02
    assert snapshot["armature_voltage_v"] / snapshot["armature_current_a"] == pytest.approx(
        7.2 / 14
    )
    _, _, generator_w = _reducer_and_friction(12e6)
    emf = math.sqrt(generator_w / r_circuit) * r_circuit  # E = I*(R_L + R_S), E*I = P
    assert snapshot["flux_rel"] == pytest.approx(emf / 3000.0, abs=0.003)
    # too few stages: 12 MW in 0.9 ohm needs E = 3,290 V, above the rated flux's 3,000 V
    state.receive({"heartbeat": 3, "load_resistor_stages": 8}, 40.0)
    state.apply(40.0)
    bench.run_for(20.0)
    snapshot = bench.plant.snapshot()
    assert snapshot["excitation_control_v"] == 10.0  # the exciter at its limit
    assert snapshot["n_fr_rpm"] > 6600.0  # the load no longer holds the speed
    state.receive({"heartbeat": 4, "load_resistor_stages": 0}, 60.0)
    state.apply(60.0)
    snapshot = bench.plant.snapshot()  # open circuit: no current, the friction only
    assert snapshot["armature_current_a"] == 0.0 and snapshot["electrical_power_kw"] == 0.0
    bench.run_for(0.01)  # nothing to load: the torque loop de-excites (no surge on reclosing)
    assert device.commands.excitation_control_v == 0.0
    assert bench.torque_loop is not None
    bench.torque_loop.update(0.01, 17000.0, FRICTION_NM, 6500.0)  # a demand, still open
    assert device.commands.excitation_control_v == 0.0


# --- the trips -------------------------------------------------------------------------

NOMINAL_COMMANDS: dict[str, float] = {
    "governor_mode": 3,
    "power_setpoint_kw": 12000.0,
    "loading_mode": 1,
    "speed_setpoint_rpm": 6500.0,
}


def _gateway(name: str) -> Gateway:
    gateway = Gateway(load_profile(name), controller="external", time_mode="fast")
    gateway.bench.set_steady(speed_rpm=6500, power_kw=12000)
    return gateway


def _control(gateway: Gateway, duration_s: float, **values: float) -> None:
    """An external controller sending ``values`` with its heartbeat every 10 ms, cycle by
    cycle, until the protection trips or ``duration_s`` has passed."""
    end_s = gateway.clock.bench_time_s + duration_s
    while gateway.clock.bench_time_s < end_s - 1e-9 and not gateway.protection.tripped:
        beat = (gateway.clock.cycle // 10) % 256
        gateway.commands.receive(
            {**NOMINAL_COMMANDS, **values, "heartbeat": beat}, gateway.clock.bench_time_s
        )
        for _ in range(10):
            gateway.clock.wait(gateway.stop_event)
            gateway.cycle()


@pytest.mark.parametrize(
    ("name", "values"),
    [
        # valves mode: the exciter driven to its top with every stage in (R_L = 0.45 ohm)
        ("gpu12-dcgen", {"excitation_control_cmd_v": 10.0, "load_resistor_stages": 16}),
        # valves mode: a current reference above the trip, within the converter's limit
        ("gpu12-dcinverter", {"inverter_current_cmd_a": 6000.0}),
    ],
)
def test_armature_overcurrent_from_a_valves_mode_command(
    name: str, values: dict[str, float]
) -> None:
    gateway = _gateway(name)
    _control(gateway, 0.5)
    assert not gateway.protection.tripped
    commanded_s = gateway.clock.bench_time_s
    _control(gateway, 5.0, loading_mode=5, **values)
    assert gateway.protection.cause == "armature_overcurrent"
    tripped_s = gateway.protection.tripped_at_s
    assert tripped_s is not None and 0.2 <= tripped_s - commanded_s < 1.0  # 0.2 s delay


@pytest.mark.parametrize("name", PROFILES)
def test_generator_overspeed_from_a_pickup_reading_high(name: str) -> None:
    gateway = _gateway(name)
    _control(gateway, 0.5)
    assert not gateway.protection.tripped
    scp = gateway.acquisition.scp
    k = [spec.name for spec in scp.specs].index("n_generator_pickup_2_rpm")
    scp.chains[k].offset += 200.0  # a failed pickup reading 1,200 rpm: 1-out-of-2 trips
    _control(gateway, 1.0)
    assert gateway.protection.cause == "generator_overspeed"


def _preheated(name: str, fault: str, quantity: str, until_c: float) -> tuple[list[float], float]:
    """The nominal bench's plant state once ``fault`` has heated ``quantity`` to
    ``until_c`` (the plant alone, faster than the gateway), and how long it took."""
    bench = Bench(load_profile(name))
    bench.set_steady(speed_rpm=6500, power_kw=12000)
    bench.plant.set_fault(fault, True)
    while bench.plant.snapshot()[quantity] < until_c:
        bench.run_for(1.0)
        assert bench.time_s < 2000.0, f"{quantity} never reached {until_c}"
    return list(bench.plant.state), bench.time_s


@pytest.mark.parametrize(
    ("name", "fault", "quantity", "until_c", "node", "trip"),
    [
        # fans lost at 12 MW: the bank's 11.3 MW against 15 % of its 50 kW/K
        ("gpu12-dcgen", "resistor_fans_lost", "load_resistor_c", 398.0,
         (9.0e6, 50000.0, 25.0), "load_resistor_hot"),
        ("gpu12-dcgen", "oil_cooler_lost", "reducer_oil_c", 89.8,
         (3.6e6, 7500.0, 35.0), "reducer_oil_hot"),
        ("gpu12-dcinverter", "winding_cooling_lost", "winding_c", 154.5,
         (3.0e6, 5000.0, 40.0), "winding_hot"),
        ("gpu12-dcinverter", "oil_cooler_lost", "reducer_oil_c", 89.8,
         (3.6e6, 7500.0, 35.0), "reducer_oil_hot"),
    ],
)  # fmt: skip
def test_a_lost_cooling_heats_its_node_at_the_hand_rate_and_trips(
    name: str,
    fault: str,
    quantity: str,
    until_c: float,
    node: tuple[float, float, float],
    trip: str,
) -> None:
    nominal = Bench(load_profile(name)).set_steady(speed_rpm=6500, power_kw=12000)
    capacity, conductance, coolant_c = node
    start_c = nominal[quantity]
    heat_w = (start_c - coolant_c) * conductance  # steady: the loss the node carries away
    # with 15 % of the conductance left: T -> coolant + heat/(0.15*G), lag C/(0.15*G)
    final_c = coolant_c + heat_w / (0.15 * conductance)
    tau_s = capacity / (0.15 * conductance)
    expected_s = tau_s * math.log((final_c - start_c) / (final_c - until_c))
    state, took_s = _preheated(name, fault, quantity, until_c)
    assert took_s == pytest.approx(expected_s, abs=1.5)  # whole seconds, and the field's
    gateway = _gateway(name)
    gateway.bench.plant.state = state
    gateway.bench.plant.set_fault(fault, True)
    _control(gateway, 0.5)
    assert not gateway.protection.tripped  # below the threshold yet
    _control(gateway, 20.0)
    assert gateway.protection.cause == trip


def test_inverter_enable_reaches_the_device_in_torque_mode() -> None:
    profile = load_profile("gpu12-dcinverter")
    bench = Bench(profile)
    bench.set_steady(speed_rpm=6500, power_kw=12000)
    state = CommandState(build_registry(profile), bench, "trip", idle_power_kw=1000.0)
    device = bench.device
    assert isinstance(device, DcInverter)
    assert state.values["inverter_enable"] == 1.0  # the channel's default: released
    values = {"heartbeat": 1, "governor_mode": 3, "power_setpoint_kw": 12000.0}
    state.receive({**values, "loading_mode": 2, "torque_setpoint_knm": 17.6}, 0.0)
    state.apply(0.0)
    assert device.commands.inverter_enabled is True
    state.receive({"heartbeat": 2, "inverter_enable": 0}, 0.01)
    state.apply(0.01)
    assert bench.dyno.mode == "torque"
    assert device.commands.inverter_enabled is False  # a bool, as the device keeps it
    bench.run_for(0.3)  # blocked: the current decays with the loop lag, the torque with it
    snapshot = bench.plant.snapshot()
    assert snapshot["armature_current_a"] < 50.0 and snapshot["network_power_kw"] < 150.0
    assert snapshot["inverter_enabled"] == 0.0
