# A quick tour of the bench, short enough for the README's first minute
# (`hilgw run --duration 60`, the default scenario of `hilgw run`): no start sequence
# (Table 2's start-up alone takes ~77 s to idle), but the static mode at Table 2's nominal
# point, then two load steps between Table-2 modes and back, each judged against
# Table 2's bands (speeds given to +15 °C, converted to the run's ambient).
#
# The brake (loading-system controller) holds each mode's free-turbine speed, the
# governor its power (Table 1's). Each step's check is the mean over its settled part, as
# in table2-acceptance but after 12 s instead of a minute: the modes are neighbours, so
# the free turbine overshoots by ~100 rpm and settles within ~10 s. The expectations
# hold at every instant: the free turbine stays below the 7,250 rpm overspeed trip.
# All of it lasts 45 s of bench time; the verdicts come at 5, 25 and 45 s.
# Written for +15 °C, the default bench's ambient: the start point is not converted (the
# static mode starts where it is told), so at -60 or +45 °C the first step begins far
# from its converted setpoints (and at +45 °C the exhaust-temperature limiter holds the
# engine below the maximum mode: see table2-acceptance-plus45).
name: quick tour
description: >-
  Nominal mode from the static mode, a step up to the maximum mode and back to nominal,
  with Table 2's bands; 45 s.
reference: iso
start: {speed_rpm: 6500, power_kw: 12000}
steps:
  - name: nominal mode 12 MW
    duration_s: 5
    governor: {mode: power, power_kw: 12000}
    dynamometer: {mode: speed, speed_rpm: 6500}
    check: {settle_s: 1, speed_rpm: [6400, 6600], torque_knm: [15.5, 22.5], power_kw: [11760, 12240]}
  - name: maximum mode 13 MW
    duration_s: 20
    governor: {mode: power, power_kw: 13332}
    dynamometer: {mode: speed, speed_rpm: 6730}
    check: {settle_s: 12, speed_rpm: [6630, 6830], torque_knm: [16.5, 23.5], power_kw: [13068, 13596]}
    expect:
      - {name: "maximum mode: below the overspeed trip", value: plant.n_fr_rpm, below: 7250}
  - name: back to nominal 12 MW
    duration_s: 20
    governor: {mode: power, power_kw: 12000}
    dynamometer: {mode: speed, speed_rpm: 6500}
    check: {settle_s: 12, speed_rpm: [6400, 6600], torque_knm: [15.5, 22.5], power_kw: [11760, 12240]}
    expect:
      - {name: "back to nominal: below the overspeed trip", value: plant.n_fr_rpm, below: 7250}
