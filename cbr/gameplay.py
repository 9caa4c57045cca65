"""Plays a case's solution on paper to check the gameplay rules and derive its ball path.

The paper's two conditions (§3.2): some robot's first action gets the ball, and only one
robot controls the ball at a time. Walking through the sequences in the order their
preconditions allow (a receive waits for its pass) also tells where every kick starts
and where it goes, which is the case's ball path (§4.3.1) with the kick table of
`field_sim.geometry`. A robot that gets the ball faces the attacking goal; a dribble
turns it along the dribble; a turn sets its heading.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from cbr.model import Action, Vec
from field_sim.geometry import (
    KICKS,
    PASS_MAX_DISTANCE,
    PASS_MIN_DISTANCE,
    Goal,
    Segment,
    attack_sign,
    kick_segment,
)


class GameplayError(Exception):
    """`field` names the offending role/action (e.g. `role[1].actions[0]`)."""

    def __init__(self, field: str, message: str) -> None:
        super().__init__(f"{field}: {message}")
        self.field = field
        self.message = message


@dataclass
class _Robot:
    position: Vec
    heading: float
    next_action: int = 0


def derive_ball_path(
    robots: Sequence[Vec], actions: Sequence[Sequence[Action]], defending_goal: Goal
) -> tuple[Segment, ...]:
    """The ball path of a gameplay, ball-relative; raises GameplayError if it breaks a rule."""
    return tuple(segment for segment, _ in derive_kicks(robots, actions, defending_goal))


def derive_kicks(
    robots: Sequence[Vec], actions: Sequence[Sequence[Action]], defending_goal: Goal
) -> tuple[tuple[Segment, tuple[int, int]], ...]:
    """Each trajectory of the ball path with the (role, action index) whose kick makes it."""
    starters = [i for i, seq in enumerate(actions) if seq and seq[0].name == "get_ball"]
    if not starters:
        raise GameplayError("role", "no robot's first action is get_ball")
    if len(starters) > 1:
        raise GameplayError(
            "role",
            f"roles {starters[0]} and {starters[1]} both start with get_ball: "
            "only one robot may control the ball at a time",
        )
    facing = 0.0 if attack_sign(defending_goal) > 0 else math.pi
    team = [_Robot(position=robots[i], heading=facing) for i in range(len(robots))]
    ball: Vec = (0.0, 0.0)
    holder: int | None = None
    passes_made: set[tuple[int, int]] = set()
    path: list[tuple[Segment, tuple[int, int]]] = []

    def where(role: int, index: int) -> str:
        return f"role[{role}].actions[{index}]"

    progressed = True
    while progressed:
        progressed = False
        for role, robot in enumerate(team):
            while robot.next_action < len(actions[role]):
                index = robot.next_action
                action = actions[role][index]
                field = where(role, index)
                name = action.name
                if name == "receive_ball":
                    passer = int(action.args[0])
                    if (passer, role) not in passes_made:
                        break  # waits for the pass: its precondition
                    holder = role
                    ball = robot.position
                elif name == "get_ball":
                    if holder is not None and holder != role:
                        raise GameplayError(field, f"gets the ball while role {holder} controls it")
                    holder = role
                    robot.position = ball
                    robot.heading = facing
                elif name in ("kick", "pass_ball", "dribble"):
                    if holder != role:
                        raise GameplayError(field, f"{name} without controlling the ball")
                    if name == "kick":
                        kind = str(action.args[0])
                        direction = robot.heading + KICKS[kind].angle
                        segment = kick_segment(kind, ball, direction)
                        path.append((segment, (role, index)))
                        ball = _nominal_end(ball, direction, KICKS[kind].distance)
                        holder = None
                    elif name == "pass_ball":
                        receiver = int(action.args[0])
                        target = _receive_position(robots[receiver], actions[receiver], role)
                        dx, dy = target[0] - ball[0], target[1] - ball[1]
                        distance = math.hypot(dx, dy)
                        if not PASS_MIN_DISTANCE <= distance <= PASS_MAX_DISTANCE:
                            raise GameplayError(
                                field,
                                f"pass of {distance:.0f} mm is outside "
                                f"[{PASS_MIN_DISTANCE:.0f}, {PASS_MAX_DISTANCE:.0f}]",
                            )
                        segment = kick_segment("pass", ball, math.atan2(dy, dx), distance)
                        path.append((segment, (role, index)))
                        passes_made.add((role, receiver))
                        holder = None
                        robot.heading = math.atan2(dy, dx)
                    else:
                        target = (float(action.args[0]), float(action.args[1]))
                        dx, dy = target[0] - ball[0], target[1] - ball[1]
                        if dx or dy:
                            robot.heading = math.atan2(dy, dx)
                        ball = target
                        robot.position = target
                elif name == "go_to":
                    if holder == role:
                        raise GameplayError(field, "go_to while controlling the ball (use dribble)")
                    robot.position = (float(action.args[0]), float(action.args[1]))
                elif name == "turn":
                    robot.heading = _turn_heading(action, robot.position)
                robot.next_action += 1
                progressed = True
    for role, robot in enumerate(team):
        if robot.next_action < len(actions[role]):
            action = actions[role][robot.next_action]
            raise GameplayError(
                where(role, robot.next_action),
                f"{action} waits for a pass that never comes",
            )
    return tuple(path)


def _nominal_end(start: Vec, direction: float, distance: float) -> Vec:
    return (start[0] + distance * math.cos(direction), start[1] + distance * math.sin(direction))


def _turn_heading(action: Action, position: Vec) -> float:
    if len(action.args) == 1:
        return math.radians(float(action.args[0]))
    return math.atan2(float(action.args[1]) - position[1], float(action.args[0]) - position[0])


def _receive_position(start: Vec, sequence: Sequence[Action], passer: int) -> Vec:
    """Where the receiver waits for the pass: its offset moved by the go_to before receiving."""
    position = start
    for action in sequence:
        if action.name == "receive_ball" and int(action.args[0]) == passer:
            break
        if action.name == "go_to":
            position = (float(action.args[0]), float(action.args[1]))
    return position
