# The same ~12 MW engine on the paper's pump scheme (§2.2.1, Fig. 5): a speed reducer
# drives water pumps connected in parallel, a control valve with an electric actuator is
# the control device, and the water is recycled through a cooling tower, so the heat the
# water takes up on the line's resistance leaves it only over minutes.
#
# Sizing (hilgw.plant.loads.water_pump, hand-checked in tests/test_pump_scheme.py):
#   reducer 4.4:1 (6,500 rpm of the free turbine = 1,477 rpm of the pumps);
#   4 double-suction pumps of H0 = 320 m, H = 320 - 50*Q^2 (270 m at the best point,
#   Q_bep = 1 m^3/s, eta_max 0.85: 3.1 MW each at the best point), NPSH_r 7 m there
#   (suction specific speed 1480*sqrt(0.5)/7^0.75 = 244, a good double-suction design);
#   the header discharges 10 m up over the tower through a 250 m line of 1.2 m bore, an
#   equal-percentage valve (C_open 0.38 m^3/s/sqrt(m), R = 30) beside a minimum-flow
#   bypass (0.045: ~0.2 Q_bep per pump at shut-off).
#   At 6,500 rpm the four pumps absorb 8.3 MW with the valve shut (the bypass), 12 MW at
#   about 80 % opening (3.64 m^3/s) and 17.6 MW fully open: the engine's nominal 12 MW,
#   its 13.3 MW maximum mode and transients up to ~16 MW are inside. Fewer pumps in
#   service (the setting pumps_in_service_cmd) lower both ends in proportion.
#   Recycled water: a 120 m^3 basin (C = 5.0e8 J/K) under a tower rejecting 16 MW at
#   20 K over its 20 °C coolant (G = 800 kW/K): C/G = 627 s, the basin at 35 °C in a
#   steady 12 MW (20 + 12e6/8e5).
extends: bases/gpu12-base   # the engine, its channels, the runtime commands and trips
bench:
  id: gpu12-pump
  name: GPU 12 MW engine on water pumps
  description: >-
    Two-shaft gas turbine loaded by four water pumps in parallel behind a 4.4:1 reducer,
    throttled by a control valve, on a recycled water supply with a cooling tower
    (paper Fig. 5).
loading_device:
  kind: water_pump
  pump_count: 4
  pumps_in_service: 4
  reducer: {ratio: 4.4, efficiency: 0.98}
  reducer_inertia_kg_m2: 6.0        # referred to the free turbine
  max_pump_speed_rpm: 1650.0        # 111 % of the pumps' rated speed (7,260 rpm of the turbine)
  changeover_time_s: 20.0           # a pump switched in or out: its discharge valve's stroke
  friction_nm: 60.0
  cavitation_collapse_m: 3.0        # the head is gone 3 m below a zero margin
  pump:
    rated_speed_rpm: 1480.0
    shutoff_head_m: 320.0
    head_coefficient_s2_per_m5: 50.0
    bep_flow_m3_s: 1.0
    best_efficiency: 0.85
    npsh_required_bep_m: 7.0
    npsh_required_shutoff_share: 0.4
    rotor_inertia_kg_m2: 40.0       # 4 * 40 / 4.4^2 = 8.3 kg*m^2 at the free turbine
  valve:
    flow_coefficient_open: 0.38
    rangeability: 30.0
    time_constant_s: 0.5
    rate_per_s: 0.1                 # a 10 s full stroke of the electric actuator
  line:
    static_head_m: 10.0
    pipe_resistance_s2_per_m5: 1.0
    bypass_flow_coefficient: 0.045
    length_m: 250.0
    area_m2: 1.13
  water:
    basin: {heat_capacity_j_per_k: 5.013e8, conductance_w_per_k: 8.0e5, coolant_c: 20.0}
    basin_level_m: 4.0              # full level above the impeller eyes (flooded suction)
    basin_depth_m: 8.0
    suction_resistance_s2_per_m5: 0.8
    atmosphere_kpa: 101.325
controllers:
  dynamometer:
    speed_kp_nm_per_rpm: 15.0
    speed_ti_s: 8.0
    speed_rate_rpm_s: 25.0
    torque_rate_knm_s: 2.0
    max_torque_knm: 28.0
    load_law_exponent: 2.0
  torque_loop:              # control valve: the pumps' static inverse plus this trim
    kp: 0.3
    ti_s: 5.0
    torque_floor_knm: 1.0
simulation:
  solver_step_s: 0.01       # the water column's fastest lag is 0.025 s (1 pump, valve open, overspeed)

# --- The pump bench's instrumentation (hilgw.plant.loads.water_pump), added to the
# engine's channels of the base, through the same measuring chain as the brake's.
acquisition:
  scp:
    $append:
      # temperatures: type K thermocouples (the basin's a resistance thermometer's range)
      - {name: "t_pump_supply_{i}_c", count: 2, quantity: supply_water_c, unit: degC, range: [0, 120], rate_hz: 5,
         sensor: {kind: thermocouple}, time_constant_s: 3.0, noise: 0.1, description: water at the pump suction header}
      - {name: "t_pump_return_{i}_c", count: 2, quantity: return_water_c, unit: degC, range: [0, 120], rate_hz: 5,
         sensor: {kind: thermocouple}, time_constant_s: 3.0, noise: 0.1, description: "return water behind the valve, to the tower (limit 50 °C)"}
      - {name: t_basin_c, quantity: basin_water_c, unit: degC, range: [0, 120], rate_hz: 2,
         sensor: {kind: thermocouple}, time_constant_s: 10.0, noise: 0.05, description: cooling-tower basin water}
      - {name: t_tower_outlet_c, quantity: tower_outlet_water_c, unit: degC, range: [0, 120], rate_hz: 2,
         sensor: {kind: thermocouple}, time_constant_s: 5.0, noise: 0.1, description: water falling from the tower fill into the basin}
      # pressures: 4-20 mA transmitters on the suction and discharge headers of the set
      - {name: "p_pump_suction_{i}_kpa", count: 2, quantity: suction_pressure_kpa, unit: kPa, range: [-100, 200], rate_hz: 50,
         sensor: {kind: current_loop}, time_constant_s: 0.02, noise: 0.2, encoding: {bits: 16, signed: true},
         description: suction header pressure (gauge)}
      - {name: "p_pump_discharge_{i}_kpa", count: 2, quantity: discharge_pressure_kpa, unit: kPa, range: [0, 4000], rate_hz: 50,
         sensor: {kind: current_loop}, time_constant_s: 0.02, noise: 1.0, description: discharge header pressure (gauge)}
      # flow: electromagnetic flowmeter in the discharge line
      - {name: q_pump_water_m3_s, quantity: pump_flow_m3_s, unit: m3/s, range: [0, 8], rate_hz: 10,
         sensor: {kind: current_loop}, time_constant_s: 0.5, noise: 0.005, description: header flow (magnetic flowmeter)}
      # speed: a pickup on the reducer's output shaft
      - {name: n_pump_rpm, quantity: pump_speed_rpm, unit: rpm, range: [0, 2000], rate_hz: 10,
         sensor: {kind: speed_pickup, teeth: 120}, description: pump speed behind the 4.4:1 reducer}
      - {name: "n_pump_pickup_{i}_rpm", count: 2, quantity: pump_speed_rpm, unit: rpm, range: [0, 2000], rate_hz: 20,
         sensor: {kind: speed_pickup, teeth: 120}, description: "pump overspeed pickups (5 rpm per pulse at 20 Hz)"}
      # the control valve: its position transmitter and its command echoed
      - {name: pump_valve_pos, quantity: pump_valve_pos, unit: "1", range: [0, 1], rate_hz: 50,
         sensor: {kind: current_loop}, time_constant_s: 0.02, noise: 0.001, description: control valve position feedback}
      - {name: pump_valve_cmd_echo, quantity: pump_valve_cmd, unit: "1", range: [0, 1], rate_hz: 50,
         description: control valve position command (as the actuator receives it)}
      # computed: the cavitation margin, the heads and powers, the set's state
      - {name: npsh_available_m, quantity: npsh_available_m, unit: m, range: [-20, 30], rate_hz: 10,
         encoding: {bits: 16, signed: true}, description: "NPSH available (suction head + atmosphere - vapour pressure)"}
      - {name: cavitation_margin_m, quantity: cavitation_margin_m, unit: m, range: [-20, 30], rate_hz: 10,
         encoding: {bits: 16, signed: true}, description: NPSH available - NPSH required}
      - {name: pump_head_m, quantity: pump_head_m, unit: m, range: [0, 400], rate_hz: 10,
         description: head of the set (discharge - suction)}
      - {name: hydraulic_power_kw, quantity: hydraulic_power_kw, unit: kW, range: [0, 20000], rate_hz: 10,
         description: rho*g*Q*H of the set}
      - {name: pump_shaft_power_kw, quantity: pump_shaft_power_kw, unit: kW, range: [0, 20000], rate_hz: 10,
         description: the pumps' shaft power (the heat into the water)}
      - {name: pumps_in_service, quantity: pumps_in_service, unit: "", range: [0, 8], rate_hz: 2,
         encoding: {bits: 8}, description: pumps in service (the setting)}
      - {name: pumps_engaged, quantity: pumps_engaged, unit: "", range: [0, 8], rate_hz: 2,
         encoding: {bits: 16}, description: "pumps delivering (a pump changing over counts in part: 20 s a pump)"}
  discrete:
    $append:
      - {name: pump_valve_open_ls, quantity: pump_valve_pos, above: 0.98, hysteresis: 0.01}
      - {name: pump_valve_closed_ls, quantity: pump_valve_pos, below: 0.02, hysteresis: 0.01}
      - {name: "pump_delivering_{i}", count: 4, quantity: pumps_engaged, above: 0.5,
         description: "pump delivering (the set's count: each contact reads 1 while one pump or more is)"}
      - {name: cavitation_margin_low, quantity: cavitation_margin_m, below: 2.0, hysteresis: 0.2,
         description: "cavitation margin alarm (2 m)"}
  commands:
    $append:
      - {name: pump_valve_cmd, unit: "1", range: [0, 1], encoding: {resolution: 0.0001},
         description: control valve position (loading mode valves)}
      - {name: pumps_in_service_cmd, kind: enum, range: [0, 4], default: 4, encoding: {bits: 8, resolution: 1},
         choices: {0: none, 1: one, 2: two, 3: three, 4: four},
         description: "pumps in service (every loading mode; the valve stays the control device)"}
protection:
  trips:
    $append:
      # Return water over 50 °C (either thermocouple, 5 s): the usual limit of a cooling
      # tower's PVC fill (50-55 °C); water that hot also takes 0.9 m more off the suction's
      # NPSH than 25 °C water (vapour pressure 12.3 kPa against 3.2 kPa). A steady 16 MW
      # holds the basin at 40 °C: only a failing tower reaches it.
      - {name: pump_return_water_hot, channels: [t_pump_return_1_c, t_pump_return_2_c], above: 50.0,
         delay_s: 5.0, description: return water over-temperature}
      # Cavitation margin below 1 m (NPSH_a - NPSH_r), 1 s: the least margin ANSI/HI 9.6.1
      # asks of a pump in continuous service; the head starts to break down at 0. Normal
      # modes keep 6 m or more; a low basin or hot water take it away. Armed while the
      # pumps turn (at standstill the computed margin means nothing).
      - {name: pump_cavitation, channels: [cavitation_margin_m], below: 1.0, delay_s: 1.0,
         armed_when: {channel: n_fr_fast_rpm, above: 1000.0}, description: pump cavitation margin low}
      # Low suction pressure, -30 kPa gauge (2oo2 of the transmitters, 2 s): the full basin
      # gives +33 kPa at the suction header at nominal flow (4 m less the line's 0.7 m);
      # -30 kPa is 3 m of suction lift, where the nominal flow's NPSH_r (6.3 m) leaves
      # less than 0.5 m of margin even in a cool basin. The backup of the computed margin
      # (which reads the temperature too): a drained basin or a blocked strainer.
      - {name: pump_suction_pressure_low, channels: [p_pump_suction_1_kpa, p_pump_suction_2_kpa], vote: 2,
         below: -30.0, delay_s: 2.0, armed_when: {channel: n_fr_fast_rpm, above: 1000.0},
         description: low pump suction pressure}
      # Pump overspeed behind the reducer, 1650 rpm (111 % of rated; 7,260 rpm of the free
      # turbine, just above its own 7,250 rpm trip): the pumps' own pickups as a backup
      # that does not depend on the turbine's speed measurement.
      - {name: pump_overspeed, channels: [n_pump_pickup_1_rpm, n_pump_pickup_2_rpm], vote: 1,
         above: 1650.0, description: pump overspeed (pickups behind the reducer)}
