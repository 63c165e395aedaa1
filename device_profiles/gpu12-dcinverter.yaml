# The same ~12 MW engine on a DC generator that feeds the supply network through a
# regenerating converter (paper §2.1.2, Fig. 2): the power goes back to the plant's
# three-phase 6 kV network instead of into a load resistor.
# Sizing: the 15 MW DC machine of gpu12-dcgen (3,000 V, 5,000 A at 1,000 rpm behind the
# 6.5:1 reducer), a 15 MW converter (97.5 % with its network transformer, current limit
# 7,500 A = 150 % for short times), network side 6 kV at cos(phi) 0.98 (~1,100 A at
# 11 MW). The exciter holds rated flux; the converter is current-controlled (30 ms lag),
# so the torque follows the current reference: the torque loop sets it (feedforward
# through the torque constant plus a PI trim), in loading mode valves a controller does
# (inverter_current_cmd_a). inverter_enable releases the converter and closes its
# network breaker (every loading mode). At 12 MW the network gets 11.13 MW (92.7 %):
# reducer 2.0 %, armature 2.5 %, converter 2.4 %, friction 0.3 % of the shaft power.
extends: bases/gpu12-base   # the engine, its channels, the runtime commands and trips
bench:
  id: gpu12-dci
  name: GPU 12 MW engine on a DC generator with a network inverter
  description: Two-shaft gas turbine loaded by a DC generator whose power a current-controlled converter returns to the 6 kV network (regenerative).
loading_device:
  kind: dc_generator_inverter
  reducer:
    ratio: 6.5
    efficiency: 0.98
    # the reducer of gpu12-dcgen: oil on its cooler (240 kW at 12 MW: ~32 K), bearing metal
    oil: {heat_capacity_j_per_k: 3.6e6, conductance_w_per_k: 7500.0, coolant_c: 35.0}
    bearing: {heat_capacity_j_per_k: 81000.0, conductance_w_per_k: 900.0, coolant_c: 35.0}
  generator_inertia_kg_m2: 800.0     # referred to the free turbine: 800/6.5^2 = 18.9 kg*m^2
  emf_v_per_rpm: 3.0                 # 3,000 V at 1,000 rpm and rated flux
  armature_resistance_ohm: 0.02      # 304 kW at 3,900 A (12 MW)
  rated_current_a: 5000.0
  max_current_a: 7500.0
  current_time_constant_s: 0.03
  converter_efficiency: 0.975
  network_voltage_v: 6000.0
  network_power_factor: 0.98
  # armature winding and core, forced air at 40 degC: 100 K rise at the 5,000 A rating
  # (class F allows 105 K), ~61 K at 12 MW; 10 min lag
  winding: {heat_capacity_j_per_k: 3.0e6, conductance_w_per_k: 5000.0, coolant_c: 40.0}
  natural_cooling_share: 0.15
  friction_nm: 60.0
  excitation:
    exciter_gain: 22.0
    exciter_time_constant_s: 0.02
    rated_field_voltage_v: 220.0
    rated_field_current_a: 400.0
    field_time_constant_s: 0.8
    eddy_time_constant_s: 0.2
    control_max_v: 10.0
controllers:
  dynamometer:
    speed_kp_nm_per_rpm: 6.0
    speed_ti_s: 8.0
    speed_rate_rpm_s: 25.0
    torque_rate_knm_s: 2.0
    max_torque_knm: 28.0
  torque_loop:             # current trim: rated amperes per torque error / rated torque
    kp: 0.3                # (its loop gain; the feedforward does the rest)
    ti_s: 0.5
simulation:
  solver_step_s: 0.005     # the current loop's 30 ms and the exciter's 20 ms

# --- The machine's and the converter's measurements (hilgw.plant.loads.dc_inverter,
# .electric), added to the engine's channels of the base.
acquisition:
  scp:
    $append:
      - {name: n_generator_rpm, quantity: generator_speed_rpm, unit: rpm, range: [0, 1500], rate_hz: 20,
         noise: 0.2, description: generator speed behind the 6.5:1 reducer}
      - {name: "n_generator_pickup_{i}_rpm", count: 2, quantity: generator_speed_rpm, unit: rpm, range: [0, 1500],
         rate_hz: 20, sensor: {kind: speed_pickup, teeth: 240},
         description: "generator speed pickups behind the reducer (5 rpm per pulse at 20 Hz)"}
      - {name: u_excitation_v, quantity: excitation_voltage_v, unit: V, range: [-50, 300], rate_hz: 50,
         sensor: {kind: voltage}, noise: 0.1, description: field winding voltage (thyristor exciter)}
      - {name: i_field_a, quantity: field_current_a, unit: A, range: [0, 1000], rate_hz: 50,
         sensor: {kind: current_loop}, time_constant_s: 0.01, noise: 0.5,
         description: "field current (DC current transducer, 4-20 mA)"}
      - {name: u_excitation_control_v, quantity: excitation_control_v, unit: V, range: [0, 10], rate_hz: 50,
         sensor: {kind: voltage}, noise: 0.002, description: "exciter's control input U_EC, fed back"}
      - {name: flux_rel, quantity: flux_rel, unit: "1", range: [0, 1.5], rate_hz: 50, noise: 0.001,
         description: field flux relative to rated (from the field current)}
      - {name: u_dc_link_v, quantity: armature_voltage_v, unit: V, range: [0, 4000], rate_hz: 50,
         sensor: {kind: voltage}, noise: 1.0, description: armature terminal (DC link) voltage}
      - {name: i_armature_a, quantity: armature_current_a, unit: A, range: [0, 8000], rate_hz: 50,
         noise: 2.0, description: armature (DC link) current (shunt)}
      - {name: i_armature_ref_a, quantity: current_reference_a, unit: A, range: [0, 8000], rate_hz: 50,
         description: "converter's current reference, fed back"}
      - {name: p_dc_link_kw, quantity: electrical_power_kw, unit: kW, range: [-1000, 17000], rate_hz: 10,
         encoding: {bits: 16, signed: true}, description: DC power into the converter}
      - {name: p_network_kw, quantity: network_power_kw, unit: kW, range: [-1000, 17000], rate_hz: 10,
         encoding: {bits: 16, signed: true}, description: active power returned to the 6 kV network}
      - {name: i_network_a, quantity: network_current_a, unit: A, range: [0, 2000], rate_hz: 10,
         sensor: {kind: current_loop}, noise: 0.5, description: network line current at 6 kV (transducer)}
      - {name: p_converter_loss_kw, quantity: converter_loss_kw, unit: kW, range: [0, 1000], rate_hz: 2,
         description: "converter's losses (DC power less network power)"}
      - {name: regenerated_share, quantity: regenerated_share, unit: "1", range: [0, 1], rate_hz: 2,
         description: network power over shaft power}
      - {name: "t_winding_{i}_c", count: 2, quantity: winding_c, unit: degC, range: [0, 250], rate_hz: 2,
         spread: [0, 2], sensor: {kind: thermocouple}, time_constant_s: 10.0, noise: 0.1,
         description: armature winding temperature (embedded detectors)}
      - {name: "t_reducer_oil_{i}_c", count: 2, quantity: reducer_oil_c, unit: degC, range: [0, 150], rate_hz: 2,
         spread: [0, 0.5], sensor: {kind: thermocouple}, time_constant_s: 5.0, noise: 0.1,
         description: reducer oil sump temperature}
      - {name: "t_reducer_bearing_{i}_c", count: 2, quantity: reducer_bearing_c, unit: degC, range: [0, 150],
         rate_hz: 2, spread: [0, 1], sensor: {kind: thermocouple}, time_constant_s: 10.0, noise: 0.1,
         description: reducer bearing metal temperature}
  discrete:
    $append:
      - {name: inverter_running, quantity: inverter_enabled, above: 0.5,
         description: converter released and its network breaker closed}
  commands:
    $append:
      - {name: inverter_current_cmd_a, unit: A, range: [0, 8000], encoding: {resolution: 0.25},
         description: converter current reference (loading mode valves)}
      - {name: inverter_enable, kind: discrete, range: [0, 1], default: 1,
         description: "release the converter and close its network breaker (every loading mode; 0: blocked, open)"}

# --- The machine's trips, after the engine's.
protection:
  trips:
    $append:
      # Armature overcurrent: 5,500 A, 110 % of the machine's 5,000 A rating as gpu12-dcgen,
      # below the converter's 7,500 A short-time limit (the trip catches a reference or
      # converter fault the limit lets through); the Table-2 program peaks at ~4,260 A.
      - {name: armature_overcurrent, channels: [i_armature_a], above: 5500.0, delay_s: 0.2,
         description: generator armature (DC link) overcurrent}
      # Generator overspeed behind the reducer: 1,150 rpm, as gpu12-dcgen (115 % of rated,
      # under the free turbine's 7,500 rpm never-exceed speed).
      - {name: generator_overspeed, channels: [n_generator_pickup_1_rpm, n_generator_pickup_2_rpm],
         above: 1150.0, description: "generator overspeed behind the reducer (1-out-of-2 pickups)"}
      # Winding over-temperature: 155 degC, the class F limit; the winding runs at ~100 degC
      # at 12 MW and ~140 degC at the rated current.
      - {name: winding_hot, channels: [t_winding_1_c, t_winding_2_c], above: 155.0, delay_s: 2.0,
         description: armature winding over-temperature}
      # Reducer oil over-temperature, as gpu12-dcgen (alarm 80, trip 90 degC; ~67 degC at 12 MW).
      - {name: reducer_oil_hot, channels: [t_reducer_oil_1_c, t_reducer_oil_2_c], above: 90.0,
         delay_s: 5.0, description: reducer oil over-temperature}
