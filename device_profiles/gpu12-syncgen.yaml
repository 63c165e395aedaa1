# The same ~12 MW engine on a 2-pole synchronous generator loaded by star-connected
# resistors (paper §2.1.3, eq. 5-6) behind a reducer to 3,000 rpm at 6,500 rpm.
extends: bases/gpu12-base   # the engine, its channels, the runtime commands and trips
bench:
  id: gpu12-sg
  name: GPU 12 MW engine on a synchronous generator
  description: Two-shaft gas turbine loaded by a synchronous generator and a switched resistor star.
loading_device:
  kind: synchronous_generator
  reducer: {ratio: 2.1666667, efficiency: 0.98}
  pole_pairs: 1
  generator_inertia_kg_m2: 250.0
  emf_v_per_rpm: 2.2                 # 6.6 kV phase EMF at 3,000 rpm and rated flux
  stator_resistance_ohm: 0.005
  synchronous_inductance_h: 0.0005
  section_resistance_ohm: 30.0
  sections_total: 12
  sections_at_start: 12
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

# --- The generator's measurements (hilgw.plant.loads.synchronous_generator), added to the
# engine's channels of the base: speed and frequency, excitation, phase quantities, power.
acquisition:
  scp:
    $append:
      - {name: n_generator_rpm, quantity: generator_speed_rpm, unit: rpm, range: [0, 4000], rate_hz: 20,
         noise: 0.2, description: "generator speed behind the reducer (3,000 rpm at 6,500)"}
      - {name: f_generator_hz, quantity: frequency_hz, unit: Hz, range: [0, 70], rate_hz: 20, noise: 0.01,
         description: stator frequency}
      - {name: u_excitation_v, quantity: excitation_voltage_v, unit: V, range: [-50, 300], rate_hz: 50,
         sensor: {kind: voltage}, noise: 0.1, description: field winding voltage (thyristor exciter)}
      - {name: flux_rel, quantity: flux_rel, unit: "1", range: [0, 1.5], rate_hz: 50, noise: 0.001,
         description: field flux relative to rated (from the field current)}
      - {name: u_phase_v, quantity: phase_voltage_v, unit: V, range: [0, 10000], rate_hz: 50,
         sensor: {kind: voltage}, noise: 2.0, description: phase voltage across a resistor section}
      - {name: i_phase_a, quantity: phase_current_a, unit: A, range: [0, 2000], rate_hz: 50, noise: 0.5,
         description: phase current (current transformer)}
      - {name: p_electrical_kw, quantity: electrical_power_kw, unit: kW, range: [-1000, 17000], rate_hz: 10,
         encoding: {bits: 16, signed: true}, description: electrical power into the resistor star}
      - {name: sections_connected, quantity: sections_connected, unit: "", range: [0, 255], rate_hz: 2,
         encoding: {bits: 8}, description: resistor sections switched in}
