# Table 2 at +45 °C: speeds convert to 4,728 / 5,359 / 5,989 / 6,515 / 6,830 / 7,072 rpm.
extends: table2-acceptance.yaml
name: Table 2 acceptance test program at +45 °C
ambient_c: 45
