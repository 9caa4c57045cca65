"""The CBR attacker: election, retrieval, the case broadcast and the reuse FSM of paper
Fig. 10, on filtered estimates, with the repair that keeps the team on one shared state.

A tick has two halves. Deciding (`_decide`) changes state and sends messages: the re-sends
of `agents.repair`, aborts (`agents.reuse`), the election (`agents.selector`, when this
robot selects) and the retrieval in INITIAL,
Ready at the adapted position, one step of the action sequence, the end of the epoch.
Acting (`_act`) only turns the state into this tick's motor command.

What the brain hears is checked before it counts: a teammate's belief or message of an
older incarnation or trial is ignored (`agents.team`), an epoch implausibly far ahead of
every epoch known is not adopted (and a robot alone that far above its team falls back to
the team's epoch, `agents.election`), and each belief also stands for the coordination
messages it implies (`agents.repair.implied_by`). A restarted robot remembers nothing: it
waits an election round for its team before electing alone (its epochs would start again
at 1), and as a coordinator whose teammates play a case of its epoch that it does not hold,
it aborts the epoch rather than send a second case in it.
"""

from __future__ import annotations

from agents import skills
from agents.brain import Tick, belief_of
from agents.election import (
    ELECTION_ROUND,
    RETRIEVAL_WINDOW,
    TAKEOVER_SILENCE,
    AloneAbove,
    Election,
)
from agents.estimate import BallFilter, OpponentFilter, PoseFilter
from agents.executor import shot_shut
from agents.reactive import Mate, ReactivePlayer
from agents.repair import implied_by
from agents.reuse import (
    ARRIVAL_TOLERANCE,
    BALL_DRIFT,
    STATE_TIMEOUT,
    Coordination,
    Positioning,
    Reuse,
    State,
)
from agents.selector import Selector
from agents.skills import Point, View
from agents.team import SILENCE, TeamView
from bus.messages import (
    BallPercept,
    Belief,
    CaseAssigned,
    CoordinationMessage,
    EpochEnded,
    Message,
    MotorCommand,
    Percept,
    RoleAssignment,
    Team,
)
from cbr.casebase import CaseBase
from cbr.model import Problem
from cbr.retrieval import Retrieval, Retriever, finish
from field_sim.geometry import BALL_DECELERATION, Goal

__all__ = [
    "ARRIVAL_TOLERANCE",
    "BALL_DRIFT",
    "ELECTION_RETRY",
    "STATE_TIMEOUT",
    "CBRAttacker",
    "Positioning",
    "State",
]

ELECTION_RETRY = ELECTION_ROUND


class CBRAttacker:
    def __init__(
        self,
        name: str,
        case_base: CaseBase,
        retriever: Retriever,
        *,
        defending: Goal = "yellow",
        positioning: Positioning = "dependent",
        carpet: float = BALL_DECELERATION,
    ) -> None:
        """`carpet`: how the robot believes the carpet slows a free ball (mm/s²: the world
        profile's, as a team calibrates its robots to the field)."""
        self.name = name
        self.team: Team = "attack"
        self.case_base = case_base
        self.retriever = retriever
        self.defending = defending
        self.positioning = positioning
        self.mates = TeamView(name)
        # One clock of the ball held, whatever plays it: a case, the next one, the default.
        self.held = skills.HoldClock()
        self.protocol = Coordination(name, case_base, defending, positioning, self.held)
        self.default = ReactivePlayer(defending, self.held, name)
        self.ball_filter = BallFilter(carpet)
        self.pose_filter = PoseFilter()
        self.opponent_filter = OpponentFilter()
        self._opponent_estimates: list[Point] = []
        self._alone_above = AloneAbove()
        self._ball_sigma = 0.0
        self._pose_sigma = 0.0
        self._commanded: MotorCommand | None = None  # last tick's: the pose filter's odometry
        self.selector = Selector(name, self.mates, self.protocol)
        self._view: View | None = None
        self._percept: Percept | None = None
        self._trial: int | None = None
        self._woke_at: float | None = None

    # --- what the protocol state looks like from outside ------------------------------

    @property
    def election(self) -> Election:
        return self.protocol.election

    @property
    def state(self) -> State:
        return self.protocol.state

    @property
    def reuse(self) -> Reuse | None:
        return self.protocol.reuse

    @property
    def aborts(self) -> list[str]:
        return self.protocol.aborts

    @property
    def cases_used(self) -> list[str]:
        return self.protocol.cases_used

    @property
    def role(self) -> int | None:
        """This robot's role in the case it plays (None: no case, or not in it)."""
        reuse = self.reuse
        return None if reuse is None or reuse.play is None else reuse.play.role

    @property
    def target(self) -> Point | None:
        """This robot's adapted position in the case it plays."""
        reuse = self.reuse
        return None if reuse is None or reuse.play is None else reuse.adapted[self.name]

    @property
    def state_timeout(self) -> float | None:
        """How long the current state may last (simulated seconds; None: for ever)."""
        return STATE_TIMEOUT.get(self.state)

    # --- inputs -----------------------------------------------------------------------

    def on_percept(self, percept: Percept) -> Tick:
        if percept.trial != self._trial:
            self._new_trial(percept.trial, percept.time)
        elif self._percept is not None and percept.time - self._percept.time > SILENCE:
            self._woke_at = percept.time  # stopped (SIGSTOP, a stall) and running again
            self.protocol.woke(self._percept.time, percept.time)
        self._percept = percept
        self.protocol.now = percept.time
        view = self._estimate(percept)
        self.held.update(view)
        if not percept.playing:
            self.protocol.pause()
            command = view.command("stop")
        elif self._just_woke(percept.time):
            # Back from a stop and not heard from its team since: whatever it holds (an
            # epoch, a case, its part in it) may be over. It stands still and acts in
            # nothing until a teammate's belief tells it where the team is.
            command = skills.stand(view)
        else:
            self._decide(view)
            command = self._act(view)
        self._commanded = command
        return Tick(command, self.protocol.flush())

    def on_message(self, message: Message) -> list[Message]:
        now = self._now()
        if isinstance(message, Belief):
            if self.mates.on_belief(message, now):
                self._on_belief(message)
        elif (
            isinstance(message, CoordinationMessage)
            and message.sender != self.name
            and self.mates.admits(message.sender, message.incarnation)
            and self._plausible(message.fence, message.sender)
        ):
            self._hear(message)
        return self.protocol.flush()

    def on_liveliness(self, robot: str, alive: bool) -> list[Message]:
        self.mates.on_liveliness(robot, alive)
        if not alive:
            self.selector.on_departure(self._now())
        return []

    def _hear(self, message: CoordinationMessage) -> None:
        if isinstance(message, EpochEnded):
            self.selector.on_epoch_end(message)
        self.protocol.on_coordination(message)

    def belief(self) -> Belief | None:
        election, reuse = self.election, self.reuse
        if reuse is not None and reuse.fence != election.fence:
            reuse = None
        play = reuse.play if reuse is not None else None
        executor = reuse.executor if reuse is not None else None
        view = self._view
        return belief_of(
            self._percept,
            self.state,
            epoch=election.fence[0],
            selector=election.fence[1],
            case_id=reuse.case.id if reuse is not None else None,
            backups=self.default.backups,
            pose=view.pose if view is not None else None,
            ball=self._ball_percept(),
            coordinator=election.coordinator or "",
            role=play.role if play is not None else None,
            step=executor.index if executor is not None else 0,
            ready=reuse is not None and self.name in reuse.ready,
            passed=reuse.passed if reuse is not None else None,
            done=reuse is not None and self.name in reuse.done,
            ended=election.ended,
        )

    # --- what the brain hears ---------------------------------------------------------

    def _on_belief(self, belief: Belief) -> None:
        election = self.election
        if belief.fence < election.fence or not self._plausible(belief.fence, belief.robot):
            return  # behind us: our re-sends are for it, nothing in it is news
        # A teammate lives in a newer epoch (we were cut off): leave ours. (With its
        # coordinator known, the election it implies does the same.)
        if not belief.coordinator and election.adopt(belief.fence, None, self._now()):
            self.protocol.drop_case()
        for message in implied_by(belief):
            self._hear(message)

    def _plausible(self, fence: tuple[int, str], sender: str) -> bool:
        """An epoch no further ahead than legitimate elections go from what others say."""
        others = [b.epoch for b in self.mates.teammates(self._now()) if b.robot != sender]
        return self.election.plausible(fence, max(others, default=0))

    # --- deciding: state changes and messages -----------------------------------------

    def _decide(self, view: View) -> None:
        now, protocol = view.time, self.protocol
        present = self.mates.present(now)
        beliefs = self.mates.teammates(now)
        self._fall_back_if_alone_above(beliefs, now)
        held = any(b.has_ball for b in beliefs)
        lately = self.mates.lately(now, TAKEOVER_SILENCE)
        protocol.check(view, self._ball_sigma, present, held, lately)
        # What teammates missed of what we sent before this tick (nothing of an epoch just
        # aborted: a case re-sent in the tick of its abort is a coordinator acting), then
        # this tick.
        protocol.resend(beliefs)
        if protocol.state == "INITIAL":
            self.selector.elect_if_due(view, present, beliefs)
            self._retrieve_if_coordinator(view, beliefs)
        protocol.position(view, self._pose_sigma)
        teammates = {b.robot: (b.pose[0], b.pose[1]) for b in beliefs}
        protocol.execute(view, teammates, self._opponent_points())
        protocol.end_epoch_if_all_done()

    def _fall_back_if_alone_above(self, beliefs: list[Belief], now: float) -> None:
        if not self._alone_above.due(self.election.fence[0], [b.epoch for b in beliefs], now):
            return
        team = max(beliefs, key=lambda b: b.fence)
        self.protocol.drop_case()
        self.election.fall_back(team.fence, team.coordinator or None, now)
        if team.ended:
            self.election.end()

    def _just_woke(self, now: float) -> bool:
        """Running again after a stop, and no teammate has spoken since (for at most an
        election round): its picture of the team is as old as the stop."""
        woke = self._woke_at
        return woke is not None and now - woke < ELECTION_ROUND and not self.mates.heard_since(woke)

    def _retrieve_if_coordinator(self, view: View, beliefs: list[Belief]) -> None:
        election = self.election
        if election.coordinator != self.name or election.ended or self.reuse is not None:
            return
        if view.time - election.adopted_at >= RETRIEVAL_WINDOW:
            self.protocol.give_up()  # no case in time: the selector elects on this word
            return
        held = [
            b.case_id for b in beliefs if b.fence == election.fence and b.case_id and not b.ended
        ]
        if held:
            # Teammates play a case of our epoch we do not hold: we are a restarted process
            # that learnt its old role from their beliefs. Another case would split the team.
            self.protocol.abort(f"case {held[0]} of this epoch is not known to its coordinator")
            return
        team = {self.name: view.position}
        for belief in beliefs:
            team[belief.robot] = (belief.pose[0], belief.pose[1])
        # A rolling ball is judged where it will stop: the case must fit the ball it gets.
        ball = skills.ball_rest(view)
        problem = Problem.of(self.defending, ball, team, self._opponent_points())
        result = self._playable(problem, self.retriever.retrieve(problem))
        if result.retrieved is None:
            return  # default behaviour now, a new retrieval at the next tick
        roles = tuple(
            RoleAssignment(robot, role, *result.adapted[robot])
            for robot, role in sorted(result.correspondence.items())
        )
        message = self.protocol.send(
            CaseAssigned,
            case_id=result.retrieved.id,
            ball=ball,
            roles=roles,
            ball_sigma=self._ball_sigma,
        )
        self.protocol.apply_case(message)

    def _playable(self, problem: Problem, result: Retrieval) -> Retrieval:
        """The case to play of `result`: its first that was not given up just now from here
        (`Coordination.retry_barred`) and whose opening shot no body shuts (the executor
        would give it up at its kick: `agents.executor.shot_shut`)."""
        sigma = self.opponent_filter.sigma
        for k, candidate in enumerate(result.candidates):
            if self.protocol.retry_barred(candidate.id, problem.ball):
                continue
            if not shot_shut(
                candidate.case, problem.ball, problem.opponents, self.defending, sigma
            ):
                return result if k == 0 else finish(problem, [candidate])
        return Retrieval(())

    # --- acting: the command ----------------------------------------------------------

    def _act(self, view: View) -> MotorCommand:
        protocol, reuse = self.protocol, self.reuse
        if protocol.executed is not None:
            return protocol.executed
        if self.state == "ADAPT" and reuse is not None and reuse.play is not None:
            # Walk round the ball, not through it: the case needs it where it is.
            target = reuse.adapted[self.name]
            return skills.go_to(view, skills.detour(view, target, view.ball))
        if self.state == "WAIT_AT_POS":
            return skills.stand(view)
        busy = self.state in ("EXECUTE", "WAIT_END", "ADAPT") and reuse is not None
        playing_others = (
            busy and reuse is not None and bool(set(reuse.roles) - reuse.done - {self.name})
        )
        return self.default.act(
            view, self._mates(view), self._opponent_points(), teammate_busy=playing_others
        )

    # --- helpers ----------------------------------------------------------------------

    def _estimate(self, percept: Percept) -> View:
        """The percept as the filters see it: the brain's view of this tick."""
        holding = self._view is not None and self._view.holding
        pose = self.pose_filter.update(percept.pose, percept.time, self._commanded, holding)
        ball = self.ball_filter.update(percept.ball, percept.time)
        self._opponent_estimates = self.opponent_filter.update(percept.opponents, percept.time)
        self._pose_sigma, self._ball_sigma = pose.sigma, ball.sigma
        self._view = View(
            percept.robot,
            percept.tick,
            percept.time,
            pose.pose,
            ball.position,
            ball.velocity,
            ball.seen,
            percept.holding_ball,
            grab_missed=(
                self._commanded is not None
                and self._commanded.action == "grab"
                and not percept.holding_ball
                and pose.sigma + ball.sigma > 0.0
            ),
            opponent_sigma=self.opponent_filter.sigma,
            carpet=self.ball_filter.carpet,
        )
        return self._view

    def _ball_percept(self) -> BallPercept | None:
        estimate = self.ball_filter.estimate
        if estimate is None:
            return None
        (x, y), (vx, vy) = estimate.position, estimate.velocity
        return BallPercept(x, y, vx, vy, estimate.seen, estimate.age)

    def _now(self) -> float:
        return self._percept.time if self._percept is not None else 0.0

    def _mates(self, view: View) -> list[Mate]:
        return [
            Mate(b.robot, (b.pose[0], b.pose[1]), b.has_ball)
            for b in self.mates.teammates(view.time)
        ]

    def _opponent_points(self) -> list[Point]:
        return list(self._opponent_estimates)

    def _new_trial(self, trial: int, now: float) -> None:
        self._trial = trial
        self._woke_at = None
        self.selector.reset(now)
        self.mates.reset(trial)
        self.protocol.reset(now)
        self.default.reset()
        self.ball_filter.reset()
        self.pose_filter.reset()
        self._commanded = None
        self.opponent_filter.reset()
        self._alone_above.reset()
