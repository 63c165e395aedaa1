# Every sensor fault kind once (except on protection channels: an open brake-inlet
# transducer reads below range and trips the 1-out-of-2 low-pressure trip), offline or live, at the nominal operating point: each
# step injects one fault on one channel for a few seconds and asserts what a test
# engineer watching that channel would see. Run: hilgw simulate --scenario sensor-faults
name: sensor fault library
description: stuck-at, offset, drift, noise, spikes, dropout, open circuit, saturation, disagreement.
reference: physical
start: {speed_rpm: 6500, power_kw: 12000}
steps:
  - {name: settle, duration_s: 2, governor: {mode: power, power_kw: 12000},
     dynamometer: {mode: speed, speed_rpm: 6500}}
  - {name: stuck at 100 rpm, duration_s: 3,
     inject: [{id: stuck, kind: stuck_at, channels: [n_fr_pickup_1_rpm], value: 100, duration_s: 2}],
     expect: [{value: n_fr_pickup_1_rpm, within: [90, 110], after_s: 0.5, for_s: 1.5}]}
  - {name: offset of 25 degC, duration_s: 3,
     inject: [{id: offset, kind: offset, channels: [t_oil_supply_c], delta: 25, duration_s: 2}],
     expect: [{value: t_oil_supply_c, above: 70, after_s: 0.5, for_s: 1.5}]}
  - {name: drift of 50 kPa/s, duration_s: 3,
     inject: [{id: drift, kind: drift, channels: [p_oil_supply_kpa], rate_per_s: 50, duration_s: 2}],
     expect: [{value: p_oil_supply_kpa, above: 350, after_s: 1.9, for_s: 0.1}]}
  - {name: noise, duration_s: 3,
     inject: [{id: noise, kind: noise, channels: [torque_knm], sigma: 2.0, duration_s: 2}],
     expect: [{value: torque_knm, within: [16.0, 19.2], how: mean, after_s: 0.5, for_s: 1.5},
              {value: plant.torque_knm, within: [17.0, 18.2], after_s: 0.5, for_s: 1.5}]}
  - {name: dropout, duration_s: 3,
     inject: [{id: dropout, kind: dropout, channels: [p_fuel_supply_kpa], hold_last: true,
               duration_s: 2}],
     expect: [{value: p_fuel_supply_kpa, above: 0, after_s: 0.5, for_s: 1.5}]}
  - {name: open 4-20 mA loop, duration_s: 3,
     inject: [{id: open, kind: open_circuit, channels: [p_oil_bearing_1_kpa], duration_s: 2}],
     expect: [{value: p_oil_bearing_1_kpa, below: 0, after_s: 0.5, for_s: 1.5}]}
  - {name: saturated ADC, duration_s: 3,
     inject: [{id: saturation, kind: saturation, channels: [t_exhaust_01_c], duration_s: 2}],
     expect: [{value: t_exhaust_01_c, above: 790, after_s: 0.5, for_s: 1.5}]}
  - {name: disagreeing pickup, duration_s: 3,
     inject: [{id: disagree, kind: disagreement, channels: [n_fr_pickup_3_rpm], delta: 300, duration_s: 2}],
     expect: [{value: n_fr_pickup_3_rpm, within: [6700, 6900], after_s: 0.5, for_s: 1.5},
              {value: n_fr_pickup_2_rpm, within: [6400, 6600], after_s: 0.5, for_s: 1.5}]}
