"""Fault plans, faulty transport, process faults, noise, invariant checkers, reports."""
