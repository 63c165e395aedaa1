"""The device profile: the one description of a bench from which everything is built."""
