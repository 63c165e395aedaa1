# The engine every GPU-12 bench shares: a ~12 MW two-shaft gas-pumping-unit engine, its
# measuring chain (the acquisition of everything that measures the engine, not a loading
# device), the commands the runtime reads and the engine's protection trips.
#
# A base, not a bench (abstract: true): it has no bench identity and no loading device, so
# it is not loadable by itself. The benches extend it (extends: bases/gpu12-base) and add
# their device, its channels, commands and trips:
#   gpu12-hydrobrake (the default), gpu12-dcgen, gpu12-syncgen (a generator), gpu12-field
#   (eq. 8, no loading device) and the other bundled benches;
#   tests/fixtures/gpu12-hydrobrake-flat.yaml is the default bench written out in one file
#   (tests/test_profile_inheritance.py checks they are equal: an edit here belongs there too).
# Mappings merge key by key, lists replace; a child adds channels with
#   scp: {$after: {NAME: [...]}, $append: [...]}   and removes a key with  key: null.
#
# Parameter values are plausible for an engine of this class (free turbine 6,500 rpm
# nominal, gas generator ~10,650 rpm), chosen so the steady states reproduce the paper's
# Table 1 and the test modes of Table 2 sit inside their torque bands:
#   Table 1: 3,790 kW at 4,500 rpm; 12,000 kW (11,760-12,240) at 6,500 rpm;
#            13,332 kW (13,068-13,596) at 6,730 rpm.
# f3 follows N_E = 12,000 kW * (n_T/10,650)^10.5 above idle, so the gas-generator speed
# modes of Table 2 ("Mode 10,000 / 10,250 / 10,500") give 6.2 / 8.0 / 10.3 MW.
abstract: true
schema_version: 1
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
    inertia_kg_m2: 38.0   # free turbine rotor; a loading device adds its own
    k_n: 0.05             # K_N [rpm^2/W]: imbalance-rate term of eq. 7
    t_n_s: 0.5
    n_floor_rpm: 300.0
    power_knee_rpm: 7500.0  # above it the free turbine's power falls off ...
    runaway_rpm: 13000.0    # ... to nothing at its runaway speed
controllers:
  governor:
    crossover_rad_s: 1.0
    ti_s: 1.5
    n_t_rate_rpm_s: 40.0       # acceleration/deceleration schedule of the n_T reference
    n_t_max_rpm: 10900.0       # corrected n_T cap (compressor aerodynamics; a cold day's)
simulation:
  solver_step_s: 0.01
  save_step_s: 0.1
# --- The bench's lower level (paper §3, Fig. 7) -------------------------------------
# About 200 SCP signals (analog at 2-100 Hz, discrete contacts) and 24 RCP channels of a
# PXI-4472 class system, plus the command channels a controller writes. Channel names
# carry their unit; "count" expands an entry into numbered channels.
acquisition:
  seed: 20210501
  # Quantities at sensor locations that the engine model of the paper does not give
  # directly: plausible shapes for a 12 MW engine (value = base + f(source), lagged).
  quantities:
    t2_c: {source: n_t_corr_rpm, base: ambient_c, lag_s: 5.0, unit: degC, description: compressor discharge temperature,
           table: {x: [0, 5000, 8000, 9500, 10650, 11100], y: [0, 40, 160, 280, 400, 440]}}
    t45_c: {source: n_t_corr_rpm, base: ambient_c, lag_s: 3.0, unit: degC, description: free-turbine inlet temperature,
            table: {x: [0, 5000, 8000, 9500, 10650, 11100], y: [0, 150, 380, 520, 640, 690]}}
    # T4 is the engine's own output (egt_c: ambient + fuel ratio x (steady rise + start-up
    # loss), see hilgw.plant.gas_turbine), so a rich start reads hot; the table passes it on,
    # 0.5 s for the gas path's mixing (the thermocouples add their own 2 s).
    t4_c: {source: egt_c, lag_s: 0.5, unit: degC, description: exhaust gas temperature,
           table: {x: [-100, 2000], y: [-100, 2000]}}
    p2_kpa: {source: n_t_corr_rpm, lag_s: 0.5, unit: kPa, description: compressor discharge pressure (gauge),
             table: {x: [0, 5000, 8000, 9500, 10650, 11100], y: [0, 60, 450, 1000, 1750, 2000]}}
    p45_kpa: {source: n_t_corr_rpm, lag_s: 0.5, unit: kPa, description: free-turbine inlet pressure (gauge),
              table: {x: [0, 5000, 8000, 9500, 10650, 11100], y: [0, 15, 110, 250, 420, 480]}}
    dp_inlet_kpa: {source: n_t_corr_rpm, unit: kPa, description: inlet depression,
                   table: {x: [0, 5000, 10650, 11100], y: [0, 0.2, 2.2, 2.5]}}
    p_fuel_manifold_kpa: {source: g_f_kg_s, lag_s: 0.3, unit: kPa, description: fuel manifold pressure,
                          table: {x: [0, 0.1, 0.35, 0.7, 0.95], y: [0, 400, 900, 1600, 2100]}}
    p_fuel_supply_kpa: {source: g_f_kg_s, lag_s: 1.0, unit: kPa, description: regulated fuel supply pressure,
                        table: {x: [0, 1], y: [2800, 2600]}}
    p_oil_kpa: {source: n_t_rpm, lag_s: 1.0, unit: kPa, description: lube oil pressure (auxiliary pump at rest),
                table: {x: [0, 3000, 7000, 10650, 11100], y: [150, 200, 320, 400, 410]}}
    g_oil_kg_s: {source: n_t_rpm, lag_s: 2.0, unit: kg/s, description: lube oil flow,
                 table: {x: [0, 3000, 10650], y: [0.5, 1.5, 4.0]}}
    t_oil_drain_c: {source: n_e_kw, lag_s: 120.0, unit: degC, description: bearing oil drain temperature,
                    table: {x: [0, 4000, 12000, 16000], y: [40, 55, 70, 76]}}
    t_oil_supply_c: {source: n_e_kw, lag_s: 200.0, unit: degC, description: oil supply temperature,
                     table: {x: [0, 16000], y: [40, 52]}}
    t_bearing_metal_c: {source: n_fr_rpm, lag_s: 90.0, unit: degC, description: bearing metal temperature,
                        table: {x: [0, 3000, 6500, 7500], y: [40, 55, 85, 95]}}
    t_fuel_c: {source: g_f_kg_s, unit: degC, description: fuel temperature, table: {x: [0, 1], y: [15, 15]}}
    t_enclosure_c: {source: n_e_kw, base: ambient_c, lag_s: 600.0, unit: degC, description: enclosure air,
                    table: {x: [0, 16000], y: [5, 25]}}
  scp:
    # temperatures: type K thermocouples through SCXI conditioning, 16-bit ADC
    - {name: "t_inlet_air_{i}_c", count: 4, quantity: ambient_c, unit: degC, range: [-70, 70], rate_hz: 2,
       sensor: {kind: thermocouple, cjc_error_c: 0.2}, time_constant_s: 5.0, noise: 0.05, description: engine inlet air}
    - {name: "t_compressor_out_{i}_c", count: 4, quantity: t2_c, unit: degC, range: [-70, 700], rate_hz: 10,
       spread: [0.5, -0.3, 0.8, -1.0], sensor: {kind: thermocouple, cjc_error_c: 0.3}, time_constant_s: 2.0, noise: 0.2}
    - {name: "t_ft_inlet_{i:02d}_c", count: 12, quantity: t45_c, unit: degC, range: [0, 1000], rate_hz: 10,
       spread: [6, -4, 9, -2, 3, -8, 5, -6, 1, 7, -3, -9], sensor: {kind: thermocouple, cjc_error_c: 0.3},
       time_constant_s: 1.5, noise: 0.5, description: free-turbine inlet (T45) rake}
    - {name: "t_exhaust_{i:02d}_c", count: 24, quantity: t4_c, unit: degC, range: [0, 800], rate_hz: 10,
       spread: [8, 3, -5, -9, -4, 2, 7, 11, 6, -1, -7, -10, -6, 0, 5, 9, 4, -2, -8, -11, -5, 1, 6, 10],
       sensor: {kind: thermocouple, cjc_error_c: 0.3}, time_constant_s: 2.0, noise: 0.5,
       description: exhaust thermocouples around the annulus (spread shows the combustor pattern)}
    - {name: "t_bearing_metal_{i:02d}_c", count: 12, quantity: t_bearing_metal_c, unit: degC, range: [0, 150], rate_hz: 2,
       spread: [0, 2, -1, 3, 1, -2, 4, 0, -3, 2, 1, -1], sensor: {kind: thermocouple}, time_constant_s: 10.0, noise: 0.1}
    - {name: "t_oil_drain_{i}_c", count: 6, quantity: t_oil_drain_c, unit: degC, range: [0, 150], rate_hz: 2,
       spread: [0, 1.5, -1, 2, -0.5, 1], sensor: {kind: thermocouple}, time_constant_s: 8.0, noise: 0.1}
    - {name: t_oil_supply_c, quantity: t_oil_supply_c, unit: degC, range: [0, 150], rate_hz: 2,
       sensor: {kind: thermocouple}, time_constant_s: 8.0, noise: 0.1}
    - {name: t_fuel_c, quantity: t_fuel_c, unit: degC, range: [-50, 100], rate_hz: 2,
       sensor: {kind: thermocouple}, time_constant_s: 8.0, noise: 0.1}
    - {name: "t_enclosure_{i}_c", count: 4, quantity: t_enclosure_c, unit: degC, range: [-70, 150], rate_hz: 2,
       spread: [0, 2, -1, 3], sensor: {kind: thermocouple}, time_constant_s: 20.0, noise: 0.1}
    # pressures: 4-20 mA transmitters (NAMUR NE43) through 250 ohm
    - {name: p_ambient_kpa, quantity: ambient_kpa, unit: kPa, range: [80, 110], rate_hz: 2,
       sensor: {kind: current_loop}, noise: 0.01}
    - {name: "dp_inlet_{i}_kpa", count: 2, quantity: dp_inlet_kpa, unit: kPa, range: [0, 5], rate_hz: 10,
       sensor: {kind: current_loop}, time_constant_s: 0.05, noise: 0.005}
    - {name: "p_compressor_out_{i}_kpa", count: 3, quantity: p2_kpa, unit: kPa, range: [0, 2500], rate_hz: 50,
       sensor: {kind: current_loop}, time_constant_s: 0.02, noise: 1.0}
    - {name: "p_ft_inlet_{i}_kpa", count: 2, quantity: p45_kpa, unit: kPa, range: [0, 600], rate_hz: 50,
       sensor: {kind: current_loop}, time_constant_s: 0.02, noise: 0.3}
    - {name: p_fuel_supply_kpa, quantity: p_fuel_supply_kpa, unit: kPa, range: [0, 4000], rate_hz: 20,
       sensor: {kind: current_loop}, time_constant_s: 0.05, noise: 2.0}
    - {name: "p_fuel_manifold_{i}_kpa", count: 2, quantity: p_fuel_manifold_kpa, unit: kPa, range: [0, 4000], rate_hz: 50,
       sensor: {kind: current_loop}, time_constant_s: 0.02, noise: 2.0}
    - {name: p_oil_supply_kpa, quantity: p_oil_kpa, unit: kPa, range: [0, 600], rate_hz: 10,
       sensor: {kind: current_loop}, time_constant_s: 0.05, noise: 0.5}
    - {name: "p_oil_bearing_{i}_kpa", count: 8, quantity: p_oil_kpa, unit: kPa, range: [0, 600], rate_hz: 10,
       spread: [-20, -25, -30, -22, -35, -28, -40, -33], sensor: {kind: current_loop}, time_constant_s: 0.05, noise: 0.5}
    # speeds: redundant magnetic pickups over toothed wheels, counted over the sample period
    - {name: "n_t_pickup_{i}_rpm", count: 3, quantity: n_t_rpm, unit: rpm, range: [0, 12000], rate_hz: 20,
       sensor: {kind: speed_pickup, teeth: 120}, description: gas-generator speed (10 rpm per pulse at 20 Hz)}
    - {name: "n_fr_pickup_{i}_rpm", count: 3, quantity: n_fr_rpm, unit: rpm, range: [0, 9000], rate_hz: 10,
       sensor: {kind: speed_pickup, teeth: 60}, description: free-turbine speed (10 rpm per pulse at 10 Hz)}
    # flows
    - {name: g_fuel_kg_s, quantity: g_f_kg_s, unit: kg/s, range: [0, 1.2], rate_hz: 20,
       sensor: {kind: current_loop}, time_constant_s: 0.2, noise: 0.001, description: fuel mass flow (Coriolis)}
    - {name: g_oil_kg_s, quantity: g_oil_kg_s, unit: kg/s, range: [0, 6], rate_hz: 10,
       sensor: {kind: current_loop}, time_constant_s: 0.5, noise: 0.01}
    # force, torque, power: load cell on the torque arm (F = M/L), torque and power computed
    - {name: torque_knm, quantity: torque_knm, unit: kN*m, range: [-2, 30], rate_hz: 100, noise: 0.005,
       encoding: {bits: 16, signed: true}, description: shaft torque M = F*L}
    - {name: power_kw, quantity: n_g_kw, unit: kW, range: [-1000, 17000], rate_hz: 10,
       encoding: {bits: 16, signed: true}, description: absorbed power N = M*w}
    # actuator positions: LVDTs and position transmitters
    - {name: "a_di_pos_{i}_deg", count: 2, quantity: a_di_deg, unit: deg, range: [0, 60], rate_hz: 50,
       sensor: {kind: voltage}, time_constant_s: 0.01, noise: 0.02, description: gas regulator angle}
    # overall vibration and pulsation levels: RMS of the RCP blocks
    - {name: "acc_gg_{i}_rms_g", count: 6, quantity: "acc_gg_{i}_g_rms", unit: g, range: [0, 20], rate_hz: 10}
    - {name: "acc_ft_{i}_rms_g", count: 6, quantity: "acc_ft_{i}_g_rms", unit: g, range: [0, 20], rate_hz: 10}
    - {name: "p_pulse_cc_{i}_rms_kpa", count: 4, quantity: "p_pulse_cc_{i}_kpa_rms", unit: kPa, range: [0, 50], rate_hz: 10}
    # the 1 kHz control frame: the loop signals, as the DAQ computes them every cycle
    - {name: n_fr_fast_rpm, quantity: n_fr_rpm, unit: rpm, range: [0, 9000], rate_hz: 1000, noise: 0.5,
       description: "free-turbine speed (period measurement, every cycle)"}
    - {name: n_t_fast_rpm, quantity: n_t_rpm, unit: rpm, range: [0, 12000], rate_hz: 1000, noise: 0.5,
       description: "gas-generator speed (period measurement, every cycle)"}
    - {name: torque_fast_knm, quantity: torque_knm, unit: kN*m, range: [-2, 30], rate_hz: 1000, noise: 0.005,
       encoding: {bits: 16, signed: true}, description: shaft torque (every cycle)}
    - {name: a_di_fast_deg, quantity: a_di_deg, unit: deg, range: [0, 60], rate_hz: 1000, noise: 0.02,
       description: gas regulator angle (every cycle)}
    # the gateway's own status record (cycle counter, time mode, timing, rejected commands)
    - {name: gateway_cycle, quantity: gateway_cycle, unit: "", range: [0, 4294967295], rate_hz: 100,
       encoding: {bits: 32}, description: "runtime cycle counter (lockstep: the controller waits for it)"}
    - {name: gateway_time_mode, quantity: gateway_time_mode, unit: "", range: [0, 255], rate_hz: 10,
       encoding: {bits: 8}, description: "0 fast, 1 realtime, 2 lockstep"}
    - {name: gateway_overruns, quantity: gateway_overruns, unit: "", range: [0, 65535], rate_hz: 10,
       description: "runtime deadline misses (wraps: 65,535 + 1 is 0)"}
    - {name: gateway_rejected_commands, quantity: gateway_rejected_commands, unit: "", range: [0, 65535],
       rate_hz: 10, description: "command frames rejected on every endpoint (wraps: 65,535 + 1 is 0)"}
    - {name: bench_state, quantity: gateway_bench_state, unit: "", range: [0, 255], rate_hz: 10,
       encoding: {bits: 8}, description: "the bench's state (the ICD's state machine)"}
    - {name: sequence_state, quantity: gateway_sequence_state, unit: "", range: [0, 255], rate_hz: 10,
       encoding: {bits: 8}, description: "the start sequence's state"}
    - {name: trip_cause, quantity: gateway_trip_cause, unit: "", range: [0, 255], rate_hz: 10,
       encoding: {bits: 8}, description: "the first-out trip the protection latched (0 none, then the trips in profile order)"}
  discrete:
    - {name: gateway_watchdog_fired, quantity: gateway_watchdog_fired, above: 0.5,
       description: the controller heartbeat watchdog has fired (latched until trip_reset)}
    - {name: protection_tripped, quantity: gateway_protection_tripped, above: 0.5,
       description: "the protection system has tripped the bench (latched until trip_reset)"}
    - {name: "fuel_shutoff_open_{i}", count: 2, quantity: fuel_shutoff_open, above: 0.5}
    # UV flame scanners: they read the combustion (the plant's flame intensity), not the
    # fuel flow, so unburnt fuel after a flame-out reads "no flame"
    - {name: "flame_detected_{i}", count: 2, quantity: flame_intensity, above: 0.2, hysteresis: 0.05}
    - {name: starter_engaged, quantity: starter_on, above: 0.5, description: starter clutch engaged}
    - {name: igniter_on, quantity: igniter_on, above: 0.5, description: igniter exciter energised}
    - {name: gg_running, quantity: n_t_rpm, above: 3000, hysteresis: 100}
    - {name: ft_rotating, quantity: n_fr_rpm, above: 30, hysteresis: 10}
    - {name: oil_pressure_ok, quantity: p_oil_kpa, above: 120, hysteresis: 10}
    - {name: "oil_pump_running_{i}", count: 2, quantity: p_oil_kpa, above: 100, hysteresis: 10}
    - {name: ft_overspeed_switch, quantity: n_fr_rpm, above: 7400, hysteresis: 50}
    - {name: gg_overspeed_switch, quantity: n_t_rpm, above: 11000, hysteresis: 50}
    - {name: exhaust_temp_high, quantity: t4_c, above: 520, hysteresis: 5}
    - {name: "bearing_temp_high_{i:02d}", count: 12, quantity: t_bearing_metal_c, above: 110, hysteresis: 2}
    - {name: vibration_alarm_gg, quantity: acc_gg_1_g_rms, above: 1.5, hysteresis: 0.1}
    - {name: vibration_alarm_ft, quantity: acc_ft_1_g_rms, above: 1.5, hysteresis: 0.1}
    - {name: "fire_detected_{i}", count: 2, quantity: t_enclosure_c, above: 90}
    - {name: "gas_detected_{i}", count: 2, quantity: t_enclosure_c, above: 500,
       description: "combustible gas detector (no gas leaks are modelled, reads clear)"}
    - {name: "enclosure_door_closed_{i}", count: 4, quantity: ambient_c, above: -1000,
       description: door contact (doors stay closed in the emulation)}
    - {name: emergency_stop_released, quantity: ambient_c, above: -1000}
    - {name: lube_oil_level_ok, quantity: ambient_c, above: -1000}
    - {name: "filter_dp_high_{i}", count: 3, quantity: ambient_c, above: 1000,
       description: "fuel, oil and air filter differential-pressure switches (clean filters)"}
    - {name: "ventilation_fan_running_{i}", count: 2, quantity: ambient_c, above: -1000}
  rcp_sample_rate_hz: 25600
  rcp_block_s: 0.01
  rcp:
    - {name: "acc_gg_{i}_g", count: 6, kind: vibration, unit: g, range: [-50, 50], sensitivity_mv_per_unit: 100, noise: 0.05,
       harmonics: [{shaft: gas_generator, order: 1, amplitude: 0.5, reference_rpm: 10650},
                   {shaft: gas_generator, order: 2, amplitude: 0.15, reference_rpm: 10650, phase_deg: 40},
                   {shaft: free_turbine, order: 1, amplitude: 0.1, reference_rpm: 6500, phase_deg: 75}],
       description: IEPE accelerometers on the gas-generator casing}
    - {name: "acc_ft_{i}_g", count: 6, kind: vibration, unit: g, range: [-50, 50], sensitivity_mv_per_unit: 100, noise: 0.05,
       harmonics: [{shaft: free_turbine, order: 1, amplitude: 0.6, reference_rpm: 6500},
                   {shaft: free_turbine, order: 2, amplitude: 0.2, reference_rpm: 6500, phase_deg: 110},
                   {shaft: gas_generator, order: 1, amplitude: 0.1, reference_rpm: 10650, phase_deg: 20}],
       description: IEPE accelerometers on the free-turbine casing}
    - {name: "p_pulse_cc_{i}_kpa", count: 4, kind: pulsation, unit: kPa, range: [-100, 100], sensitivity_mv_per_unit: 50, noise: 0.5,
       tones: [{frequency_hz: 180, amplitude: 2.0}, {frequency_hz: 420, amplitude: 0.7}],
       harmonics: [{shaft: gas_generator, order: 1, amplitude: 0.3, reference_rpm: 10650}],
       description: dynamic pressure in the combustor (pulsation)}
    - {name: "strain_shaft_{i}_ue", count: 4, kind: strain, unit: ue, range: [-1000, 1000], sensitivity_mv_per_unit: 5, noise: 2.0,
       harmonics: [{shaft: free_turbine, order: 1, amplitude: 20, reference_rpm: 6500},
                   {shaft: free_turbine, order: 2, amplitude: 5, reference_rpm: 6500, phase_deg: 60}],
       description: dynamic strain on the output shaft}
  # Commands carry their values with headroom (e.g. 0.001 deg per count up to 65.5 deg
  # for a 0..60 deg range), so an out-of-range command is detected and rejected.
  commands:
    - {name: heartbeat, kind: counter, range: [0, 255], encoding: {bits: 8, resolution: 1}, timeout_s: 0.5,
       description: "controller alive counter, +1 per frame"}
    - {name: governor_mode, kind: enum, range: [0, 3], encoding: {bits: 8, resolution: 1},
       choices: {0: "off", 1: angle, 2: n_t, 3: power},
       description: "governor mode: off, gas-regulator angle (a_diz_deg), gas-generator speed (n_t_setpoint_rpm), engine power (power_setpoint_kw)"}
    - {name: a_diz_deg, unit: deg, range: [0, 60], encoding: {resolution: 0.001}, description: commanded gas-regulator angle (governor mode angle)}
    - {name: n_t_setpoint_rpm, unit: rpm, range: [0, 12000], encoding: {resolution: 0.25}, description: gas-generator speed setpoint (mode n_t)}
    - {name: power_setpoint_kw, unit: kW, range: [0, 16000], encoding: {resolution: 0.5}, description: engine power setpoint (mode power)}
    - {name: loading_mode, kind: enum, range: [0, 5], encoding: {bits: 8, resolution: 1},
       choices: {0: "off", 1: speed, 2: torque, 3: power, 4: cubic, 5: valves},
       description: "loading mode: off, n = const (speed), M = const (torque), N = const (power), N = f(n) (cubic), valves direct (valves)"}
    - {name: speed_setpoint_rpm, unit: rpm, range: [0, 8000], encoding: {resolution: 0.2}, description: free-turbine speed to hold (n = const)}
    - {name: torque_setpoint_knm, unit: kN*m, range: [0, 28], encoding: {resolution: 0.001}, description: torque to hold (M = const)}
    - {name: load_power_setpoint_kw, unit: kW, range: [0, 16000], encoding: {resolution: 0.5}, description: "power to absorb (N = const, N = f(n))"}
    - {name: start, kind: discrete, range: [0, 1], description: start request}
    - {name: stop, kind: discrete, range: [0, 1], description: normal stop request}
    - {name: trip_reset, kind: discrete, range: [0, 1], description: reset a protection trip}
# --- The protection system (hilgw.runtime.protection) ---------------------------------
# Trips on the measured channels (k-out-of-n votes, persistence, arming), latched until a
# trip_reset once the cause has cleared; a trip shuts the fuel off (shut-off valve and
# governor) and the loading device brakes the rotor to standstill (a bench adds its
# device's trips with trips: {$after: {...}, $append: [...]}).
protection:
  stop_rate_rpm_s: 500.0
  standstill_rpm: {n_fr_fast_rpm: 100.0, n_t_fast_rpm: 100.0}
  # A channel in NE43 fault (open or shorted 4-20 mA loop, burnt-out thermocouple) votes
  # toward the trip (fail-safe, IEC 61511-1 11.3: a 2oo3 degrades to 1oo2); a trip may say
  # faulted_channels: exclude instead (k of the healthy channels: a 2oo3 becomes 2oo2).
  faulted_channels: trip
  # The start sequence sees the flame through the UV scanners (light-off: one lit; flame
  # lost: both dark), as a burner control does, not through the combustion itself.
  flame_scanners: [flame_detected_1, flame_detected_2]
  trips:
    # Free-turbine overspeed. Losing the brake's whole load at 12 MW accelerates the rotor
    # at ~3,400 rpm/s (N_E/(J*w) = 12 MW/(50 kg*m^2 * 681 rad/s)). The trip shuts the fuel
    # off at once; the engine's power follows the fuel (combustion, ~0.1 s), not the
    # gas generator's lag, so the rotor overshoots the threshold by ~150 rpm. The 10 Hz
    # pickups count over a 100 ms gate (up to ~150 ms, 500 rpm, late), so the primary trip
    # reads the 1 kHz period measurement; the voted pickups are the backup. 7,250 rpm
    # clears the +45 °C maximum mode (7,072 rpm, transients to ~7,200); 7,500 rpm is the
    # never-exceed speed: the brake's maximum speed (loading_device.max_speed_rpm) and the
    # free turbine's power knee (engine.free_turbine.power_knee_rpm). The peak after each
    # overspeed trip is logged against it.
    - {name: ft_overspeed, channels: [n_fr_fast_rpm], above: 7250.0, limit_rpm: 7500.0,
       description: free-turbine overspeed (1 kHz speed measurement)}
    - {name: ft_overspeed_voted, channels: [n_fr_pickup_1_rpm, n_fr_pickup_2_rpm, n_fr_pickup_3_rpm],
       vote: 2, above: 7300.0, description: "free-turbine overspeed, 2-out-of-3 pickups (backup)"}
    # Gas-generator overspeed: above the governor's 10,900 rpm physical n_T cap, at the
    # gg_overspeed_switch's 11,000 rpm; the voted 20 Hz pickups are the backup at the same
    # setting (a stuck-open fuel valve takes n_T to ~11,040 rpm at most, the top of f2,
    # so a backup above it would never fire; 10 rpm per pulse, 50 ms late). A bench
    # trips at the engine's own overspeed setting, just above the governor's top limit
    # (103 % of the 10,650 rpm nominal): the governor's overshoot onto its cap never trips,
    # a governor or fuel-valve failure (a stuck-open regulator) does.
    - {name: gg_overspeed, channels: [n_t_fast_rpm], above: 11000.0,
       description: gas-generator (n_T) overspeed (1 kHz speed measurement)}
    - {name: gg_overspeed_voted, channels: [n_t_pickup_1_rpm, n_t_pickup_2_rpm, n_t_pickup_3_rpm],
       vote: 2, above: 11000.0, description: "gas-generator overspeed, 2-out-of-3 pickups (backup)"}
    # Start faults (the start sequence, hilgw.control.start_sequence, waits; these trip).
    # No light-off: both flame scanners see no flame for 10 s while the igniter sparks
    # (a typical light-off time limit of aero-derivative starts is 10-15 s).
    - {name: no_light_off, channels: [flame_detected_1, flame_detected_2], vote: 2, below: 0.5,
       delay_s: 10.0, armed_when: {channel: igniter_on, above: 0.5},
       description: no light-off within 10 s of ignition}
    # Flame failure: both scanners dark for 1 s, the flame-failure response time of burner
    # safety controls (EN 298: at most 1 s), while the gas regulator stands open above 10 deg
    # (0.07 kg/s; the light-off fuel is 7 deg, so the ignition window is the no_light_off
    # trip's; idle is ~12.5 deg): unburnt fuel into a hot engine. The regulator's position,
    # not the fuel flow, arms it: a closing regulator (a normal stop, the sequence's fuel gate
    # after a flame-out) is below 10 deg within ~0.3 s, while the measured flow lags by
    # the fuel line and the flowmeter. Not while tripped: the shut-off valve puts the flame
    # out before the regulator has closed, which must not hold the reset off.
    - {name: flame_failure, channels: [flame_detected_1, flame_detected_2], vote: 2, below: 0.5,
       delay_s: 1.0, armed_when: {channel: a_di_pos_1_deg, above: 10.0}, while_tripped: false,
       description: flame failure (no flame with the gas regulator open)}
    # Hung start: lit, but the gas generator stays below ~4,000 rpm (37 %, under the
    # 4,700 rpm starter cut-out) for 45 s (a normal start passes it ~20 s after light-off).
    - {name: hung_start, channels: [n_t_fast_rpm], below: 4000.0, delay_s: 45.0,
       armed_when: {channel: flame_detected_1, above: 0.5},
       description: hung start (no acceleration to self-sustaining speed)}
    # Hot start: two of four exhaust thermocouples over the 700 °C start limit while the
    # starter is engaged (a normal start peaks near 560 °C at light-off).
    - {name: hot_start, channels: [t_exhaust_01_c, t_exhaust_07_c, t_exhaust_13_c, t_exhaust_19_c],
       vote: 2, above: 700.0, armed_when: {channel: starter_engaged, above: 0.5},
       description: hot start (exhaust over the start limit)}
    # Casing vibration (RMS of the RCP blocks): about 0.4 g at nominal, alarms at 1.5 g.
    - {name: vibration_gg, channels: [acc_gg_1_rms_g, acc_gg_2_rms_g, acc_gg_3_rms_g, acc_gg_4_rms_g,
                                      acc_gg_5_rms_g, acc_gg_6_rms_g],
       vote: 2, above: 2.5, delay_s: 1.0, description: gas-generator casing vibration}
    - {name: vibration_ft, channels: [acc_ft_1_rms_g, acc_ft_2_rms_g, acc_ft_3_rms_g, acc_ft_4_rms_g,
                                      acc_ft_5_rms_g, acc_ft_6_rms_g],
       vote: 2, above: 2.5, delay_s: 1.0, description: free-turbine casing vibration}
# --- The fieldbuses (every bench of the hall speaks them the same way) ------------------
# Loopback only by default; Zenoh with its listen endpoint set and no scouting. The keys
# live under hilgw/<bench.id>/, the CAN IDs at the base IDs below, Modbus unit 1.
endpoints:
  can: {enabled: true, interface: socketcan, channel: vcan0, bitrate: 500000, command_base_id: 0x100,
        measurement_base_id: 0x200, command_cycle_ms: 10, max_bus_load: 0.7}
  modbus: {enabled: true, host: 127.0.0.1, port: 5020, device_id: 1, analog_format: float32, word_order: big}
  zenoh: {enabled: true, prefix: hilgw, mode: peer, listen: ["tcp/127.0.0.1:7447"],
          multicast_scouting: false, gossip_scouting: false}
