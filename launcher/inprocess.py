"""One trial in one process: the same brains and simulator core as the distributed match,
talking over the in-memory bus with a seeded scheduler instead of Zenoh.

Every message still goes through the codec and a subscription; the scheduler delivers it
`delay_ticks` control ticks after it was published (plus a seeded jitter if asked), in
publication order, so a trial is a pure function of its inputs: the same scenario, seed
and settings give the same trial, event for event.
"""

from __future__ import annotations

import heapq
import itertools
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np

from agents.brain import Brain
from agents.cbr_attacker import CBRAttacker, Positioning
from agents.players import Keeper, ReactiveAttacker
from bus.keys import MatchKeys, parse_alive
from bus.memory import MemoryBus, MemoryTransport
from bus.messages import Belief, CaseAssigned, CoordinationMessage, Message, ScenarioSpec, SimEvent
from cbr.casebase import CaseBase
from cbr.fast import FastRetriever
from cbr.retrieval import Retriever
from field_sim.world import FieldSimulator
from referee.rules import TRIAL_TIMEOUT, Outcome, TrialJudge

MATCH = "inprocess"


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


def make_brains(
    approach: str,
    case_base: CaseBase | None = None,
    retriever: Retriever | None = None,
    positioning: Positioning = "dependent",
) -> dict[str, Brain]:
    """The four robots of a trial: two attackers of `approach`, the defender, the goalie."""
    attackers: dict[str, Brain] = {}
    if approach == "cbr":
        base = case_base if case_base is not None else CaseBase.load()
        engine = retriever if retriever is not None else FastRetriever(base)
        for name in ("attack-1", "attack-2"):
            attackers[name] = CBRAttacker(name, base, engine, positioning=positioning)
    elif approach == "reactive":
        for name in ("attack-1", "attack-2"):
            attackers[name] = ReactiveAttacker(name)
    else:
        raise ValueError(f"approach must be cbr or reactive, got {approach!r}")
    return {
        **attackers,
        "defend-1": Keeper("defend-1", "defender"),
        "defend-2": Keeper("defend-2", "goalie"),
    }


class InProcessTrial:
    """A trial's world, brains and bus; `run()` plays it to its outcome."""

    def __init__(
        self,
        scenario: ScenarioSpec,
        brains: Mapping[str, Brain],
        *,
        seed: int,
        trial: int = 0,
        delay_ticks: int = 0,
        jitter_ticks: int = 0,
        timeout: float = TRIAL_TIMEOUT,
        simulator: FieldSimulator | None = None,
    ) -> None:
        self.seed, self.trial = seed, trial
        self.brains = dict(brains)
        self.scheduler = SeededScheduler(
            np.random.default_rng([seed, 7]), delay_ticks, jitter_ticks
        )
        self.bus = MemoryBus(schedule=self.scheduler.schedule)
        self.keys = MatchKeys(MATCH)
        self.sim = simulator if simulator is not None else FieldSimulator()
        self.judge = TrialJudge(timeout=timeout)
        self.events: list[SimEvent] = []
        self.cases: list[CaseAssigned] = []
        self.coordination: list[CoordinationMessage] = []
        self.last_beliefs: dict[str, Belief] = {}
        self.transports: dict[str, MemoryTransport] = {}
        self._keys: dict[str, tuple[str, str]] = {}
        for name in self.brains:
            team, robot_id = name.rsplit("-", 1)
            self._keys[name] = (self.keys.coord(team), self.keys.belief(team, robot_id))
        for name, brain in self.brains.items():
            self._wire(name, brain)
        self._tap()
        for event in self.sim.reset(scenario, seed, trial):
            self.events.append(event)
        self.scheduler.run_due()

    def _wire(self, name: str, brain: Brain) -> None:
        transport = self.bus.transport(name)
        self.transports[name] = transport
        team, robot_id = name.rsplit("-", 1)
        coord_key = self.keys.coord(team)

        def publish_all(messages: list[Message]) -> None:
            for message in messages:
                transport.publish(coord_key, message)

        def on_message(_key: str, message: Message) -> None:
            if message.sender != name:
                publish_all(brain.on_message(message))

        def on_alive(key: str, alive: bool) -> None:
            robot = parse_alive(key).robot
            if robot != name:
                publish_all(brain.on_liveliness(robot, alive))

        transport.subscribe(self.keys.belief_all(team), on_message, Belief)
        transport.subscribe(coord_key, on_message, CoordinationMessage)
        transport.subscribe_liveliness(self.keys.alive_all(team), on_alive)
        transport.declare_liveliness(self.keys.alive(team, robot_id, f"{self.seed}-{self.trial}"))

    def _tap(self) -> None:
        """What the referee overhears: the cases coordinators send, the robots' beliefs."""
        tap = self.bus.transport("referee")

        def on_case(_key: str, message: CoordinationMessage) -> None:
            self.coordination.append(message)
            if isinstance(message, CaseAssigned):
                self.cases.append(message)

        def on_belief(_key: str, belief: Belief) -> None:
            self.last_beliefs[belief.robot] = belief

        tap.subscribe(self.keys.coord("attack"), on_case, CoordinationMessage)
        tap.subscribe(self.keys.belief_all("attack"), on_belief, Belief)

    def step(self) -> Outcome | None:
        """One control tick: percepts to brains, their messages out, commands to the world."""
        commands = {}
        for name in self.sim.robots:
            brain = self.brains[name]
            answer = brain.on_percept(self.sim.percept(name))
            commands[name] = answer.command
            transport = self.transports[name]
            coord_key, belief_key = self._keys[name]
            for message in answer.messages:
                transport.publish(coord_key, message)
            belief = brain.belief()
            if belief is not None:
                transport.publish(belief_key, belief)
        outcome = None
        for event in self.sim.step(commands):
            self.events.append(event)
            outcome = self.judge.observe(event) or outcome
        outcome = self.judge.tick(self.sim.time) or outcome
        self.scheduler.tick += 1
        self.scheduler.run_due()
        return outcome

    def run(self) -> TrialResult:
        while self.judge.outcome is None:
            self.step()
        assert self.judge.outcome is not None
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
    timeout: float = TRIAL_TIMEOUT,
) -> TrialResult:
    brains = make_brains(approach, case_base, retriever, positioning)
    return InProcessTrial(
        scenario, brains, seed=seed, trial=trial, delay_ticks=delay_ticks, timeout=timeout
    ).run()
