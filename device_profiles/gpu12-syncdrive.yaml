# The same ~12 MW engine on the regenerative scheme of paper §2.1.4 (Fig. 4): a 2-pole
# synchronous machine behind a reducer to 3,000 rpm at 6,500 rpm, its stator on a
# frequency converter ("an electric power drive of comparable power") that returns the
# power to the plant's 10 kV supply network (hilgw.plant.loads.synchronous_drive).
#
# Sizing: machine and converter 16 MW (1.33 x the engine's 12 MW nominal, the maximum
# mode's 13.3 MW with margin), stator 6,000 V line at 50 Hz (k_E = 1.1547 V/rpm per
# phase), rated stator current 1,540 A (16 MW / (3 * 3,464 V)); the drive's torque limit
# 60 kN*m on the machine shaft (1.18 x rated torque at 3,000 rpm, a short-time overload)
# and its power limit 16 MW; converter efficiency 97.5 %, reducer 98 %. At 10 kV the
# network carries ~924 A at 16 MW. At nominal (12 MW, 6,500 rpm) the network gets back
# ~11.3 MW: the regenerated share is ~94 %.
extends: bases/gpu12-base   # the engine, its channels, the runtime commands and trips
bench:
  id: gpu12-sd
  name: GPU 12 MW engine on a synchronous machine and electric power drive
  description: >-
    Two-shaft gas turbine loaded by a synchronous machine whose frequency converter
    returns the power to a 10 kV network (paper Fig. 4, regenerative).
loading_device:
  kind: synchronous_drive
  reducer: {ratio: 2.1666667, efficiency: 0.98}
  pole_pairs: 1
  rated_speed_rpm: 3000.0
  generator_inertia_kg_m2: 250.0
  emf_v_per_rpm: 1.1547             # 3,464 V phase, 6,000 V line at 3,000 rpm
  stator_resistance_ohm: 0.008      # ~30 kW copper loss at nominal (0.25 %)
  synchronous_inductance_h: 0.004   # X_S = 1.26 ohm at 50 Hz (0.56 p.u.)
  core_loss_kw: 120.0               # iron + brushless excitation at 3,000 rpm
  max_torque_knm: 60.0
  max_power_kw: 16000.0
  torque_time_constant_s: 0.03      # the drive's current loop
  converter_efficiency: 0.975
  network_voltage_v: 10000.0
  network_reactive_kvar: 250.0
  friction_nm: 60.0
controllers:
  dynamometer:               # the actuator is the torque itself (30 ms), so the speed loop may be stiff
    speed_kp_nm_per_rpm: 15.0
    speed_ti_s: 8.0
    speed_rate_rpm_s: 25.0
    torque_rate_knm_s: 2.0
    max_torque_knm: 24.0     # 50 kN*m on the machine shaft: below the 1,700 A overcurrent trip
  torque_loop:               # trim on the drive's static inverse, kN*m per relative torque error
    kp: 2.0
    ti_s: 2.0
    torque_floor_knm: 1.0
simulation:
  solver_step_s: 0.005       # resolves the drive's 30 ms torque lag (6 steps)

acquisition:
  scp:
    $append:
      - {name: n_generator_rpm, quantity: generator_speed_rpm, unit: rpm, range: [0, 4000], rate_hz: 20,
         noise: 0.2, description: "machine speed behind the reducer (3,000 rpm at 6,500)"}
      - {name: f_stator_hz, quantity: frequency_hz, unit: Hz, range: [0, 70], rate_hz: 20, noise: 0.01,
         description: "stator frequency (the drive's output frequency, n_G*p/60)"}
      - {name: u_stator_v, quantity: stator_voltage_v, unit: V, range: [0, 8000], rate_hz: 50,
         sensor: {kind: voltage}, noise: 2.0, description: stator line voltage (VT)}
      - {name: i_stator_a, quantity: stator_current_a, unit: A, range: [0, 2500], rate_hz: 100, noise: 0.5,
         description: stator phase current (CT; balanced phases)}
      - {name: pf_stator, quantity: stator_power_factor, unit: "1", range: [-1, 1], rate_hz: 10,
         encoding: {bits: 16, signed: true}, description: power factor at the machine terminals}
      - {name: torque_airgap_knm, quantity: airgap_torque_knm, unit: kN*m, range: [-5, 70], rate_hz: 100,
         noise: 0.01, encoding: {bits: 16, signed: true},
         description: "air-gap torque (the drive's estimate, machine shaft)"}
      - {name: torque_ref_fb_knm, quantity: torque_reference_knm, unit: kN*m, range: [-5, 70], rate_hz: 100,
         encoding: {bits: 16, signed: true},
         description: "the drive's torque reference after its torque and power limits (feedback)"}
      - {name: p_stator_kw, quantity: electrical_power_kw, unit: kW, range: [-2000, 18000], rate_hz: 10,
         encoding: {bits: 16, signed: true}, description: stator active power into the converter}
      - {name: p_network_kw, quantity: network_power_kw, unit: kW, range: [-2000, 18000], rate_hz: 10,
         encoding: {bits: 16, signed: true}, description: active power returned to the 10 kV network}
      - {name: i_network_a, quantity: network_current_a, unit: A, range: [0, 1200], rate_hz: 10, noise: 0.2,
         description: network line current at 10 kV}
      - {name: pf_network, quantity: network_power_factor, unit: "1", range: [-1, 1], rate_hz: 10,
         encoding: {bits: 16, signed: true}, description: network-side power factor}
      - {name: p_converter_loss_kw, quantity: converter_loss_kw, unit: kW, range: [0, 1000], rate_hz: 2,
         description: converter losses (from its input and output power)}
      - {name: regenerated_share, quantity: regenerated_share, unit: "1", range: [-1, 1.2], rate_hz: 2,
         encoding: {bits: 16, signed: true}, description: network power / free-turbine shaft power}
      # temperatures: Pt100 RTDs with 4-20 mA head transmitters (NE43 faults detectable)
      - {name: "t_stator_winding_{i}_c", count: 3, quantity: winding_c, unit: degC, range: [0, 200], rate_hz: 2,
         spread: [0, 1.5, -1], sensor: {kind: current_loop}, time_constant_s: 5.0, noise: 0.1,
         description: "stator slot RTDs, one per phase"}
      - {name: t_converter_c, quantity: converter_c, unit: degC, range: [0, 120], rate_hz: 2,
         sensor: {kind: current_loop}, time_constant_s: 5.0, noise: 0.1, description: converter heat-sink temperature}
      - {name: t_reducer_oil_c, quantity: reducer_oil_c, unit: degC, range: [0, 150], rate_hz: 2,
         sensor: {kind: current_loop}, time_constant_s: 10.0, noise: 0.1, description: reducer oil sump}
      - {name: t_reducer_bearing_c, quantity: reducer_bearing_c, unit: degC, range: [0, 150], rate_hz: 2,
         sensor: {kind: current_loop}, time_constant_s: 10.0, noise: 0.1, description: reducer bearing metal}
  discrete:
    $append:
      - {name: drive_ready, quantity: drive_enabled, above: 0.5,
         description: "drive enabled and its network breaker closed"}
      - {name: winding_temp_high, quantity: winding_c, above: 120, hysteresis: 2,
         description: "pre-alarm; the protection trips at 130 °C"}
      - {name: converter_temp_high, quantity: converter_c, above: 70, hysteresis: 2,
         description: converter heat sinks hot (alarm)}
  commands:
    $append:
      - {name: drive_torque_ref_knm, unit: kN*m, range: [0, 65], encoding: {resolution: 0.001},
         description: "the drive's torque reference on the machine shaft (loading mode valves)"}
      - {name: drive_enable, kind: discrete, range: [0, 1], default: 1,
         description: "drive enable and network breaker (every loading mode; 0 blocks the drive, no load)"}

# --- The machine's and drive's trips, beside the engine's of the base. -----------------
protection:
  trips:
    $append:
      # Stator overcurrent: 110 % of the 1,540 A rated current for 1 s (the drive's
      # overload relay; its 60 kN*m torque limit allows 1,814 A for a short time, the
      # internal dynamometer stops at 24 kN*m on the free turbine, 1,510 A).
      - {name: drive_overcurrent, channels: [i_stator_a], above: 1700.0, delay_s: 1.0,
         description: stator overcurrent (110 % of rated for 1 s)}
      # Machine overspeed: 112 % of 3,000 rpm (7,280 rpm on the free turbine), above the
      # free turbine's 7,250 rpm trip and below its 7,500 rpm never-exceed speed: the
      # machine's own backup when a load rejection overspeeds the shaft.
      - {name: generator_overspeed, channels: [n_generator_rpm], above: 3360.0,
         description: machine overspeed (112 % of rated)}
      # Stator winding over-temperature: 130 °C, 2 of 3 slot RTDs for 2 s (class F
      # insulation, 155 °C, used to class B's 130 °C as large machines are; rated load
      # runs at ~97 °C with 40 °C cooling air).
      - {name: winding_overtemp, channels: [t_stator_winding_1_c, t_stator_winding_2_c, t_stator_winding_3_c],
         vote: 2, above: 130.0, delay_s: 2.0, description: stator winding over-temperature}
