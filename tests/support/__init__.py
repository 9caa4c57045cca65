"""Helpers shared by the integration tests and benchmarks: real processes on loopback."""
