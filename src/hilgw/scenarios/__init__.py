"""Scenarios: the test programs that steer the bench (a timeline of steps for now)."""
