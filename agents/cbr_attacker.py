"""The CBR attacker: election, retrieval, case broadcast and the reuse FSM of paper Fig. 10.

States: INITIAL (election and retrieval happen here; the robot plays the default, reactive
behaviour), ADAPT (walk to the adapted position), WAIT_AT_POS (independent positioning
only), EXECUTE (play the action sequence), WAIT_END (out of the case, or done with it).

Dependent positioning (the default): when the robot whose first action is get_ball reaches
its adapted position it sends Ready and every robot of the case starts EXECUTE at once.
Independent positioning: every robot sends Ready at its position and waits for all.
Every state but INITIAL has a timeout in simulated time; an abort from anyone, for any
reason, sends the whole team back to INITIAL under the next epoch.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Literal, TypeVar

from agents import skills
from agents.brain import Tick, belief_of
from agents.election import NO_EPOCH, Election, Fence, closest_to_ball, selector_of
from agents.executor import Play, SequenceExecutor
from agents.reactive import Mate, ReactivePlayer
from agents.skills import Point, View
from agents.team import TeamView
from bus.messages import (
    Abort,
    Belief,
    CaseAssigned,
    CoordinationMessage,
    CoordinatorElected,
    EpochEnded,
    Message,
    MotorCommand,
    PassMade,
    Percept,
    Ready,
    RobotReport,
    RoleAssignment,
    SequenceDone,
    Team,
)
from cbr.casebase import CaseBase
from cbr.model import Problem
from cbr.retrieval import Retriever
from field_sim.geometry import Goal

C = TypeVar("C", bound=CoordinationMessage)
State = Literal["INITIAL", "ADAPT", "WAIT_AT_POS", "EXECUTE", "WAIT_END"]
Positioning = Literal["dependent", "independent"]

STATE_TIMEOUT: Mapping[State, float] = {
    "ADAPT": 10.0,
    "WAIT_AT_POS": 6.0,
    "EXECUTE": 40.0,
    "WAIT_END": 25.0,
}
# The selector names a coordinator again when no case came within this long.
ELECTION_RETRY = 1.0
# Before anyone plays it, a ball this far from the case's anchor makes the case stale.
BALL_DRIFT = 600.0
# Close enough to the adapted position to be "at position".
ARRIVAL_TOLERANCE = 150.0


@dataclass
class _Reuse:
    """The case of the current epoch as this robot plays it."""

    fence: Fence
    coordinator: str
    play: Play | None  # None: this robot is not in the case
    roles: dict[str, int]
    adapted: dict[str, Point]
    executor: SequenceExecutor | None = None
    ready: set[str] = field(default_factory=set)
    done: set[str] = field(default_factory=set)
    ball_played: bool = False


class CBRAttacker:
    def __init__(
        self,
        name: str,
        case_base: CaseBase,
        retriever: Retriever,
        *,
        defending: Goal = "yellow",
        positioning: Positioning = "dependent",
    ) -> None:
        self.name = name
        self.team: Team = "attack"
        self.case_base = case_base
        self.retriever = retriever
        self.defending = defending
        self.positioning = positioning
        self.mates = TeamView(name)
        self.election = Election()
        self.default = ReactivePlayer(defending)
        self.state: State = "INITIAL"
        self.state_since = 0.0
        self.reuse: _Reuse | None = None
        self.cases_used: list[str] = []
        self.aborts: list[str] = []
        self._percept: Percept | None = None
        self._trial: int | None = None
        self._outbox: list[Message] = []

    # --- inputs ---------------------------------------------------------------------

    def on_percept(self, percept: Percept) -> Tick:
        if percept.trial != self._trial:
            self._new_trial(percept.trial, percept.time)
        self._percept = percept
        view = View.of(percept)
        if not percept.playing:
            self._enter("INITIAL", percept.time)
            self.reuse = None
            return Tick(view.command("stop"), self._flush())
        now = percept.time
        present = self.mates.present(now)
        self._check_reuse(view, present)
        if self.state == "INITIAL":
            self._elect_if_selector(view, present)
            self._retrieve_if_coordinator(view, present)
        self._end_epoch_if_all_done(now)
        return Tick(self._act(view), self._flush())

    def on_message(self, message: Message) -> list[Message]:
        now = self._now()
        if isinstance(message, Belief):
            self.mates.on_belief(message, now)
            fence = (message.epoch, message.selector)
            if fence > self.election.fence and self.election.adopt(fence, None, now):
                # A teammate lives in a newer epoch (we were cut off): leave ours.
                self._drop_case(now)
        elif isinstance(message, CoordinationMessage) and message.sender != self.name:
            self._on_coordination(message, now)
        return self._flush()

    def on_liveliness(self, robot: str, alive: bool) -> list[Message]:
        self.mates.on_liveliness(robot, alive)
        return []

    def belief(self) -> Belief | None:
        reuse = self.reuse
        return belief_of(
            self._percept,
            self.state,
            epoch=self.election.fence[0],
            selector=self.election.fence[1],
            case_id=reuse.play.case.id if reuse and reuse.play else None,
            backups=self.default.backups,
        )

    # --- election and retrieval (INITIAL) ---------------------------------------------

    def _elect_if_selector(self, view: View, present: set[str]) -> None:
        if selector_of(present) != self.name:
            return
        heard = {b.robot for b in self.mates.teammates(view.time)}
        if present - heard - {self.name} and view.time - self.state_since < ELECTION_RETRY:
            return  # a present teammate's belief has not arrived yet: wait for it a little
        election = self.election
        stale = (
            election.coordinator is None
            or election.coordinator not in present
            or view.time - election.adopted_at >= ELECTION_RETRY
        )
        if not stale:
            return
        positions = {self.name: view.position}
        for belief in self.mates.teammates(view.time):
            positions[belief.robot] = (belief.pose[0], belief.pose[1])
        coordinator = closest_to_ball(positions, view.ball)
        fence = election.next_fence(self.name)
        election.adopt(fence, coordinator, view.time)
        self._send(CoordinatorElected, coordinator=coordinator)

    def _retrieve_if_coordinator(self, view: View, present: set[str]) -> None:
        if self.election.coordinator != self.name or self.reuse is not None:
            return
        team = {self.name: view.position}
        for belief in self.mates.teammates(view.time):
            team[belief.robot] = (belief.pose[0], belief.pose[1])
        opponents = tuple((o.x, o.y) for o in self._opponents())
        # A rolling ball is judged where it will stop: the case must fit the ball it gets.
        ball = skills.ball_rest(view)
        problem = Problem.of(self.defending, ball, team, opponents)
        result = self.retriever.retrieve(problem)
        if result.retrieved is None:
            return  # default behaviour now, a new retrieval at the next tick
        roles = tuple(
            RoleAssignment(robot, role, *result.adapted[robot])
            for robot, role in sorted(result.correspondence.items())
        )
        message = self._send(CaseAssigned, case_id=result.retrieved.id, ball=ball, roles=roles)
        self._apply_case(message, view.time)

    # --- coordination messages --------------------------------------------------------

    def _on_coordination(self, message: CoordinationMessage, now: float) -> None:
        election = self.election
        if not election.admits(message.fence):
            return
        if isinstance(message, CoordinatorElected | CaseAssigned):
            named = (
                message.coordinator if isinstance(message, CoordinatorElected) else message.sender
            )
            if election.adopt(message.fence, named, now):
                self._drop_case(now)
            elif message.fence == election.fence and election.coordinator is None:
                # We learnt of this epoch from a belief before its announcement arrived.
                election.coordinator = named
        if isinstance(message, CoordinatorElected):
            return
        if isinstance(message, CaseAssigned):
            if message.sender != election.coordinator:
                self._abort(f"case from {message.sender}, not coordinator {election.coordinator}")
                return
            if self.reuse is not None and self.reuse.fence == message.fence:
                return  # already playing it
            self._apply_case(message, now)
            return
        reuse = self.reuse
        if message.fence > election.fence:
            # A newer epoch we missed the start of: follow it, out of its case.
            election.adopt(message.fence, None, now)
            self._drop_case(now)
            return
        if reuse is None or reuse.fence != message.fence:
            return
        if isinstance(message, Abort | EpochEnded):
            self._drop_case(now)
            election.end()
        elif isinstance(message, Ready):
            if message.robot not in reuse.roles:
                self._abort(f"ready from {message.robot}, who is not in the case")
                return
            reuse.ready.add(message.robot)
            self._start_if_ready(now)
        elif isinstance(message, PassMade):
            reuse.ball_played = True
            if reuse.executor is not None:
                reuse.executor.on_pass(message.receiver)
        elif isinstance(message, SequenceDone):
            reuse.done.add(message.robot)
            self._end_epoch_if_all_done(now)

    def _apply_case(self, message: CaseAssigned, now: float) -> None:
        if message.case_id not in self.case_base:
            self._abort(f"unknown case {message.case_id}")
            return
        case = self.case_base[message.case_id]
        roles = {a.robot: a.role for a in message.roles}
        adapted = {a.robot: (a.x, a.y) for a in message.roles}
        play = None
        if self.name in roles:
            play = Play(case, roles[self.name], roles, message.ball, self.defending, adapted)
        self.reuse = _Reuse(message.fence, message.sender, play, roles, adapted)
        if message.sender == self.name:
            self.cases_used.append(case.id)
        self._enter("ADAPT" if play is not None else "WAIT_END", now)

    # --- the reuse FSM ----------------------------------------------------------------

    def _check_reuse(self, view: View, present: set[str]) -> None:
        """Abort when the case stops fitting: timeouts, a robot gone, the ball moved."""
        reuse = self.reuse
        if self.state == "INITIAL" or reuse is None:
            return
        now = view.time
        if now - self.state_since > STATE_TIMEOUT[self.state]:
            if self.state == "WAIT_END" and reuse.play is None:
                self._drop_case(now)  # never heard the end: just go back
                self.election.end()
            else:
                self._abort(f"timeout in {self.state}")
            return
        gone = sorted(set(reuse.roles) - present)
        if gone and self.state != "WAIT_END":
            self._abort(f"{gone[0]} left the team")
            return
        if reuse.coordinator not in present and reuse.coordinator != self.name:
            self._abort(f"coordinator {reuse.coordinator} left the team")
            return
        executor = reuse.executor
        if executor is not None and executor.timed_out(now):
            self._abort(f"timeout in {executor.current}")
            return
        played = reuse.ball_played or any(m.has_ball for m in self._mates(view))
        if self.state in ("ADAPT", "WAIT_AT_POS") and not played and reuse.play is not None:
            drift = math.dist(skills.ball_rest(view), reuse.play.anchor)
            if drift > BALL_DRIFT:
                self._abort(f"ball {drift:.0f} mm from the case's")

    def _start_if_ready(self, now: float) -> None:
        reuse = self.reuse
        if reuse is None or reuse.play is None or self.state not in ("ADAPT", "WAIT_AT_POS"):
            return
        getter = reuse.play.robot_of(reuse.play.case.getter_role)
        if self.positioning == "dependent":
            go = getter in reuse.ready
        else:
            go = set(reuse.roles) <= reuse.ready
        if go:
            reuse.executor = SequenceExecutor(reuse.play, self.name, now)
            self._enter("EXECUTE", now)

    def _act(self, view: View) -> MotorCommand:
        reuse = self.reuse
        if self.state == "ADAPT" and reuse is not None and reuse.play is not None:
            target = reuse.adapted[self.name]
            getter = reuse.play.robot_of(reuse.play.case.getter_role)
            # A ball getter that already holds the ball is where the case wants it: the ball
            # moves with it, so walking to a spot relative to the ball would never arrive.
            arrived = view.distance_to(target) <= ARRIVAL_TOLERANCE
            reports = self.positioning == "independent" or getter == self.name
            if reports and (arrived or (view.holding and getter == self.name)):
                reuse.ready.add(self.name)
                self._send(Ready, robot=self.name)
                if self.positioning == "independent":
                    self._enter("WAIT_AT_POS", view.time)
                self._start_if_ready(view.time)
            if self.state == "ADAPT":
                # Walk round the ball, not through it: the case needs it where it is.
                return skills.go_to(view, skills.detour(view, target, view.ball))
        if self.state == "WAIT_AT_POS":
            return skills.stand(view)
        if self.state == "EXECUTE" and reuse is not None and reuse.executor is not None:
            teammates = {m.name: m.position for m in self._mates(view)}
            outcome = reuse.executor.step(view, teammates, [(o.x, o.y) for o in self._opponents()])
            for receiver, target in outcome.passes:
                reuse.ball_played = True
                self._send(PassMade, passer=self.name, receiver=receiver, target=target)
            if outcome.abort is not None:
                self._abort(outcome.abort)
                return outcome.command
            if reuse.executor.done:
                reuse.done.add(self.name)
                self._send(SequenceDone, robot=self.name)
                self._enter("WAIT_END", view.time)
                self._end_epoch_if_all_done(view.time)
            else:
                return outcome.command
        busy = self.state in ("EXECUTE", "WAIT_END", "ADAPT") and reuse is not None
        playing_others = (
            busy and reuse is not None and bool(set(reuse.roles) - reuse.done - {self.name})
        )
        return self.default.act(
            view,
            self._mates(view),
            [(o.x, o.y) for o in self._opponents()],
            teammate_busy=playing_others,
        )

    def _end_epoch_if_all_done(self, now: float) -> None:
        reuse = self.reuse
        if reuse is None or reuse.coordinator != self.name or not set(reuse.roles) <= reuse.done:
            return
        self._send(EpochEnded)
        self._drop_case(now)
        self.election.end()

    # --- helpers ----------------------------------------------------------------------

    def _abort(self, reason: str) -> None:
        self.aborts.append(reason)
        if self.election.fence != NO_EPOCH:
            self._send(Abort, robot=self.name, reason=reason)
        self._drop_case(self._now())
        self.election.end()

    def _drop_case(self, now: float) -> None:
        self.reuse = None
        self._enter("INITIAL", now)

    def _enter(self, state: State, now: float) -> None:
        if state != self.state:
            self.state = state
            self.state_since = now

    def _send(self, kind: type[C], **fields: object) -> C:
        number, selector = self.election.fence
        message = kind(
            sender=self.name,
            time=self._now(),
            epoch=number,
            selector=selector,
            **fields,
        )
        self._outbox.append(message)
        return message

    def _flush(self) -> list[Message]:
        out, self._outbox = self._outbox, []
        return out

    def _now(self) -> float:
        return self._percept.time if self._percept is not None else 0.0

    def _mates(self, view: View) -> list[Mate]:
        return [
            Mate(b.robot, (b.pose[0], b.pose[1]), b.has_ball)
            for b in self.mates.teammates(view.time)
        ]

    def _opponents(self) -> tuple[RobotReport, ...]:
        return self._percept.opponents if self._percept is not None else ()

    def _new_trial(self, trial: int, now: float) -> None:
        self._trial = trial
        self.state_since = now
        self.mates.reset()
        self.election.reset()
        self.default.reset()
        self.reuse = None
        self.cases_used = []
        self.aborts = []
        self.state = "INITIAL"
