"""Fieldbus endpoints: adapters that only translate between the registry and a bus."""
