"""The reactive attacker: CMDash'06 as the paper describes it (§6, §6.3.1).

"The robots always try to go after the ball as fast as possible and move alone towards the
attacking goal": the robot nearer a free ball goes for it (the other stands off, so the two
never fight for it). The robot with the ball says so (its belief's `has_ball`) and plays it
alone: an opponent within about 40 cm of the ball and in front of it is dodged diagonally,
carrying the ball, before the kick; within SHOOTING_RANGE of the goal it shoots at the part
of the goal mouth the goalie leaves open ("tries to score avoiding the goalie ...
turning"); farther out it kicks the ball forward, towards the goal (Fig. 13a), and a kick
that would come to rest in the goalie's area is struck to stop in front of it
(`skills.short_of_area`, the CBR team's low-level kick too: the paper's two approaches share
CMDash'06's skills and differ in "the reasoning engine"). A robot whose teammate has the
ball backs away from it; each back-up is counted (paper Table 2). Nobody plans a pass. The
CBR team plays this too whenever it has no case.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from agents import skills
from agents.skills import Point, View
from bus.messages import MotorCommand
from field_sim.geometry import (
    KICKS,
    Goal,
    in_penalty_area,
    other_goal,
)

# From this close to the goal (the ball's distance to the goal centre) the robot shoots,
# aiming where the goalie leaves the goal open: a forward kick from there still crosses the
# goal line at half its launch speed or more (the carpet slows it evenly, so within three
# quarters of its roll); from farther out it would die near the line, in the goalie's area.
# Farther out the robot kicks the ball forward, towards the goal (Fig. 13a).
SHOOTING_RANGE = 0.75 * KICKS["forward"].distance
DODGE_ANGLE = math.radians(45.0)
DODGE_STEP = 350.0
DODGE_TIME = 2.0
# Held this long, the robot stops dodging or carrying and kicks (the league lets nobody hold
# the ball more than 3 s).
HOLD_PATIENCE = 2.0
# Nobody has the ball: the robot farther from it by this much leaves it to its teammate and
# waits behind and beside the ball (the team's implicit coordination, §6: no two robots
# "fighting" for the ball at the same time). Of two robots about as near (within the margin)
# the one whose name comes first goes: both would go, and walking to the same spot behind the
# ball they pushed each other there for good.
YIELD_MARGIN = 150.0
SUPPORT_BEHIND = 500.0
SUPPORT_ASIDE = 700.0
# A support spot nearer than this to a teammate's way to the ball is in its way (two robots'
# bodies and a margin).
SUPPORT_CLEARANCE = 400.0
# A robot backing up keeps this far from the ball.
BACK_UP_DISTANCE = 900.0


@dataclass(frozen=True)
class _Dodge:
    heading: float
    start: Point
    since: float


@dataclass(frozen=True)
class Mate:
    """What the reactive player needs of a teammate."""

    name: str
    position: Point
    has_ball: bool


class ReactivePlayer:
    def __init__(
        self, defending: Goal = "yellow", held: skills.HoldClock | None = None, name: str = ""
    ) -> None:
        """`held`: the robot's hold clock, when a brain plays this beside other plans;
        `name`: the robot's, which settles which of two robots about as near the ball goes."""
        self.defending = defending
        self.name = name
        self.backups = 0
        self._backing = False
        self._dodge: _Dodge | None = None
        self._held = held if held is not None else skills.HoldClock()

    def reset(self) -> None:
        self.backups = 0
        self._backing = False
        self._dodge = None
        self._held.reset()

    def act(
        self,
        view: View,
        mates: Sequence[Mate],
        opponents: Sequence[Point],
        *,
        teammate_busy: bool = False,
    ) -> MotorCommand:
        """`teammate_busy`: a teammate plays the ball (a CBR case): keep a close distance to
        the ball without going after it (§6.3.1), to be at hand for the next case."""
        self._held.update(view)
        if view.holding and self._held.must_kick(view):
            return view.command("kick", kick="forward")
        if view.holding:
            self._backing = False
            return self._attack(view, opponents)
        self._dodge = None
        holder = next((m for m in mates if m.has_ball), None)
        if teammate_busy:
            self._backing = False
            return self._support(view, mates)
        if holder is not None:
            if not self._backing:
                self._backing = True
                self.backups += 1
            return self._back_up(view, holder)
        self._backing = False
        if self._leaves_the_ball(view, mates):
            return self._support(view)
        return skills.get_ball(
            view, skills.heading_to(view.ball, skills.goal_centre(self.defending))
        )

    def _leaves_the_ball(self, view: View, mates: Sequence[Mate]) -> bool:
        """Whether a teammate goes for the free ball instead: one nearer by YIELD_MARGIN, or
        one about as near whose name comes first."""
        mine = view.distance_to(view.ball)
        for mate in mates:
            theirs = math.dist(mate.position, view.ball)
            if theirs + YIELD_MARGIN < mine:
                return True
            if abs(theirs - mine) <= YIELD_MARGIN and mate.name < self.name:
                return True
        return False

    def _support(self, view: View, busy: Sequence[Mate] = ()) -> MotorCommand:
        """Stand off the ball, behind it and to the side nearer the field's middle (where
        the ball will be, if it rolls), or the other side when that one is in the way of the
        teammate going for the ball (`busy`: those playing it), within SUPPORT_CLEARANCE of
        its way there."""
        sign = 1.0 if self.defending == "yellow" else -1.0
        bx, by = skills.ball_rest(view)
        middle = -1.0 if by > 0 else 1.0
        spots = [
            (bx - sign * SUPPORT_BEHIND, by + side * SUPPORT_ASIDE) for side in (middle, -middle)
        ]
        spots = [skills.clamp_to_field(spot, 200.0) for spot in spots]
        getter = min(busy, key=lambda m: math.dist(m.position, (bx, by)), default=None)
        if getter is not None:
            way = (getter.position, (bx, by))
            near = _off_way(spots[0], *way)
            if near < SUPPORT_CLEARANCE and near < _off_way(spots[1], *way):
                spots.reverse()
        return skills.go_to(view, spots[0])

    def _back_up(self, view: View, holder: Mate | None) -> MotorCommand:
        away_from = holder.position if holder is not None else view.ball
        dx, dy = view.position[0] - away_from[0], view.position[1] - away_from[1]
        distance = math.hypot(dx, dy)
        if distance >= BACK_UP_DISTANCE:
            return skills.stand(view)
        if distance < 1.0:
            dx, dy, distance = 0.0, 1.0, 1.0
        target = skills.clamp_to_field(
            (
                away_from[0] + dx / distance * BACK_UP_DISTANCE,
                away_from[1] + dy / distance * BACK_UP_DISTANCE,
            )
        )
        return skills.go_to(view, target)

    def _attack(self, view: View, opponents: Sequence[Point]) -> MotorCommand:
        goal = skills.goal_centre(self.defending)
        to_goal = skills.heading_to(view.ball, goal)
        if self._dodge is None:
            threat = self._threat(view, opponents, to_goal)
            if threat is not None:
                # Dodge diagonally to the side the opponent is not on (unless that side is
                # off the field), then kick.
                bearing = math.atan2(threat[1] - view.ball[1], threat[0] - view.ball[0])
                heading = to_goal - math.copysign(DODGE_ANGLE, math.sin(bearing - to_goal))
                if not skills.stays_in(view.ball, heading, DODGE_STEP + 300.0):
                    heading = 2.0 * to_goal - heading
                self._dodge = _Dodge(heading, view.ball, view.time)
        dodge = self._dodge
        held = self._held.since
        patient = held is not None and view.time - held < HOLD_PATIENCE
        if dodge is not None:
            moved = math.dist(view.ball, dodge.start)
            if moved < DODGE_STEP and view.time - dodge.since < DODGE_TIME and patient:
                target = (
                    dodge.start[0] + (DODGE_STEP + 100) * math.cos(dodge.heading),
                    dodge.start[1] + (DODGE_STEP + 100) * math.sin(dodge.heading),
                )
                return skills.go_to(view, skills.clamp_to_field(target, 200.0), dodge.heading)
            blocked = self._threat(view, opponents, to_goal) is not None
            in_range = math.dist(view.ball, goal) <= SHOOTING_RANGE
            if (
                blocked
                and not in_range
                and skills.stays_in(view.ball, dodge.heading, KICKS["forward"].distance)
            ):
                # Still blocked after the dodge: kick past the opponent along the diagonal.
                return skills.aim_and_kick(view, "forward", dodge.heading)
        distance = math.dist(view.ball, goal)
        if distance <= SHOOTING_RANGE or dodge is not None:
            # In range, or out of a dodge: the kick goes at the goal, past the goalie. The
            # robot considers only the goalie and opponents close to the ball (§6.3.1: the
            # defender farther off is "too far from the ball to be considered").
            attacked = other_goal(self.defending)
            seen = [
                o
                for o in opponents
                if math.dist(o, view.ball) <= skills.NEAR_BALL or in_penalty_area(*o, attacked)
            ]
            aim = skills.shot_target(view.ball, seen, self.defending)
            return skills.aim_and_kick(view, "forward", skills.heading_to(view.ball, aim))
        short = skills.short_of_area(view.ball, to_goal, "forward", self.defending)
        if short is not None:
            # It would come to rest in the goalie's area: kicked to stop in front of it,
            # whence the next grab shoots.
            return skills.aim_and_kick(view, "pass", to_goal, short)
        return skills.aim_and_kick(view, "forward", to_goal)

    def _threat(self, view: View, opponents: Sequence[Point], to_goal: float) -> Point | None:
        """The nearest opponent within `skills.NEAR_BALL` of the ball and ahead of it."""
        near = [o for o in opponents if math.dist(o, view.ball) <= skills.NEAR_BALL]
        ahead = [
            o
            for o in near
            if math.cos(math.atan2(o[1] - view.ball[1], o[0] - view.ball[0]) - to_goal) > 0.3
        ]
        return min(ahead, key=lambda o: math.dist(o, view.ball)) if ahead else None


def _off_way(point: Point, start: Point, end: Point) -> float:
    """How far `point` is from the segment `start`-`end`."""
    dx, dy = end[0] - start[0], end[1] - start[1]
    length2 = dx * dx + dy * dy
    t = (
        0.0
        if length2 == 0.0
        else ((point[0] - start[0]) * dx + (point[1] - start[1]) * dy) / length2
    )
    t = min(max(t, 0.0), 1.0)
    return math.dist(point, (start[0] + t * dx, start[1] + t * dy))
