"""The robot's walking engine: speed limits, the go-to controller and command checking.

Rates are in the robot's body frame: vx forward, vy to the left, omega counter-clockwise.
The translational limit is an ellipse (300 mm/s forward, 200 sideways) so that walking
diagonally is not faster than walking straight; holding the ball shrinks it to a 200 mm/s
circle. A world profile may set other limits (`field_sim.profile.Speeds`).

A go-to target is chosen from where the robot believes it is; `target_from_belief` moves it
to where the same walk leads from where the robot truly is.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Final, get_args

from bus.messages import MotorAction, MotorCommand
from field_sim import geometry
from field_sim.profile import Speeds

MOTOR_ACTIONS: frozenset[str] = frozenset(get_args(MotorAction))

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
    geometry.MAX_FORWARD_SPEED,
    geometry.MAX_SIDE_SPEED,
    geometry.MAX_TURN_RATE,
    geometry.MAX_SPEED_WITH_BALL,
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
    forward, left = _body_offset(pose, target)
    far = math.hypot(ex, ey) > GOTO_FACING_DISTANCE
    heading = math.atan2(ey, ex) if far else ttheta
    turn = geometry.wrap_angle(heading - theta)
    return clip_rates(
        GOTO_POSITION_GAIN * forward,
        GOTO_POSITION_GAIN * left,
        GOTO_HEADING_GAIN * turn,
        holding_ball=holding_ball,
        speeds=speeds,
    )


def _body_offset(
    pose: tuple[float, float, float], point: tuple[float, float, float]
) -> tuple[float, float]:
    """`point` seen from `pose`: (forward, left) in its body frame."""
    x, y, theta = pose
    ex, ey = point[0] - x, point[1] - y
    cos_t, sin_t = math.cos(theta), math.sin(theta)
    return cos_t * ex + sin_t * ey, -sin_t * ex + cos_t * ey


def target_from_belief(
    target: tuple[float, float, float],
    believed: tuple[float, float, float],
    pose: tuple[float, float, float],
) -> tuple[float, float, float]:
    """Where a robot at the true `pose` walks when it believed it stood at `believed` and
    chose the global `target`: the target's offset in the believed body frame
    (believed⁻¹ ∘ target) laid out from the true pose (pose ∘ offset). A robot that knows
    where it is goes to `target` itself."""
    if believed == pose:
        return target  # exactly, not within rounding: a noiseless world stays bit for bit
    btheta, ttheta = believed[2], target[2]
    forward, left = _body_offset(believed, target)
    x, y, theta = pose
    cos_t, sin_t = math.cos(theta), math.sin(theta)
    return (
        x + cos_t * forward - sin_t * left,
        y + sin_t * forward + cos_t * left,
        geometry.wrap_angle(theta + ttheta - btheta),
    )


def command_problem(command: MotorCommand) -> str | None:
    """Why the world cannot execute `command`, in a few words; None when it can."""
    if command.action not in MOTOR_ACTIONS:
        actions = ", ".join(sorted(MOTOR_ACTIONS))
        return f"unknown action {command.action!r} (expected one of {actions})"
    vx, vy, omega = command.vx, command.vy, command.omega
    # The common case at once (a simulator checks each robot's command every tick): three
    # floats whose sum is finite are each finite; anything else is looked at one by one.
    if not (
        type(vx) is float
        and type(vy) is float
        and type(omega) is float
        and math.isfinite(vx + vy + omega)
    ):
        for field in ("vx", "vy", "omega"):
            value = getattr(command, field)
            if not _is_finite_number(value):
                return f"{field} must be a finite number, got {value!r}"
    if command.action == "goto":
        target = command.target
        if not _is_pose(target):
            return f"goto needs a target (x, y, theta) of finite numbers, got {target!r}"
    believed = command.believed
    if believed is not None and not _is_pose(believed):
        return f"believed must be a pose (x, y, theta) of finite numbers, got {believed!r}"
    if command.action == "kick":
        if command.kick not in geometry.KICKS:
            kinds = ", ".join(geometry.KICK_TYPES)
            return f"unknown kick {command.kick!r} (expected one of {kinds})"
        distance = command.kick_distance
        if distance is not None and not _is_finite_number(distance):
            return f"kick_distance must be a finite number, got {distance!r}"
    return None


def _is_pose(value: object) -> bool:
    return (
        isinstance(value, tuple | list)
        and len(value) == 3
        and all(_is_finite_number(v) for v in value)
    )


def _is_finite_number(value: object) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)
