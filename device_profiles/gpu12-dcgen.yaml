# The same ~12 MW engine on a DC generator with a load resistor behind a speed reducer
# (paper §2.1.1, eq. 1-4, Fig. 1): about 15 MW at 1,000 generator rpm (3,000 V, 5,000 A
# rated), excitation through a thyristor exciter, a 15 MW bank of 16 equal steel-grid
# stages (7.2 ohm each, 12 in circuit at start: R_L = 0.6 ohm) with forced-air fans.
# The loading-system controller acts on the excitation (the torque loop, or directly in
# loading mode valves: excitation_control_cmd_v) and holds the stages in circuit
# (load_resistor_stages, every loading mode). Instrumented as such a bench is: armature
# and field voltage and current, the exciter's command fed back, the resistor bank's and
# the reducer's oil and bearing temperatures, the generator's speed behind the reducer.
extends: bases/gpu12-base   # the engine, its channels, the runtime commands and trips
bench:
  id: gpu12-dc
  name: GPU 12 MW engine on a DC generator
  description: Two-shaft gas turbine loaded by a DC generator and a staged load resistor through a 6.5:1 reducer.
loading_device:
  kind: dc_generator
  reducer:
    ratio: 6.5
    efficiency: 0.98
    # gearbox oil: ~1.5 t of oil and casing steel on an oil cooler (35 degC water) sized
    # for the 2 % loss at rated load: 240 kW at 12 MW lifts it ~32 K; 8 min lag
    oil: {heat_capacity_j_per_k: 3.6e6, conductance_w_per_k: 7500.0, coolant_c: 35.0}
    # bearing metal, heated by the 60 N*m friction (41 kW at 6,500 rpm): ~45 K over its oil
    bearing: {heat_capacity_j_per_k: 81000.0, conductance_w_per_k: 900.0, coolant_c: 35.0}
  generator_inertia_kg_m2: 800.0     # referred to the free turbine: 800/6.5^2 = 18.9 kg*m^2
  emf_v_per_rpm: 3.0                 # 3,000 V at 1,000 rpm and rated flux
  armature_resistance_ohm: 0.02
  resistor_stage_ohm: 7.2            # R_L = 7.2/stages: 0.6 ohm with 12, 0.45 ohm with 16
  resistor_stages_total: 16
  resistor_stages_at_start: 12       # = the load_resistor_stages command's default below
  # the bank: ~18 t of steel grids (9 MJ/K), fans for a 300 K rise at 15 MW (50 kW/K):
  # 3 min time constant, ~250 degC at 12 MW in 25 degC air
  resistor: {heat_capacity_j_per_k: 9.0e6, conductance_w_per_k: 50000.0, coolant_c: 25.0}
  natural_cooling_share: 0.15        # what a node keeps of its cooling when fans/cooler fail
  friction_nm: 60.0
  excitation:
    exciter_gain: 22.0
    exciter_time_constant_s: 0.02
    rated_field_voltage_v: 220.0
    rated_field_current_a: 400.0     # R_f = 0.55 ohm: 88 kW field at rated flux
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
  torque_loop:             # excitation control volts per relative torque error
    kp: 2.0
    ti_s: 1.0
    torque_floor_knm: 1.0
simulation:
  solver_step_s: 0.005

# --- The generator's measurements (hilgw.plant.loads.dc_generator, .electric), added to
# the engine's channels of the base.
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
      - {name: u_armature_v, quantity: armature_voltage_v, unit: V, range: [0, 4000], rate_hz: 50,
         sensor: {kind: voltage}, noise: 1.0, description: armature terminal voltage}
      - {name: i_armature_a, quantity: armature_current_a, unit: A, range: [0, 8000], rate_hz: 50,
         noise: 2.0, description: armature current (shunt)}
      - {name: p_electrical_kw, quantity: electrical_power_kw, unit: kW, range: [-1000, 17000], rate_hz: 10,
         encoding: {bits: 16, signed: true}, description: electrical power into the load resistor}
      - {name: r_load_ohm, quantity: load_resistance_ohm, unit: ohm, range: [0, 10], rate_hz: 2,
         description: "load resistor R_stage/stages (0: open circuit, no stage in)"}
      - {name: load_resistor_stages_in, quantity: load_resistor_stages, unit: "", range: [0, 255], rate_hz: 2,
         encoding: {bits: 8}, description: resistor stages in circuit (contactor feedback)}
      - {name: "t_load_resistor_{i}_c", count: 2, quantity: load_resistor_c, unit: degC, range: [0, 600],
         rate_hz: 2, spread: [0, 3], sensor: {kind: thermocouple, cjc_error_c: 0.3}, time_constant_s: 10.0,
         noise: 0.3, description: load resistor bank element temperature (type K)}
      - {name: "t_reducer_oil_{i}_c", count: 2, quantity: reducer_oil_c, unit: degC, range: [0, 150], rate_hz: 2,
         spread: [0, 0.5], sensor: {kind: thermocouple}, time_constant_s: 5.0, noise: 0.1,
         description: reducer oil sump temperature}
      - {name: "t_reducer_bearing_{i}_c", count: 2, quantity: reducer_bearing_c, unit: degC, range: [0, 150],
         rate_hz: 2, spread: [0, 1], sensor: {kind: thermocouple}, time_constant_s: 10.0, noise: 0.1,
         description: reducer bearing metal temperature}
  commands:
    $append:
      - {name: excitation_control_cmd_v, unit: V, range: [0, 10], encoding: {resolution: 0.001},
         description: exciter control voltage U_EC (loading mode valves)}
      - {name: load_resistor_stages, unit: "", range: [0, 16], default: 12, encoding: {bits: 8, resolution: 1},
         description: "resistor stages in circuit, every loading mode (0: open circuit)"}

# --- The generator's trips, after the engine's.
protection:
  trips:
    $append:
      # Armature overcurrent: 5,500 A is 110 % of the 5,000 A rating (15 MW at 3,000 V), an
      # overload setting well inside the 150 % for 1 min a DC machine is built to stand
      # (IEC 60034-1); the Table-2 program peaks at ~4,630 A. Rated flux with all 16 stages
      # in (0.45 ohm) drives ~6,400 A at 1,000 rpm: more stages than the exciter can carry.
      - {name: armature_overcurrent, channels: [i_armature_a], above: 5500.0, delay_s: 0.2,
         description: generator armature overcurrent}
      # Generator overspeed behind the reducer: 1,150 rpm is 115 % of the 1,000 rpm rating,
      # just below the free turbine's 7,500 rpm never-exceed speed (1,154 rpm here) and
      # within the machine's 120 % overspeed test (IEC 60034-1 §9.7); its own pickups back
      # up the free-turbine trip at 7,250 rpm (1,115 rpm) should the reducer's ratio not hold.
      - {name: generator_overspeed, channels: [n_generator_pickup_1_rpm, n_generator_pickup_2_rpm],
         above: 1150.0, description: "generator overspeed behind the reducer (1-out-of-2 pickups)"}
      # Resistor over-temperature: steel-grid elements are rated ~400 degC over long
      # periods; the bank runs at ~250 degC at 12 MW and ~290 degC at 13.3 MW.
      - {name: load_resistor_hot, channels: [t_load_resistor_1_c, t_load_resistor_2_c], above: 400.0,
         delay_s: 2.0, description: load resistor bank over-temperature}
      # Reducer oil over-temperature: a turbine gearbox's usual trip (alarm 80 degC); the
      # oil runs at ~67 degC at 12 MW, ~70 degC at 13.3 MW.
      - {name: reducer_oil_hot, channels: [t_reducer_oil_1_c, t_reducer_oil_2_c], above: 90.0,
         delay_s: 5.0, description: reducer oil over-temperature}
