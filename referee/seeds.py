"""Trial seeds: one per (run seed, scenario, approach, trial number), whoever plays it.

`cbrsoccer run` (over Zenoh) and `cbrsoccer experiment` (in process, on any number of
workers) derive the same seed for the same trial, so their trials can be compared and an
experiment gives the same rows whatever its worker count.
"""

from __future__ import annotations

import hashlib

import numpy as np


def trial_seed(run_seed: int, scenario: str, approach: str, number: int) -> int:
    """A 63-bit seed for one trial; stable across processes, machines and Python versions."""
    # str hash() is salted per process, so the names go through a fixed digest instead.
    names = hashlib.sha256(f"{scenario}\0{approach}".encode()).digest()
    entropy = [run_seed, int.from_bytes(names[:8], "little"), number]
    state = np.random.SeedSequence(entropy).generate_state(2, dtype=np.uint32)
    return (int(state[0]) << 31) ^ int(state[1])
