"""A frozen picture of everything that moves: what determinism is checked against."""

from __future__ import annotations

from dataclasses import dataclass

import pymunk


@dataclass(frozen=True)
class BodyState:
    """One body's exact pose and velocity (raw pymunk values: theta is not wrapped)."""

    name: str
    x: float
    y: float
    theta: float
    vx: float
    vy: float
    omega: float


@dataclass(frozen=True)
class WorldSnapshot:
    """Everything that moves, at the start of tick `tick`; equal snapshots mean equal worlds."""

    tick: int
    trial: int
    ball: BodyState
    robots: tuple[BodyState, ...]
    holder: str | None
    in_play: bool


def body_state(name: str, body: pymunk.Body) -> BodyState:
    x, y = body.position
    vx, vy = body.velocity
    return BodyState(name, x, y, body.angle, vx, vy, body.angular_velocity)
