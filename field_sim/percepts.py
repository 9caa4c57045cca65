"""What each robot is told about the world, and the hook that makes it imperfect.

The paper's simulator was noiseless (§6.2), so the true percept is the default. A
NoiseModel (the chaos package's localisation noise) turns the truth into what the robot
believes it sees; it draws from a generator of its own so that noise never changes the
physics' random stream.
"""

from __future__ import annotations

from typing import Any, Final, Protocol, TypeVar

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
    seen = made(BallPercept, {"x": bx, "y": by, "vx": bvx, "vy": bvy, "seen": True, "age": 0.0})
    return made(
        Percept,
        {
            "sender": SIMULATOR_NAME,
            "time": time,
            "tick": tick,
            "trial": trial,
            "robot": robot,
            "pose": pose,
            "ball": seen,
            "holding_ball": holding_ball,
            "opponents": opponents,
            "playing": playing,
        },
    )


T = TypeVar("T")
_new: Final = object.__new__
_set: Final = object.__setattr__


def made(cls: type[T], fields: dict[str, Any]) -> T:
    """A frozen message class from every one of its fields, without its `__init__`, which
    only stores them, one `object.__setattr__` each (the simulator makes four percepts a
    tick, on the lockstep's critical path; tests/field_sim/test_percepts.py checks that the
    result equals the constructor's)."""
    made = _new(cls)
    _set(made, "__dict__", fields)
    return made
