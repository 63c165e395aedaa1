"""The measuring channels: physical quantity -> sensor -> conditioning -> ADC -> code.

The channel registry built here is the neutral middle between the plant and the CAN,
Modbus and Zenoh endpoints: they read it, it knows nothing of them.
"""
