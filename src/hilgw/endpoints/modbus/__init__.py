"""Modbus: the register map generated from the registry, and (later) the server."""
