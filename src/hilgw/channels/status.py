"""Status bits of a channel reading (0: good). Fieldbus endpoints carry them as they are."""

STATUS_OK = 0
STATUS_FAULT_LOW = 1  # NE43: loop current below 3.6 mA (open circuit, sensor fault)
STATUS_FAULT_HIGH = 2  # NE43: loop current above 21 mA (short circuit)
STATUS_SATURATED = 4  # the ADC or the encoding clipped the value
STATUS_STALE = 8  # no new sample yet (set by endpoints)
