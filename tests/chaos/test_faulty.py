"""Message faults over a real MemoryBus: who loses what, when, and what the timeline says."""

from __future__ import annotations

import asyncio
import math
from collections.abc import Callable

import pytest

from bus.keys import MatchKeys
from bus.memory import MemoryBus
from bus.messages import (
    BallPercept,
    CoordinatorElected,
    Message,
    Percept,
    Ready,
    SimStatus,
    TrialControl,
)
from bus.timeline import ListTimeline, TimelineEntry
from chaos.clock import MatchLater
from chaos.faulty import (
    AsyncioLater,
    BusTrialClock,
    FaultyTransport,
    FixedClock,
    TrialMoment,
    rng_for,
)
from chaos.plan import FaultPlan, parse_plan
from chaos.targets import RoleContext

K = MatchKeys("m")
COORD = K.coord("attack")


class FakeLater:
    """Holds late deliveries until the test runs them, in time order (ties: call order)."""

    def __init__(self) -> None:
        self.pending: list[tuple[float, int, Callable[[], None]]] = []

    def call_later(self, seconds: float, callback: Callable[[], None]) -> object:
        self.pending.append((seconds, len(self.pending), callback))
        return None

    @property
    def delays(self) -> list[float]:
        return [seconds for seconds, _, _ in self.pending]

    def run(self) -> None:
        pending, self.pending = sorted(self.pending, key=lambda p: p[:2]), []
        for _, _, callback in pending:
            callback()


class Inbox:
    def __init__(self) -> None:
        self.got: list[tuple[str, Message]] = []

    def __call__(self, key: str, message: Message) -> None:
        self.got.append((key, message))

    @property
    def numbers(self) -> list[int]:
        return [message.epoch for _, message in self.got if isinstance(message, Ready)]


def ready(sender: str, number: int) -> Ready:
    """A small coordination message whose epoch numbers it in the test's sequence."""
    return Ready(sender=sender, time=0.0, epoch=number, selector="attack-1", robot=sender)


def plan_of(faults: str, seed: int = 11) -> FaultPlan:
    return parse_plan(f'name = "t"\nseed = {seed}\n{faults}', "t.toml")


async def settle() -> None:
    for _ in range(5):
        await asyncio.sleep(0)


class Rig:
    """One bus, one publisher and a FaultyTransport for `process` under `plan`."""

    def __init__(
        self,
        plan: FaultPlan,
        process: str = "attack-2",
        roles: Callable[[], RoleContext] | None = None,
    ) -> None:
        self.bus = MemoryBus()
        self.publisher = self.bus.transport("pub")
        self.later = FakeLater()
        self.clock = FixedClock(TrialMoment(number=0, trial=1, time=5.0, tick=50))
        self.timeline = ListTimeline()
        self.transport = FaultyTransport(
            self.bus.transport(process),
            plan,
            process,
            rng=rng_for(plan, process),
            later=self.later,
            clock=self.clock,
            timeline=self.timeline,
            incarnation="inc-1",
            roles=roles,
        )
        self.inbox = Inbox()

    def listen(self, key_expr: str = K.team("attack") + "/**") -> None:
        self.transport.subscribe(key_expr, self.inbox, Message)

    async def send(self, sender: str, numbers: range | list[int], key: str = COORD) -> None:
        for number in numbers:
            self.publisher.publish(key, ready(sender, number))
        await settle()


DROP_TEAM = '[[fault]]\nkind = "drop"\nkeys = ["team/*/coord", "team/*/belief/*"]\n'


async def test_a_drop_of_30_percent_drops_a_binomially_plausible_exact_share() -> None:
    rig = Rig(plan_of(DROP_TEAM + "probability = 0.3\n"))
    rig.listen()
    await rig.send("attack-1", range(1000))
    dropped = 1000 - len(rig.inbox.got)
    assert dropped == 319
    assert abs(dropped - 300) < 3 * math.sqrt(1000 * 0.3 * 0.7)
    assert rig.transport.faults == {"dropped": dropped}
    assert len(rig.timeline.entries) == dropped
    assert rig.inbox.numbers == sorted(rig.inbox.numbers)  # the rest in order, at once
    assert rig.later.pending == []


async def test_the_same_seed_gives_the_same_fates_and_each_receiver_its_own() -> None:
    plan = plan_of(DROP_TEAM + "probability = 0.3\n")
    fates = []
    for process in ("attack-2", "attack-2", "defend-1"):
        rig = Rig(plan, process)
        rig.listen()
        await rig.send("attack-1", range(200))
        fates.append(rig.inbox.numbers)
    assert fates[0] == fates[1]
    assert fates[0] != fates[2]


@pytest.mark.parametrize(
    ("fault", "sender", "key", "moment", "delivered"),
    [
        ("", "attack-1", COORD, TrialMoment(0, 1, 5.0, 50), False),
        ("", "attack-1", K.belief("attack", 1), TrialMoment(0, 1, 5.0, 50), True),
        ('from = "attack-1"\n', "defend-1", COORD, TrialMoment(0, 1, 5.0, 50), True),
        ('from = "attackers"\n', "attack-1", COORD, TrialMoment(0, 1, 5.0, 50), False),
        ('to = "defend-1"\n', "attack-1", COORD, TrialMoment(0, 1, 5.0, 50), True),
        ('to = "robots"\n', "attack-1", COORD, TrialMoment(0, 1, 5.0, 50), False),
        ("start = 2.0\nend = 4.0\n", "attack-1", COORD, TrialMoment(0, 1, 5.0, 50), True),
        ("start = 2.0\nend = 6.0\n", "attack-1", COORD, TrialMoment(0, 1, 5.0, 50), False),
        ("trials = [1]\n", "attack-1", COORD, TrialMoment(0, 1, 5.0, 50), True),
        ("trials = [1]\n", "attack-1", COORD, TrialMoment(1, 9, 5.0, 50), False),
        ("trials = [1]\n", "attack-1", COORD, TrialMoment(None, 9, 5.0, 50), True),
        ("", "attack-1", COORD, None, True),
    ],
    ids=[
        "matching",
        "other-key",
        "other-sender",
        "sender-in-group",
        "other-receiver",
        "receiver-in-group",
        "after-the-window",
        "inside-the-window",
        "other-trial",
        "named-trial",
        "trial-number-unknown",
        "outside-any-trial",
    ],
)
async def test_a_drop_acts_only_on_its_keys_senders_receivers_window_and_trials(
    fault: str, sender: str, key: str, moment: TrialMoment | None, delivered: bool
) -> None:
    rig = Rig(
        plan_of('[[fault]]\nkind = "drop"\nkeys = ["team/*/coord"]\nprobability = 1.0\n' + fault)
    )
    rig.clock.moment = moment
    rig.listen()
    await rig.send(sender, [1], key)
    assert len(rig.inbox.got) == (1 if delivered else 0)
    assert rig.transport.faults == ({} if delivered else {"dropped": 1})


async def test_a_dropped_message_is_one_fault_entry_stamped_with_the_trial_moment() -> None:
    rig = Rig(plan_of('[[fault]]\nkind = "noise"\n' + DROP_TEAM + "probability = 1.0\n"))
    rig.listen()
    await rig.send("attack-1", [1])
    assert rig.timeline.entries == [
        TimelineEntry(
            "fault",
            "attack-2",
            "inc-1",
            time=5.0,
            tick=50,
            trial=1,
            data={
                "fault": "drop",
                "plan_fault": 1,
                "target": "attack-2",
                "key": COORD,
                "type": "ready",
                "from": "attack-1",
            },
        )
    ]


async def test_a_plan_without_faults_for_a_subscription_hands_it_the_inner_one() -> None:
    rig = Rig(plan_of(DROP_TEAM + 'probability = 1.0\nto = "defenders"\n'))
    inner_type = type(rig.bus.transport("x").subscribe(COORD, Inbox(), Message))
    assert type(rig.transport.subscribe(COORD, Inbox(), Message)) is inner_type
    robot = Rig(plan_of(DROP_TEAM + "probability = 1.0\n"))
    assert type(robot.transport.subscribe(K.percept("attack-2"), Inbox(), Message)) is inner_type
    assert (
        type(robot.transport.subscribe(K.team("attack") + "/**", Inbox(), Message))
        is not inner_type
    )
    assert type(Rig(plan_of("")).transport.subscribe(K.everything, Inbox(), Message)) is inner_type


async def test_a_delay_delivers_each_message_later_by_its_drawn_delay_in_that_order() -> None:
    plan = plan_of(
        '[[fault]]\nkind = "delay"\nkeys = ["team/*/coord"]\nmean = 0.1\njitter = 0.05\n'
    )
    rig = Rig(plan)
    rig.listen()
    await rig.send("attack-1", range(6))
    assert rig.inbox.got == []
    expected = rng_for(plan, "attack-2")
    (fault,) = plan.message_faults
    delays = []
    for _ in range(6):
        expected.random()
        delays.append(fault.draw_delay(expected))
    assert rig.later.delays == delays
    assert [e.data["delay"] for e in rig.timeline.entries] == delays
    rig.later.run()
    assert rig.inbox.numbers == sorted(range(6), key=lambda n: delays[n])
    assert rig.inbox.numbers != list(range(6))
    assert rig.transport.faults == {"delayed": 6}


@pytest.mark.parametrize(
    ("distribution", "mean", "low", "high"),
    [
        ("normal", 0.1, 0.0, math.inf),
        ("uniform", 0.1, 0.05, 0.15),
        ("exponential", 0.1, 0.05, math.inf),
    ],
    ids=["normal", "uniform", "exponential"],
)
def test_a_delay_distribution_has_its_mean_and_is_never_negative(
    distribution: str, mean: float, low: float, high: float
) -> None:
    plan = plan_of(
        '[[fault]]\nkind = "delay"\nkeys = ["**"]\nmean = 0.1\njitter = 0.05\n'
        f'distribution = "{distribution}"\n'
    )
    (fault,) = plan.message_faults
    rng = rng_for(plan, "x")
    draws = [fault.draw_delay(rng) for _ in range(4000)]
    assert min(draws) >= low and max(draws) <= high
    assert sum(draws) / len(draws) == pytest.approx(mean, abs=0.004)


async def test_a_reordered_message_is_overtaken_by_the_ones_after_it() -> None:
    rig = Rig(
        plan_of(
            '[[fault]]\nkind = "reorder"\nkeys = ["team/*/coord"]\nprobability = 1.0\nwindow = 0.15\nend = 2.0\n'
        )
    )
    rig.listen()
    rig.clock.moment = TrialMoment(0, 1, 1.0, 10)
    await rig.send("attack-1", [1])
    rig.clock.moment = TrialMoment(0, 1, 3.0, 30)
    await rig.send("attack-1", [2, 3])
    assert rig.inbox.numbers == [2, 3]
    (held,) = rig.later.delays
    assert 0.0 <= held <= 0.15
    rig.later.run()
    assert rig.inbox.numbers == [2, 3, 1]
    assert rig.transport.faults == {"reordered": 1}
    assert rig.timeline.entries[0].data["fault"] == "reorder"


async def test_a_duplicate_arrives_again_a_little_later() -> None:
    rig = Rig(
        plan_of(
            '[[fault]]\nkind = "duplicate"\nkeys = ["team/*/coord"]\nprobability = 1.0\ncopies = 2\nspread = 0.02\n'
        )
    )
    rig.listen()
    await rig.send("attack-1", [1])
    assert rig.inbox.numbers == [1]
    assert len(rig.later.delays) == 2
    assert all(0.0 <= d <= 0.02 for d in rig.later.delays)
    rig.later.run()
    assert rig.inbox.numbers == [1, 1, 1]
    assert rig.transport.faults == {"duplicated": 1}
    assert rig.timeline.entries[0].data["copies"] == 2


async def test_faults_add_up_a_delayed_duplicate_comes_after_the_delay() -> None:
    rig = Rig(
        plan_of(
            '[[fault]]\nkind = "duplicate"\nkeys = ["team/*/coord"]\nprobability = 1.0\n'
            '[[fault]]\nkind = "delay"\nkeys = ["team/*/coord"]\nmean = 0.5\n'
        )
    )
    rig.listen()
    await rig.send("attack-1", [1])
    original, copy = rig.later.delays
    assert original == 0.5
    assert 0.5 <= copy <= 0.52
    assert [e.data["fault"] for e in rig.timeline.entries] == ["duplicate", "delay"]


async def test_a_late_delivery_to_a_closed_subscription_is_dropped() -> None:
    rig = Rig(plan_of('[[fault]]\nkind = "delay"\nkeys = ["team/*/coord"]\nmean = 0.1\n'))
    sub = rig.transport.subscribe(COORD, rig.inbox, Message)
    await rig.send("attack-1", [1])
    sub.close()
    rig.later.run()
    assert rig.inbox.got == []


PARTITION = '[[fault]]\nkind = "partition"\ngroups = [["attack-1"], ["attack-2"]]\nend = 8.0\n'


@pytest.mark.parametrize(
    ("direction", "receiver", "sender", "heard"),
    [
        ("both", "attack-2", "attack-1", False),
        ("both", "attack-1", "attack-2", False),
        ("both", "attack-2", "defend-1", True),
        ("both", "attack-2", "attack-2", True),
        ("one-way", "attack-1", "attack-2", False),
        ("one-way", "attack-2", "attack-1", True),
    ],
    ids=[
        "both-b-from-a",
        "both-a-from-b",
        "both-outsider",
        "both-itself",
        "one-way-first-from-second",
        "one-way-second-from-first",
    ],
)
async def test_a_partition_cuts_the_groups_apart(
    direction: str, receiver: str, sender: str, heard: bool
) -> None:
    rig = Rig(plan_of(PARTITION + f'direction = "{direction}"\n'), receiver)
    rig.listen()
    await rig.send(sender, [1])
    assert len(rig.inbox.got) == (1 if heard else 0)
    assert rig.transport.faults == ({} if heard else {"partitioned": 1})
    assert [e.data["fault"] for e in rig.timeline.entries] == ([] if heard else ["partition"])


async def test_a_message_layer_partition_ends_with_its_window_and_leaves_tokens_visible() -> None:
    rig = Rig(plan_of(PARTITION))
    rig.listen()
    seen: list[tuple[str, bool]] = []
    rig.transport.subscribe_liveliness(K.alive_all("attack"), lambda k, a: seen.append((k, a)))
    rig.publisher.declare_liveliness(K.alive("attack", 1, "i1"))
    await rig.send("attack-1", [1])
    rig.clock.moment = TrialMoment(0, 1, 8.0, 80)
    await rig.send("attack-1", [2])
    assert rig.inbox.numbers == [2]
    assert seen == [(K.alive("attack", 1, "i1"), True)]


async def test_a_role_target_follows_the_coordinator_this_robot_hears_elected() -> None:
    rig = Rig(
        plan_of(
            '[[fault]]\nkind = "drop"\nkeys = ["team/*/belief/*"]\nprobability = 1.0\nfrom = "coordinator"\n'
        )
    )
    rig.listen()
    await rig.send("attack-1", [1], K.belief("attack", 1))
    rig.publisher.publish(
        COORD,
        CoordinatorElected(
            sender="attack-1", time=0.0, epoch=1, selector="attack-1", coordinator="attack-1"
        ),
    )
    await rig.send("attack-1", [2], K.belief("attack", 1))
    await rig.send("defend-1", [3], K.belief("attack", 1))
    assert rig.inbox.numbers == [1, 3]


async def test_a_role_target_can_come_from_the_runner_that_knows_the_roles() -> None:
    plan = plan_of(
        '[[fault]]\nkind = "drop"\nkeys = ["team/*/coord"]\nprobability = 1.0\nto = "coordinator"\n'
    )
    coordinator = Rig(plan, "attack-2", roles=lambda: RoleContext(coordinator="attack-2"))
    coordinator.listen()
    await coordinator.send("attack-1", [1])
    other = Rig(plan, "attack-1", roles=lambda: RoleContext(coordinator="attack-2"))
    other.listen()
    await other.send("attack-2", [1])
    assert (coordinator.inbox.numbers, other.inbox.numbers) == ([], [1])


async def test_publishing_passes_through_and_stats_are_the_inner_ones() -> None:
    rig = Rig(plan_of(DROP_TEAM + "probability = 1.0\n"))
    other = rig.bus.transport("other")
    inbox = Inbox()
    other.subscribe(COORD, inbox, Message)
    rig.transport.publish(COORD, ready("attack-2", 1))
    await settle()
    assert inbox.numbers == [1]
    assert rig.transport.stats.published[COORD] == 1
    rig.transport.close()
    rig.transport.publish(COORD, ready("attack-2", 2))
    assert rig.transport.stats.dropped[(COORD, "closed")] == 1


async def test_the_bus_clock_follows_sim_status_and_reset_numbers() -> None:
    bus = MemoryBus()
    referee, sim = bus.transport("referee"), bus.transport("sim")
    clock = BusTrialClock(bus.transport("robot"), K)
    assert clock.now() is None
    sim.publish(
        K.sim_status, SimStatus("field_sim", 0.3, tick=3, trial=7, playing=True, clock="lockstep")
    )
    await settle()
    assert clock.now() == TrialMoment(None, 7, 0.3, 3)
    referee.publish(
        K.referee_control, TrialControl("referee", 0.0, command="reset", trial=7, number=2)
    )
    referee.publish(
        K.referee_control, TrialControl("referee", 0.0, command="start", trial=7, number=-1)
    )
    sim.publish(
        K.sim_status, SimStatus("field_sim", 3.2, tick=32, trial=7, playing=True, clock="lockstep")
    )
    await settle()
    assert clock.now() == TrialMoment(2, 7, 3.2, 32)
    clock.close()


async def test_a_robot_clock_follows_its_own_percepts() -> None:
    bus = MemoryBus()
    sim = bus.transport("sim")
    clock = BusTrialClock(bus.transport("attack-1"), K, robot="attack-1")
    sim.publish(
        K.sim_status, SimStatus("field_sim", 9.9, tick=99, trial=3, playing=True, clock="lockstep")
    )
    sim.publish(K.percept("attack-2"), percept("attack-2", tick=40))
    await settle()
    assert clock.now() is None
    sim.publish(K.percept("attack-1"), percept("attack-1", tick=41))
    await settle()
    assert clock.now() == TrialMoment(None, 3, 4.1, 41)


def percept(robot: str, tick: int) -> Percept:
    return Percept(
        sender="field_sim",
        time=tick / 10,
        tick=tick,
        trial=3,
        robot=robot,
        pose=(0.0, 0.0, 0.0),
        ball=BallPercept(0.0, 0.0, 0.0, 0.0, seen=True),
        holding_ball=False,
    )


@pytest.mark.timeout(5)
async def test_asyncio_later_runs_the_callback_on_the_loop() -> None:
    done = asyncio.Event()
    AsyncioLater(asyncio.get_running_loop()).call_later(0.001, done.set)
    await asyncio.wait_for(done.wait(), 2.0)


def status(trial: int, tick: int) -> SimStatus:
    return SimStatus("field_sim", tick / 10, tick=tick, trial=trial, playing=True, clock="lockstep")


@pytest.mark.timeout(10)
async def test_match_later_holds_a_message_for_simulated_seconds_not_wall_ones() -> None:
    """In lockstep the world runs far ahead of the wall: a 0.1 s delay is one tick of play,
    released when the clock reaches it; a new trial releases what is held; a world that
    stands still lets it go after the same wall time."""
    bus = MemoryBus()
    sim = bus.transport("sim")
    clock = BusTrialClock(bus.transport("robot"), K)
    later = MatchLater(asyncio.get_running_loop(), clock)
    fired: list[str] = []
    sim.publish(K.sim_status, status(1, 10))
    await settle()
    later.call_later(0.15, lambda: fired.append("a"))
    later.call_later(0.1, lambda: fired.append("b"))
    sim.publish(K.sim_status, status(1, 11))
    await settle()
    assert fired == ["b"]
    later.call_later(30.0, lambda: fired.append("c"))
    sim.publish(K.sim_status, status(1, 12))
    await settle()
    assert fired == ["b", "a"]
    sim.publish(K.sim_status, status(2, 0))
    await settle()
    assert fired == ["b", "a", "c"]
    done = asyncio.Event()
    later.call_later(0.05, done.set)  # the world stands still at trial 2, tick 0
    await asyncio.wait_for(done.wait(), 5.0)
