# The default bench: a ~12 MW two-shaft gas-pumping-unit engine on a hydraulic brake.
#
# Parameter values are plausible for an engine of this class (free turbine 6,500 rpm
# nominal, gas generator ~10,650 rpm), chosen so the steady states reproduce the paper's
# Table 1 and the test modes of Table 2 sit inside their torque bands:
#   Table 1: 3,790 kW at 4,500 rpm; 12,000 kW (11,760-12,240) at 6,500 rpm;
#            13,332 kW (13,068-13,596) at 6,730 rpm.
# f3 follows N_E = 12,000 kW * (n_T/10,650)^10.5 above idle, so the gas-generator speed
# modes of Table 2 ("Mode 10,000 / 10,250 / 10,500") give 6.2 / 8.0 / 10.3 MW.
schema_version: 1
bench:
  id: gpu12-hb
  name: GPU 12 MW engine on a hydraulic brake
  description: >-
    Two-shaft gas turbine of a gas pumping unit (12 MW nominal at 6,500 rpm) loaded by a
    16 MW water brake with a regulated hydroaccumulator (paper Fig. 6, Tables 1-2).
ambient:
  temperature_c: 15.0
  pressure_kpa: 101.325
engine:
  model: bench            # eq. 7; "field" selects eq. 8
  gas_generator:
    t_di_s: 0.2           # gas regulator (fuel metering valve actuator)
    t_gf_s: 0.1           # fuel line
    t_nt_s: 1.5           # gas-generator rotor
    a_di_max_deg: 60.0
    f1_fuel_flow:         # A_DI [deg] -> G_FS [kg/s]
      x: [0, 5, 10, 15, 20, 25, 30, 35, 40, 45, 50, 55, 60]
      y: [0, 0.03, 0.07, 0.12, 0.18, 0.25, 0.33, 0.42, 0.51, 0.60, 0.69, 0.78, 0.86]
    f2_gas_generator_speed:   # corrected G_F [kg/s] -> corrected n_TS [rpm]
      x: [0, 0.05, 0.10, 0.15, 0.25, 0.35, 0.45, 0.55, 0.65, 0.75, 0.85, 0.95]
      y: [0, 4000, 6200, 7300, 8600, 9500, 9950, 10270, 10530, 10760, 10950, 11100]
    f3_available_power:       # corrected n_T [rpm] -> corrected N_E [kW]
      x: [0, 5000, 6000, 7000, 8000, 8500, 9000, 9500, 9750, 10000, 10250, 10500, 10650, 10750, 10900, 11100]
      y: [0, 0, 60, 250, 596, 1126, 2055, 3616, 4758, 6200, 8022, 10343, 12000, 13237, 15310, 18535]
  free_turbine:
    inertia_kg_m2: 38.0   # free turbine rotor; the brake rotor adds its own
    k_n: 0.05             # K_N [rpm^2/W]: imbalance-rate term of eq. 7
    t_n_s: 0.5
    n_floor_rpm: 300.0
    power_knee_rpm: 7500.0  # above it the free turbine's power falls off ...
    runaway_rpm: 13000.0    # ... to nothing at its runaway speed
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
    crossover_rad_s: 1.0
    ti_s: 1.5
    n_t_rate_rpm_s: 40.0
    n_t_max_rpm: 10900.0
  dynamometer:
    speed_kp_nm_per_rpm: 6.0
    speed_ti_s: 8.0
    speed_rate_rpm_s: 25.0
    torque_rate_knm_s: 2.0
    max_torque_knm: 28.0
  torque_loop:
    kp: 0.6
    ti_s: 4.0
    torque_floor_knm: 1.0
simulation:
  solver_step_s: 0.01
  save_step_s: 0.1
