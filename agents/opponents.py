"""The defender and the goalie of paper §6.1.1: each keeps to a home region it never
leaves. With the ball inside the region it goes to the ball and clears it; otherwise it
waits on the region's boundary, facing the ball. A clearance that an attacker's body stands
across is turned past it first (`skills.heading_past`, "turning before kicking", §6): struck
into the body from a hand's breadth, the ball would only come back off it.

The defending team defends the cyan goal (+x) by default. What the paper leaves open comes
from the world profile (`field_sim.profile`): how far the defender's region reaches, when it
engages, where it clears to, and where on its boundary the goalie waits — on the point
nearest the ball ("front_edge") or on its goal line, the back edge of the penalty area,
covering the shooting angle ("goal_line").
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Final

from agents import skills
from agents.skills import GRAB_DISTANCE, Point, View
from bus.messages import MotorCommand
from field_sim.geometry import (
    FIELD_HALF_X,
    FIELD_HALF_Y,
    GOAL_HALF_WIDTH,
    HOLD_DISTANCE,
    KICKS,
    PASS_MAX_DISTANCE,
    PENALTY_DEPTH,
    PENALTY_HALF_WIDTH,
    Goal,
    attack_sign,
)
from field_sim.profile import (
    Clearing,
    ClearLength,
    DefenderRules,
    DefenderStance,
    GoalieRules,
    PressedClearing,
    Stance,
    default_profile,
)

# A ball this much nearer the defender's end line than the defender is past it: it turns
# and goes for it, however far (a ball merely level with it is not yet).
PAST_MARGIN: Final = 250.0
# A clearing kick leaves the ball's line to the far end by this much: "wide" halfway to the
# side line, "side_line" square to it.
CLEARING_ANGLE: Final[dict[Clearing, float]] = {
    "upfield": 0.0,
    "wide": math.pi / 4,
    "side_line": math.pi / 2,
}
# A clearance out of the half ("half") or the region ("zone") rolls this much past its edge.
CLEAR_MARGIN: Final = 300.0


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


def defender_region(defending: Goal, reach: float = FIELD_HALF_X) -> HomeRegion:
    """From the defender's end line `reach` up the field (2700: its half), across the whole
    width, without the penalty area."""
    s = attack_sign(defending)
    line = -s * FIELD_HALF_X
    front = line + s * reach
    area = Rect(min(front, line), max(front, line), -FIELD_HALF_Y, FIELD_HALF_Y)
    return HomeRegion(area, goalie_region(defending).area)


def goal_line_spot(ball: Point, defending: Goal, depth: float) -> Point:
    """Where a goalie on its goal line covers the shooting angle from `ball`: `depth` in
    front of the line, on the bisector of the angle the goal mouth makes at the ball."""
    s = attack_sign(defending)
    line = -s * FIELD_HALF_X
    x = line + s * depth
    left, right = (line, GOAL_HALF_WIDTH), (line, -GOAL_HALF_WIDTH)
    to_left, to_right = math.dist(ball, left), math.dist(ball, right)
    # The bisector meets the mouth where it splits it as the distances to the posts do.
    aim_y = (to_right * left[1] + to_left * right[1]) / (to_left + to_right)
    along = (ball[0] - x) * s  # > 0: the ball is in front of the goalie's line
    # Where the line from the ball to that point crosses the goalie's line.
    y = ball[1] if along <= 1.0 else aim_y + (ball[1] - aim_y) * depth / (along + depth)
    return (x, min(max(y, -GOAL_HALF_WIDTH), GOAL_HALF_WIDTH))


class RegionKeeper:
    """The behaviour both opponents share; their regions, engagement, waiting spot and
    clearing differ."""

    def __init__(
        self,
        region: HomeRegion,
        defending: Goal,
        *,
        clear: Clearing = "upfield",
        engage_distance: float = math.inf,
        stance: Stance | DefenderStance = "front_edge",
        line_depth: float = 0.0,
        reach_out: float = 0.0,
        reaction: float = 0.0,
        wide_angle: float = CLEARING_ANGLE["wide"],
        clear_length: ClearLength = "forward",
        pressed: PressedClearing = "same",
        press_distance: float = 0.0,
    ) -> None:
        """`reach_out`: it also plays a ball this far outside its region (its body stays
        in; its chest reaches over the line). `reaction`: it decides where to go from the
        ball as it was that many seconds ago (the grab and the kick feel the ball as it is)."""
        self.region = region
        self.defending = defending
        self.clear = clear
        self.engage_distance = engage_distance
        self.stance = stance
        self.line_depth = line_depth
        self.reach_out = reach_out
        self.reaction = reaction
        self.wide_angle = wide_angle
        self.clear_length = clear_length
        self.pressed = pressed
        self.press_distance = press_distance
        self._held = skills.HoldClock()
        # The ball as it was seen, for the reaction delay: (time, position, velocity).
        self._seen: deque[tuple[float, Point, Point]] = deque()

    def clearing(self, ball: Point, opponents: Sequence[Point] = ()) -> float:
        """The direction it clears the ball at `ball` in: its `clear` policy, or `pressed`
        with an opponent within `press_distance` of the ball."""
        upfield = skills.heading_to(ball, skills.goal_centre(self.defending))
        side = 1.0 if ball[1] >= 0.0 else -1.0
        policy: Clearing = self.clear
        if self.pressed != "same" and any(
            math.dist(o, ball) <= self.press_distance for o in opponents
        ):
            policy = self.pressed
        # Turn from the line upfield towards the side line the ball is nearer.
        angle = self.wide_angle if policy == "wide" else CLEARING_ANGLE[policy]
        turn = angle * side * math.copysign(1.0, math.cos(upfield))
        return upfield + turn

    def clearance(self, ball: Point, direction: float) -> float | None:
        """How far a clearance from `ball` along `direction` rolls: None for the kick
        table's forward kick. With "half", far enough to cross the region's edge towards
        the attackers' end by CLEAR_MARGIN (out of its half: §6.3.1's "clear the ball from
        its defending zone (the half side of the field it defends)"), but the forward kick
        where the side line comes first (a longer kick would only put the ball out); with
        "zone", past whichever edge of the region comes first, a side line too. At least a
        forward kick and at most the longest pass."""
        if self.clear_length == "forward":
            return None
        area = self.region.area
        ux, uy = math.cos(direction), math.sin(direction)
        across = _exit(ball[0], area.x_min, area.x_max, ux)
        side = _exit(ball[1], area.y_min, area.y_max, uy)
        if self.clear_length == "half":
            if side < across:
                return None
            edge = across
        else:
            edge = min(across, side)
        if math.isinf(edge):
            return None
        out = max(0.0, edge) + CLEAR_MARGIN
        return min(max(out, KICKS["forward"].distance), PASS_MAX_DISTANCE)

    def engages(self, view: View) -> bool:
        """The ball is in its region and near it, or past it (PAST_MARGIN nearer its goal's
        end line than it is)."""
        if not self.region.contains(view.ball):
            near = self.region.nearest(view.ball)
            return self.reach_out > 0.0 and math.dist(near, view.ball) <= self.reach_out
        if view.distance_to(view.ball) <= self.engage_distance:
            return True
        line = -attack_sign(self.defending) * FIELD_HALF_X
        return abs(view.ball[0] - line) + PAST_MARGIN < abs(view.pose[0] - line)

    def guarding_spot(self, view: View) -> Point:
        """The ball in its region but not yet near: where it keeps between the ball and its
        goal, across from where it stands."""
        return self.region.nearest(self._on_goal_line_at(view.ball, view.pose[0]))

    def waiting_spot(self, ball: Point) -> Point:
        if self.stance == "goal_line":
            return goal_line_spot(ball, self.defending, self.line_depth)
        if self.stance == "goal_side":
            return self.region.nearest(self._on_goal_line_at(ball, self.region.nearest(ball)[0]))
        return self.region.nearest(ball)

    def _on_goal_line_at(self, ball: Point, x: float) -> Point:
        """The point at `x` of the line from `ball` to the centre of its own goal."""
        line = -attack_sign(self.defending) * FIELD_HALF_X
        span = ball[0] - line
        y = ball[1] if abs(span) < 1.0 else ball[1] * (x - line) / span
        return (x, y)

    def lagged(self, view: View) -> View:
        """`view` with the ball where it was `reaction` seconds ago."""
        seen = self._seen
        if seen and view.time < seen[-1][0]:
            seen.clear()  # a new trial: time starts again
        seen.append((view.time, view.ball, view.ball_velocity))
        if self.reaction <= 0.0:
            seen.popleft()
            return view
        while len(seen) > 1 and seen[1][0] <= view.time - self.reaction:
            seen.popleft()
        _, ball, velocity = seen[0]
        return replace(view, ball=ball, ball_velocity=velocity)

    def act(self, view: View, opponents: Sequence[Point] = ()) -> MotorCommand:
        """`opponents`: the other team's reported positions."""
        self._held.update(view)
        if view.holding and self._held.must_kick(view):
            return view.command("kick", kick="forward")
        if view.holding:
            direction = self.clearing(view.ball, opponents)
            # An attacker's body across the clearance's first stretch would only send the
            # ball back off it: the keeper turns past it first.
            past = skills.heading_past(view.ball, direction, opponents, view.pose[2])
            if past is not None:
                direction = past
            length = self.clearance(view.ball, direction)
            if length is None:
                return skills.aim_and_kick(view, "forward", direction)
            return skills.aim_and_kick(view, "pass", direction, length)
        if math.dist(skills.hold_point(view), view.ball) <= GRAB_DISTANCE and self.engages(view):
            return view.command("grab")
        view = self.lagged(view)
        clear = self.clearing(view.ball)
        if self.engages(view):
            command = skills.get_ball(view, clear)
            if command.action == "goto" and command.target is not None:
                x, y, theta = command.target
                tx, ty = self.region.nearest((x, y))
                return view.command("goto", target=(tx, ty, theta))
            return command
        if self.region.contains(view.ball):
            post = self.guarding_spot(view)
        else:
            post = self.waiting_spot(view.ball)
        return skills.go_to(view, post, skills.heading_to(post, view.ball))


def _exit(position: float, low: float, high: float, step: float) -> float:
    """How far a point at `position` moving `step` per unit of distance goes before it leaves
    [low, high] (inf when it does not move along this axis)."""
    if step > 1e-9:
        return (high - position) / step
    if step < -1e-9:
        return (low - position) / step
    return math.inf


def defender(defending: Goal = "cyan", rules: DefenderRules | None = None) -> RegionKeeper:
    rules = rules if rules is not None else default_profile().defender
    return RegionKeeper(
        defender_region(defending, rules.reach),
        defending,
        clear=rules.clear,
        engage_distance=rules.engage_distance,
        stance=rules.stance,
        reach_out=HOLD_DISTANCE,
        reaction=rules.reaction,
        wide_angle=math.radians(rules.wide_angle),
        clear_length=rules.clear_length,
        pressed=rules.pressed,
        press_distance=rules.press_distance,
    )


def goalie(defending: Goal = "cyan", rules: GoalieRules | None = None) -> RegionKeeper:
    rules = rules if rules is not None else default_profile().goalie
    return RegionKeeper(
        goalie_region(defending),
        defending,
        stance=rules.stance,
        line_depth=rules.line_depth,
        reaction=rules.reaction,
    )
