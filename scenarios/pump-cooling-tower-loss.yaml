# The pump bench (gpu12-pumps, paper Fig. 5) loses its cooling tower at the nominal mode:
# the recycled water's basin (C/G = 627 s) then heats at P/C, about 0.024 K/s at 12 MW,
# until the return water passes the pump_return_water_hot trip (50 degC, 5 s): some ten
# minutes of bench time, seconds offline. The fault is the device's own switch
# (cooling_tower_lost), injected with the generic device_fault kind, so any loading
# device's faults are reachable from a scenario without a fault kind of their own.
# Run: hilgw simulate gpu12-pumps --scenario pump-cooling-tower-loss --out DIR
name: pump bench loses its cooling tower
description: >-
  Nominal mode on the pump bench, cooling tower lost; the basin heats with its thermal lag
  until the return-water over-temperature trip, then a safe shutdown.
reference: physical
start: {speed_rpm: 6500, power_kw: 12000}
steps:
  - name: nominal
    duration_s: 5
    governor: {mode: power, power_kw: 12000}
    dynamometer: {mode: speed, speed_rpm: 6500}
    expect: [{value: plant.n_fr_rpm, within: [6400, 6600]}]
  - name: cooling tower lost
    mark: cooling tower lost
    inject: [{id: tower, kind: device_fault, fault: cooling_tower_lost}]
    until: {value: plant.gateway_protection_tripped, above: 0.5, timeout_s: 1500}
    expect:
      - {name: the load is held while the water heats, value: plant.n_fr_rpm, within: [6400, 6600], after_s: 1}
      - {name: the basin heats, value: scp.t_basin_c, above: 36, after_s: 120}
  - name: tripped on return-water temperature
    duration_s: 2
    expect:
      # the return water cools to the basin's temperature as the pumps run down
      - {name: the basin is hot, value: scp.t_basin_c, above: 45}
      - {name: no overspeed after the trip, value: plant.n_fr_rpm, below: 7250}
  - name: shutdown
    until: {value: plant.n_fr_rpm, below: 100, timeout_s: 300}
    expect:
      - {name: still tripped, value: plant.gateway_protection_tripped, above: 0.5}
