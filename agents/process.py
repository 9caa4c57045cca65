"""The robot process: one brain wired to the bus (DESIGN.md §1, §5, §10).

The process is the thin, impure shell around a sans-I/O brain. It holds the robot's
liveliness token, feeds the brain its percepts, its teammates' beliefs and coordination
messages and membership changes, and publishes what the brain answers: for each percept
the motor command first (the lockstep simulator waits for it), then the coordination
messages, then the robot's belief.

What reaches the brain has been checked here beyond what the codec checks: a percept is
for this robot and finite, a belief comes from a teammate on its own key, a coordination
message's sender and every liveliness key name a robot of the team. Anything else is
dropped and counted in the transport's stats, and logged once per kind, because a brain
that indexes its team by robot number must never see a name it cannot parse.

Percepts are answered newest first: when several wait in the inbox, only the last is
answered, and a tick older than one already answered is never answered late.

Nothing goes on the wire beyond DESIGN.md §10, but the process prints (stdout, one line
each, flushed) the milestones a test or an operator waits on:

    robot attack-1 ready (cbr, dependent) on tcp/127.0.0.1:7447
    peer attack-1 attack-2 joined                   (or left: its last token went)
    state attack-1 ADAPT epoch=(3,attack-1) case=pass-x coordinator=attack-2 trial=0 tick=41
    abort attack-1 epoch=(3,attack-1) ball 700 mm from the case's
    control attack-1 reset trial=4
    robot attack-1 stopping

`case=-` / `coordinator=-` mean none; `trial=-1 tick=-1` that no percept came yet.
"""

from __future__ import annotations

import asyncio
import dataclasses
import logging
import math
import re
import signal
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Literal, TypeVar

from agents.brain import Brain
from agents.cbr_attacker import CBRAttacker, Positioning
from agents.milestones import Milestones
from agents.players import Keeper, ReactiveAttacker
from bus.errors import EncodeError, KeyExprError
from bus.keys import AliveKey, MatchKeys
from bus.messages import (
    Belief,
    CoordinationMessage,
    Message,
    MotorCommand,
    Percept,
    Team,
    TrialControl,
    robot_name,
)
from bus.transport import Transport
from bus.zenoh_transport import ZenohTransport
from cbr.casebase import CaseBase

Role = Literal["attacker", "defender", "goalie"]
Approach = Literal["cbr", "reactive"]
ROLES_OF_TEAM: dict[Team, tuple[Role, ...]] = {
    "attack": ("attacker",),
    "defend": ("defender", "goalie"),
}
DEFAULT_MATCH = "local"

T = TypeVar("T")

log = logging.getLogger("agents.process")


class RobotProcessError(Exception):
    """A robot that cannot be started as asked (flags that do not fit together)."""


@dataclass(frozen=True)
class RobotSpec:
    """Who this process is: the command line, checked."""

    robot_id: int
    team: Team
    role: Role
    approach: Approach = "cbr"
    positioning: Positioning = "dependent"
    match: str = DEFAULT_MATCH

    def __post_init__(self) -> None:
        if self.robot_id < 1:
            raise RobotProcessError(f"robot id must be a positive integer, got {self.robot_id}")
        if self.role not in ROLES_OF_TEAM[self.team]:
            allowed = " or ".join(ROLES_OF_TEAM[self.team])
            raise RobotProcessError(f"a robot of team {self.team} plays {allowed}, not {self.role}")

    @property
    def name(self) -> str:
        return robot_name(self.team, self.robot_id)

    @property
    def plays_cbr(self) -> bool:
        return self.role == "attacker" and self.approach == "cbr"

    def describe(self) -> str:
        if self.role != "attacker":
            return self.role
        if self.approach == "cbr":
            return f"cbr, {self.positioning}"
        return self.approach


def build_brain(spec: RobotSpec, case_base: CaseBase | None = None) -> Brain:
    """The brain `spec` asks for; a CBR attacker retrieves from `case_base` (default: packaged)."""
    if spec.role != "attacker":
        return Keeper(spec.name, spec.role)
    if spec.approach == "reactive":
        return ReactiveAttacker(spec.name)
    from cbr.fast import FastRetriever

    base = case_base if case_base is not None else CaseBase.load()
    return CBRAttacker(spec.name, base, FastRetriever(base), positioning=spec.positioning)


# --- the process --------------------------------------------------------------------------


class RobotProcess:
    """One brain on one transport. `start()` subscribes and declares the liveliness token."""

    def __init__(
        self,
        spec: RobotSpec,
        brain: Brain,
        transport: Transport,
        incarnation: str,
        *,
        emit: Callable[[str], None] | None = None,
        observe: Callable[[RobotProcess], None] | None = None,
        loop: asyncio.AbstractEventLoop | None = None,
    ) -> None:
        """`emit` prints milestone lines; `observe` (benchmarks, tests) is called after
        every input the brain handled, with this process."""
        self.spec = spec
        self.name = spec.name
        self.brain = brain
        self.transport = transport
        self.incarnation = incarnation
        self.keys = MatchKeys(spec.match)
        # (trial, tick, playing) of the last answer: a paused simulator repeats its tick, and
        # the first playing percept of a trial shares its tick with the paused ones before it.
        self.answered: tuple[int, int, bool] | None = None
        self._emit = emit if emit is not None else _discard
        self.milestones = Milestones(brain, self._emit)
        self._observe = observe
        self._loop = loop
        self._pending: Percept | None = None
        self._team_robot = re.compile(rf"^{re.escape(spec.team)}-([1-9][0-9]{{0,5}})$")
        # Live incarnations per teammate: a restarted robot's old token may vanish after its
        # new one appeared, and that must not make the robot look gone.
        self._incarnations: dict[str, set[str]] = {}
        self._failed: set[str] = set()
        self._logged: set[str] = set()
        self._cmd_key = self.keys.cmd(self.name)
        self._coord_key = self.keys.coord(spec.team)
        self._belief_key = self.keys.belief(spec.team, spec.robot_id)
        self._belief_prefix = self.keys.belief_all(spec.team).removesuffix("*")

    def start(self) -> None:
        t, k = self.transport, self.keys
        team = self.spec.team
        t.subscribe(k.percept(self.name), self._on_percept, Percept)
        # One subscription for beliefs and coordination: Zenoh keeps a publisher's order
        # within a subscriber but not across two, and a teammate's belief must not overtake
        # the coordination message it sent just before (its epoch would come unannounced).
        t.subscribe(f"{k.team(team)}/**", self._on_team, Message)
        t.subscribe(k.referee_control, self._on_control, TrialControl)
        t.subscribe_liveliness(k.alive_all(team), self._on_alive)
        # Last: a peer that sees this token knows the router has the subscribers above.
        t.declare_liveliness(k.alive(team, self.spec.robot_id, self.incarnation))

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
        if first:
            # After the inbox's current batch: if it holds newer percepts, answer the newest.
            loop = self._loop if self._loop is not None else asyncio.get_running_loop()
            loop.call_soon(self._answer_pending)

    def _answer_pending(self) -> None:
        percept, self._pending = self._pending, None
        if percept is not None:
            self.answer(percept)

    def answer(self, percept: Percept) -> None:
        """Run the brain on `percept` and publish command, coordination messages, belief."""
        now = (percept.trial, percept.tick, percept.playing)
        last = self.answered
        if last is not None and last[0] == now[0] and now[1:] <= last[1:]:
            self._drop(self.keys.percept(self.name), "stale_tick", f"tick {percept.tick} again")
            return
        self.answered = now
        tick = self._guard("on_percept", lambda: self.brain.on_percept(percept))
        command = tick.command if tick is not None else _stop(self.name, percept)
        if command.tick != percept.tick or command.sender != self.name:
            command = dataclasses.replace(command, tick=percept.tick, sender=self.name)
        if not self._publish(self._cmd_key, command):
            # The simulator waits for a command: a stop is better than none.
            self._publish(self._cmd_key, _stop(self.name, percept))
        self._publish_coordination(tick.messages if tick is not None else [])
        belief = self._guard("belief", self.brain.belief)
        if belief is not None:
            stamped = dataclasses.replace(belief, incarnation=self.incarnation)
            self._publish(self._belief_key, stamped)
        self._after_input()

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
        if belief.robot != robot or belief.sender != robot or not self._team_robot.match(robot):
            self._drop(key, "bad_belief", f"a belief of {belief.robot!r} on the key of {robot!r}")
            return
        if robot != self.name:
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
        replies = self._guard("on_message", lambda: self.brain.on_message(message))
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
        live = self._incarnations.setdefault(robot, set())
        was_present = bool(live)
        if alive:
            live.add(token.incarnation)
        else:
            live.discard(token.incarnation)
        if bool(live) == was_present:
            return
        self._emit(f"peer {self.name} {robot} {'joined' if live else 'left'}")
        replies = self._guard("on_liveliness", lambda: self.brain.on_liveliness(robot, bool(live)))
        self._publish_coordination(replies or [])
        self._after_input()

    def _on_control(self, _key: str, control: TrialControl) -> None:
        # Brains reset themselves when a percept of a new trial comes; this is for the log.
        self._emit(f"control {self.name} {control.command} trial={control.trial}")

    # --- helpers --------------------------------------------------------------------

    def _after_input(self) -> None:
        self.milestones.check(None if self.answered is None else self.answered[:2])
        if self._observe is not None:
            self._observe(self)

    def _publish_coordination(self, messages: list[Message]) -> None:
        for message in messages:
            self.milestones.sent(message)
            self._publish(self._coord_key, message)

    def _publish(self, key: str, message: Message) -> bool:
        """Publish, or drop (logged once) a message the codec cannot carry: a brain's bug."""
        try:
            self.transport.publish(key, message)
        except EncodeError as error:
            self._drop(key, "encode_error", f"cannot send a {type(message).__name__}: {error}")
            return False
        return True

    def _guard(self, what: str, call: Callable[[], T]) -> T | None:
        """`call()`, or None if the brain raised: logged once per handler, never fatal."""
        try:
            return call()
        except Exception:
            self.transport.stats.dropped[(what, "brain_error")] += 1
            if what not in self._failed:
                self._failed.add(what)
                log.exception("%s: the brain's %s failed (logged once)", self.name, what)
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


def _percept_problem(percept: Percept, me: str) -> str | None:
    """Why `percept` must not reach the brain, or None."""
    if percept.robot != me:
        return f"a percept of {percept.robot!r}"
    if percept.tick < 0 or percept.trial < 0:
        return f"negative tick or trial ({percept.tick}, {percept.trial})"
    b = percept.ball
    numbers: list[float] = [*percept.pose, b.x, b.y, b.vx, b.vy, b.age, percept.time]
    numbers.extend(v for o in percept.opponents for v in (o.x, o.y, o.theta))
    if not all(math.isfinite(v) for v in numbers):
        return "a percept with a non-finite number"
    return None


def load_case_base(paths: tuple[Path, ...]) -> CaseBase:
    """The case base from `paths` (the packaged one if empty); CaseFileError if bad."""
    return CaseBase.load(list(paths) if paths else None)


async def serve(
    spec: RobotSpec,
    brain: Brain,
    router: str,
    incarnation: str,
    *,
    emit: Callable[[str], None],
    connect_timeout: float = 0.0,
) -> None:
    """Run `brain` as robot `spec` over the router at `router` until SIGTERM or SIGINT.

    The session is opened here, inside the running loop, so after any fork; it is closed
    (its liveliness token withdrawn at once) however this returns. TransportError if the
    router cannot be reached.
    """
    loop = asyncio.get_running_loop()
    transport = ZenohTransport.open(router, connect_timeout=connect_timeout)
    # Only now: until there is a session to close, the default SIGTERM (die) is right, and
    # a robot still waiting for its router must not hold off the signal for the timeout.
    stop = asyncio.Event()
    for signum in (signal.SIGTERM, signal.SIGINT):
        loop.add_signal_handler(signum, stop.set)
    try:
        robot = RobotProcess(spec, brain, transport, incarnation, emit=emit, loop=loop)
        robot.start()
        emit(f"robot {spec.name} ready ({spec.describe()}) on {router}")
        await stop.wait()
        emit(f"robot {spec.name} stopping")
    finally:
        transport.close()
