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
    FIELD_HALF_X,
    GOAL_HALF_WIDTH,
    HOLD_DISTANCE,
    KICKS,
    PASS_MAX_DISTANCE,
    PASS_MIN_DISTANCE,
    THRESHOLD,
    Goal,
    Segment,
    attack_sign,
    kick_segment,
    wrap_angle,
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
# A pass this long (mm) may be made with a side kick (whose roll is 1.2 m).
SIDE_PASS = (800.0, 1700.0)
# A kick the case sends within this angle (cosine) of the goal's direction is a shot.
SHOT_CONE = math.cos(math.radians(50.0))
# A body is across a shot only beyond this many times the doubt of its estimate (about 95 %):
# at one σ, 100 mm of localisation noise had cases given up 2.2 times as often as without.
SHOT_DOUBT = 2.0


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
    def __init__(
        self, play: Play, me: str, started: float, held: skills.HoldClock | None = None
    ) -> None:
        """`held`: the robot's hold clock (the limit counts from its grab, not from this
        case's start)."""
        self.play = play
        self.me = me
        self.sequence: Sequence[Action] = play.case.actions[play.role]
        self.index = 0
        self.action_started = started
        self.pass_seen = False
        self._kicked = False
        self._held = held if held is not None else skills.HoldClock()
        self._opponents: Sequence[Point] = ()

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
        self._held.update(view)
        self._opponents = opponents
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
            command = skills.get_ball(view, self._approach_heading(view, teammates))
            if command.action == "grab" and self._receiver_not_ready(view, teammates, opponents):
                # Held, the ball must go within 3 s: wait behind it for the receiver instead.
                return Outcome(skills.stand(view))
            return Outcome(command)
        if name == "go_to":
            target = self.play.point(float(args[0]), float(args[1]))
            if view.distance_to(target) <= POSITION_TOLERANCE:
                return None
            return Outcome(skills.go_to(view, target))
        if name == "dribble":
            target = self.play.point(float(args[0]), float(args[1]))
            if math.dist(view.ball, target) <= POSITION_TOLERANCE or self._held.must_kick(view):
                # There, or held as long as the league allows: the next action plays the
                # ball from here (a dribble that went on would have it taken away).
                return None
            # The ball rides ahead of the robot: walk the robot so the ball reaches target.
            heading = skills.heading_to(view.ball, target)
            return Outcome(skills.go_to(view, _behind(target, heading), heading))
        if name == "turn":
            if self._shot_follows(self.index):
                return None  # the shot that follows aims itself
            heading = self._turn_heading(action, view)
            if skills.facing(view, heading) or (view.holding and self._held.must_kick(view)):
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
        direction, shot = self._kick_direction(view, self.index, opponents)
        if shot:
            # The kick skill aims a shot past the goalie, so the goalie on its line is not in
            # its way; a body within 40 cm across its first stretch is (anyone's, the goalie's
            # too), as any opponent on a kick's path is (the paper's free path, §4.3.1).
            # Retrieval judges the same (`shot_shut`).
            slack = SHOT_DOUBT * view.opponent_sigma
            if skills.body_in_the_way(view.ball, direction, opponents, slack):
                return Outcome(skills.stand(view), abort=f"opponent on the path of {action}")
        elif _blocked(kick_segment(kind, view.ball, direction), opponents, view) is not None:
            return Outcome(skills.stand(view), abort=f"opponent on the path of {action}")
        else:
            short = skills.short_of_area(view.ball, direction, kind, self.play.defending)
            if short is not None:
                # Moving the ball forward, not a shot: it would come to rest in the goalie's
                # area, so it is kicked (the pass kick's adjustable strength) to stop in front.
                command = skills.aim_and_kick(view, "pass", direction, short)
                if self._held.must_kick(view):
                    command = view.command("kick", kick="pass", kick_distance=short)
                self._kicked = self._kicked or command.action == "kick"
                return Outcome(command)
        command = skills.aim_and_kick(view, kind, direction)
        if self._held.must_kick(view):
            command = view.command("kick", kick=kind)  # the ball-holding rule: now or never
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
        waiting = (
            not pressed
            and view.time - self.action_started < RECEIVER_PATIENCE
            and not self._held.must_kick(view)
        )
        post = self.play.adapted.get(receiver)
        if waiting and post is not None and math.dist(target, post) > RECEIVER_NEAR:
            towards = skills.heading_to(view.ball, target)
            kind = _pass_kick(view.pose[2], towards, math.dist(view.ball, target))
            heading = skills.kick_heading(kind, towards)
            return Outcome(skills.turn_to(view, heading))
        # Led to where the receiver is going when pressed (it runs there while the ball
        # rolls), else at the receiver where it is; if that way is shut, the other.
        for aim in (post, target) if pressed else (target, post):
            if aim is None:
                continue
            distance = min(max(math.dist(view.ball, aim), PASS_MIN_DISTANCE), PASS_MAX_DISTANCE)
            direction = skills.heading_to(view.ball, aim)
            lane = kick_segment("pass", view.ball, direction, distance)
            if _blocked(lane, opponents, view) is None:
                target = aim
                break
        else:
            return Outcome(skills.stand(view), abort=f"opponent on the pass to {receiver}")
        kind = _pass_kick(view.pose[2], direction, distance)
        command = skills.aim_and_kick(view, kind, direction, distance if kind == "pass" else None)
        if self._held.must_kick(view):
            command = view.command("kick", kick=kind, kick_distance=distance)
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

    def _receiver_not_ready(
        self, view: View, teammates: Mapping[str, Point], opponents: Sequence[Point]
    ) -> bool:
        """The next action passes, no opponent presses, and the receiver is still on its
        way to its spot (for at most RECEIVER_PATIENCE)."""
        following = self.sequence[self.index + 1] if self.index + 1 < len(self.sequence) else None
        if following is None or following.name != "pass_ball":
            return False
        if view.time - self.action_started >= RECEIVER_PATIENCE:
            return False
        if any(math.dist(o, view.ball) < PRESSURE_RADIUS for o in opponents):
            return False
        receiver = self.play.robot_of(int(following.args[0]))
        where, post = teammates.get(receiver), self.play.adapted.get(receiver)
        return where is not None and post is not None and math.dist(where, post) > RECEIVER_NEAR

    def _approach_heading(self, view: View, teammates: Mapping[str, Point]) -> float:
        """Get the ball already facing where the next action will send it."""
        following = self.sequence[self.index + 1] if self.index + 1 < len(self.sequence) else None
        if following is not None and following.name == "pass_ball":
            receiver = self.play.robot_of(int(following.args[0]))
            # Facing where the receiver is going: the pass is led there (see _pass).
            target = self.play.adapted.get(receiver) or teammates.get(receiver)
            if target is not None:
                direction = skills.heading_to(view.ball, target)
                # Come at the ball the way that needs the least walking round it: for a
                # side pass, facing across the pass.
                arrival = skills.heading_to(view.position, view.ball)
                kind = _pass_kick(arrival, direction, math.dist(view.ball, target))
                return skills.kick_heading(kind, direction)
        return self._next_heading(view, offset=1)

    def _kick_direction(
        self, view: View, index: int, opponents: Sequence[Point]
    ) -> tuple[float, bool]:
        """Where the kick at `index` sends the ball, and whether it is a shot: a kick the
        case sends at the goal from within a kick of it (or that would cross the goal mouth
        from here), which the kick skill aims where the goalie leaves the goal open (the
        same low-level skill as the reactive team's)."""
        segment = self.play.case.segment_of(self.play.role, index)
        defending = self.play.defending
        if segment is None:
            return skills.heading_to(view.ball, skills.goal_centre(defending)), False
        direction = _direction(segment)
        if _at_goal(view.ball, direction, defending) or _designed_shot(
            self.play.case, segment, defending
        ):
            aim = skills.shot_target(view.ball, opponents, defending)
            return skills.heading_to(view.ball, aim), True
        return direction, False

    def _shot_follows(self, index: int) -> bool:
        """Whether the action after `index` is a kick the case sends at the goal."""
        if index + 1 >= len(self.sequence) or self.sequence[index + 1].name != "kick":
            return False
        segment = self.play.case.segment_of(self.play.role, index + 1)
        return segment is not None and _designed_shot(self.play.case, segment, self.play.defending)

    def _next_heading(self, view: View, offset: int = 1) -> float:
        at = self.index + offset
        following = self.sequence[at] if at < len(self.sequence) else None
        if following is not None and following.name == "turn" and self._shot_follows(at):
            at, following = at + 1, self.sequence[at + 1]  # the shot aims itself
        if following is not None:
            if following.name == "kick":
                direction, _ = self._kick_direction(view, at, self._opponents)
                return skills.kick_heading(str(following.args[0]), direction)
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


def _at_goal(ball: Point, direction: float, defending: Goal) -> bool:
    """Whether a kick from `ball` along `direction` crosses the attacked end line between the
    posts (a shot), within a forward kick's roll."""
    line = attack_sign(defending) * FIELD_HALF_X
    dx = math.cos(direction)
    run = (line - ball[0]) / dx if abs(dx) > 1e-9 else math.inf
    if not 0.0 < run <= KICKS["forward"].distance:
        return False
    return abs(ball[1] + run * math.sin(direction)) <= GOAL_HALF_WIDTH


def _pass_kick(heading: float, direction: float, distance: float) -> str:
    """The kick that sends a pass along `direction` with the least turning from `heading`:
    the pass kick, or a side kick ("left", "right") when the pass is about as long as a
    side kick rolls (CMDash'06's low-level kicks, the same for both approaches)."""
    kinds = ["pass"]
    if SIDE_PASS[0] <= distance <= SIDE_PASS[1]:
        kinds += ["left", "right"]
    return min(kinds, key=lambda k: abs(wrap_angle(skills.kick_heading(k, direction) - heading)))


def _designed_shot(case: Case, segment: Segment, defending: Goal) -> bool:
    """Whether the case kicks the ball forward towards the attacked end line from within a
    kick of the goal (the trajectory is relative to the case's ball): then it is a shot,
    wherever the ball is now, and the kick skill aims it."""
    start = (case.ball[0] + segment.start[0], case.ball[1] + segment.start[1])
    goal = skills.goal_centre(defending)
    towards = math.cos(_direction(segment) - skills.heading_to(start, goal))
    return towards > SHOT_CONE and math.dist(start, goal) <= KICKS["forward"].distance


def _behind(target: Point, heading: float) -> Point:
    return (
        target[0] - HOLD_DISTANCE * math.cos(heading),
        target[1] - HOLD_DISTANCE * math.sin(heading),
    )


def shot_shut(
    case: Case, ball: Point, opponents: Sequence[Point], defending: Goal, sigma: float
) -> bool:
    """Whether `case`, anchored at `ball`, opens with a shot from there that a body stands
    across (`sigma`: the doubt of the opponents' estimates). The case's own trajectory may be
    free while the shot the kick skill aims past the goalie is not: the executor would give
    the case up at its first kick, and retrieval would pick it again."""
    if not case.ball_path:
        return False
    segment = case.ball_path[0]
    if math.hypot(*segment.start) > 1.0:
        return False  # the first kick is from elsewhere: judged there, when it comes
    direction = _direction(segment)
    if not (_at_goal(ball, direction, defending) or _designed_shot(case, segment, defending)):
        return False
    aim = skills.heading_to(ball, skills.shot_target(ball, opponents, defending))
    return skills.body_in_the_way(ball, aim, opponents, SHOT_DOUBT * sigma)


def _blocked(segment: Segment, opponents: Sequence[Point], view: View) -> Point | None:
    """The first opponent in the way of `segment` (the paper's Fig. 7 membership), judged
    beyond the doubt of its estimate: an opponent whose estimate is σ off the line may as well
    stand σ farther from it, and a case is not given up on noise."""
    for opponent in opponents:
        if segment.membership(*opponent, slack=view.opponent_sigma) > THRESHOLD:
            return opponent
    return None
