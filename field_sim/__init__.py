"""The field simulator: the only authority on the true world.

Kept light on purpose: `import field_sim.geometry` must not pull in pymunk or Zenoh.
"""
