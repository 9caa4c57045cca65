"""Turns a robot's action sequence of the retrieved case into motor commands (paper §3.2).

Actions run one after the other, each ending by itself: get_ball when the ball is held,
a kick or pass when the ball has left, receive_ball when the pass has been caught,
go_to/dribble on arrival, turn when facing. Preconditions are kept: a receive waits for
the PassMade message, a pass aims at the receiver's *current* position, and a kick checks
that its trajectory is still free of opponents. What the executor cannot do it reports
as an abort reason; the coordination FSM decides what follows.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

from agents import skills
from agents.skills import POSITION_TOLERANCE, Point, View
from bus.messages import MotorCommand
from cbr.model import Action, Case
from field_sim.geometry import (
    HOLD_DISTANCE,
    PASS_MAX_DISTANCE,
    PASS_MIN_DISTANCE,
    THRESHOLD,
    Goal,
    Segment,
    kick_segment,
)

# Simulated seconds an action may take before the case is given up.
ACTION_TIMEOUT: Mapping[str, float] = {
    "get_ball": 10.0,
    "kick": 4.0,
    "pass_ball": 8.0,
    "receive_ball": 12.0,
    "go_to": 10.0,
    "turn": 4.0,
    "wait": 1.0,
    "dribble": 12.0,
}
# The passer waits (holding the ball) for the receiver to be this near its adapted position
# (dependent positioning starts it before it arrives), unless an opponent comes this close
# to the ball or the wait passes RECEIVER_PATIENCE: then it passes to where the receiver is.
RECEIVER_NEAR = 250.0
RECEIVER_PATIENCE = 6.0
PRESSURE_RADIUS = 700.0
# Once the pass is on its way, the receiver goes for the ball when it is this slow or near.
RECEIVE_SPEED = 250.0
RECEIVE_NEAR = 350.0
NEEDS_BALL = frozenset({"kick", "pass_ball", "dribble"})


@dataclass(frozen=True)
class Play:
    """A case as one robot plays it: its role, everyone's roles, where it is anchored."""

    case: Case
    role: int
    roles: Mapping[str, int]
    anchor: Point
    defending: Goal
    adapted: Mapping[str, Point] = field(default_factory=dict)

    def point(self, dx: float, dy: float) -> Point:
        return (self.anchor[0] + dx, self.anchor[1] + dy)

    def robot_of(self, role: int) -> str:
        return next(r for r, k in self.roles.items() if k == role)


@dataclass
class Outcome:
    """One tick of execution: the command, messages to send, and whether it ended."""

    command: MotorCommand
    passes: list[tuple[str, Point]] = field(default_factory=list)  # (receiver, target)
    abort: str | None = None


class SequenceExecutor:
    def __init__(self, play: Play, me: str, started: float) -> None:
        self.play = play
        self.me = me
        self.sequence: Sequence[Action] = play.case.actions[play.role]
        self.index = 0
        self.action_started = started
        self.pass_seen = False
        self._kicked = False

    @property
    def done(self) -> bool:
        return self.index >= len(self.sequence)

    @property
    def current(self) -> Action | None:
        return None if self.done else self.sequence[self.index]

    def on_pass(self, receiver: str) -> None:
        if receiver == self.me:
            self.pass_seen = True

    def timed_out(self, now: float) -> bool:
        action = self.current
        return action is not None and now - self.action_started > ACTION_TIMEOUT[action.name]

    def step(
        self, view: View, teammates: Mapping[str, Point], opponents: Sequence[Point]
    ) -> Outcome:
        """The command for this tick; advances past every action that has ended."""
        while not self.done:
            action = self.sequence[self.index]
            if action.name in NEEDS_BALL and not view.holding and not self._kicked:
                return Outcome(skills.stand(view), abort=f"lost the ball before {action}")
            outcome = self._act(action, view, teammates, opponents)
            if outcome is not None:
                return outcome
            self._advance(view.time)
        return Outcome(skills.stand(view))

    def _advance(self, now: float) -> None:
        self.index += 1
        self.action_started = now
        self._kicked = False

    def _act(
        self, action: Action, view: View, teammates: Mapping[str, Point], opponents: Sequence[Point]
    ) -> Outcome | None:
        """An Outcome while the action goes on, None once it has ended."""
        name, args = action.name, action.args
        if name == "wait":
            return None
        if name == "get_ball":
            if view.holding:
                return None
            return Outcome(skills.get_ball(view, self._approach_heading(view, teammates)))
        if name == "go_to":
            target = self.play.point(float(args[0]), float(args[1]))
            if view.distance_to(target) <= POSITION_TOLERANCE:
                return None
            return Outcome(skills.go_to(view, target))
        if name == "dribble":
            target = self.play.point(float(args[0]), float(args[1]))
            if math.dist(view.ball, target) <= POSITION_TOLERANCE:
                return None
            # The ball rides ahead of the robot: walk the robot so the ball reaches target.
            heading = skills.heading_to(view.ball, target)
            return Outcome(skills.go_to(view, _behind(target, heading), heading))
        if name == "turn":
            heading = self._turn_heading(action, view)
            if skills.facing(view, heading):
                return None
            return Outcome(skills.turn_to(view, heading))
        if name == "kick":
            return self._kick(action, view, opponents)
        if name == "pass_ball":
            return self._pass(action, view, teammates, opponents)
        return self._receive(view)

    def _kick(self, action: Action, view: View, opponents: Sequence[Point]) -> Outcome | None:
        if self._kicked and not view.holding:
            return None
        kind = str(action.args[0])
        segment = self.play.case.segment_of(self.play.role, self.index)
        direction = (
            _direction(segment)
            if segment
            else skills.heading_to(view.ball, skills.goal_centre(self.play.defending))
        )
        blocker = _blocked(kick_segment(kind, view.ball, direction), opponents)
        if blocker is not None:
            return Outcome(skills.stand(view), abort=f"opponent on the path of {action}")
        command = skills.aim_and_kick(view, kind, direction)
        self._kicked = self._kicked or command.action == "kick"
        return Outcome(command)

    def _pass(
        self,
        action: Action,
        view: View,
        teammates: Mapping[str, Point],
        opponents: Sequence[Point],
    ) -> Outcome | None:
        if self._kicked and not view.holding:
            return None
        receiver = self.play.robot_of(int(action.args[0]))
        target = teammates.get(receiver)
        if target is None:
            return Outcome(skills.stand(view), abort=f"receiver {receiver} unknown")
        pressed = any(math.dist(o, view.ball) < PRESSURE_RADIUS for o in opponents)
        waiting = not pressed and view.time - self.action_started < RECEIVER_PATIENCE
        post = self.play.adapted.get(receiver)
        if waiting and post is not None and math.dist(target, post) > RECEIVER_NEAR:
            return Outcome(skills.turn_to(view, skills.heading_to(view.ball, target)))
        # At the receiver where it is; if that way is shut, lead it to where it is going.
        for aim in (target, post):
            if aim is None:
                continue
            distance = min(max(math.dist(view.ball, aim), PASS_MIN_DISTANCE), PASS_MAX_DISTANCE)
            direction = skills.heading_to(view.ball, aim)
            if _blocked(kick_segment("pass", view.ball, direction, distance), opponents) is None:
                target = aim
                break
        else:
            return Outcome(skills.stand(view), abort=f"opponent on the pass to {receiver}")
        command = skills.aim_and_kick(view, "pass", direction, distance)
        outcome = Outcome(command)
        if command.action == "kick":
            self._kicked = True
            outcome.passes.append((receiver, target))
        return outcome

    def _receive(self, view: View) -> Outcome | None:
        if view.holding:
            return None
        if not self.pass_seen:
            post = self.play.adapted.get(self.me)
            if post is not None and view.distance_to(post) > POSITION_TOLERANCE:
                return Outcome(skills.go_to(view, post))
            return Outcome(skills.stand(view))
        vx, vy = view.ball_velocity
        speed = math.hypot(vx, vy)
        heading = self._next_heading(view)
        if speed < RECEIVE_SPEED or view.distance_to(view.ball) < RECEIVE_NEAR:
            return Outcome(skills.get_ball(view, heading))
        # Step into the ball's line, facing it, and let it come.
        ux, uy = vx / speed, vy / speed
        rx, ry = view.position
        along = (rx - view.ball[0]) * ux + (ry - view.ball[1]) * uy
        meet = (view.ball[0] + along * ux, view.ball[1] + along * uy)
        return Outcome(skills.go_to(view, meet, math.atan2(-uy, -ux)))

    def _approach_heading(self, view: View, teammates: Mapping[str, Point]) -> float:
        """Get the ball already facing where the next action will send it."""
        following = self.sequence[self.index + 1] if self.index + 1 < len(self.sequence) else None
        if following is not None and following.name == "pass_ball":
            target = teammates.get(self.play.robot_of(int(following.args[0])))
            if target is not None:
                return skills.heading_to(view.ball, target)
        return self._next_heading(view, offset=1)

    def _next_heading(self, view: View, offset: int = 1) -> float:
        following = (
            self.sequence[self.index + offset] if self.index + offset < len(self.sequence) else None
        )
        if following is not None:
            if following.name == "kick":
                segment = self.play.case.segment_of(self.play.role, self.index + offset)
                if segment is not None:
                    return skills.kick_heading(str(following.args[0]), _direction(segment))
            if following.name == "dribble":
                return skills.heading_to(
                    view.ball, self.play.point(float(following.args[0]), float(following.args[1]))
                )
            if following.name == "turn":
                return self._turn_heading(following, view)
        return skills.heading_to(view.ball, skills.goal_centre(self.play.defending))

    def _turn_heading(self, action: Action, view: View) -> float:
        if len(action.args) == 1:
            return math.radians(float(action.args[0]))
        target = self.play.point(float(action.args[0]), float(action.args[1]))
        return skills.heading_to(view.ball, target)


def _direction(segment: Segment) -> float:
    return math.atan2(segment.end[1] - segment.start[1], segment.end[0] - segment.start[0])


def _behind(target: Point, heading: float) -> Point:
    return (
        target[0] - HOLD_DISTANCE * math.cos(heading),
        target[1] - HOLD_DISTANCE * math.sin(heading),
    )


def _blocked(segment: Segment, opponents: Sequence[Point]) -> Point | None:
    for opponent in opponents:
        if segment.membership(*opponent) > THRESHOLD:
            return opponent
    return None
