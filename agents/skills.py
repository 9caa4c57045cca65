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
    BALL_HOLDING_LIMIT,
    BALL_RADIUS,
    CARPET_HALF_X,
    CARPET_HALF_Y,
    FIELD_HALF_X,
    FIELD_HALF_Y,
    GOAL_HALF_WIDTH,
    GRAB_REACH,
    HOLD_DISTANCE,
    KICKS,
    PASS_MIN_DISTANCE,
    PENALTY_DEPTH,
    ROBOT_LENGTH,
    ROBOT_WIDTH,
    Goal,
    attack_sign,
    in_penalty_area,
    other_goal,
    wrap_angle,
)

Point = tuple[float, float]

# Close enough to a target position, and to a heading, to call it reached.
POSITION_TOLERANCE = 80.0
HEADING_TOLERANCE = 0.12
# A kick waits until the robot faces its direction this closely (the kick itself strays by
# about 0.1 rad, `geometry.KICKS`: a looser aim would add to that).
AIM_TOLERANCE = 0.04
# A grab is tried once the ball is this near the hold point (the world allows GRAB_REACH).
GRAB_DISTANCE = GRAB_REACH * 0.85
# A ball rolling this fast (mm/s) within acos(PUSH_ALIGNED) of the robot's heading, and seen
# within PUSH_NEAR of its hold point, is being pushed by it (`pushing`).
PUSH_SPEED = (40.0, 350.0)
PUSH_ALIGNED = math.cos(math.radians(30.0))
PUSH_NEAR = GRAB_REACH + 100.0
# Approaching from the wrong side, first go round to this far behind the ball.
BEHIND_MARGIN = 260.0
# A robot's centre stays this far inside the carpet's edge (a wall): half its length and a
# little, so that it can stand there whichever way it faces.
WALL_CLEARANCE = ROBOT_LENGTH / 2 + 50.0
TURN_GAIN = 3.0
MIN_TURN_RATE = 0.3
# A robot holding the ball kicks once it has held it this long, aimed or not: the league's
# ball-holding rule (BALL_HOLDING_LIMIT) would make it let go a moment later.
KICK_BY = BALL_HOLDING_LIMIT - 0.4

# A kick moving the ball forward stops this far in front of the goalie's area.
AREA_MARGIN = 400.0

# A body across the first BLOCK_LENGTH of a kick's roll is in its way (farther on, the ball
# has strayed and the body moved); turning before kicking ("they try to avoid opponents
# (turning before kicking ...)", paper §6) tries headings up to MAX_SIDESTEP either side, in
# steps of SIDESTEP. Only opponents within NEAR_BALL of the ball count, here and in the
# reactive player's decisions (the paper's "approximately 40 cm away at most", §6.3.1).
BLOCK_LENGTH = 700.0
SIDESTEP = math.radians(15.0)
MAX_SIDESTEP = math.radians(90.0)
NEAR_BALL = 400.0

# Where in the goal mouth a shot may aim (the posts are at +-400), every 20 mm.
SHOT_AIMS = tuple(float(y) for y in range(-340, 341, 20))
# Half the width an opponent's body may block across a shot: more than half its width,
# since it is not always square to the ball (half its length is 150).
BODY_HALF_WIDTH = ROBOT_WIDTH / 2 + 40.0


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
    # The robot tried a grab last tick, does not hold the ball, and its estimates are
    # uncertain: it stands a tick before grabbing again, its estimates sharpening (`get_ball`).
    grab_missed: bool = False
    # σ (mm, per axis) of the brain's estimates of the opponents' positions (0: as seen).
    opponent_sigma: float = 0.0
    # mm/s²: how the robot believes the carpet slows a free ball (its calibration: the
    # world profile's `ball.deceleration`).
    carpet: float = BALL_DECELERATION

    @staticmethod
    def of(percept: Percept, carpet: float = BALL_DECELERATION) -> View:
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
            carpet=carpet,
        )

    @property
    def position(self) -> Point:
        return (self.pose[0], self.pose[1])

    def distance_to(self, point: Point) -> float:
        return math.dist(self.position, point)

    def command(self, action: MotorAction, **fields: object) -> MotorCommand:
        """`action` in this robot's name at this tick. A go-to says which pose it was chosen
        from (the view's, which is what the robot believes), so that the world walks the
        robot from where it truly is by the offset it meant."""
        if action == "goto":
            fields.setdefault("believed", self.pose)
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
    roll = speed * speed / (2.0 * view.carpet)
    return (view.ball[0] + vx / speed * roll, view.ball[1] + vy / speed * roll)


def shot_target(ball: Point, opponents: Sequence[Point], defending: Goal) -> Point:
    """The point of the attacked goal mouth a shot from `ball` should aim at: the one whose
    line keeps the widest angle from the posts and from every opponent's body in the way
    (the goalie, mostly), the nearer the centre on a tie. A kick strays by a few degrees,
    so an angle, not a distance, is what keeps a shot in."""
    gx = attack_sign(defending) * FIELD_HALF_X
    best: tuple[float, float, Point] | None = None
    for y in SHOT_AIMS:
        target = (gx, y)
        length = math.dist(ball, target)
        if length < 1.0:
            return target
        ux, uy = (target[0] - ball[0]) / length, (target[1] - ball[1]) / length
        # Room to the nearer post, as an angle seen from the ball.
        margin = (GOAL_HALF_WIDTH - BALL_RADIUS - abs(y)) / length
        for ox, oy in opponents:
            along = (ox - ball[0]) * ux + (oy - ball[1]) * uy
            if 0.0 < along < length + BODY_HALF_WIDTH:
                side = abs(-(ox - ball[0]) * uy + (oy - ball[1]) * ux)
                margin = min(margin, (side - BODY_HALF_WIDTH - BALL_RADIUS) / max(along, 1.0))
        key = (round(margin, 4), -abs(y), target)
        if best is None or key[:2] > best[:2]:
            best = key
    assert best is not None
    return best[2]


def short_of_area(ball: Point, direction: float, kind: str, defending: Goal) -> float | None:
    """The roll that stops a `kind` kick from `ball` along `direction` AREA_MARGIN in front
    of the attacked penalty area, if its full roll would end inside it; else None. A ball
    that comes to rest in the goalie's area is the goalie's (CMDash'06's low-level kicks
    are the same for both approaches: the pass kick's adjustable strength)."""
    spec = KICKS[kind]
    roll = spec.distance * (1.0 + 2.0 * spec.distance_sd)  # a long one, not the mean
    end = (ball[0] + roll * math.cos(direction), ball[1] + roll * math.sin(direction))
    if not in_penalty_area(end[0], end[1], other_goal(defending)):
        return None
    front = attack_sign(defending) * (FIELD_HALF_X - PENALTY_DEPTH - AREA_MARGIN)
    dx = math.cos(direction) * attack_sign(defending)
    if dx <= 0.1:
        return None
    short = (front - ball[0]) * attack_sign(defending) / dx
    return short if short >= PASS_MIN_DISTANCE else None


def stays_in(start: Point, heading: float, distance: float) -> bool:
    """Whether a ball rolling `distance` from `start` along `heading` ends on the field, with
    a 100 mm margin."""
    x = start[0] + distance * math.cos(heading)
    y = start[1] + distance * math.sin(heading)
    return abs(x) < FIELD_HALF_X - 100.0 and abs(y) < FIELD_HALF_Y - 100.0


def body_across(start: Point, heading: float, body: Point, slack: float = 0.0) -> bool:
    """Whether a robot whose centre is at `body` stands across the first BLOCK_LENGTH of a
    kick from `start` along `heading`; with `slack`, taken that much farther from the line
    (an estimate's doubt about it)."""
    ux, uy = math.cos(heading), math.sin(heading)
    bx, by = body[0] - start[0], body[1] - start[1]
    along = bx * ux + by * uy
    side = abs(-bx * uy + by * ux) + slack
    return 0.0 < along < BLOCK_LENGTH and side < BODY_HALF_WIDTH + BALL_RADIUS


def body_in_the_way(
    ball: Point, heading: float, opponents: Sequence[Point], slack: float = 0.0
) -> bool:
    """Whether an opponent within NEAR_BALL of the ball stands across the first stretch of a
    kick from `ball` along `heading` (`body_across`, with its `slack`)."""
    return any(
        math.dist(o, ball) <= NEAR_BALL and body_across(ball, heading, o, slack) for o in opponents
    )


def heading_past(
    ball: Point, heading: float, opponents: Sequence[Point], facing_now: float
) -> float | None:
    """Turning before kicking: `heading` if no opponent within NEAR_BALL of the ball stands
    across its first stretch, else the nearest heading within MAX_SIDESTEP that passes them
    all and whose forward kick stays on the field (of two, the one nearer `facing_now`, the
    robot's heading); None when every one is blocked."""
    near = [o for o in opponents if math.dist(o, ball) <= NEAR_BALL]
    roll = KICKS["forward"].distance
    for step in range(round(MAX_SIDESTEP / SIDESTEP) + 1):
        turns = sorted(
            {step * SIDESTEP, -step * SIDESTEP},
            key=lambda turn: abs(wrap_angle(heading + turn - facing_now)),
        )
        for turn in turns:
            candidate = heading + turn
            if body_in_the_way(ball, candidate, near):
                continue
            if step == 0 or stays_in(ball, candidate, roll):
                return candidate
    return None


def clamp_to_field(point: Point, margin: float = 100.0) -> Point:
    return (
        max(-FIELD_HALF_X + margin, min(FIELD_HALF_X - margin, point[0])),
        max(-FIELD_HALF_Y + margin, min(FIELD_HALF_Y - margin, point[1])),
    )


def within_reach(point: Point) -> Point:
    """The nearest point to `point` that a robot's centre can reach (not in or behind the
    carpet's wall)."""
    limit_x, limit_y = CARPET_HALF_X - WALL_CLEARANCE, CARPET_HALF_Y - WALL_CLEARANCE
    return (max(-limit_x, min(limit_x, point[0])), max(-limit_y, min(limit_y, point[1])))


def reachable(point: Point) -> bool:
    return within_reach(point) == point


def go_to(view: View, target: Point, heading: float | None = None) -> MotorCommand:
    """Walk to `target`, ending with `heading` (default: facing the ball), as seen from the
    pose the robot believes it has (`View.command`). A target in or behind the wall is
    taken to the nearest point before it: a robot pressing on a wall never gets there."""
    target = within_reach(target)
    if heading is None:
        heading = heading_to(target, view.ball) if math.dist(target, view.ball) > 1 else 0.0
    return view.command("goto", target=(target[0], target[1], heading))


def stand(view: View, face: Point | None = None) -> MotorCommand:
    """Stay put, turning to face `face` (default: the ball)."""
    look = view.ball if face is None else face
    return turn_to(view, heading_to(view.position, look))


def turn_to(view: View, heading: float) -> MotorCommand:
    error = wrap_angle(heading - view.pose[2])
    omega = TURN_GAIN * error
    if abs(error) > AIM_TOLERANCE / 2:
        # The last few degrees at a walking pace, not a crawl (a kick waits for them).
        omega = math.copysign(max(abs(omega), MIN_TURN_RATE), error)
    return view.command("walk", omega=omega)


def facing(view: View, heading: float, tolerance: float = HEADING_TOLERANCE) -> bool:
    return abs(wrap_angle(heading - view.pose[2])) <= tolerance


def hold_point(view: View) -> Point:
    x, y, theta = view.pose
    return (x + HOLD_DISTANCE * math.cos(theta), y + HOLD_DISTANCE * math.sin(theta))


def pushing(view: View) -> bool:
    """The robot walks the ball ahead of its chest: the ball rolls at a walking pace along
    the robot's heading, near its hold point. It touches the ball, whatever the estimates say
    of the distance (with noisy ones, a ball seen a little out of reach is pushed along)."""
    vx, vy = view.ball_velocity
    speed = math.hypot(vx, vy)
    if not PUSH_SPEED[0] <= speed <= PUSH_SPEED[1]:
        return False
    theta = view.pose[2]
    along = (vx * math.cos(theta) + vy * math.sin(theta)) / speed
    return along >= PUSH_ALIGNED and math.dist(hold_point(view), view.ball) <= PUSH_NEAR


def get_ball(view: View, heading: float) -> MotorCommand:
    """Come at the ball from behind along `heading`, then grab it (retrying after a slip).
    A ball by the wall whose far side along `heading` no robot can reach is come at from
    where the robot is (it turns with the ball afterwards)."""
    if view.holding:
        return turn_to(view, heading)
    near = math.dist(hold_point(view), view.ball) <= GRAB_DISTANCE or pushing(view)
    if near and view.grab_missed:
        # Grabbed at air: the estimates are off by more than the reach, and a grab at once
        # would miss the same way. Standing a tick, the pose filter averages its samples
        # against the robot's own command, as the ball filter does a still ball's, so the
        # next grab is aimed on sharper estimates (and once they no longer put the ball in
        # reach, the robot walks to it); a step in (the reply before the pose filter
        # averaged) walked blind.
        return stand(view)
    if near:
        return view.command("grab")
    bx, by = view.ball
    ux, uy = math.cos(heading), math.sin(heading)
    reach = HOLD_DISTANCE + BEHIND_MARGIN
    if not reachable((bx - reach * ux, by - reach * uy)) and view.distance_to(view.ball) > 1.0:
        heading = heading_to(view.position, view.ball)
        ux, uy = math.cos(heading), math.sin(heading)
    along = (view.pose[0] - bx) * ux + (view.pose[1] - by) * uy  # < 0: behind the ball
    if along > -0.8 * HOLD_DISTANCE:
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
        waypoints = [
            (
                obstacle[0] + s * nx * (HOLD_DISTANCE + 120),
                obstacle[1] + s * ny * (HOLD_DISTANCE + 120),
            )
            for s in (side, -side)
        ]
        # Round the side away from the robot's offset, unless a wall is there.
        return next((w for w in waypoints if reachable(w)), waypoints[0])
    return target


def kick_heading(kind: str, ball_direction: float) -> float:
    """The heading that sends a `kind` kick along `ball_direction`."""
    return wrap_angle(ball_direction - KICKS[kind].angle)


def aim_and_kick(
    view: View, kind: str, ball_direction: float, distance: float | None = None
) -> MotorCommand:
    """Turn with the ball until the kick goes along `ball_direction`, then kick."""
    heading = kick_heading(kind, ball_direction)
    if not facing(view, heading, AIM_TOLERANCE):
        return turn_to(view, heading)
    return view.command("kick", kick=kind, kick_distance=distance)


class HoldClock:
    """How long the robot has held the ball (brains keep one: skills keep no state). One
    robot has one: the league's limit counts from the grab, whatever the robot's plans did
    meanwhile (a case aborted, another retrieved, the default play in between)."""

    def __init__(self) -> None:
        self.since: float | None = None

    def reset(self) -> None:
        self.since = None

    def update(self, view: View) -> None:
        if not view.holding:
            self.since = None
        elif self.since is None:
            self.since = view.time

    def must_kick(self, view: View) -> bool:
        return self.since is not None and view.time - self.since >= KICK_BY
