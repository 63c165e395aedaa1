# A quick tour of the bench, short enough for the README's first minute
# (`hilgw run --duration 60`, the default scenario of `hilgw run`): no start sequence
# (Table 2's start-up alone takes ~77 s to idle), but the static mode at Table 2's nominal
# point, then a load step to Table 2's maximum mode and back, each mode judged against
# Table 2's bands (speeds given to +15 °C, converted to the run's ambient).
#
# The brake (loading-system controller) holds each mode's free-turbine speed, the
# governor its power (Table 1's). A mode change is two steps: the step to the mode hands
# over the setpoints and lasts the settling (the free turbine overshoots by ~100 rpm and
# settles within ~10 s; it must stay below the 7,250 rpm overspeed trip all along), then
# the mode's own step checks Table 2's bands on its mean, as table2-acceptance does after
# its minute of settling. Every window opens where its step starts, so a run that ends
# early (a shorter --duration, Ctrl-C) judges each open assertion on what it saw.
# All of it lasts 45 s of bench time; verdicts come at 5, 17, 25, 37 and 45 s.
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
    # the static mode starts settled: checked from the first cycle
    check: {settle_s: 0, speed_rpm: [6400, 6600], torque_knm: [15.5, 22.5], power_kw: [11760, 12240]}
  - name: to the maximum mode
    duration_s: 12
    governor: {mode: power, power_kw: 13332}
    dynamometer: {mode: speed, speed_rpm: 6730}
    expect:
      - {name: "to the maximum mode: below the overspeed trip", value: plant.n_fr_rpm, below: 7250}
  - name: maximum mode 13 MW
    duration_s: 8
    check: {settle_s: 0, speed_rpm: [6630, 6830], torque_knm: [16.5, 23.5], power_kw: [13068, 13596]}
  - name: back to nominal
    duration_s: 12
    governor: {mode: power, power_kw: 12000}
    dynamometer: {mode: speed, speed_rpm: 6500}
    expect:
      - {name: "back to nominal: below the overspeed trip", value: plant.n_fr_rpm, below: 7250}
  - name: nominal mode 12 MW again
    duration_s: 8
    check: {settle_s: 0, speed_rpm: [6400, 6600], torque_knm: [15.5, 22.5], power_kw: [11760, 12240]}
