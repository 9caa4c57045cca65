"""Fault plans in the in-process runner: deterministic simulation testing of the real program.

Each seed is one trial of the plan's "run": trial number `n` plays the world seed
`trial_seed(1, scenario, approach, n)` (trial `n` of a distributed `cbrsoccer chaos` run
with its default seed, whatever the plan, so that plans are compared on the same worlds),
with the same robot-process cores, simulator core and outcome rules as a distributed match,
over the in-memory bus, and the plan applied in simulated time:

- message faults and message-layer partitions: each process's transport is a
  `chaos.faulty.FaultyTransport` (its own seeded fates; delays on the scheduler's ticks);
- link faults and link-layer partitions: a `SimulatedLink` under it drops everything to and
  from the process while blackholed (its token lapses after the lease, as Zenoh's would),
  delays it under latency, and withdraws and redeclares its token on a reset;
- process faults: the runner's crash / restart (a new incarnation) / pause / resume hooks;
  a `referee-kill` is recorded but changes nothing, because here the runner is the referee
  and keeps no state a crash could lose (the distributed suite tests the real one);
- noise: `chaos.noise.PlanNoise` in the simulator core.

The timeline is a list in causal order with simulated times (no wall clock), judged with
`clock="sim"`. Same plan, approach, scenario and seed: the same timeline, entry for entry.
"""

from __future__ import annotations

import functools
import itertools
import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path

from bus.memory import MemoryBus
from bus.messages import Message
from bus.timeline import ListTimeline, TimelineEntry
from bus.transport import (
    LivelinessHandler,
    LivelinessToken,
    M,
    MessageHandler,
    Subscription,
    Transport,
)
from chaos.checkers import Bounds, CheckResult, RecordedTrial, check, worst
from chaos.clock import TrialMoment
from chaos.faults import LinkFault, PartitionFault, ProcessFault
from chaos.faulty import FaultyTransport, rng_for
from chaos.noise import PlanNoise
from chaos.plan import FaultPlan
from chaos.roles import RoleTracker
from chaos.targets import REFEREE, ROLES
from field_sim import geometry
from field_sim.profile import WorldProfile
from field_sim.scenarios import load_scenario
from field_sim.world import FieldSimulator
from launcher.chaos_report import PlanSummary, summarise, write_timeline
from launcher.inprocess import LEASE, MATCH, InProcessTrial, SeededScheduler, brain_factory
from referee.seeds import trial_seed

RUNNER = "launcher"
# The run seed whose trials the in-process seeds replay: `cbrsoccer chaos`'s default.
RUN_SEED = 1
# Simulated-time bounds: a killed robot's token goes at once here, a paused one's after LEASE.
SIM_BOUNDS = Bounds(failover_kill=0.25, failover_pause=1.5)


class TickLater:
    """`chaos.faulty.Later` on the trial's scheduler: seconds become whole control ticks.

    Bound late: the trial's transports (which take it) are made before its scheduler is
    reachable, and nothing is delayed until the trial plays."""

    def __init__(self) -> None:
        self.scheduler: SeededScheduler | None = None

    def call_later(self, seconds: float, callback: Callable[[], None]) -> object:
        assert self.scheduler is not None, "the trial plays before anything is delayed"
        ticks = max(0, math.ceil(seconds / geometry.CONTROL_PERIOD - 1e-9))
        self.scheduler.schedule_in(ticks, callback)
        return None


class TrialClock:
    """The trial's simulated moment, once the trial exists (its transports come first)."""

    def __init__(self, number: int) -> None:
        self.number = number
        self.trial: InProcessTrial | None = None

    def now(self) -> TrialMoment | None:
        trial = self.trial
        if trial is None:
            return None
        return TrialMoment(self.number, trial.trial, trial.sim.time, trial.sim.tick)


class SimulatedLink:
    """A process's link to the router in simulated time: blackhole, latency, reset."""

    def __init__(self, inner: Transport, later: TickLater) -> None:
        self.inner = inner
        self.stats = inner.stats
        self.blackholed = False
        self.latency: tuple[float, float] = (0.0, 0.0)
        self.lost = 0
        self._later = later
        self._tokens: dict[str, LivelinessToken | None] = {}

    def publish(self, key: str, message: Message) -> None:
        if self.blackholed:
            self.lost += 1
            return
        self.inner.publish(key, message)

    def publish_raw(self, key: str, payload: bytes) -> None:
        if self.blackholed:
            self.lost += 1
            return
        self.inner.publish_raw(key, payload)

    def subscribe(self, key_expr: str, handler: MessageHandler[M], expect: type[M]) -> Subscription:
        def deliver(key: str, message: M) -> object:
            if self.blackholed:
                self.lost += 1
                return None
            if self.latency[0] > 0.0:

                def late() -> None:
                    handler(key, message)

                self._later.call_later(self.latency[0], late)
                return None
            return handler(key, message)

        return self.inner.subscribe(key_expr, deliver, expect)

    def declare_liveliness(self, key: str) -> LivelinessToken:
        token = self.inner.declare_liveliness(key)
        self._tokens[key] = token
        return token

    def subscribe_liveliness(
        self, key_expr: str, on_change: LivelinessHandler, *, history: bool = True
    ) -> Subscription:
        return self.inner.subscribe_liveliness(key_expr, on_change, history=history)

    def close(self) -> None:
        self._tokens.clear()
        self.inner.close()

    def drop_tokens(self) -> None:
        """The router dropped the session (lease out, or reset): its tokens go."""
        for key, token in self._tokens.items():
            if token is not None:
                token.close()
                self._tokens[key] = None

    def restore_tokens(self) -> None:
        """The session is back: its tokens are declared again."""
        for key, token in list(self._tokens.items()):
            if token is None:
                self._tokens[key] = self.inner.declare_liveliness(key)


@dataclass
class SeedResult:
    """One seed's trial: its outcome, timeline and verdict."""

    number: int
    seed: int
    outcome: str
    timeline: list[TimelineEntry]
    checks: list[CheckResult]
    verdict: str = field(init=False)

    def __post_init__(self) -> None:
        self.verdict = worst(c.verdict for c in self.checks)


class ChaosTrial:
    """One trial of the in-process runner with a fault plan applied in simulated time."""

    def __init__(
        self,
        plan: FaultPlan,
        approach: str,
        *,
        scenario: str,
        number: int,
        run_seed: int = RUN_SEED,
        timeout: float | None = None,
        profile: WorldProfile | None = None,
    ) -> None:
        """Trial `number` plays the world of trial `number` of a run seeded `run_seed`
        (whatever the plan: every plan meets the same worlds); the plan's own seed draws
        the faults' fates. The world is `profile`'s (default `paper`); `timeout` overrides
        its safety limit."""
        self.plan = plan
        self.number = number
        self.seed = trial_seed(run_seed, scenario, approach, number)
        self.timeline = ListTimeline()
        self.roles = RoleTracker()
        self.clock = TrialClock(number)
        self.links: dict[str, SimulatedLink] = {}
        self._done: set[int] = set()
        self._open: dict[int, frozenset[str]] = {}
        self._due: list[tuple[float, int, Callable[[], None]]] = []
        self._blackholed_since: dict[str, float] = {}
        make_brain = brain_factory(approach, profile=profile)
        brains = {
            name: make_brain(name) for name in ("attack-1", "attack-2", "defend-1", "defend-2")
        }
        self.later = TickLater()
        self._order = itertools.count()
        self._sim: FieldSimulator | None = None
        # The run and the trial begin before anything of the trial happens (its robots
        # start and enter INITIAL as it is built).
        self._record(
            "run",
            RUNNER,
            {"event": "begin", "mode": "inprocess", "plan": plan.name, "seed": self.seed},
        )
        self._trial_entry("begin", None)
        self.trial = InProcessTrial(
            load_scenario(scenario),
            brains,
            seed=self.seed,
            trial=number,
            timeout=timeout,
            profile=profile,
            noise=PlanNoise(plan, self.clock, self.timeline) if plan.noise_faults else None,
            timeline=_Observed(self.timeline, self.roles),
            transport_factory=self._transport,
            make_brain=make_brain,
        )
        self.clock.trial = self.trial
        self.later.scheduler = self.trial.scheduler
        self._sim = self.trial.sim

    # --- the transports of the trial's processes ----------------------------------------------

    def _transport(self, name: str, bus: MemoryBus) -> Transport:
        link = SimulatedLink(bus.transport(name), self.later)
        self.links[name] = link
        if not self.plan.message_faults and not self.plan.message_partitions:
            return link
        return FaultyTransport(
            link,
            self.plan,
            name,
            rng=rng_for(self.plan, name, str(len(self.links))),
            later=self.later,
            clock=self.clock,
            timeline=self.timeline,
            match=MATCH,
        )

    # --- playing ----------------------------------------------------------------------

    def play(self) -> SeedResult:
        scenario_key = "chaos"
        trial = self.trial
        while trial.judge.outcome is None:
            self._apply_faults()
            trial.step()
        outcome = trial.judge.outcome
        self._trial_entry("end", outcome)
        self._trial_entry("recording", outcome)
        self._trial_entry("recorded", outcome)
        self._record(
            "run",
            RUNNER,
            {
                "event": "end",
                "mode": "inprocess",
                "plan": self.plan.name,
                "seed": self.seed,
                "status": 0,
            },
        )
        rows = [RecordedTrial("inprocess", scenario_key, "inprocess", self.number)]
        checks = check(self.timeline.entries, rows, bounds=SIM_BOUNDS, clock="sim")
        return SeedResult(self.number, self.seed, str(outcome), self.timeline.entries, checks)

    def _apply_faults(self) -> None:
        sim = self.trial.sim
        now = sim.time
        while self._due and self._due[0][0] <= now + 1e-9:
            self._due.pop(0)[2]()
        for fault in self.plan.process_faults:
            if fault.index in self._done or not fault.in_trial(self.number):
                continue
            if now >= self.plan.fault_time(fault, self.number):
                self._done.add(fault.index)
                self._process_fault(fault)
        for window in self.plan.window_faults:
            self._window(window, now)
        for name, since in list(self._blackholed_since.items()):
            if now - since >= LEASE:
                self.links[name].drop_tokens()
                del self._blackholed_since[name]

    def _process_fault(self, fault: ProcessFault) -> None:
        trial = self.trial
        if fault.kind == "referee-kill":
            self._record(
                "process",
                REFEREE,
                {
                    "event": "kill",
                    "pid": None,
                    "status": None,
                    "planned": True,
                    "plan_fault": fault.index,
                },
            )
            self._record(
                "process",
                REFEREE,
                {
                    "event": "restart",
                    "pid": None,
                    "status": None,
                    "planned": True,
                    "plan_fault": fault.index,
                },
            )
            return
        victims = self.plan.targets(fault.index, fault.target, self.number, self.roles.context())
        note = {"plan_fault": fault.index, "role": fault.target if fault.target in ROLES else None}
        for name in sorted(victims):
            if name not in trial.cores or trial.state(name) != "running":
                continue
            if fault.kind == "pause":
                trial.pause(name, note=note)
                duration = fault.duration or 0.0
                self._at(trial.sim.time + duration, functools.partial(self._resume, name))
                continue
            trial.crash(name, note=note)
            if fault.restart_after is not None:
                back = trial.sim.time + fault.restart_after
                self._at(back, functools.partial(trial.restart, name))

    def _resume(self, name: str) -> None:
        if self.trial.state(name) == "paused":
            self.trial.resume(name)

    def _window(self, fault: LinkFault | PartitionFault, now: float) -> None:
        active = fault.window.active(self.number, now)
        if isinstance(fault, LinkFault) and fault.effect == "reset":
            if active and fault.index not in self._done:
                self._done.add(fault.index)
                names = self._targets(fault)
                links = [self.links[name] for name in names if name in self.links]
                for link in links:
                    link.drop_tokens()
                # The session is gone from the router until it is back: for that long the
                # team cannot hear the robot (a partition), as when a real link resets.
                self._fault_entry(fault, "reset", "begin", names)
                self._at(
                    now + geometry.CONTROL_PERIOD, functools.partial(self._reconnect, fault, links)
                )
            return
        if active and fault.index not in self._open and fault.index not in self._done:
            self._done.add(fault.index)
            names = self._targets(fault)
            self._open[fault.index] = names
            for name in names:
                self._set_link(fault, name, on=True)
            self._fault_entry(fault, _fault_kind(fault), "begin", names)
        elif not active and fault.index in self._open:
            for name in self._open.pop(fault.index):
                self._set_link(fault, name, on=False)
            self._fault_entry(fault, _fault_kind(fault), "end")

    def _targets(self, fault: LinkFault | PartitionFault) -> frozenset[str]:
        if isinstance(fault, PartitionFault):
            if fault.layer != "link":
                return frozenset()
            return frozenset(r for group in fault.groups[1:] for r in group)
        return self.plan.targets(fault.index, fault.target, self.number, self.roles.context())

    def _set_link(self, fault: LinkFault | PartitionFault, name: str, *, on: bool) -> None:
        link = self.links.get(name)
        if link is None:
            return
        effect = "blackhole" if isinstance(fault, PartitionFault) else fault.effect
        if effect == "blackhole":
            link.blackholed = on
            if on:
                self._blackholed_since[name] = self.trial.sim.time
            else:
                self._blackholed_since.pop(name, None)
                link.restore_tokens()
        elif effect == "latency" and isinstance(fault, LinkFault):
            link.latency = (fault.latency, fault.jitter) if on else (0.0, 0.0)
        # A throttle is not simulated in process: nothing here is limited by bandwidth.

    # --- helpers ----------------------------------------------------------------------

    def _at(self, when: float, action: Callable[[], None]) -> None:
        self._due.append((when, next(self._order), action))
        self._due.sort(key=lambda item: (item[0], item[1]))

    def _record(self, kind: str, process: str, data: dict[str, object]) -> None:
        sim = self._sim
        self.timeline.record(
            TimelineEntry(
                kind,  # type: ignore[arg-type]
                process,
                time=None if sim is None else sim.time,
                tick=None if sim is None else sim.tick,
                trial=self.number,
                data=data,
            )
        )

    def _trial_entry(self, event: str, outcome: object) -> None:
        self._record(
            "trial",
            REFEREE,
            {
                "event": event,
                "number": self.number,
                "run": "inprocess",
                "scenario": "chaos",
                "approach": "inprocess",
                "outcome": None if outcome is None else str(outcome),
            },
        )

    def _reconnect(self, fault: LinkFault, links: list[SimulatedLink]) -> None:
        for link in links:
            link.restore_tokens()
        self._fault_entry(fault, "reset", "end")

    def _fault_entry(
        self,
        fault: LinkFault | PartitionFault,
        kind: str,
        phase: str | None,
        targets: Iterable[str] = (),
    ) -> None:
        data: dict[str, object] = {
            "fault": kind,
            "plan_fault": fault.index,
            "target": ",".join(sorted(targets)),
        }
        if phase is not None:
            data["phase"] = phase
        if isinstance(fault, PartitionFault):
            data["layer"] = fault.layer
            data["groups"] = [list(g) for g in fault.groups]
        self._record("fault", RUNNER, data)


def _fault_kind(fault: LinkFault | PartitionFault) -> str:
    return "partition" if isinstance(fault, PartitionFault) else fault.effect


class _Observed:
    """The trial's timeline, also shown to the role tracker as it is written."""

    def __init__(self, timeline: ListTimeline, roles: RoleTracker) -> None:
        self.timeline = timeline
        self.roles = roles

    def record(self, entry: TimelineEntry) -> None:
        self.timeline.record(entry)
        self.roles.observe(entry)


def play_seeds(
    plan: FaultPlan,
    approach: str,
    *,
    scenario: str,
    first_seed: int,
    seeds: int,
    folder: Path,
    say: Callable[[str], None],
    started: float,
    profile: WorldProfile | None = None,
) -> PlanSummary:
    """`seeds` trials numbered from `first_seed`, each judged on its own; the summary of all."""
    import time

    results: list[SeedResult] = []
    failing: list[dict[str, object]] = []
    everything: list[TimelineEntry] = []
    for number in range(first_seed, first_seed + seeds):
        result = ChaosTrial(
            plan, approach, scenario=scenario, number=number, profile=profile
        ).play()
        results.append(result)
        everything.extend(result.timeline)
        if result.verdict != "valid":
            replay = (
                f"cbrsoccer chaos --inprocess --seed {number} --seeds 1 {plan.name} "
                f"--approach {approach} --scenario {scenario}"
            )
            failing.append(
                {
                    "seed": number,
                    "verdict": result.verdict,
                    "replay": replay,
                    "checks": [
                        f"{c.name}: {c.summary}" for c in result.checks if c.verdict != "valid"
                    ],
                }
            )
            say(f"{plan.name} {approach} seed {number}: {result.verdict} — replay: {replay}")
    merged = _merge_checks([r.checks for r in results])
    write_timeline(folder, f"{plan.name}-{approach}-inprocess", everything)
    summary = summarise(
        plan=plan.name,
        description=plan.description,
        approach=approach,
        scenario=scenario,
        mode="inprocess",
        outcomes=[r.outcome for r in results],
        timeline=everything,
        checks=merged,
        wall_seconds=time.monotonic() - started,
    )
    summary.failing_seeds = failing
    return summary


def _merge_checks(per_seed: list[list[CheckResult]]) -> list[CheckResult]:
    """One result per checker over every seed: the worst verdict, violations summed."""
    if not per_seed:
        return []
    merged = []
    for index, first in enumerate(per_seed[0]):
        same = [seed_checks[index] for seed_checks in per_seed]
        verdict = worst(c.verdict for c in same)
        bad = next((c for c in same if c.verdict == verdict), first)
        figures: dict[str, object] = {}
        latencies: dict[str, list[float]] = {}
        for c in same:
            values = c.figures.get("latencies", {})
            if isinstance(values, dict):
                for kind, numbers in values.items():
                    latencies.setdefault(str(kind), []).extend(numbers)
        if latencies:
            figures["latencies"] = latencies
        merged.append(
            CheckResult(
                name=first.name,
                verdict=verdict,
                summary=bad.summary if verdict != "valid" else f"valid over {len(same)} seeds",
                violations=tuple(v for c in same for v in c.violations)[:5],
                count=sum(c.count for c in same),
                figures=figures,
            )
        )
    return merged
