# The same ~12 MW engine on a DC generator with a load resistor behind a speed reducer
# (paper §2.1.1, eq. 1-4): about 15 MW at 1,000 generator rpm, excitation through a
# thyristor exciter. The loading-system controller acts on the excitation.
extends: bases/gpu12-base   # the engine, its channels, the runtime commands and trips
bench:
  id: gpu12-dc
  name: GPU 12 MW engine on a DC generator
  description: Two-shaft gas turbine loaded by a DC generator and load resistor through a 6.5:1 reducer.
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

# --- The generator's measurements (hilgw.plant.loads.dc_generator), added to the engine's
# channels of the base: speed behind the reducer, excitation, armature, electrical power.
acquisition:
  scp:
    $append:
      - {name: n_generator_rpm, quantity: generator_speed_rpm, unit: rpm, range: [0, 1500], rate_hz: 20,
         noise: 0.2, description: generator speed behind the 6.5:1 reducer}
      - {name: u_excitation_v, quantity: excitation_voltage_v, unit: V, range: [-50, 300], rate_hz: 50,
         sensor: {kind: voltage}, noise: 0.1, description: field winding voltage (thyristor exciter)}
      - {name: flux_rel, quantity: flux_rel, unit: "1", range: [0, 1.5], rate_hz: 50, noise: 0.001,
         description: field flux relative to rated (from the field current)}
      - {name: u_armature_v, quantity: armature_voltage_v, unit: V, range: [0, 4000], rate_hz: 50,
         sensor: {kind: voltage}, noise: 1.0, description: armature terminal voltage}
      - {name: i_armature_a, quantity: armature_current_a, unit: A, range: [0, 8000], rate_hz: 50,
         noise: 2.0, description: armature current (shunt)}
      - {name: p_electrical_kw, quantity: electrical_power_kw, unit: kW, range: [-1000, 17000], rate_hz: 10,
         encoding: {bits: 16, signed: true}, description: electrical power into the load resistor}
      - {name: r_load_ohm, quantity: load_resistance_ohm, unit: ohm, range: [0, 10], rate_hz: 2,
         description: load resistor setting}
