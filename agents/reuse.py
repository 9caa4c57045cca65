"""One robot's side of the coordination protocol: the epoch's case and the reuse FSM of
paper Fig. 10.

States: INITIAL (election and retrieval happen here; the robot plays the default, reactive
behaviour), ADAPT (walk to the adapted position), WAIT_AT_POS (independent positioning
only), EXECUTE (play the action sequence), WAIT_END (out of the case, or done with it).

Dependent positioning (the default): when the robot whose first action is get_ball reaches
its adapted position it sends Ready and every robot of the case starts EXECUTE at once.
Independent positioning: every robot sends Ready at its position and waits for all. Every
state but INITIAL has a timeout in simulated time; an abort from anyone, for any reason,
ends the epoch (a tombstone) and sends the whole team back to INITIAL.

Every message handler here is idempotent: the brain feeds it the real messages and those
its teammates' beliefs imply (`agents.repair`), often both, often again.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from collections.abc import Set as AbstractSet
from dataclasses import dataclass, field
from typing import Any, Literal, TypeVar

from agents import skills
from agents.election import NO_EPOCH, Election, Fence
from agents.executor import Play, SequenceExecutor
from agents.repair import Resender
from agents.skills import Point, View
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
    PassNote,
    Ready,
    SequenceDone,
)
from cbr.casebase import CaseBase
from cbr.model import Case
from field_sim.geometry import Goal

C = TypeVar("C", bound=CoordinationMessage)
State = Literal["INITIAL", "ADAPT", "WAIT_AT_POS", "EXECUTE", "WAIT_END"]
Positioning = Literal["dependent", "independent"]

# Safety nets, not the way back: a lost Ready, PassMade, SequenceDone or EpochEnded is
# repaired by the next belief that gets through, so no wait needs to cover a lost message,
# only the longest legitimate stint (scenario 3, 100 trials, with and without 30 % of the
# team's messages lost: ADAPT 7.5 s, EXECUTE 20.2 s). A robot outside the case waits in
# WAIT_END while the case's robots adapt and execute, whose own timeouts abort it (and the
# abort reaches it as a message or in their beliefs), so its net is their sum.
_ADAPT, _EXECUTE = 8.0, 25.0
STATE_TIMEOUT: Mapping[State, float] = {
    "ADAPT": _ADAPT,
    "WAIT_AT_POS": 6.0,
    "EXECUTE": _EXECUTE,
    "WAIT_END": _ADAPT + _EXECUTE,
}
# Before anyone plays it, a ball this far from the case's anchor makes the case stale; the
# threshold grows by DRIFT_SIGMAS standard deviations of the two estimates' difference.
BALL_DRIFT = 600.0
DRIFT_SIGMAS = 3.0
# Close enough to the adapted position to be "at position", and never closer than
# ARRIVAL_SIGMAS standard deviations of the robot's own position estimate.
ARRIVAL_TOLERANCE = 150.0
ARRIVAL_SIGMAS = 2.0
# A case given up is not retrieved again for RETRY_AFTER seconds while the ball is within
# RETRY_DISTANCE of where that case was anchored: from the same place the same case meets
# the same end (the same opponent across its kick, the same body on a robot's way to its
# spot), and the team would retrieve it, adapt and give it up for ever.
RETRY_AFTER = 2.0
RETRY_DISTANCE = 300.0
# A case given up because a robot left the team fits as well as before: a teammate's Abort
# for that is no bar to it (any other reason it gives is).
LEFT_THE_TEAM = "left the team"


@dataclass
class Reuse:
    """The case of the current epoch as this robot plays it."""

    fence: Fence
    coordinator: str
    case: Case
    play: Play | None  # None: this robot is not in the case
    roles: dict[str, int]
    adapted: dict[str, Point]
    anchor: Point
    anchor_sigma: float = 0.0
    executor: SequenceExecutor | None = None
    ready: set[str] = field(default_factory=set)
    done: set[str] = field(default_factory=set)
    ball_played: bool = False
    passed: PassNote | None = None  # the pass this robot made

    @property
    def getter(self) -> str | None:
        role = self.case.getter_role
        return next((r for r, k in self.roles.items() if k == role), None)


class Coordination:
    """The epoch, the case and the FSM state of robot `name`, and the messages it sends."""

    def __init__(
        self,
        name: str,
        case_base: CaseBase,
        defending: Goal,
        positioning: Positioning,
        held: skills.HoldClock | None = None,
    ) -> None:
        """`held`: the robot's hold clock, which every case's executor counts with."""
        self.name = name
        self.held = held if held is not None else skills.HoldClock()
        self.case_base = case_base
        self.defending = defending
        self.positioning = positioning
        self.election = Election()
        self.resender = Resender()
        self.state: State = "INITIAL"
        self.state_since = 0.0
        self.reuse: Reuse | None = None
        self.cases_used: list[str] = []
        self.aborts: list[str] = []
        # Case id -> where it was anchored and when it was given up (`retry_barred`).
        self.given_up: dict[str, tuple[Point, float]] = {}
        self.now = 0.0
        # What the executor asked of the body this tick (None: not executing).
        self.executed: MotorCommand | None = None
        self._outbox: list[Message] = []

    def reset(self, now: float) -> None:
        """A new trial."""
        self.election.reset()
        self.resender.reset()
        self.reuse = None
        self.cases_used = []
        self.aborts = []
        self.given_up = {}
        self.state, self.state_since = "INITIAL", now

    def woke(self, stopped_at: float, now: float) -> None:
        """Running again after a stop: what it heard while stopped it handled on the clock
        of its last percept (`stopped_at`), so an epoch or state it entered then starts now
        (else a case would look stale, or a state timed out, the moment it wakes)."""
        if self.election.adopted_at >= stopped_at:
            self.election.adopted_at = now
        if self.state_since >= stopped_at:
            self.state_since = now

    def pause(self) -> None:
        """The world is not playing: every case is over."""
        if self.reuse is not None:
            self.drop_case()
            self.election.end()
        self._enter("INITIAL")

    # --- messages ---------------------------------------------------------------------

    def on_coordination(self, message: CoordinationMessage) -> None:
        """A teammate's message, or one its belief implies."""
        election = self.election
        if not election.admits(message.fence):
            return
        if isinstance(message, CoordinatorElected | CaseAssigned):
            named = (
                message.coordinator if isinstance(message, CoordinatorElected) else message.sender
            )
            if election.adopt(message.fence, named, self.now):
                self.drop_case()
            elif election.coordinator is None:
                # We learnt of this epoch before its announcement arrived.
                election.coordinator = named
        if isinstance(message, CoordinatorElected):
            return
        if isinstance(message, CaseAssigned):
            if message.sender != election.coordinator:
                self.abort(f"case from {message.sender}, not coordinator {election.coordinator}")
            elif self.reuse is None:
                self.apply_case(message)
            return
        if election.adopt(message.fence, None, self.now):
            self.drop_case()  # a newer epoch we missed the start of: follow it, out of its case
        if isinstance(message, Abort | EpochEnded):
            if isinstance(message, Abort) and not message.reason.endswith(LEFT_THE_TEAM):
                self._note_given_up()
            # Before its case too: a tombstone, so that the case, arriving late, is ignored.
            self.drop_case()
            election.end()
            return
        reuse = self.reuse
        if reuse is None or reuse.fence != message.fence:
            return  # the case has not come yet: the sender's beliefs will say it again
        if isinstance(message, Ready):
            if message.robot not in reuse.roles:
                self.abort(f"ready from {message.robot}, who is not in the case")
                return
            reuse.ready.add(message.robot)
            self._start_if_ready()
        elif isinstance(message, PassMade):
            reuse.ball_played = True
            if reuse.executor is not None:
                reuse.executor.on_pass(message.receiver)
        elif isinstance(message, SequenceDone):
            reuse.done.add(message.robot)
            self.end_epoch_if_all_done()

    def apply_case(self, message: CaseAssigned) -> None:
        if message.case_id not in self.case_base:
            self.abort(f"unknown case {message.case_id}")
            return
        case = self.case_base[message.case_id]
        roles = {a.robot: a.role for a in message.roles}
        adapted = {a.robot: (a.x, a.y) for a in message.roles}
        play = None
        if self.name in roles:
            play = Play(case, roles[self.name], roles, message.ball, self.defending, adapted)
        self.reuse = Reuse(
            message.fence,
            message.sender,
            case,
            play,
            roles,
            adapted,
            message.ball,
            message.ball_sigma,
        )
        if message.sender == self.name:
            self.cases_used.append(case.id)
        self._enter("ADAPT" if play is not None else "WAIT_END")

    def resend(self, beliefs: list[Belief]) -> None:
        """Send again what a teammate's belief shows it missed (`agents.repair`)."""
        self._outbox.extend(self.resender.due(self.election, beliefs, self.now))

    # --- the FSM ----------------------------------------------------------------------

    def check(
        self,
        view: View,
        ball_sigma: float,
        present: set[str],
        held: bool,
        lately: AbstractSet[str] = frozenset(),
    ) -> None:
        """Abort when the case stops fitting: a timeout, a robot of the case gone, the ball
        moved (`held`: a teammate has the ball, so it is in play). `lately`: teammates whose
        token is up and who spoke within TAKEOVER_SILENCE (`TeamView.lately`)."""
        reuse = self.reuse
        if self.state == "INITIAL" or reuse is None:
            return
        now = view.time
        if now - self.state_since > STATE_TIMEOUT[self.state]:
            self.abort(f"timeout in {self.state}", unfit=True)
            return
        # A robot that finished its sequence is not needed any more.
        gone = sorted(set(reuse.roles) - reuse.done - {self.name} - present)
        if gone:
            self.abort(f"{gone[0]} {LEFT_THE_TEAM}")
            return
        if reuse.coordinator not in present and not self._plays_on(reuse, lately):
            self.abort(f"coordinator {reuse.coordinator} {LEFT_THE_TEAM}")
            return
        executor = reuse.executor
        if executor is not None and executor.timed_out(now):
            self.abort(f"timeout in {executor.current}", unfit=True)
            return
        played = reuse.ball_played or held
        if self.state in ("ADAPT", "WAIT_AT_POS") and not played and reuse.play is not None:
            drift = math.dist(skills.ball_rest(view), reuse.anchor)
            spread = math.hypot(ball_sigma, reuse.anchor_sigma)
            if drift > BALL_DRIFT + DRIFT_SIGMAS * spread:
                self.abort(f"ball {drift:.0f} mm from the case's", unfit=True)

    def _plays_on(self, reuse: Reuse, lately: AbstractSet[str]) -> bool:
        """Whether this robot plays its part out though the coordinator fell silent: it is
        in EXECUTE, the coordinator has played its own part (or has none) and so is needed
        only to end the epoch, and its token is still up and its silence recent (most likely
        it is losing beliefs, not gone: `agents.selector` waits as long before electing
        without it). A shot half taken is not thrown away for a missing "done"; once its own
        part is over the robot gives the case up if the coordinator is still silent, and a
        coordinator whose token dropped is replaced at once."""
        coordinator = reuse.coordinator
        return (
            self.state == "EXECUTE"
            and coordinator in lately
            and (coordinator not in reuse.roles or coordinator in reuse.done)
        )

    def position(self, view: View, pose_sigma: float) -> None:
        """In ADAPT: report the adapted position reached (the getter, or everyone when
        positioning is independent)."""
        reuse = self.reuse
        if self.state != "ADAPT" or reuse is None or reuse.play is None:
            return
        getter = reuse.getter
        if self.positioning == "dependent" and getter != self.name:
            return
        tolerance = max(ARRIVAL_TOLERANCE, ARRIVAL_SIGMAS * pose_sigma)
        arrived = view.distance_to(reuse.adapted[self.name]) <= tolerance
        # A ball getter that already holds the ball is where the case wants it: the ball
        # moves with it, so walking to a spot relative to the ball would never arrive.
        if arrived or (view.holding and getter == self.name):
            reuse.ready.add(self.name)
            self.send(Ready, robot=self.name)
            if self.positioning == "independent":
                self._enter("WAIT_AT_POS")
            self._start_if_ready()

    def execute(
        self, view: View, teammates: Mapping[str, Point], opponents: Sequence[Point]
    ) -> None:
        """In EXECUTE: one step of the action sequence (its command is `executed`)."""
        self.executed = None
        reuse = self.reuse
        if self.state != "EXECUTE" or reuse is None or reuse.executor is None:
            return
        outcome = reuse.executor.step(view, teammates, opponents)
        for receiver, target in outcome.passes:
            reuse.ball_played = True
            reuse.passed = PassNote(receiver, target)
            self.send(PassMade, passer=self.name, receiver=receiver, target=target)
        if outcome.abort is not None:
            self.abort(outcome.abort, unfit=True)
            self.executed = outcome.command
        elif reuse.executor.done:
            reuse.done.add(self.name)
            self.send(SequenceDone, robot=self.name)
            self._enter("WAIT_END")
            self.end_epoch_if_all_done()
        else:
            self.executed = outcome.command

    def give_up(self) -> None:
        """The coordinator found no case within its window: the epoch ends without one."""
        self.send(EpochEnded)
        self.election.end()

    def end_epoch_if_all_done(self) -> None:
        reuse = self.reuse
        if reuse is None or reuse.coordinator != self.name or not set(reuse.roles) <= reuse.done:
            return
        self.send(EpochEnded)
        self.drop_case()
        self.election.end()

    def _start_if_ready(self) -> None:
        reuse = self.reuse
        if reuse is None or reuse.play is None or self.state not in ("ADAPT", "WAIT_AT_POS"):
            return
        if self.positioning == "dependent":
            go = reuse.getter in reuse.ready
        else:
            go = set(reuse.roles) <= reuse.ready
        if go:
            reuse.executor = SequenceExecutor(reuse.play, self.name, self.now, self.held)
            self._enter("EXECUTE")

    # --- helpers ----------------------------------------------------------------------

    def retry_barred(self, case_id: str, ball: Point) -> bool:
        """Whether `case_id` was given up too lately, and too near `ball`, to be retrieved."""
        noted = self.given_up.get(case_id)
        if noted is None:
            return False
        anchor, when = noted
        return self.now - when < RETRY_AFTER and math.dist(anchor, ball) < RETRY_DISTANCE

    def _note_given_up(self) -> None:
        reuse = self.reuse
        if reuse is not None:
            self.given_up[reuse.case.id] = (reuse.anchor, self.now)

    def abort(self, reason: str, *, unfit: bool = False) -> None:
        """Give the case up and tell the team; `unfit`: it no longer fits the game (a
        timeout, the ball gone, an action that cannot be done), so it is not retried from
        here at once (`retry_barred`)."""
        if unfit:
            self._note_given_up()
        self.aborts.append(reason)
        if self.election.fence != NO_EPOCH:
            self.send(Abort, robot=self.name, reason=reason)
        self.drop_case()
        self.election.end()

    def drop_case(self) -> None:
        self.reuse = None
        self._enter("INITIAL")

    def _enter(self, state: State) -> None:
        if state != self.state:
            self.state = state
            self.state_since = self.now

    def send(self, kind: type[C], **fields: Any) -> C:
        number, selector = self.election.fence
        message = kind(sender=self.name, time=self.now, epoch=number, selector=selector, **fields)
        self.resender.sent(message)
        self._outbox.append(message)
        return message

    def flush(self) -> list[Message]:
        out, self._outbox = self._outbox, []
        return out
