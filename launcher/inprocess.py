"""One trial in one process: the robot processes' own core (`agents.robot_core`) and the
simulator core of the distributed match, talking over the in-memory bus with a seeded
scheduler instead of Zenoh.

Each robot is a `RobotCore` on its own transport, subscribed and holding its liveliness
token exactly as the robot process over Zenoh is; every belief, coordination message and
token change reaches the brains through the cores' own subscriptions. Each control tick
the runner gives every running robot its percept (`core.answer`), steps the world with the
commands they return, and lets the scheduler deliver what was published `delay_ticks`
ticks ago (plus a seeded jitter if asked), in publication order. So a trial is a pure
function of its inputs: the same scenario, seed and settings give the same trial, event
for event and timeline entry for timeline entry.

For deterministic simulation testing the runner also plays process faults in simulated
time: `crash`, `restart`, `pause` and `resume` a robot (see `InProcessTrial`).
"""

from __future__ import annotations

import heapq
import itertools
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Final

import numpy as np

from agents.brain import Brain
from agents.cbr_attacker import Positioning
from agents.players import Keeper
from agents.robot_core import RobotCore
from agents.spec import Approach, RobotSpec, Role, build_brain
from bus.keys import MatchKeys
from bus.membership import make_incarnation
from bus.memory import MemoryBus
from bus.messages import Belief, CaseAssigned, CoordinationMessage, ScenarioSpec, SimEvent, Team
from bus.timeline import NullTimeline, Timeline, TimelineEntry
from bus.transport import Transport
from cbr.casebase import CaseBase
from cbr.fast import FastRetriever
from cbr.retrieval import Retriever
from field_sim.percepts import NoiseModel
from field_sim.profile import WorldProfile, default_profile
from field_sim.world import FieldSimulator
from launcher.pausable import PausableTransport
from launcher.procs import LauncherError
from referee.rules import Outcome, TrialJudge
from referee.trace import Trace, TraceRecorder

MATCH = "inprocess"
ROBOTS: Final = ("attack-1", "attack-2", "defend-1", "defend-2")
# Simulated seconds a paused robot's token outlives it: bus.zenoh_transport.LEASE_MS.
LEASE: Final = 1.0

TransportFactory = Callable[[str, MemoryBus], Transport]
BrainFactory = Callable[[str], Brain]


class ProcessFaultError(LauncherError):
    """A process fault that does not fit the robot's state (crash a robot that is down)."""


class SeededScheduler:
    """Runs bus deliveries at a later control tick, in the order they were scheduled."""

    def __init__(
        self, rng: np.random.Generator | None = None, delay_ticks: int = 0, jitter_ticks: int = 0
    ) -> None:
        self.rng = rng if rng is not None else np.random.default_rng(0)
        self.delay_ticks = delay_ticks
        self.jitter_ticks = jitter_ticks
        self.tick = 0
        self._queue: list[tuple[int, int, Callable[[], None]]] = []
        self._order = itertools.count()

    def schedule(self, callback: Callable[[], None]) -> None:
        due = self.tick + self.delay_ticks
        if self.jitter_ticks:
            due += int(self.rng.integers(0, self.jitter_ticks + 1))
        heapq.heappush(self._queue, (due, next(self._order), callback))

    def schedule_in(self, ticks: int, callback: Callable[[], None]) -> None:
        """Run `callback` `ticks` control ticks from now (0: with this tick's deliveries),
        after everything already due by then (a delay, not the bus's own delivery lag)."""
        heapq.heappush(self._queue, (self.tick + ticks, next(self._order), callback))

    def run_due(self) -> int:
        """Deliver everything due by now (and what those deliveries send with no delay)."""
        delivered = 0
        while self._queue and self._queue[0][0] <= self.tick:
            heapq.heappop(self._queue)[2]()
            delivered += 1
        return delivered


@dataclass
class TrialResult:
    trial: int
    seed: int
    outcome: Outcome
    duration: float
    defender_possession: int
    backups: dict[str, int] = field(default_factory=dict)
    single_cases: int = 0
    multiple_cases: int = 0
    cases: list[str] = field(default_factory=list)
    aborts: int = 0
    events: list[SimEvent] = field(default_factory=list)
    trace: Trace | None = None
    # Defender possession by both rules (the profile's rule is `defender_possession`).
    possession: dict[str, int] = field(default_factory=dict)


def brain_factory(
    approach: str,
    case_base: CaseBase | None = None,
    retriever: Retriever | None = None,
    positioning: Positioning = "dependent",
    profile: WorldProfile | None = None,
) -> BrainFactory:
    """Makes the brain of a robot by name: attackers of `approach`, `defend-2` the goalie,
    any other defender the defender (playing `profile`'s rules). Every CBR attacker shares
    one case base and engine."""
    if approach not in ("cbr", "reactive"):
        raise ValueError(f"approach must be cbr or reactive, got {approach!r}")
    base, engine = None, None
    if approach == "cbr":
        base = case_base if case_base is not None else CaseBase.load()
        engine = retriever if retriever is not None else FastRetriever(base)

    kind: Approach = "cbr" if approach == "cbr" else "reactive"

    def make(name: str) -> Brain:
        team, number = name.rsplit("-", 1)
        if team == "defend":
            spec = RobotSpec(int(number), "defend", _defend_role(name), match=MATCH)
        else:
            spec = RobotSpec(int(number), "attack", "attacker", kind, positioning, MATCH)
        return build_brain(spec, base, profile, engine)

    return make


def make_brains(
    approach: str,
    case_base: CaseBase | None = None,
    retriever: Retriever | None = None,
    positioning: Positioning = "dependent",
    profile: WorldProfile | None = None,
) -> dict[str, Brain]:
    """The four robots of a trial: two attackers of `approach`, the defender, the goalie."""
    make = brain_factory(approach, case_base, retriever, positioning, profile)
    return {name: make(name) for name in ROBOTS}


def _defend_role(name: str) -> Role:
    # By convention (agents.cli): defend-1 is the defender, defend-2 the goalie.
    return "goalie" if name == "defend-2" else "defender"


def _spec_of(name: str, brain: Brain) -> RobotSpec:
    team_text, number = name.rsplit("-", 1)
    team: Team = "attack" if team_text == "attack" else "defend"
    role: Role = "attacker"
    if team == "defend":
        keeper_role = brain.role if isinstance(brain, Keeper) else _defend_role(name)
        role = "goalie" if keeper_role == "goalie" else "defender"
    return RobotSpec(int(number), team, role, match=MATCH)


def _memory_transport(name: str, bus: MemoryBus) -> Transport:
    # As the robot process's session on a plain transport: a robot does not hear its own
    # beliefs and coordination messages (it would ignore them), so they are not decoded.
    return bus.transport(name, loopback=False)


class InProcessTrial:
    """A trial's world, robot cores and bus; `run()` plays it to its outcome.

    Hooks for the in-process chaos runner, all in simulated time between two `step()`s:
    `crash(robot)` closes its transport (its token goes, it answers no more percepts and
    the world keeps its last command, as the lockstep simulator does for a robot that
    sent none); `restart(robot)` starts a new core with a new brain (`make_brain`), a new
    incarnation and a new transport; `pause(robot)` / `resume(robot)` stop and continue
    it as SIGSTOP / SIGCONT would: while paused it answers no percepts and what the bus
    delivers to it waits, in order, for `resume()`; its token outlives the pause by the
    session's `LEASE` and comes back on resume. Each is a `process` entry of the
    timeline (`planned: true`); the cores record their own entries there too.
    """

    def __init__(
        self,
        scenario: ScenarioSpec,
        brains: Mapping[str, Brain],
        *,
        seed: int,
        trial: int = 0,
        delay_ticks: int = 0,
        jitter_ticks: int = 0,
        timeout: float | None = None,
        profile: WorldProfile | None = None,
        simulator: FieldSimulator | None = None,
        noise: NoiseModel | None = None,
        timeline: Timeline | None = None,
        transport_factory: TransportFactory | None = None,
        make_brain: BrainFactory | None = None,
        label: tuple[str, str] = ("", ""),
    ) -> None:
        """`transport_factory(name, bus)` makes each process's transport (default
        `bus.transport(name)`; the chaos harness wraps it); `make_brain(name)` makes the
        brain of a restarted robot; `noise` goes to the simulator (not with `simulator`);
        `label` is the (scenario, approach) the trial's trace is filed under. The world and
        the trial's rules are `profile`'s (default `paper`): the simulator, the safety
        limit (`timeout` overrides it) and the possession rule; the brains are the
        caller's, so give the keepers the same profile (`make_brains(profile=...)`)."""
        if simulator is not None and noise is not None:
            raise ValueError("give the simulator its noise model, or no simulator")
        self.seed, self.trial = seed, trial
        self.brains = dict(brains)
        self.scheduler = SeededScheduler(
            np.random.default_rng([seed, 7]), delay_ticks, jitter_ticks
        )
        self.bus = MemoryBus(schedule=self.scheduler.schedule)
        self.keys = MatchKeys(MATCH)
        profile = profile if profile is not None else default_profile()
        self.profile = profile
        self.sim = (
            simulator if simulator is not None else FieldSimulator(profile=profile, noise=noise)
        )
        self.judge = TrialJudge(
            timeout=profile.trial.safety_limit if timeout is None else timeout,
            possession=profile.trial.possession,
            window=profile.trial.window,
        )
        self.timeline: Timeline = timeline if timeline is not None else NullTimeline()
        self.events: list[SimEvent] = []
        self.cases: list[CaseAssigned] = []
        self.coordination: list[CoordinationMessage] = []
        self.last_beliefs: dict[str, Belief] = {}
        # What the referee's trace keeps: the true world each tick, cases, states, events.
        self.trace = TraceRecorder(label[0] or scenario.name, label[1], trial)
        self.cores: dict[str, RobotCore] = {}
        self.transports: dict[str, PausableTransport] = {}
        self._new_transport = transport_factory or _memory_transport
        self._make_brain = make_brain
        self._starts: dict[str, int] = {}
        self._down: set[str] = set()
        self._paused: dict[str, float] = {}
        for name, brain in self.brains.items():
            self._start(name, brain)
            self._record_process(name, "start")
        self._tap()
        for event in self.sim.reset(scenario, seed, trial):
            self.events.append(event)
        self.scheduler.run_due()

    # --- processes ------------------------------------------------------------------

    def _start(self, name: str, brain: Brain) -> None:
        serial = self._starts.get(name, 0)
        self._starts[name] = serial + 1
        # Simulated nanoseconds since the trial began, and the start count as the "pid":
        # a restarted robot's incarnation is newer than every one before it.
        incarnation = make_incarnation(round(self.sim.time * 1e9), serial)
        transport = PausableTransport(self._new_transport(name, self.bus))
        # As the robot process does on a plain transport (no fault plan's wrapper, which sees
        # every message): the keepers, which play no protocol, take no team messages, and a
        # belief nobody subscribes to is not made.
        plain = self._new_transport is _memory_transport
        spec = _spec_of(name, brain)
        core = RobotCore(
            spec,
            brain,
            transport,
            incarnation,
            timeline=self.timeline,
            team_messages=spec.role == "attacker" or not plain,
            heard=self.bus.heard if plain else None,
        )
        self.brains[name] = brain
        self.transports[name] = transport
        self.cores[name] = core
        core.start()

    def state(self, robot: str) -> str:
        """`running`, `paused` or `down` (crashed)."""
        self._known(robot)
        if robot in self._down:
            return "down"
        return "paused" if robot in self._paused else "running"

    def crash(self, robot: str, *, note: Mapping[str, object] | None = None) -> None:
        """SIGKILL: the robot's transport closes (its token goes at once)."""
        if self.state(robot) == "down":
            raise ProcessFaultError(f"cannot crash {robot}: it is down already")
        self._record_process(robot, "kill", note)
        self._paused.pop(robot, None)
        self._down.add(robot)
        self.transports[robot].close()

    def restart(self, robot: str) -> None:
        """A new process for `robot` (the running one is crashed first): new brain, new
        incarnation, new transport."""
        if self._make_brain is None:
            raise ProcessFaultError(f"cannot restart {robot}: the trial has no make_brain")
        if self.state(robot) != "down":
            self.crash(robot)
        self._down.discard(robot)
        self._start(robot, self._make_brain(robot))
        self._record_process(robot, "restart")

    def pause(self, robot: str, *, note: Mapping[str, object] | None = None) -> None:
        """SIGSTOP: no percepts answered, deliveries held, the token kept for `LEASE`."""
        if self.state(robot) != "running":
            raise ProcessFaultError(f"cannot pause {robot}: it is {self.state(robot)}")
        self._paused[robot] = self.sim.time
        self.transports[robot].pause()
        self._record_process(robot, "pause", note)

    def resume(self, robot: str) -> None:
        """SIGCONT: the token comes back if it lapsed, then the held deliveries, in order."""
        if self.state(robot) != "paused":
            raise ProcessFaultError(f"cannot resume {robot}: it is {self.state(robot)}")
        del self._paused[robot]
        self._record_process(robot, "resume")
        self.transports[robot].resume()

    def _known(self, robot: str) -> None:
        if robot not in self.cores:
            raise ProcessFaultError(f"no robot {robot!r} in this trial")

    def _lapse_leases(self) -> None:
        for robot, since in self._paused.items():
            transport = self.transports[robot]
            if self.sim.time - since >= LEASE and not transport.lapsed:
                transport.lapse()

    def _record_process(
        self, robot: str, event: str, note: Mapping[str, object] | None = None
    ) -> None:
        """A `process` entry; `note` adds what the fault's author knows (its plan fault,
        the role the victim was chosen for)."""
        self.timeline.record(
            TimelineEntry(
                "process",
                robot,
                self.cores[robot].incarnation,
                time=self.sim.time,
                tick=self.sim.tick,
                trial=self.trial,
                data={
                    "event": event,
                    "pid": None,
                    "status": None,
                    "planned": True,
                    **(note or {}),
                },
            )
        )

    # --- the trial ------------------------------------------------------------------

    def _tap(self) -> None:
        """What the referee overhears: the cases coordinators send, the robots' beliefs."""
        tap = self._new_transport("referee", self.bus)
        # A case re-sent to repair a loss (or duplicated on the way) is still one case used,
        # as the referee's own watch counts them (Table 3).
        seen: set[tuple[str, int, str, str]] = set()

        def on_case(_key: str, message: CoordinationMessage) -> None:
            self.coordination.append(message)
            self.trace.on_coordination(message)
            if isinstance(message, CaseAssigned):
                once = (message.sender, message.epoch, message.selector, message.case_id)
                if once not in seen:
                    seen.add(once)
                    self.cases.append(message)

        def on_belief(_key: str, belief: Belief) -> None:
            self.last_beliefs[belief.robot] = belief
            self.trace.on_belief(belief)

        tap.subscribe(self.keys.coord("attack"), on_case, CoordinationMessage)
        tap.subscribe(self.keys.belief_all("attack"), on_belief, Belief)

    def step(self) -> Outcome | None:
        """One control tick: percepts to the running robots, their commands to the world."""
        commands = {}
        self.trace.on_frame(self.sim.frame())
        for name in self.sim.robots:
            if name in self._down or name in self._paused:
                continue  # the world keeps its last command
            command = self.cores[name].answer(self.sim.percept(name))
            if command is not None:
                commands[name] = command
        outcome = None
        for event in self.sim.step(commands):
            self.events.append(event)
            self.trace.on_event(event)
            outcome = self.judge.observe(event) or outcome
        outcome = self.judge.tick(self.sim.time) or outcome
        if self._paused:
            self._lapse_leases()
        self.scheduler.tick += 1
        self.scheduler.run_due()
        return outcome

    def run(self) -> TrialResult:
        while self.judge.outcome is None:
            self.step()
        assert self.judge.outcome is not None
        self.trace.on_frame(self.sim.frame())  # where the trial ended
        multiple = sum(1 for c in self.cases if len(c.roles) > 1)
        aborts = sum(len(getattr(b, "aborts", [])) for b in self.brains.values())
        return TrialResult(
            trial=self.trial,
            seed=self.seed,
            outcome=self.judge.outcome,
            duration=self.judge.ended_at if self.judge.ended_at is not None else self.sim.time,
            defender_possession=self.judge.defender_possession,
            backups={r: b.backups for r, b in sorted(self.last_beliefs.items())},
            single_cases=len(self.cases) - multiple,
            multiple_cases=multiple,
            cases=[c.case_id for c in self.cases],
            aborts=aborts,
            events=self.events,
            trace=self.trace.finish(self.judge.outcome),
            possession=self.judge.possession_counts,
        )


def play_trial(
    scenario: ScenarioSpec,
    approach: str,
    *,
    seed: int,
    trial: int = 0,
    case_base: CaseBase | None = None,
    retriever: Retriever | None = None,
    positioning: Positioning = "dependent",
    delay_ticks: int = 0,
    timeout: float | None = None,
    scenario_key: str = "",
    profile: WorldProfile | None = None,
) -> TrialResult:
    make = brain_factory(approach, case_base, retriever, positioning, profile)
    brains = {name: make(name) for name in ROBOTS}
    return InProcessTrial(
        scenario,
        brains,
        seed=seed,
        trial=trial,
        delay_ticks=delay_ticks,
        timeout=timeout,
        profile=profile,
        make_brain=make,
        label=(scenario_key, approach),
    ).run()
