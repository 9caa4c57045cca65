"""One simulated robot: its pymunk body and what its walking engine is doing."""

from __future__ import annotations

import math

from field_sim import geometry
from field_sim.bodies import RobotBody
from field_sim.geometry import STANDING


class SimRobot:
    """A robot on the field: body handles, its team and its current walk or go-to target."""

    __slots__ = ("body", "legs", "name", "shape", "target", "team", "walk")

    def __init__(self, parts: RobotBody) -> None:
        self.name = parts.name
        self.team = parts.name.split("-", 1)[0]
        self.body = parts.body
        self.shape = parts.shape
        self.legs = parts.legs
        # Raw commanded body rates; clipped each tick, since the limit depends on the ball.
        self.walk = STANDING
        self.target: tuple[float, float, float] | None = None

    def stand(self) -> None:
        self.walk = STANDING
        self.target = None

    def pose(self) -> tuple[float, float, float]:
        x, y = self.body.position
        return (x, y, geometry.wrap_angle(self.body.angle))

    def hold_point(self) -> tuple[float, float]:
        """Where a held ball's centre is: HOLD_DISTANCE ahead of the robot's centre."""
        x, y = self.body.position
        angle = self.body.angle
        return (
            x + geometry.HOLD_DISTANCE * math.cos(angle),
            y + geometry.HOLD_DISTANCE * math.sin(angle),
        )

    def hold_point_velocity(self) -> tuple[float, float]:
        vx, vy = self.body.velocity
        omega = self.body.angular_velocity
        angle = self.body.angle
        rx = geometry.HOLD_DISTANCE * math.cos(angle)
        ry = geometry.HOLD_DISTANCE * math.sin(angle)
        return (vx - omega * ry, vy + omega * rx)

    def reaches(self, x: float, y: float) -> bool:
        """True when a ball centred at (x, y) is within grabbing (or kicking) reach."""
        hx, hy = self.hold_point()
        return math.hypot(x - hx, y - hy) <= geometry.GRAB_REACH
