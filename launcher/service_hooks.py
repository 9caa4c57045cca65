"""A fault plan as the hooks one service applies itself: its message faults and its noise.

`cbrsoccer sim|robot|referee --chaos PLAN` builds these for the process it starts: the
service's transport is wrapped in a `chaos.faulty.FaultyTransport` (the plan's message
faults and message-layer partitions, this process as the receiver, its own seeded fates,
delays in the match's simulated seconds, `chaos.clock.MatchLater`) and the simulator's
percepts go through the plan's `chaos.noise.PlanNoise`. Windows follow the trial: the
wrapper's clock listens on the service's own (inner) transport to the referee's resets and
the simulator's status — a robot follows its own percepts instead, which is what it acts on.
"""

from __future__ import annotations

import asyncio

from bus.hooks import ServiceHooks
from bus.keys import MatchKeys
from bus.timeline import Timeline
from bus.transport import Transport
from chaos.clock import BusTrialClock, MatchLater, TrialClock, TrialMoment
from chaos.faulty import FaultyTransport, rng_for
from chaos.noise import PlanNoise
from chaos.plan import FaultPlan, load_plan
from chaos.targets import SIM, is_robot


class _LateClock:
    """A trial clock whose source is known only once the service has a transport."""

    def __init__(self) -> None:
        self.source: TrialClock | None = None

    def now(self) -> TrialMoment | None:
        return None if self.source is None else self.source.now()


def chaos_hooks(plan: FaultPlan | str, process: str, incarnation: str = "") -> ServiceHooks:
    """The hooks that apply `plan` (a plan, or its name or file) in service `process`."""
    if isinstance(plan, str):
        plan = load_plan(plan)
    fault_plan = plan
    clock = _LateClock()

    def wrap(inner: Transport, keys: MatchKeys, timeline: Timeline) -> Transport:
        robot = process if is_robot(process) else None
        source = clock.source = BusTrialClock(inner, keys, robot=robot)
        if noise is not None:
            noise.timeline = timeline
        if not fault_plan.message_faults and not fault_plan.message_partitions:
            return inner
        return FaultyTransport(
            inner,
            fault_plan,
            process,
            rng=rng_for(fault_plan, process, incarnation),
            later=MatchLater(asyncio.get_running_loop(), source),
            clock=clock,
            timeline=timeline,
            incarnation=incarnation,
            match=keys.match,
        )

    noise = PlanNoise(fault_plan, clock) if process == SIM and fault_plan.noise_faults else None
    return ServiceHooks(name=process, wrap=wrap, noise=noise)
