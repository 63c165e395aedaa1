"""Internal reference controllers, so the bench runs closed without an external controller.

The gas-turbine fuel governor acts on A_DIZ; the loading-system (dynamometer) controller
turns a loading mode into a torque demand, which a device-specific torque loop turns into
valve or excitation commands. Later an external controller may replace either loop.
"""
