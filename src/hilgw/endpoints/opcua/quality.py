"""A channel's status bits as an OPC UA StatusCode (pure: the codes as numbers).

OPC UA Part 8 §6.3.2 (data access status codes) and Part 4 §7.39:

- ``STATUS_FAULT_LOW`` / ``STATUS_FAULT_HIGH`` (NE43: the loop current below 3.6 mA or
  above 21 mA, an open or a short circuit): the sensor failed, **BadSensorFailure**;
- ``STATUS_STALE`` before the channel's first sample: **BadWaitingForInitialData**
  (no value yet); after it (a stale fault, a channel not refreshed): the value is the
  last one the source gave, **UncertainLastUsableValue**;
- ``STATUS_SATURATED`` (the ADC or the encoding clipped): the value is outside the
  range the channel measures, **UncertainEngineeringUnitsExceeded**;
- otherwise **Good**. Bad wins over Uncertain, and a stale reading over a saturated one.
"""

from __future__ import annotations

from hilgw.channels.status import (
    STATUS_FAULT_HIGH,
    STATUS_FAULT_LOW,
    STATUS_SATURATED,
    STATUS_STALE,
)

GOOD = 0x00000000
BAD_SENSOR_FAILURE = 0x808C0000
BAD_WAITING_FOR_INITIAL_DATA = 0x80320000
UNCERTAIN_LAST_USABLE_VALUE = 0x40900000
UNCERTAIN_ENGINEERING_UNITS_EXCEEDED = 0x40940000
BAD_OUT_OF_RANGE = 0x803C0000
BAD_USER_ACCESS_DENIED = 0x801F0000
BAD_TYPE_MISMATCH = 0x80740000
BAD_RESOURCE_UNAVAILABLE = 0x80040000


def status_code(bits: int, sampled: bool) -> int:
    """The StatusCode of a reading with status ``bits``; ``sampled``: it had a sample."""
    if bits & (STATUS_FAULT_LOW | STATUS_FAULT_HIGH):
        return BAD_SENSOR_FAILURE
    if bits & STATUS_STALE:
        return UNCERTAIN_LAST_USABLE_VALUE if sampled else BAD_WAITING_FOR_INITIAL_DATA
    if not sampled:
        return BAD_WAITING_FOR_INITIAL_DATA
    if bits & STATUS_SATURATED:
        return UNCERTAIN_ENGINEERING_UNITS_EXCEEDED
    return GOOD
