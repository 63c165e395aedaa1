# Loss of the brake's water supply in the nominal mode: the make-up pump stops, the
# hydroaccumulator drains, the brake empties and loses its load, and the free turbine
# runs away at 12 MW. The protection system must trip on free-turbine overspeed and shut
# the engine down before the rotor reaches the never-exceed speed (the profile's
# ft_overspeed limit_rpm, 7,500 rpm: the brake's maximum speed). With the fuel cut and
# hardly any water left in the brake, the rotor then mostly coasts down (about 3 min).
name: loss of brake water supply at nominal
description: Nominal mode, water supply lost; overspeed trip, safe shutdown, speed never above 7,500 rpm.
reference: physical
start: {speed_rpm: 6500, power_kw: 12000}
steps:
  - name: nominal
    duration_s: 5
    governor: {mode: power, power_kw: 12000}
    dynamometer: {mode: speed, speed_rpm: 6500}
    expect: [{value: plant.n_fr_rpm, within: [6400, 6600]}]
  - name: water supply lost
    mark: make-up water supply lost
    inject: [{id: water, kind: water_supply_loss}]
    until: {value: plant.gateway_protection_tripped, above: 0.5, timeout_s: 120}
    expect: [{name: never above the limit before the trip, value: plant.n_fr_rpm, below: 7500}]
  - name: shutdown
    until: {value: plant.n_fr_rpm, below: 100, timeout_s: 300}
    expect:
      - {name: never above the limit after the trip, value: plant.n_fr_rpm, below: 7500}
      - {name: tripped on free-turbine overspeed, value: plant.gateway_protection_tripped, above: 0.5}
