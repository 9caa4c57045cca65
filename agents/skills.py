"""Motion skills every brain shares: walk to a pose, get behind the ball and grab it, turn
with the ball, kick. Each takes the robot's view of the moment and returns one
MotorCommand; none keeps state, so a brain can switch skills at any tick.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from bus.messages import MotorAction, MotorCommand, Percept
from field_sim.geometry import (
    BALL_DECELERATION,
    FIELD_HALF_X,
    FIELD_HALF_Y,
    GRAB_REACH,
    HOLD_DISTANCE,
    KICKS,
    Goal,
    attack_sign,
    wrap_angle,
)

Point = tuple[float, float]

# Close enough to a target position, and to a heading, to call it reached.
POSITION_TOLERANCE = 80.0
HEADING_TOLERANCE = 0.12
# A grab is tried once the ball is this near the hold point (the world allows GRAB_REACH).
GRAB_DISTANCE = GRAB_REACH * 0.6
# Approaching from the wrong side, first go round to this far behind the ball.
BEHIND_MARGIN = 260.0
TURN_GAIN = 3.0
# Where in the goal mouth a shot may aim (the posts are at +-400).
SHOT_AIMS = (-330.0, -165.0, 0.0, 165.0, 330.0)


@dataclass(frozen=True)
class View:
    """What a skill needs from a percept, in the robot's name."""

    robot: str
    tick: int
    time: float
    pose: tuple[float, float, float]
    ball: Point
    ball_velocity: Point
    ball_seen: bool
    holding: bool

    @staticmethod
    def of(percept: Percept) -> View:
        b = percept.ball
        return View(
            percept.robot,
            percept.tick,
            percept.time,
            percept.pose,
            (b.x, b.y),
            (b.vx, b.vy),
            b.seen,
            percept.holding_ball,
        )

    @property
    def position(self) -> Point:
        return (self.pose[0], self.pose[1])

    def distance_to(self, point: Point) -> float:
        return math.dist(self.position, point)

    def command(self, action: MotorAction, **fields: object) -> MotorCommand:
        return MotorCommand(
            sender=self.robot,
            time=self.time,
            tick=self.tick,
            action=action,
            **fields,  # type: ignore[arg-type]
        )


def heading_to(origin: Point, target: Point) -> float:
    return math.atan2(target[1] - origin[1], target[0] - origin[0])


def goal_centre(defending: Goal) -> Point:
    """The centre of the goal a team attacks."""
    return (attack_sign(defending) * FIELD_HALF_X, 0.0)


def ball_rest(view: View) -> Point:
    """Where the ball will stop if nobody touches it (it slows at a constant rate)."""
    vx, vy = view.ball_velocity
    speed = math.hypot(vx, vy)
    if view.holding or speed < 1.0:
        return view.ball
    roll = speed * speed / (2.0 * BALL_DECELERATION)
    return (view.ball[0] + vx / speed * roll, view.ball[1] + vy / speed * roll)


def shot_target(ball: Point, opponents: Sequence[Point], defending: Goal) -> Point:
    """The point of the attacked goal mouth farthest from any opponent in the way."""
    gx = attack_sign(defending) * FIELD_HALF_X
    best: tuple[float, float, Point] | None = None
    for y in SHOT_AIMS:
        target = (gx, y)
        length = math.dist(ball, target)
        ux, uy = (target[0] - ball[0]) / length, (target[1] - ball[1]) / length
        clearance = math.inf
        for ox, oy in opponents:
            along = (ox - ball[0]) * ux + (oy - ball[1]) * uy
            if 0.0 < along < length:
                clearance = min(clearance, abs(-(ox - ball[0]) * uy + (oy - ball[1]) * ux))
        key = (min(clearance, 1e6), -abs(y), target)
        if best is None or key[:2] > best[:2]:
            best = key
    assert best is not None
    return best[2]


def clamp_to_field(point: Point, margin: float = 100.0) -> Point:
    return (
        max(-FIELD_HALF_X + margin, min(FIELD_HALF_X - margin, point[0])),
        max(-FIELD_HALF_Y + margin, min(FIELD_HALF_Y - margin, point[1])),
    )


def go_to(view: View, target: Point, heading: float | None = None) -> MotorCommand:
    """Walk to `target`, ending with `heading` (default: facing the ball)."""
    if heading is None:
        heading = heading_to(target, view.ball) if math.dist(target, view.ball) > 1 else 0.0
    return view.command("goto", target=(target[0], target[1], heading))


def stand(view: View, face: Point | None = None) -> MotorCommand:
    """Stay put, turning to face `face` (default: the ball)."""
    look = view.ball if face is None else face
    return turn_to(view, heading_to(view.position, look))


def turn_to(view: View, heading: float) -> MotorCommand:
    error = wrap_angle(heading - view.pose[2])
    return view.command("walk", omega=TURN_GAIN * error)


def facing(view: View, heading: float, tolerance: float = HEADING_TOLERANCE) -> bool:
    return abs(wrap_angle(heading - view.pose[2])) <= tolerance


def hold_point(view: View) -> Point:
    x, y, theta = view.pose
    return (x + HOLD_DISTANCE * math.cos(theta), y + HOLD_DISTANCE * math.sin(theta))


def get_ball(view: View, heading: float) -> MotorCommand:
    """Come at the ball from behind along `heading`, then grab it (retrying after a slip)."""
    if view.holding:
        return turn_to(view, heading)
    if math.dist(hold_point(view), view.ball) <= GRAB_DISTANCE:
        return view.command("grab")
    bx, by = view.ball
    ux, uy = math.cos(heading), math.sin(heading)
    along = (view.pose[0] - bx) * ux + (view.pose[1] - by) * uy  # < 0: behind the ball
    if along > -0.8 * HOLD_DISTANCE:
        reach = HOLD_DISTANCE + BEHIND_MARGIN
        behind = (bx - reach * ux, by - reach * uy)
        return go_to(view, detour(view, behind, view.ball), heading)
    return go_to(view, (bx - HOLD_DISTANCE * ux, by - HOLD_DISTANCE * uy), heading)


def detour(view: View, target: Point, obstacle: Point) -> Point:
    """A waypoint round `obstacle` (the ball) when it lies between the robot and `target`."""
    rx, ry = view.position
    tx, ty = target
    dx, dy = tx - rx, ty - ry
    length = math.hypot(dx, dy)
    if length < 1:
        return target
    ox, oy = obstacle[0] - rx, obstacle[1] - ry
    u = (ox * dx + oy * dy) / length
    v = (-ox * dy + oy * dx) / length
    if 0 < u < length and abs(v) < HOLD_DISTANCE + 60:
        side = -1.0 if v > 0 else 1.0
        nx, ny = -dy / length, dx / length
        return (
            obstacle[0] + side * nx * (HOLD_DISTANCE + 120),
            obstacle[1] + side * ny * (HOLD_DISTANCE + 120),
        )
    return target


def kick_heading(kind: str, ball_direction: float) -> float:
    """The heading that sends a `kind` kick along `ball_direction`."""
    return wrap_angle(ball_direction - KICKS[kind].angle)


def aim_and_kick(
    view: View, kind: str, ball_direction: float, distance: float | None = None
) -> MotorCommand:
    """Turn with the ball until the kick goes along `ball_direction`, then kick."""
    heading = kick_heading(kind, ball_direction)
    if not facing(view, heading):
        return turn_to(view, heading)
    return view.command("kick", kick=kind, kick_distance=distance)
