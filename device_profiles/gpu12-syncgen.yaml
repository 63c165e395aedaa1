# The same ~12 MW engine on a 2-pole synchronous generator loaded by star-connected
# resistors (paper §2.1.3, eq. 5-6) behind a reducer to 3,000 rpm at 6,500 rpm.
#
# Sizing: a 16 MVA generator (rated stator current 1,500 A), 12 parallel sections of
# 30 ohm per phase (2.5 ohm at all 12: 11.7 MW into the star at nominal, 3,122 V phase
# at 47 % flux); a 16 MW forced-air grid resistor bank (~300 degC at nominal, 375 K rise
# at 16 MW). Every watt ends as heat in the resistors: nothing returns to a network
# (compare gpu12-syncdrive, the regenerative scheme of §2.1.4).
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
  breaker_closed_at_start: true
  friction_nm: 60.0
  stator_winding: {heat_capacity_j_per_k: 2.0e6, conductance_w_per_k: 560.0, coolant_c: 40.0}
  resistor_bank: {heat_capacity_j_per_k: 5.0e6, conductance_w_per_k: 42700.0, coolant_c: 25.0}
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

# --- The generator bench's instrumentation (hilgw.plant.loads.synchronous_generator),
# added to the engine's channels of the base: speed and frequency, the three phases
# (a balanced star: each phase its own VT and CT reading the same quantity), line
# voltage, active and reactive power and power factor at the terminals, the exciter and
# the field, breaker and resistor sections, stator winding, resistor bank and reducer
# temperatures.
acquisition:
  scp:
    $append:
      - {name: n_generator_rpm, quantity: generator_speed_rpm, unit: rpm, range: [0, 4000], rate_hz: 20,
         noise: 0.2, description: "generator speed behind the reducer (3,000 rpm at 6,500)"}
      - {name: f_generator_hz, quantity: frequency_hz, unit: Hz, range: [0, 70], rate_hz: 20, noise: 0.01,
         description: stator frequency}
      - {name: u_excitation_v, quantity: excitation_voltage_v, unit: V, range: [-50, 300], rate_hz: 50,
         sensor: {kind: voltage}, noise: 0.1, description: field winding voltage (thyristor exciter)}
      - {name: u_excitation_control_v, quantity: excitation_control_v, unit: V, range: [0, 10], rate_hz: 50,
         description: "the exciter's control voltage U_EC (feedback of the command)"}
      - {name: i_field_a, quantity: field_current_a, unit: A, range: [0, 600], rate_hz: 50, noise: 0.2,
         sensor: {kind: current_loop}, description: field current (DC shunt transducer)}
      - {name: flux_rel, quantity: flux_rel, unit: "1", range: [0, 1.5], rate_hz: 50, noise: 0.001,
         description: field flux relative to rated (from the field current)}
      - {name: "u_phase_l{i}_v", count: 3, quantity: phase_voltage_v, unit: V, range: [0, 10000], rate_hz: 50,
         sensor: {kind: voltage}, noise: 2.0, description: "phase voltage (VT per phase; balanced star)"}
      - {name: u_line_v, quantity: line_voltage_v, unit: V, range: [0, 15000], rate_hz: 50,
         sensor: {kind: voltage}, noise: 3.0, description: line voltage L1-L2}
      - {name: "i_phase_l{i}_a", count: 3, quantity: phase_current_a, unit: A, range: [0, 3000], rate_hz: 100,
         noise: 0.5, description: "phase current (CT per phase; balanced star)"}
      - {name: p_electrical_kw, quantity: electrical_power_kw, unit: kW, range: [-1000, 17000], rate_hz: 10,
         encoding: {bits: 16, signed: true}, description: active power into the resistor star}
      - {name: q_reactive_kvar, quantity: reactive_power_kvar, unit: kvar, range: [-2000, 2000], rate_hz: 10,
         encoding: {bits: 16, signed: true},
         description: "reactive power at the terminals (0: a resistive star takes none)"}
      - {name: pf_generator, quantity: power_factor, unit: "1", range: [-1, 1], rate_hz: 10,
         encoding: {bits: 16, signed: true}, description: power factor at the terminals}
      - {name: q_machine_kvar, quantity: machine_reactive_kvar, unit: kvar, range: [0, 3000], rate_hz: 10,
         description: "reactive power of the synchronous reactance, 3*I^2*X_S (computed, not a terminal reading)"}
      - {name: sections_connected, quantity: sections_connected, unit: "", range: [0, 255], rate_hz: 2,
         encoding: {bits: 8}, description: resistor sections switched in}
      # temperatures: slot RTDs (Pt100, 4-20 mA head transmitters), resistor thermocouples
      - {name: "t_stator_winding_{i}_c", count: 3, quantity: stator_winding_c, unit: degC, range: [0, 200],
         rate_hz: 2, spread: [0, 1.5, -1], sensor: {kind: current_loop}, time_constant_s: 5.0, noise: 0.1,
         description: "stator slot RTDs, one per phase"}
      - {name: "t_resistor_{i}_c", count: 2, quantity: resistor_c, unit: degC, range: [0, 600], rate_hz: 2,
         spread: [0, -4], sensor: {kind: thermocouple}, time_constant_s: 10.0, noise: 0.3,
         description: "resistor bank, hottest-spot thermocouples"}
      - {name: t_reducer_oil_c, quantity: reducer_oil_c, unit: degC, range: [0, 150], rate_hz: 2,
         sensor: {kind: current_loop}, time_constant_s: 10.0, noise: 0.1, description: reducer oil sump}
      - {name: t_reducer_bearing_c, quantity: reducer_bearing_c, unit: degC, range: [0, 150], rate_hz: 2,
         sensor: {kind: current_loop}, time_constant_s: 10.0, noise: 0.1, description: reducer bearing metal}
  discrete:
    $append:
      - {name: generator_breaker_closed, quantity: breaker_closed, above: 0.5,
         description: generator breaker closed (auxiliary contact)}
      - {name: winding_temp_high, quantity: stator_winding_c, above: 120, hysteresis: 2,
         description: "pre-alarm; the protection trips at 130 °C"}
      - {name: resistor_temp_high, quantity: resistor_c, above: 380, hysteresis: 5,
         description: "pre-alarm; the protection trips at 420 °C"}
  commands:
    $append:
      - {name: excitation_control_cmd_v, unit: V, range: [0, 10], encoding: {resolution: 0.0002},
         description: "exciter control voltage U_EC (loading mode valves)"}
      - {name: breaker_close_cmd, kind: discrete, range: [0, 1], default: 1,
         description: "generator breaker: 1 closed, 0 open (every loading mode)"}
      - {name: resistor_sections_cmd, range: [0, 12], default: 12, encoding: {bits: 8, resolution: 1},
         description: "resistor sections switched in (every loading mode)"}

# --- The generator's trips, beside the engine's of the base. --------------------------
protection:
  trips:
    $append:
      # Stator overcurrent: 110 % of the 1,500 A rated current for 0.3 s, 2 of the 3 CTs
      # (a definite-time overcurrent stage; IEC 60034-1's 1.5 x I_N for 30 s is the
      # machine's thermal capability, a bench relay sits well inside it). The maximum mode
      # draws ~1,330 A. On a resistor star an over-excitation is self-limiting: the current
      # E/R_L stalls the engine and falls with the speed (full excitation at nominal peaks
      # near 1,700 A for ~0.6 s), so the stage must be short to see it.
      - {name: stator_overcurrent, channels: [i_phase_l1_a, i_phase_l2_a, i_phase_l3_a], vote: 2,
         above: 1650.0, delay_s: 0.3, description: stator overcurrent (110 % of rated for 0.3 s)}
      # Generator overspeed: 112 % of 3,000 rpm (7,280 rpm on the free turbine), above the
      # free turbine's 7,250 rpm trip and below its 7,500 rpm never-exceed speed.
      - {name: generator_overspeed, channels: [n_generator_rpm], above: 3360.0,
         description: generator overspeed (112 % of rated)}
      # Stator winding over-temperature: 130 °C, 2 of 3 slot RTDs for 2 s (class F
      # insulation used to class B's 130 °C; nominal runs at ~82 °C, rated current ~100 °C).
      - {name: winding_overtemp, channels: [t_stator_winding_1_c, t_stator_winding_2_c, t_stator_winding_3_c],
         vote: 2, above: 130.0, delay_s: 2.0, description: stator winding over-temperature}
      # Resistor over-temperature: 420 °C on either thermocouple for 2 s (the bank's 375 K
      # element rise at 16 MW over 25 °C air is 400 °C; nominal runs at ~300 °C).
      - {name: resistor_overtemp, channels: [t_resistor_1_c, t_resistor_2_c], above: 420.0, delay_s: 2.0,
         description: load resistor over-temperature}
