# The acceptance test program of the paper's Table 2 (speeds given to +15 °C).
#
# The brake (loading-system controller) holds the free-turbine speed of each mode; the
# engine's governor sets the engine's mode: a gas-generator speed for "Mode 10,000 /
# 10,250 / 10,500" (read as n_T setpoints in rpm), a power for the minimum, nominal and
# maximum modes (Table 1's powers). Table 2's printed 5,630 rpm for the maximum mode is a
# typo for 6,730 rpm (its -60 °C and +45 °C columns, 5,788 and 7,072 rpm, confirm it).
# The start-up step starts the engine through the bench's start sequence (from standstill:
# crank, purge, light-off, starter-assisted acceleration, idle at about 77 s); the
# governor takes the step's setpoint over at idle, well inside Table 2's 3 min.
# Checks: Table 2's speed (±100 rpm) and torque bands, Table 1's power bands, over each
# mode after it settled (the 3rd minimum follows a 2,230 rpm ramp down at 25 rpm/s, so it
# settles after 120 s, the others after 60 s).
name: Table 2 acceptance test program
description: Start-up, 1st/2nd minimum, modes 10,000/10,250/10,500, nominal, maximum, 3rd minimum, stop.
reference: iso
steps:
  - name: start-up
    duration_s: 180
    sequence: start   # crank, purge, light-off, starter-assisted acceleration, idle
    governor: {mode: power, power_kw: 3790, n_t_rate_rpm_s: 80}
    dynamometer: {mode: speed, speed_rpm: 4500}
  - name: 1st minimum mode
    duration_s: 300
    governor: {mode: power, power_kw: 3790}
    dynamometer: {mode: speed, speed_rpm: 4500}
    check: {settle_s: 60, speed_rpm: [4400, 4600], torque_knm: [6.0, 12.5], power_kw: [3714, 3866]}
  - name: 2nd minimum mode
    duration_s: 300
    governor: {mode: power, power_kw: 3790}
    dynamometer: {mode: speed, speed_rpm: 4500}
    check: {settle_s: 60, speed_rpm: [4400, 4600], torque_knm: [6.0, 12.5], power_kw: [3714, 3866]}
  - name: mode 10,000
    duration_s: 300
    governor: {mode: n_t, n_t_rpm: 10000}
    dynamometer: {mode: speed, speed_rpm: 5100}
    check: {settle_s: 60, speed_rpm: [5000, 5200], torque_knm: [8.5, 15.5]}
  - name: mode 10,250
    duration_s: 300
    governor: {mode: n_t, n_t_rpm: 10250}
    dynamometer: {mode: speed, speed_rpm: 5700}
    check: {settle_s: 60, speed_rpm: [5600, 5800], torque_knm: [11.5, 18.5]}
  - name: mode 10,500
    duration_s: 300
    governor: {mode: n_t, n_t_rpm: 10500}
    dynamometer: {mode: speed, speed_rpm: 6200}
    check: {settle_s: 60, speed_rpm: [6100, 6300], torque_knm: [14.0, 21.0]}
  - name: nominal mode 12 MW
    duration_s: 300
    governor: {mode: power, power_kw: 12000}
    dynamometer: {mode: speed, speed_rpm: 6500}
    check: {settle_s: 60, speed_rpm: [6400, 6600], torque_knm: [15.5, 22.5], power_kw: [11760, 12240]}
  - name: maximum mode 13 MW
    duration_s: 300
    governor: {mode: power, power_kw: 13332}
    dynamometer: {mode: speed, speed_rpm: 6730}
    check: {settle_s: 60, speed_rpm: [6630, 6830], torque_knm: [16.5, 23.5], power_kw: [13068, 13596]}
  - name: 3rd minimum mode
    duration_s: 300
    governor: {mode: power, power_kw: 3790}
    dynamometer: {mode: speed, speed_rpm: 4500}
    check: {settle_s: 120, speed_rpm: [4400, 4600], torque_knm: [6.0, 12.5], power_kw: [3714, 3866]}
  - name: stop
    duration_s: 240
    sequence: stop
    governor: {mode: "off"}
    dynamometer: {mode: speed, speed_rpm: 0}
    check: {settle_s: 220, at_most: {n_fr_rpm: 1.0, n_t_rpm: 1.0}}
