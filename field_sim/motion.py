"""What the simulator adds to the walk engine (`field_sim.geometry`'s `clip_rates` and
`goto_rates`, which the robots' pose filters run too): command checking, and where a go-to
chosen from a believed pose leads the true body.

A go-to target is chosen from where the robot believes it is; `target_from_belief` moves it
to where the same walk leads from where the robot truly is.
"""

from __future__ import annotations

import math
from typing import get_args

from bus.messages import MotorAction, MotorCommand
from field_sim import geometry
from field_sim.geometry import body_offset

MOTOR_ACTIONS: frozenset[str] = frozenset(get_args(MotorAction))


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
    forward, left = body_offset(believed, target)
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
