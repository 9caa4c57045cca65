"""The defender and the goalie of paper §6.1.1: each keeps to a home region it never
leaves. With the ball inside the region it goes to the ball and clears it; otherwise it
holds the point of the region's boundary nearest the ball, facing the ball.

The defending team defends the cyan goal (+x): the goalie's region is the penalty area,
the defender's is its half of the field without the penalty area.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from agents import skills
from agents.skills import GRAB_DISTANCE, Point, View
from bus.messages import MotorCommand
from field_sim.geometry import (
    FIELD_HALF_X,
    FIELD_HALF_Y,
    PENALTY_DEPTH,
    PENALTY_HALF_WIDTH,
    Goal,
    attack_sign,
)


@dataclass(frozen=True)
class Rect:
    x_min: float
    x_max: float
    y_min: float
    y_max: float

    def contains(self, p: Point) -> bool:
        return self.x_min <= p[0] <= self.x_max and self.y_min <= p[1] <= self.y_max

    def clamp(self, p: Point) -> Point:
        return (min(max(p[0], self.x_min), self.x_max), min(max(p[1], self.y_min), self.y_max))


@dataclass(frozen=True)
class HomeRegion:
    """A rectangle, optionally without a rectangular hole (the defender's penalty area)."""

    area: Rect
    hole: Rect | None = None

    def contains(self, p: Point) -> bool:
        return self.area.contains(p) and not (self.hole is not None and self.hole.contains(p))

    def nearest(self, p: Point) -> Point:
        """The point of the region nearest `p` (p itself when inside)."""
        q = self.area.clamp(p)
        hole = self.hole
        if hole is None or not hole.contains(q):
            return q
        # Out of the hole by its nearest edge that is not also the area's border.
        area = self.area
        exits: list[tuple[float, Point]] = []
        if hole.x_min > area.x_min:
            exits.append((q[0] - hole.x_min, (hole.x_min, q[1])))
        if hole.x_max < area.x_max:
            exits.append((hole.x_max - q[0], (hole.x_max, q[1])))
        if hole.y_min > area.y_min:
            exits.append((q[1] - hole.y_min, (q[0], hole.y_min)))
        if hole.y_max < area.y_max:
            exits.append((hole.y_max - q[1], (q[0], hole.y_max)))
        return min(exits)[1] if exits else q


def goalie_region(defending: Goal) -> HomeRegion:
    s = attack_sign(defending)  # the goalie's goal is on the -s end
    line = -s * FIELD_HALF_X
    inner = line + s * PENALTY_DEPTH
    return HomeRegion(
        Rect(min(line, inner), max(line, inner), -PENALTY_HALF_WIDTH, PENALTY_HALF_WIDTH)
    )


def defender_region(defending: Goal) -> HomeRegion:
    s = attack_sign(defending)
    line = -s * FIELD_HALF_X
    half = Rect(min(0.0, line), max(0.0, line), -FIELD_HALF_Y, FIELD_HALF_Y)
    return HomeRegion(half, goalie_region(defending).area)


class RegionKeeper:
    """The behaviour both opponents share; only their regions differ."""

    def __init__(self, region: HomeRegion, defending: Goal) -> None:
        self.region = region
        self.defending = defending

    def act(self, view: View) -> MotorCommand:
        clear = skills.heading_to(view.ball, skills.goal_centre(self.defending))
        if view.holding:
            return skills.aim_and_kick(view, "forward", clear)
        if self.region.contains(view.ball):
            if math.dist(skills.hold_point(view), view.ball) <= GRAB_DISTANCE:
                return view.command("grab")
            command = skills.get_ball(view, clear)
            if command.action == "goto" and command.target is not None:
                x, y, theta = command.target
                tx, ty = self.region.nearest((x, y))
                return view.command("goto", target=(tx, ty, theta))
            return command
        post = self.region.nearest(view.ball)
        return skills.go_to(view, post, skills.heading_to(post, view.ball))


def defender(defending: Goal = "cyan") -> RegionKeeper:
    return RegionKeeper(defender_region(defending), defending)


def goalie(defending: Goal = "cyan") -> RegionKeeper:
    return RegionKeeper(goalie_region(defending), defending)
