"""The field, the robots, the ball, the kicks and the walk engine, as plain constants and
pure functions.

This module imports nothing of the project and nothing but the standard library, so the
CBR engine and the robot brains can share the field's facts without pulling in pymunk or
Zenoh. Units: millimetres, radians, seconds. Origin at the centre spot; the yellow goal is
on the -x end line, the cyan goal on the +x end line.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Final, Literal

Goal = Literal["yellow", "cyan"]
GOALS: Final[tuple[Goal, Goal]] = ("yellow", "cyan")

# Field of play (inside the lines) and carpet (where robots may walk).
FIELD_HALF_X: Final = 2700.0
FIELD_HALF_Y: Final = 1800.0
CARPET_HALF_X: Final = 3000.0
CARPET_HALF_Y: Final = 2000.0

# Goals: mouth between the posts, depth behind the end line.
GOAL_HALF_WIDTH: Final = 400.0
GOAL_DEPTH: Final = 500.0
POST_RADIUS: Final = 25.0

# Penalty area in front of each goal.
PENALTY_DEPTH: Final = 650.0
PENALTY_HALF_WIDTH: Final = 650.0

# An out over the end line at most this far outside a post counts as "close" (paper §6.1.3).
CLOSE_MARGIN: Final = 250.0

BALL_RADIUS: Final = 42.5

# Sony AIBO ERS-7 class robot.
ROBOT_LENGTH: Final = 300.0
ROBOT_WIDTH: Final = 180.0
MAX_FORWARD_SPEED: Final = 300.0
MAX_SIDE_SPEED: Final = 200.0
MAX_TURN_RATE: Final = 2.0
MAX_SPEED_WITH_BALL: Final = 200.0
# The ball sits this far in front of the robot's centre when held (chest grab).
HOLD_DISTANCE: Final = ROBOT_LENGTH / 2 + BALL_RADIUS
# A grab reaches a ball whose centre is within this distance of the hold point.
GRAB_REACH: Final = 90.0
GRAB_FAILURE_PROBABILITY: Final = 0.15
# A grab at a ball another robot holds takes it only this often: a held ball sits under the
# holder's chin, and a robot cannot simply pull it away.
STEAL_PROBABILITY: Final = 0.3
# The Four-Legged League's ball-holding rule: no robot may hold the ball longer than this
# (seconds); the simulator makes a holder let go at the limit, the brains kick before it.
BALL_HOLDING_LIMIT: Final = 3.0

CONTROL_PERIOD: Final = 0.1
PHYSICS_SUBSTEP: Final = 0.01

# Fuzzy-membership and similarity thresholds of the paper (exp(-1), printed as 0.367).
THRESHOLD: Final = 0.367


def defending_goal_x(goal: Goal) -> float:
    """The x of the end line of the goal a team defends."""
    return -FIELD_HALF_X if goal == "yellow" else FIELD_HALF_X


def attack_sign(defending: Goal) -> float:
    """+1 when the team attacks towards +x (it defends yellow), else -1."""
    return 1.0 if defending == "yellow" else -1.0


def other_goal(goal: Goal) -> Goal:
    return "cyan" if goal == "yellow" else "yellow"


def in_field(x: float, y: float) -> bool:
    return -FIELD_HALF_X <= x <= FIELD_HALF_X and -FIELD_HALF_Y <= y <= FIELD_HALF_Y


def in_penalty_area(x: float, y: float, goal: Goal) -> bool:
    """True inside the penalty area in front of `goal` (the end line to 650 mm out)."""
    gx = defending_goal_x(goal)
    depth = (x - gx) * (1.0 if goal == "yellow" else -1.0)
    return 0.0 <= depth <= PENALTY_DEPTH and abs(y) <= PENALTY_HALF_WIDTH


@dataclass(frozen=True)
class KickSpec:
    """One kick of the robot and the fuzzy trajectory (paper §4.3.1) that describes it.

    The simulator draws the ball's rolling distance from a normal law of mean `distance`
    (a pass: the target distance) and relative spread `distance_sd`, and its direction
    from the robot's heading plus `angle` with spread `angle_sd` (a pass of another length
    keeps the lateral spread its end has at `distance`: `direction_sd`). The case base's
    ball-path segments use `segment()` below, so cases and simulator describe the same
    kick; a test checks that most simulated end points fall inside the segment.
    """

    name: str
    angle: float
    distance: float
    distance_sd: float
    angle_sd: float
    rmin: float
    rmax: float

    def segment_length(self, distance: float | None = None) -> float:
        """Trajectory length: the nominal roll plus three spreads, so long kicks stay inside."""
        nominal = self.distance if distance is None else distance
        return nominal * (1.0 + 3.0 * self.distance_sd)

    def direction_sd(self, distance: float) -> float:
        """The spread of the direction of a kick rolling `distance` on average: `angle_sd`
        at the table's distance; at another (a pass's), the angle whose end strays as far
        sideways, as the trajectory's radius there is the same for every length."""
        if distance <= 0.0 or distance == self.distance:
            return self.angle_sd
        return math.atan(math.tan(self.angle_sd) * self.distance / distance)


def trajectory_spread(distance: float, distance_sd: float, rmin: float, rmax: float) -> float:
    """The direction spread (rad) of a kick whose end points fill its fuzzy trajectory as
    the paper's simulator does ("the ball can end in different points within its
    trajectory", §6.2): at the nominal end the lateral spread is half the trajectory's
    radius there, so 95 % of kicks end inside the trapezoid that "covers the area of the
    field where the ball could most likely go through" (§4.3.1)."""
    length = distance * (1.0 + 3.0 * distance_sd)
    radius = rmin + (rmax - rmin) * distance / length
    return math.atan(radius / 2.0 / distance)


def _kick(
    name: str, angle: float, distance: float, sd: float, rmin: float, rmax: float
) -> KickSpec:
    spread = trajectory_spread(distance, sd, rmin, rmax)
    return KickSpec(name, angle, distance, sd, spread, rmin, rmax)


KICKS: Final[dict[str, KickSpec]] = {
    "forward": _kick("forward", 0.0, 1800.0, 0.07, 100.0, 400.0),
    "left": _kick("left", math.pi / 2, 1200.0, 0.10, 100.0, 400.0),
    "right": _kick("right", -math.pi / 2, 1200.0, 0.10, 100.0, 400.0),
    "pass": _kick("pass", 0.0, 1500.0, 0.08, 100.0, 300.0),
}
KICK_TYPES: Final = tuple(KICKS)
# Passes shorter or longer than this are not modelled by the kick.
PASS_MIN_DISTANCE: Final = 300.0
PASS_MAX_DISTANCE: Final = 3000.0


@dataclass(frozen=True)
class Segment:
    """A fuzzy ball trajectory from `start` to `end` with radii rmin (at start) and rmax."""

    start: tuple[float, float]
    end: tuple[float, float]
    rmin: float
    rmax: float

    def membership(self, qx: float, qy: float, slack: float = 0.0) -> float:
        """µ of the paper's Fig. 7: exp(-(v/ρ(u))²) for 0 ≤ u ≤ l, else 0; with `slack`, of
        the point taken that much farther from the line (an estimate's doubt about it)."""
        sx, sy = self.start
        ex, ey = self.end
        dx, dy = ex - sx, ey - sy
        length = math.hypot(dx, dy)
        if length == 0.0:
            return 0.0
        ux, uy = dx / length, dy / length
        px, py = qx - sx, qy - sy
        u = px * ux + py * uy
        if u < 0.0 or u > length:
            return 0.0
        v = abs(-px * uy + py * ux) + slack
        rho = self.rmin + (self.rmax - self.rmin) * u / length
        return math.exp(-((v / rho) ** 2))


def kick_segment(
    kind: str,
    start: tuple[float, float],
    direction: float,
    distance: float | None = None,
) -> Segment:
    """The trajectory of a kick of `kind` from `start` along the global `direction`.

    `distance` is the target distance of a pass; other kicks have a fixed roll.
    """
    spec = KICKS[kind]
    length = spec.segment_length(distance)
    end = (start[0] + length * math.cos(direction), start[1] + length * math.sin(direction))
    return Segment(start, end, spec.rmin, spec.rmax)


def wrap_angle(theta: float) -> float:
    """Angle in (-pi, pi]."""
    wrapped = math.remainder(theta, 2.0 * math.pi)
    return math.pi if wrapped == -math.pi else wrapped


BALL_DECELERATION: Final = 1800.0  # mm/s², the carpet's rolling friction (the `paper` profile's)


# --- the walk engine ---------------------------------------------------------------------
# Rates are in the robot's body frame: vx forward, vy to the left, omega counter-clockwise.
# The translational limit is an ellipse (300 mm/s forward, 200 sideways) so that walking
# diagonally is not faster than walking straight; holding the ball shrinks it to a 200 mm/s
# circle. A world profile may set other limits. It is the robot's own engine: the simulator
# runs it for the body, a robot's pose filter as its odometry.


@dataclass(frozen=True)
class Speeds:
    """Walking limits of every robot (mm/s, rad/s); `with_ball` while holding the ball."""

    forward: float
    side: float
    turn: float
    with_ball: float


# Go-to gains (per second): low enough to be stable at the 10 Hz control rate.
GOTO_POSITION_GAIN = 2.0
GOTO_HEADING_GAIN = 3.0
# Farther than this from its target a robot faces where it walks (it walks fastest forward)
# and turns to the target heading only on arrival.
GOTO_FACING_DISTANCE = 400.0


@dataclass(frozen=True)
class BodyRates:
    """Walking rates in the body frame."""

    vx: float = 0.0
    vy: float = 0.0
    omega: float = 0.0


STANDING = BodyRates()
# The AIBO's limits (the `paper` profile's speeds).
AIBO: Final = Speeds(
    MAX_FORWARD_SPEED,
    MAX_SIDE_SPEED,
    MAX_TURN_RATE,
    MAX_SPEED_WITH_BALL,
)


def clip_rates(
    vx: float, vy: float, omega: float, *, holding_ball: bool, speeds: Speeds = AIBO
) -> BodyRates:
    """The commanded rates scaled into the robot's limits, direction kept."""
    if holding_ball:
        limit_x = min(speeds.forward, speeds.with_ball)
        limit_y = min(speeds.side, speeds.with_ball)
    else:
        limit_x, limit_y = speeds.forward, speeds.side
    excess = math.hypot(vx / limit_x, vy / limit_y)
    if excess > 1.0:
        vx, vy = vx / excess, vy / excess
    turn = min(max(omega, -speeds.turn), speeds.turn)
    return BodyRates(vx, vy, turn)


def goto_rates(
    pose: tuple[float, float, float],
    target: tuple[float, float, float],
    *,
    holding_ball: bool,
    speeds: Speeds = AIBO,
) -> BodyRates:
    """A proportional step towards the global `target` pose, within the limits."""
    x, y, theta = pose
    tx, ty, ttheta = target
    ex, ey = tx - x, ty - y
    forward, left = body_offset(pose, target)
    far = math.hypot(ex, ey) > GOTO_FACING_DISTANCE
    heading = math.atan2(ey, ex) if far else ttheta
    turn = wrap_angle(heading - theta)
    return clip_rates(
        GOTO_POSITION_GAIN * forward,
        GOTO_POSITION_GAIN * left,
        GOTO_HEADING_GAIN * turn,
        holding_ball=holding_ball,
        speeds=speeds,
    )


def body_offset(
    pose: tuple[float, float, float], point: tuple[float, float, float]
) -> tuple[float, float]:
    """`point` seen from `pose`: (forward, left) in its body frame."""
    x, y, theta = pose
    ex, ey = point[0] - x, point[1] - y
    cos_t, sin_t = math.cos(theta), math.sin(theta)
    return cos_t * ex + sin_t * ey, -sin_t * ex + cos_t * ey
