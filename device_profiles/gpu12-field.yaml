# The field gas pumping unit of eq. 8: the compressor load folded into the static
# characteristic n_FRZ = f4(N_E), the compressor's operating line through the unit's
# measured points: Table 1 (3,790 kW at 4,500 rpm, 12 MW at 6,500, 13,332 kW at 6,730)
# and the Table-2 modes at this engine's powers (f3: n_T 10,000 / 10,250 / 10,500 rpm give
# 6,200 / 8,022 / 10,343 kW at 5,100 / 5,700 / 6,200 rpm). A pure cube law through the
# nominal point (the earlier f4) misses Table 1's own 3,790 kW at 4,500 rpm (4,427 rpm)
# and put mode 10,000 at 5,216 rpm, outside its 5,000-5,200 band: a pipeline compressor's
# line is steeper than N ~ n^3 at low speed (the static head of the pipeline). Outside the
# measured points the line continues as a cube law. No loading device; the governor sets
# the engine's mode.
extends: bases/gpu12-base   # the engine, its channels, the runtime commands and trips
bench:
  id: gpu12-field
  name: GPU 12 MW engine driving its gas compressor (eq. 8)
  description: Field model of the same engine; the speed follows the power.
engine:
  model: field            # eq. 8: the base's engine with the compressor's characteristic
  free_turbine: null      # eq. 8 has no free-turbine balance of its own (null: not inherited)
  field_unit:
    f4_speed:               # corrected N_E [kW] -> n_FRZ [rpm]: the measured operating line
      x: [0, 500, 1000, 2000, 3790, 6200, 8022, 10343, 12000, 13332, 15000, 18535]
      y: [0, 2278, 2870, 3616, 4500, 5100, 5700, 6200, 6500, 6730, 7000, 7511]
    t_nfr_s_per_rpm: 0.0008   # eq. 8's T_NFR: about 5 s time constant at 6,500 rpm
    inertia_kg_m2: 50.0
    n_floor_rpm: 300.0
# No loading device, so none of its channels, commands or trips: the base's engine
# channels, runtime commands (the loading ones are accepted and unused) and trips apply.
