"""Hall security: the PKI, who may do what, and the Zenoh settings that enforce it."""
