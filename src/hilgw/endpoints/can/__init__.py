"""CAN: the frame layout generated from the registry, the DBC, and (later) the endpoint."""
