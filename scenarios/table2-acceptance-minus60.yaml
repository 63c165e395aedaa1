# Table 2 at -60 °C: the same program; speeds convert to 3,870 / 4,386 / 4,902 / 5,332 /
# 5,590 / 5,788 rpm by n = n_15 * sqrt(T/288.15 K), torque bands stay.
extends: table2-acceptance.yaml
name: Table 2 acceptance test program at -60 °C
ambient_c: -60
