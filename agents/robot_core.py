"""The robot process's core: one brain on one Transport, with no asyncio and no Zenoh.

Both ways of running a robot run this: the process shell (`agents.process`) over Zenoh,
and the in-process runner (`launcher.inprocess`) over the in-memory bus. The core holds
the robot's liveliness token, feeds the brain its percepts, its teammates' beliefs and
coordination messages and membership changes, and publishes what the brain answers: for
each percept the motor command first (the lockstep simulator waits for it), then the
coordination messages, then the robot's belief.

What reaches the brain has been checked here beyond what the codec checks: a percept is
for this robot and finite, a belief comes from a teammate on its own key, a coordination
message's sender and every liveliness key name a robot of the team. Anything else is
dropped and counted in the transport's stats, and logged once per kind, because a brain
that indexes its team by robot number must never see a name it cannot parse. A brain that
raises is logged once per handler, recorded in the timeline every time, and never stops
the robot. What the robot says carries its incarnation.

Percepts that arrive on the bus are answered newest first: the first one of a batch asks
`call_soon` to answer once the batch is in, and a newer one arriving meanwhile replaces
it; a tick older than one already answered is never answered late. `call_soon` is
injected (the shell passes the loop's) so this rule, which is about the protocol and not
about asyncio, is the same everywhere and testable without a loop.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import re
from collections.abc import Callable
from typing import ParamSpec, TypeVar

from agents.brain import Brain
from agents.milestones import Milestones
from agents.repair import CASE_COPIES
from agents.spec import RobotSpec
from bus import strict
from bus.errors import EncodeError, KeyExprError
from bus.keys import NOT_APPLICABLE, AliveKey, MatchKeys
from bus.membership import Membership
from bus.messages import (
    Belief,
    CaseAssigned,
    CoordinationMessage,
    Message,
    MotorCommand,
    Percept,
    TrialControl,
)
from bus.staleness import AWAY_AFTER
from bus.timeline import Timeline
from bus.transport import Transport

T = TypeVar("T")
P = ParamSpec("P")
S = TypeVar("S", bound=Message)
CallSoon = Callable[[Callable[[], None]], object]

log = logging.getLogger("agents.process")


class RobotCore:
    """One brain on one transport. `start()` subscribes and declares the liveliness token."""

    def __init__(
        self,
        spec: RobotSpec,
        brain: Brain,
        transport: Transport,
        incarnation: str,
        *,
        emit: Callable[[str], None] | None = None,
        observe: Callable[[RobotCore], None] | None = None,
        timeline: Timeline | None = None,
        call_soon: CallSoon | None = None,
        cases: str | None = None,
        team_messages: bool = True,
        clock: Callable[[], float] | None = None,
        heard: Callable[[str], bool] | None = None,
    ) -> None:
        """`emit` prints milestone lines; `observe` (benchmarks, tests) is called after
        every input the brain handled; `timeline` gets this robot's part of the run's
        timeline; `call_soon` (default: at once) defers answering a percept from the bus;
        `cases` is the digest of a CBR attacker's case base, for its line-up token. Without
        `team_messages` the robot does not subscribe to its teammates' beliefs and
        coordination (a brain that ignores them: the robot process's keepers). With a
        `clock` (a process's monotonic seconds), an answer that took longer than
        `bus.staleness.AWAY_AFTER` is dropped: the process was stopped in the middle of it.
        `heard(key)` says whether anyone subscribes to `key` now (default: someone always
        does): a belief nobody would receive is not made."""
        self.spec = spec
        self.team_messages = team_messages
        self._heard = heard
        self.cases = cases
        self.name = spec.name
        self.brain = brain
        self.transport = transport
        self.incarnation = incarnation
        self.keys = MatchKeys(spec.match)
        # (trial, tick, playing) of the last answer: a paused simulator repeats its tick, and
        # the first playing percept of a trial shares its tick with the paused ones before it.
        self.answered: tuple[int, int, bool] | None = None
        self.membership = Membership()
        self._emit = emit if emit is not None else _discard
        self.milestones = Milestones(brain, self._emit, timeline, incarnation)
        self._observe = observe
        self._clock = clock
        self._call_soon = call_soon
        self._pending: Percept | None = None
        self._pending_since: float | None = None  # when the pending percept came (clock)
        self._team_robot = re.compile(rf"^{re.escape(spec.team)}-([1-9][0-9]{{0,5}})$")
        self._failed: set[str] = set()
        self._logged: set[str] = set()
        self._percept_key = self.keys.percept(self.name)
        self._cmd_key = self.keys.cmd(self.name)
        self._coord_key = self.keys.coord(spec.team)
        self._belief_key = self.keys.belief(spec.team, spec.robot_id)
        self._belief_prefix = self.keys.belief_all(spec.team).removesuffix("*")

    def start(self) -> None:
        t, k = self.transport, self.keys
        team = self.spec.team
        t.subscribe(self._percept_key, self._on_percept, Percept)
        # One subscription for beliefs and coordination: Zenoh keeps a publisher's order
        # within a subscriber but not across two, and a teammate's belief must not overtake
        # the coordination message it sent just before (its epoch would come unannounced).
        if self.team_messages:
            t.subscribe(f"{k.team(team)}/**", self._on_team, Message)
        t.subscribe(k.referee_control, self._on_control, TrialControl)
        t.subscribe_liveliness(k.alive_all(team), self._on_alive)
        # What it plays, for the referee (bus.keys); before `alive`, so it is there first.
        t.declare_liveliness(self.lineup_key())
        # Last: a peer that sees this token knows the router has the subscribers above.
        t.declare_liveliness(k.alive(team, self.spec.robot_id, self.incarnation))

    def lineup_key(self) -> str:
        """The key of this robot's line-up token: its role, approach, positioning, cases."""
        spec = self.spec
        attacker = spec.role == "attacker"
        return self.keys.lineup(
            spec.team,
            spec.robot_id,
            self.incarnation,
            spec.role,
            approach=spec.approach if attacker else NOT_APPLICABLE,
            positioning=spec.positioning if spec.plays_cbr else NOT_APPLICABLE,
            cases=(self.cases or NOT_APPLICABLE) if spec.plays_cbr else NOT_APPLICABLE,
        )

    # --- percepts -------------------------------------------------------------------

    def _on_percept(self, key: str, percept: Percept) -> None:
        problem = _percept_problem(percept, self.name)
        if problem is not None:
            self._drop(key, "bad_percept", problem)
            return
        first = self._pending is None
        if not first:
            self.transport.stats.dropped[(key, "superseded")] += 1
        self._pending = percept
        if self._clock is not None:
            self._pending_since = self._clock()
        if first:
            if self._call_soon is None:
                self._answer_pending()
            else:
                # After the inbox's current batch: if it holds newer percepts, answer the newest.
                self._call_soon(self._answer_pending)

    def _answer_pending(self) -> None:
        percept, self._pending = self._pending, None
        if percept is not None:
            self._answer(percept, self._pending_since)

    def answer(self, percept: Percept) -> MotorCommand | None:
        """Run the brain on `percept`, publish command, coordination messages and belief,
        and return the command; None (nothing published) for a percept that is dropped."""
        problem = _percept_problem(percept, self.name)
        if problem is not None:
            self._drop(self._percept_key, "bad_percept", problem)
            return None
        return self._answer(percept)

    def _answer(self, percept: Percept, since: float | None = None) -> MotorCommand | None:
        """The answer to `percept`, which came in at `since` on the clock (None: now)."""
        now = (percept.trial, percept.tick, percept.playing)
        last = self.answered
        if last is not None and last[0] == now[0] and now[1:] <= last[1:]:
            self._drop(self._percept_key, "stale_tick", f"tick {percept.tick} again")
            return None
        self.answered = now
        self.milestones.mark(percept)
        if self._away(since):
            # It waited here while the process was stopped: the world has moved on.
            self._drop(self._percept_key, "interrupted", f"tick {percept.tick} came too long ago")
            return None
        if since is None and self._clock is not None:
            since = self._clock()  # answered as it came: the brain's time is what counts
        tick = self._guard("on_percept", self.brain.on_percept, percept)
        if self._away(since):
            # Stopped (SIGSTOP, a stall) while it thought: the answer is to a world long
            # gone, whose team has written this robot off meanwhile. None of it goes out,
            # nor what the brain became in it (what it meant to send is repaired as a lost
            # message is, its state is recorded as the next input leaves it); the next
            # percept tells the brain how long it was away.
            self._drop(self._percept_key, "interrupted", f"the answer to tick {percept.tick}")
            return None
        command = tick.command if tick is not None else _stop(self.name, percept)
        if command.tick != percept.tick or command.sender != self.name:
            command = dataclasses.replace(command, tick=percept.tick, sender=self.name)
        if not self._publish(self._cmd_key, command):
            # The simulator waits for a command: a stop is better than none.
            command = _stop(self.name, percept)
            self._publish(self._cmd_key, command)
        self._publish_coordination(tick.messages if tick is not None else [])
        # A keeper's belief has no listener but a live view or a link plan's nemesis, when
        # there is one: without, Zenoh would not send it, so it is not made and encoded.
        if self._heard is None or self._heard(self._belief_key):
            belief = self._guard("belief", self.brain.belief)
            if belief is not None:
                self._publish(self._belief_key, _stamped(belief, self.incarnation))
        self._after_input()
        return command

    def _away(self, since: float | None) -> bool:
        """Whether the process was away (stopped, stalled) since `since` on its clock."""
        clock = self._clock
        return clock is not None and since is not None and clock() - since > AWAY_AFTER

    # --- teammates ------------------------------------------------------------------

    def _on_team(self, key: str, message: Message) -> None:
        if key == self._coord_key:
            if isinstance(message, CoordinationMessage):
                self._on_coordination(key, message)
                return
            expected = "a coordination message"
        elif key.startswith(self._belief_prefix):
            if isinstance(message, Belief):
                self._on_belief(key, message)
                return
            expected = "a Belief"
        else:
            self._drop(key, "unknown_key", f"a {type(message).__name__} on a key of no use")
            return
        self._drop(key, "unexpected_type", f"{type(message).__name__} where {expected} belongs")

    def _on_belief(self, key: str, belief: Belief) -> None:
        robot = f"{self.spec.team}-{key.rsplit('/', 1)[1]}"
        if belief.robot != robot or belief.sender != robot:
            self._drop(key, "bad_belief", f"a belief of {belief.robot!r} on the key of {robot!r}")
            return
        if robot == self.name:
            return
        if not self._team_robot.match(robot):
            self._drop(key, "bad_belief", f"a belief of {belief.robot!r} on the key of {robot!r}")
            return
        self._deliver(belief)

    def _on_coordination(self, key: str, message: CoordinationMessage) -> None:
        if not self._team_robot.match(message.sender) or not (
            message.selector == "" or self._team_robot.match(message.selector)
        ):
            self._drop(key, "bad_sender", f"{message.TYPE} from {message.sender!r}")
            return
        if message.sender != self.name:
            self.milestones.heard(message)
            self._deliver(message)

    def _deliver(self, message: Message) -> None:
        replies = self._guard("on_message", self.brain.on_message, message)
        self._publish_coordination(replies or [])
        self._after_input()

    def _on_alive(self, key: str, alive: bool) -> None:
        try:
            token: AliveKey | None = self.keys.parse_alive(key)
        except KeyExprError:
            token = None
        robot = token.robot if token is not None else ""
        if token is None or not self._team_robot.match(robot):
            self._drop(key, "bad_liveliness", f"{key!r} names no robot of team {self.spec.team}")
            return
        if robot == self.name:
            return
        if not self.membership.change(robot, token.incarnation, alive):
            return
        present = robot in self.membership
        self._emit(f"peer {self.name} {robot} {'joined' if present else 'left'}")
        replies = self._guard("on_liveliness", self.brain.on_liveliness, robot, present)
        self._publish_coordination(replies or [])
        self._after_input()

    def _on_control(self, _key: str, control: TrialControl) -> None:
        # Brains reset themselves when a percept of a new trial comes; this is for the log.
        self._emit(f"control {self.name} {control.command} trial={control.trial}")

    # --- helpers --------------------------------------------------------------------

    def _after_input(self) -> None:
        self.milestones.check()
        if self._observe is not None:
            self._observe(self)

    def _publish_coordination(self, messages: list[Message]) -> None:
        for message in messages:
            if isinstance(message, CoordinationMessage):
                message = _stamped(message, self.incarnation)
            self.milestones.sent(message)
            for _ in range(CASE_COPIES if isinstance(message, CaseAssigned) else 1):
                self._publish(self._coord_key, message)

    def _publish(self, key: str, message: Message) -> bool:
        """Publish, or drop (logged once) a message the codec cannot carry: a brain's bug."""
        try:
            self.transport.publish(key, message)
        except EncodeError as error:
            self._drop(key, "encode_error", f"cannot send a {type(message).__name__}: {error}")
            return False
        return True

    def _guard(
        self, what: str, call: Callable[P, T], *args: P.args, **kwargs: P.kwargs
    ) -> T | None:
        """`call(...)`, or None if the brain raised: logged once per handler, never fatal
        (but in strict mode, bus.strict)."""
        try:
            return call(*args, **kwargs)
        except Exception as error:
            self.transport.stats.dropped[(what, "brain_error")] += 1
            self.milestones.error(f"brain.{what}", error)
            if what not in self._failed:
                self._failed.add(what)
                log.exception("%s: the brain's %s failed (logged once)", self.name, what)
            strict.survived(f"brain.{what}", error)
            return None

    def _drop(self, key: str, reason: str, detail: str) -> None:
        self.transport.stats.dropped[(key, reason)] += 1
        # Once per reason, not per key: whoever sends garbage chooses the keys.
        if reason not in self._logged:
            self._logged.add(reason)
            log.warning("%s: dropped a message on %s (%s): %s", self.name, key, reason, detail)


def _discard(_line: str) -> None:
    pass


def _stop(name: str, percept: Percept) -> MotorCommand:
    return MotorCommand(sender=name, time=percept.time, tick=percept.tick, action="stop")


def _stamped(message: S, incarnation: str) -> S:
    """`message` as this incarnation's: a copy of the frozen dataclass with one field set
    (teammates ignore what an older incarnation of a restarted robot still says).

    Not `dataclasses.replace`: its constructor would check nothing a built message has not
    passed already, and costs five times as much, at every tick of every robot.
    """
    stamped = object.__new__(type(message))
    vars(stamped).update(vars(message), incarnation=incarnation)
    return stamped


def _percept_problem(percept: Percept, me: str) -> str | None:
    """Why `percept` must not reach the brain, or None."""
    if percept.robot != me:
        return f"a percept of {percept.robot!r}"
    if percept.tick < 0 or percept.trial < 0:
        return f"negative tick or trial ({percept.tick}, {percept.trial})"
    b = percept.ball
    numbers = (*percept.pose, b.x, b.y, b.vx, b.vy, b.age, percept.time)
    if not all(map(math.isfinite, numbers)) or not all(
        math.isfinite(o.x) and math.isfinite(o.y) and math.isfinite(o.theta)
        for o in percept.opponents
    ):
        return "a percept with a non-finite number"
    return None
