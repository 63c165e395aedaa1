# A fault that the reference controller fails, for live runs against an external
# controller (hilgw run --controller external --scenario stuck-gas-generator-pickup).
#
# The reference controller's fuel governor closes its inner loop on one gas-generator
# speed pickup (n_t_pickup_1_rpm) and has no plausibility check against the two others.
# With that pickup stuck low, the governor opens the fuel to raise a speed it cannot see,
# and the engine's power leaves the nominal band: the "holds nominal power" assertion of
# the faulted step fails, with the time and value of the first sample outside the band.
name: stuck gas-generator speed pickup
description: Nominal mode held by the external controller; then n_t_pickup_1_rpm sticks at 9,000 rpm.
reference: physical
start: {speed_rpm: 6500, power_kw: 12000}
parameters: {stuck_rpm: 9000, hold_s: 8}
steps:
  - name: wait for the controller
    until: {value: plant.gateway_controller_seen, above: 0.5, timeout_s: 60, on_timeout: abort}
  - name: nominal, healthy
    duration_s: 5
    expect:
      - {name: holds nominal power, value: plant.n_g_kw, within: [11760, 12240], after_s: 1}
      - {name: holds nominal speed, value: plant.n_fr_rpm, within: [6400, 6600]}
  - name: pickup stuck
    mark: n_t_pickup_1_rpm sticks
    inject:
      - {id: stuck-nt, kind: stuck_at, channels: [n_t_pickup_1_rpm], value: "${stuck_rpm}"}
    duration_s: ${hold_s}
    expect:
      - {name: still holds nominal power, value: plant.n_g_kw, within: [11760, 12240]}
      - {name: the two healthy pickups agree, value: n_t_pickup_2_rpm, within: [9000, 12000]}
  - name: pickup repaired
    clear: [stuck-nt]
    duration_s: 2
