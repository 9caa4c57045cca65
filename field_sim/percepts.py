"""What each robot is told about the world, and the hook that makes it imperfect.

The paper's simulator was noiseless (§6.2), so the true percept is the default. A
NoiseModel (the chaos package's localisation noise) turns the truth into what the robot
believes it sees; it draws from a generator of its own so that noise never changes the
physics' random stream.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from bus.messages import BallPercept, Percept, RobotReport

SIMULATOR_NAME = "field_sim"


class NoiseModel(Protocol):
    def perceive(self, truth: Percept, rng: np.random.Generator) -> Percept:
        """The percept the robot gets instead of `truth`."""
        ...


def true_percept(
    *,
    robot: str,
    pose: tuple[float, float, float],
    ball: tuple[float, float, float, float],
    holding_ball: bool,
    opponents: tuple[RobotReport, ...],
    tick: int,
    trial: int,
    time: float,
    playing: bool,
) -> Percept:
    """The exact view of `robot`: `ball` is (x, y, vx, vy)."""
    bx, by, bvx, bvy = ball
    return Percept(
        sender=SIMULATOR_NAME,
        time=time,
        tick=tick,
        trial=trial,
        robot=robot,
        pose=pose,
        ball=BallPercept(bx, by, bvx, bvy, seen=True),
        holding_ball=holding_ball,
        opponents=opponents,
        playing=playing,
    )
