"""Zenoh: the key expressions generated from the registry, and (later) the session."""
