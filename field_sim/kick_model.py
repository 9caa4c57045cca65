"""How a kick launches the ball, and how the carpet brings it to rest.

The kick table (geometry.KICKS) gives each kick a mean roll and a direction relative to the
robot's heading, both with a spread. The simulator rolls the ball with a constant
deceleration applied once per physics substep, so the launch speed is chosen by inverting
that discrete roll exactly: an undisturbed ball stops at the drawn distance, not at the
continuous v²/2a approximation of it. That exactness is what keeps the simulated end points
inside the case base's fuzzy trajectories.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from field_sim import geometry
from field_sim.profile import WorldProfile


@dataclass(frozen=True)
class KickLaunch:
    """One drawn kick: the global direction the ball leaves in, its roll and launch speed."""

    kind: str
    direction: float
    distance: float
    speed: float


@dataclass(frozen=True)
class KickModel:
    """The kick table's noise plus the carpet's rolling friction.

    `spread` scales every spread of the table: 1 is the table, 0 gives exact kicks (used to
    calibrate the roll). Both draws are always taken so the random stream does not depend on
    the spread. `kicks` is the table (a world profile's; default geometry.KICKS).
    """

    deceleration: float = geometry.BALL_DECELERATION
    substep: float = geometry.PHYSICS_SUBSTEP
    spread: float = 1.0
    kicks: Mapping[str, geometry.KickSpec] = field(default_factory=lambda: dict(geometry.KICKS))

    @classmethod
    def of(cls, profile: WorldProfile) -> KickModel:
        """The kicks and the carpet of a world profile."""
        return cls(deceleration=profile.ball_deceleration, kicks=profile.kick_table)

    def nominal_distance(self, kind: str, kick_distance: float | None) -> float:
        """The mean roll of a kick: a pass's requested distance (clipped), else the table's."""
        spec = self.kicks[kind]
        if kind != "pass" or kick_distance is None:
            return spec.distance
        return min(max(kick_distance, geometry.PASS_MIN_DISTANCE), geometry.PASS_MAX_DISTANCE)

    def launch(
        self,
        kind: str,
        heading: float,
        kick_distance: float | None,
        rng: np.random.Generator,
    ) -> KickLaunch:
        spec = self.kicks[kind]
        mean = self.nominal_distance(kind, kick_distance)
        direction_noise, distance_noise = rng.standard_normal(2)
        direction = geometry.wrap_angle(
            heading + spec.angle + self.spread * spec.direction_sd(mean) * float(direction_noise)
        )
        distance = max(0.0, mean * (1.0 + self.spread * spec.distance_sd * float(distance_noise)))
        return KickLaunch(kind, direction, distance, self.launch_speed(distance))

    def slowed(self, speed: float) -> float:
        """The ball's speed after one more substep on the carpet."""
        return max(0.0, speed - self.deceleration * self.substep)

    def roll_distance(self, speed: float) -> float:
        """How far a free ball launched at `speed` rolls: the sum of the substeps' moves.

        Each substep first slows the ball by a·dt and then moves it at the slowed speed,
        so the roll is dt·Σ_{k≥1} max(0, s - k·a·dt).
        """
        step = self.deceleration * self.substep
        moving = math.floor(speed / step)
        return self.substep * (moving * speed - step * moving * (moving + 1) / 2.0)

    def launch_speed(self, distance: float) -> float:
        """The speed whose discrete roll is exactly `distance` (the inverse of roll_distance)."""
        if distance <= 0.0:
            return 0.0
        step = self.deceleration * self.substep
        # The continuous roll time gives the number of moving substeps to within one or two.
        moving = max(
            1, math.floor(math.sqrt(2.0 * distance / self.deceleration) / self.substep) - 2
        )
        while True:
            speed = (distance / self.substep + step * moving * (moving + 1) / 2.0) / moving
            if speed < (moving + 1) * step:
                return speed
            moving += 1
