"""hilgw: a fieldbus gateway emulator for controller-in-the-loop testing of gas-turbine benches.

Data flow: plant (pure physics) -> channels (measuring chain) -> endpoints (CAN, Modbus,
Zenoh) <- controller commands, driven by one runtime and steered by scenarios.
"""

__version__ = "0.1.0"
