"""The bench's protection system's schema (the system itself runs in the runtime)."""
