# The default bench: a ~12 MW two-shaft gas-pumping-unit engine on a hydraulic brake.
#
# Parameter values are plausible for an engine of this class (free turbine 6,500 rpm
# nominal, gas generator ~10,650 rpm), chosen so the steady states reproduce the paper's
# Table 1 and the test modes of Table 2 sit inside their torque bands:
#   Table 1: 3,790 kW at 4,500 rpm; 12,000 kW (11,760-12,240) at 6,500 rpm;
#            13,332 kW (13,068-13,596) at 6,730 rpm.
# f3 follows N_E = 12,000 kW * (n_T/10,650)^10.5 above idle, so the gas-generator speed
# modes of Table 2 ("Mode 10,000 / 10,250 / 10,500") give 6.2 / 8.0 / 10.3 MW.
#
# The engine, its channels, the runtime commands and the engine trips come from the base
# (bases/gpu12-base); this file states the brake, its controllers, its channels (inserted
# where the bench's frame layout has them), commands and trips, and the endpoints.
# tests/test_profile_inheritance.py checks it equals tests/fixtures/gpu12-hydrobrake-flat.yaml,
# the same bench written out in one file (which the text-editing tests edit).
extends: bases/gpu12-base
bench:
  id: gpu12-hb
  name: GPU 12 MW engine on a hydraulic brake
  description: >-
    Two-shaft gas turbine of a gas pumping unit (12 MW nominal at 6,500 rpm) loaded by a
    16 MW water brake with a regulated hydroaccumulator (paper Fig. 6, Tables 1-2).
loading_device:
  kind: hydraulic_brake
  torque_coefficient_nm_per_rpm2: 8.3e-4   # 35 kN*m at 6,500 rpm when full (then clipped)
  empty_torque_share: 0.015
  max_torque_knm: 28.0
  max_power_kw: 16000.0
  max_speed_rpm: 7500.0
  rotor_inertia_kg_m2: 12.0
  friction_nm: 60.0
  working_volume_m3: 0.25
  inlet_flow_max_m3_s: 0.2
  outlet_flow_max_m3_s: 0.2
  reference_speed_rpm: 6500.0
  nominal_inlet_pressure_kpa: 400.0
  valve_time_constant_s: 0.8
  valve_rate_per_s: 0.25
  inlet_water_temperature_c: 25.0
  thermal_time_constant_s: 5.0
  design_temperature_rise_c: 30.0
  min_inlet_opening: 0.1
  cavitation_onset_kpa: 150.0
  cavitation_collapse_kpa: 30.0
  torque_arm_m: 1.2
  accumulator:
    volume_m3: 10.0
    air_volume_set_m3: 5.0
    pressure_set_kpa: 400.0
    level_gain_m3_s_per_m3: 0.5
    supply_flow_max_m3_s: 0.4
    air_regulator_time_constant_s: 30.0
controllers:
  governor:
    n_t_physical_max_rpm: 10900.0  # physical n_T cap (rotor stress), below the 11,000 trip
    egt_max_c: 500.0           # T4 limit: ISO maximum runs at ~463 °C; a hot day reaches it
    decel_fuel_ratio: 0.5      # fuel floor / steady fuel (lean blow-out at 0.3)
    accel_fuel_ratio: 1.6      # fuel ceiling / steady fuel (surge, over-temperature)
  dynamometer:             # speed loop; its integral follows M ~ n^2 along a ramp
    speed_kp_nm_per_rpm: 15.0
    speed_ti_s: 8.0
    speed_rate_rpm_s: 25.0
    torque_rate_knm_s: 2.0
    max_torque_knm: 28.0
    load_law_exponent: 2.0  # the compressor law N ~ n^3 of the test program's modes
  torque_loop:              # outlet valve: the brake's static inverse plus this trim
    kp: 0.6
    ti_s: 15.0
    torque_floor_knm: 1.0
acquisition:
  quantities:
    t_brake_bearing_c: {source: n_fr_rpm, lag_s: 90.0, unit: degC, description: brake bearing temperature,
                        table: {x: [0, 3000, 6500, 7500], y: [30, 45, 70, 80]}}
    p_brake_outlet_kpa: {source: water_flow_kg_s, lag_s: 1.0, unit: kPa, description: brake outlet pressure,
                         table: {x: [0, 50, 100, 150], y: [0, 60, 180, 350]}}
  scp:
    $after:
      "t_fuel_c":
      - {name: "t_brake_water_in_{i}_c", count: 2, quantity: inlet_water_c, unit: degC, range: [0, 120], rate_hz: 5,
         sensor: {kind: thermocouple}, time_constant_s: 3.0, noise: 0.1}
      - {name: "t_brake_water_out_{i}_c", count: 2, quantity: outlet_water_c, unit: degC, range: [0, 120], rate_hz: 5,
         sensor: {kind: thermocouple}, time_constant_s: 3.0, noise: 0.1, description: brake outlet water (limit ~70 °C)}
      - {name: "t_brake_bearing_{i}_c", count: 4, quantity: t_brake_bearing_c, unit: degC, range: [0, 150], rate_hz: 2,
         spread: [0, 1, -1, 2], sensor: {kind: thermocouple}, time_constant_s: 10.0, noise: 0.1}
      "p_oil_bearing_{i}_kpa":
      - {name: "p_brake_inlet_{i}_kpa", count: 2, quantity: inlet_pressure_kpa, unit: kPa, range: [0, 1000], rate_hz: 50,
         sensor: {kind: current_loop}, time_constant_s: 0.02, noise: 0.5, description: brake inlet water pressure}
      - {name: p_brake_outlet_kpa, quantity: p_brake_outlet_kpa, unit: kPa, range: [0, 1000], rate_hz: 20,
         sensor: {kind: current_loop}, time_constant_s: 0.05, noise: 0.5}
      - {name: p_accumulator_kpa, quantity: accumulator_pressure_kpa, unit: kPa, range: [0, 1000], rate_hz: 10,
         sensor: {kind: current_loop}, time_constant_s: 0.05, noise: 0.5, description: hydroaccumulator air cushion}
      "g_fuel_kg_s":
      - {name: q_brake_water_kg_s, quantity: water_flow_kg_s, unit: kg/s, range: [0, 200], rate_hz: 10,
         sensor: {kind: current_loop}, time_constant_s: 0.5, noise: 0.2}
      - {name: q_brake_inlet_kg_s, quantity: inlet_flow_kg_s, unit: kg/s, range: [0, 200], rate_hz: 10,
         sensor: {kind: current_loop}, time_constant_s: 0.5, noise: 0.2}
      "g_oil_kg_s":
      - {name: f_load_cell_kn, quantity: load_cell_force_kn, unit: kN, range: [-2, 25], rate_hz: 100,
         sensor: {kind: bridge, rated_kn: 25.0, sensitivity_mv_per_v: 2.0}, noise: 0.005,
         encoding: {bits: 16, signed: true}, description: torque-arm load cell (dead-weight calibrated)}
      "a_di_pos_{i}_deg":
      - {name: brake_inlet_valve_pos, quantity: inlet_valve_pos, unit: "1", range: [0, 1], rate_hz: 50,
         sensor: {kind: voltage}, noise: 0.001}
      - {name: brake_outlet_valve_pos, quantity: outlet_valve_pos, unit: "1", range: [0, 1], rate_hz: 50,
         sensor: {kind: voltage}, noise: 0.001}
      - {name: accumulator_air_m3, quantity: accumulator_air_m3, unit: m3, range: [0, 10], rate_hz: 10,
         sensor: {kind: current_loop}, noise: 0.005, description: air-cushion volume from the level sensor}
      - {name: brake_fill, quantity: brake_fill, unit: "1", range: [0, 1], rate_hz: 10, sensor: {kind: voltage},
         noise: 0.002, description: working-chamber fill (0 empty to 1 full) from the brake's level transmitter}
      "acc_ft_{i}_rms_g":
      - {name: "acc_brake_{i}_rms_g", count: 4, quantity: "acc_brake_{i}_g_rms", unit: g, range: [0, 20], rate_hz: 10}
  discrete:
    $after:
      "protection_tripped":
      - {name: brake_inlet_valve_open_ls, quantity: inlet_valve_pos, above: 0.98, hysteresis: 0.01}
      - {name: brake_inlet_valve_closed_ls, quantity: inlet_valve_pos, below: 0.02, hysteresis: 0.01}
      - {name: brake_outlet_valve_open_ls, quantity: outlet_valve_pos, above: 0.98, hysteresis: 0.01}
      - {name: brake_outlet_valve_closed_ls, quantity: outlet_valve_pos, below: 0.02, hysteresis: 0.01}
      - {name: brake_full, quantity: brake_fill, above: 0.95, hysteresis: 0.02}
      - {name: brake_empty, quantity: brake_fill, below: 0.05, hysteresis: 0.02}
      "oil_pump_running_{i}":
      - {name: accumulator_water_present, quantity: accumulator_air_m3, below: 9.9, hysteresis: 0.05}
      - {name: accumulator_level_low, quantity: accumulator_air_m3, above: 8.0, hysteresis: 0.2}
      - {name: accumulator_pressure_low, quantity: accumulator_pressure_kpa, below: 250, hysteresis: 10,
         description: "alarm: the air cushion below 250 kPa (the low inlet pressure trip is at 150)"}
      - {name: brake_inlet_pressure_low, quantity: inlet_pressure_kpa, below: 150, hysteresis: 10}
      - {name: brake_water_temp_high, quantity: outlet_water_c, above: 65, hysteresis: 2,
         description: "pre-alarm; the protection trips at 70 °C"}
      - {name: cavitation_alarm, quantity: cavitation_factor, below: 0.95, hysteresis: 0.02}
  rcp:
    $after:
      "acc_ft_{i}_g":
      - {name: "acc_brake_{i}_g", count: 4, kind: vibration, unit: g, range: [-50, 50], sensitivity_mv_per_unit: 100, noise: 0.08,
         harmonics: [{shaft: free_turbine, order: 1, amplitude: 0.4, reference_rpm: 6500, phase_deg: 200},
                     {shaft: free_turbine, order: 2, amplitude: 0.15, reference_rpm: 6500}],
         description: IEPE accelerometers on the brake bearings}
  commands:
    $after:
      "load_power_setpoint_kw":
      - {name: brake_inlet_valve_cmd, unit: "1", range: [0, 1], encoding: {resolution: 0.0001}, description: inlet valve (loading mode valves)}
      - {name: brake_outlet_valve_cmd, unit: "1", range: [0, 1], encoding: {resolution: 0.0001}, description: outlet valve (loading mode valves)}
protection:
  trips:
    $after:
      "hot_start":
      # Brake outlet water over its ~70 °C limit (either thermocouple, 2 s persistence).
      # Low brake inlet pressure (the cavitation onset), armed only while the free turbine
      # runs: a bench at standstill, brake not yet filled, must not trip.
      - {name: brake_water_hot, channels: [t_brake_water_out_1_c, t_brake_water_out_2_c],
         above: 70.0, delay_s: 2.0, description: brake outlet water over-temperature}
      - {name: brake_inlet_pressure_low, channels: [p_brake_inlet_1_kpa, p_brake_inlet_2_kpa],
         below: 150.0, delay_s: 1.0, armed_when: {channel: n_fr_fast_rpm, above: 1000.0},
         description: low brake inlet water pressure}
    $append:
      - {name: vibration_brake, channels: [acc_brake_1_rms_g, acc_brake_2_rms_g, acc_brake_3_rms_g,
                                           acc_brake_4_rms_g],
         vote: 2, above: 2.5, delay_s: 1.0, description: brake bearing vibration}
