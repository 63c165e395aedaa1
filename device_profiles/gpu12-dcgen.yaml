# The same ~12 MW engine on a DC generator with a load resistor behind a speed reducer
# (paper §2.1.1, eq. 1-4): about 15 MW at 1,000 generator rpm, excitation through a
# thyristor exciter. The loading-system controller acts on the excitation.
schema_version: 1
bench:
  id: gpu12-dc
  name: GPU 12 MW engine on a DC generator
  description: Two-shaft gas turbine loaded by a DC generator and load resistor through a 6.5:1 reducer.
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
  kind: dc_generator
  reducer: {ratio: 6.5, efficiency: 0.98}
  generator_inertia_kg_m2: 800.0     # referred to the free turbine: 800/6.5^2 = 18.9 kg*m^2
  emf_v_per_rpm: 3.0                 # 3,000 V at 1,000 rpm and rated flux
  armature_resistance_ohm: 0.02
  load_resistance_ohm: 0.6
  friction_nm: 60.0
  excitation:
    exciter_gain: 22.0
    exciter_time_constant_s: 0.02
    rated_field_voltage_v: 220.0
    field_time_constant_s: 0.8
    eddy_time_constant_s: 0.2
    control_max_v: 10.0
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
  torque_loop:             # excitation control volts per relative torque error
    kp: 2.0
    ti_s: 1.0
    torque_floor_knm: 1.0
simulation:
  solver_step_s: 0.005
  save_step_s: 0.1
