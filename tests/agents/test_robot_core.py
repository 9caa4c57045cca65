"""The robot core without a loop: its timeline entries, its checks, a bus delivered by hand."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import pytest

from agents.brain import Brain, Tick
from agents.cbr_attacker import STATE_TIMEOUT, CBRAttacker
from agents.players import Keeper, ReactiveAttacker
from agents.robot_core import RobotCore
from agents.spec import RobotSpec
from bus.keys import MatchKeys
from bus.memory import MemoryBus
from bus.messages import (
    Belief,
    CaseAssigned,
    CoordinatorElected,
    Message,
    MotorCommand,
    Percept,
    Team,
)
from bus.timeline import ListTimeline, TimelineEntry
from bus.transport import M, MessageHandler, Subscription, Transport
from cbr.fast import FastRetriever
from tests.agents.harness import case_base, percept

K = MatchKeys("core")


class HandBus:
    """A MemoryBus whose deliveries wait until `drain()`, in the order they were made."""

    def __init__(self) -> None:
        self.queue: list[Callable[[], None]] = []
        self.bus = MemoryBus(schedule=self.queue.append)

    def drain(self) -> None:
        while self.queue:
            self.queue.pop(0)()


def spec(robot_id: int, team: Team = "attack", role: str = "attacker") -> RobotSpec:
    return RobotSpec(robot_id, team, role, match="core")  # type: ignore[arg-type]


def core(
    hand: HandBus, robot_id: int, brain: Brain, timeline: ListTimeline, incarnation: str = ""
) -> RobotCore:
    me = spec(robot_id, brain.team, brain.role if isinstance(brain, Keeper) else "attacker")
    made = RobotCore(
        me, brain, hand.bus.transport(me.name), incarnation or f"inc-{robot_id}", timeline=timeline
    )
    made.start()
    return made


def summary(entry: TimelineEntry) -> tuple[Any, ...]:
    data = entry.data
    what = data.get("state") if entry.kind == "state" else data.get("type")
    return (entry.kind, entry.process, entry.tick, what, tuple(data["epoch"]))


def test_a_short_cbr_exchange_is_recorded_entry_by_entry() -> None:
    hand, timeline = HandBus(), ListTimeline()
    base = case_base()
    engine = FastRetriever(base)
    robots = [core(hand, i, CBRAttacker(f"attack-{i}", base, engine), timeline) for i in (1, 2)]
    said: list[Message] = []
    hand.bus.transport("tap").subscribe(
        f"{K.team('attack')}/**", lambda _key, message: said.append(message), Message
    )
    hand.drain()
    # attack-1 stands where the pass case wants its ball getter, attack-2 at the receiver's.
    poses = {"attack-1": (-200.0, 0.0, 0.0), "attack-2": (300.0, 900.0, 0.0)}
    for tick in (1, 2):
        for robot in robots:
            robot.answer(percept(robot.name, poses[robot.name], (0.0, 0.0), tick=tick))
        hand.drain()
    assert [summary(e) for e in timeline.entries] == [
        ("state", "attack-2", None, "INITIAL", (0, "")),  # attack-1's token came
        ("state", "attack-1", None, "INITIAL", (0, "")),
        # Tick 1: beliefs go round. Tick 2: the selector elects the robot nearest the ball,
        # which retrieves, sends the case, is at its position and says so: EXECUTE at once.
        ("send", "attack-1", 2, "elect", (1, "attack-1")),
        ("send", "attack-1", 2, "case", (1, "attack-1")),
        ("send", "attack-1", 2, "ready", (1, "attack-1")),
        ("state", "attack-1", 2, "EXECUTE", (1, "attack-1")),
        ("recv", "attack-2", 2, "elect", (1, "attack-1")),
        ("state", "attack-2", 2, "INITIAL", (1, "attack-1")),
        ("recv", "attack-2", 2, "case", (1, "attack-1")),
        ("state", "attack-2", 2, "ADAPT", (1, "attack-1")),
        # The case goes out in two copies (agents.repair.CASE_COPIES): the second changes
        # nothing.
        ("recv", "attack-2", 2, "case", (1, "attack-1")),
        ("recv", "attack-2", 2, "ready", (1, "attack-1")),
        ("state", "attack-2", 2, "EXECUTE", (1, "attack-1")),
    ]
    by = {(e.kind, e.process, summary(e)[3]): e for e in timeline.entries}
    case = by[("send", "attack-1", "case")]
    assert case.data == {
        "type": "case",
        "epoch": [1, "attack-1"],
        "from": "attack-1",
        "case": "pass",
        "roles": {"attack-1": [0, -200.0, 0.0], "attack-2": [1, 300.0, 900.0]},
    }
    assert (case.incarnation, case.time, case.tick, case.trial) == ("inc-1", 0.2, 2, 1)
    assert by[("recv", "attack-2", "case")].data == case.data
    assert by[("send", "attack-1", "elect")].data["coordinator"] == "attack-1"
    assert by[("state", "attack-2", "ADAPT")].data == {
        "state": "ADAPT",
        "epoch": [1, "attack-1"],
        "case": "pass",
        "coordinator": "attack-1",
        "role": 1,
        "target": [300.0, 900.0],
        "timeout": STATE_TIMEOUT["ADAPT"],
    }
    assert by[("state", "attack-2", "INITIAL")].data == {
        "state": "INITIAL",
        "epoch": [1, "attack-1"],
        "case": None,
        "coordinator": "attack-1",
        "role": None,
        "target": None,
        "timeout": None,
    }
    assert by[("state", "attack-1", "EXECUTE")].data["timeout"] == STATE_TIMEOUT["EXECUTE"]
    # What each robot says carries its incarnation: a restarted robot's old words are old.
    assert [
        (type(m).__name__, getattr(m, "incarnation", None)) for m in said if m.sender == "attack-1"
    ] == [
        ("Belief", "inc-1"),
        ("CoordinatorElected", "inc-1"),
        ("CaseAssigned", "inc-1"),
        ("CaseAssigned", "inc-1"),  # its second copy
        ("Ready", "inc-1"),
        ("Belief", "inc-1"),
    ]


class LosingFirstCase:
    """`inner`, losing the first copy of the first case delivered to its robot."""

    def __init__(self, inner: Transport) -> None:
        self.inner = inner
        self.lost: list[Message] = []

    def subscribe(self, key_expr: str, handler: MessageHandler[M], expect: type[M]) -> Subscription:
        def receive(key: str, message: M) -> None:
            if isinstance(message, CaseAssigned) and not self.lost:
                self.lost.append(message)
                return
            handler(key, message)

        return self.inner.subscribe(key_expr, receive, expect)

    def __getattr__(self, name: str) -> Any:
        return getattr(self.inner, name)


def test_a_case_goes_out_in_two_copies_so_one_lost_copy_costs_no_tick() -> None:
    hand, timeline = HandBus(), ListTimeline()
    base = case_base()
    engine = FastRetriever(base)
    a = core(hand, 1, CBRAttacker("attack-1", base, engine), timeline)
    losing = LosingFirstCase(hand.bus.transport("attack-2"))
    b = RobotCore(
        spec(2), CBRAttacker("attack-2", base, engine), losing, "inc-2", timeline=timeline
    )
    b.start()
    hand.drain()
    poses = {"attack-1": (-200.0, 0.0, 0.0), "attack-2": (300.0, 900.0, 0.0)}
    for tick in (1, 2):
        for robot in (a, b):
            robot.answer(percept(robot.name, poses[robot.name], (0.0, 0.0), tick=tick))
        hand.drain()
    assert len(losing.lost) == 1
    sends = [e for e in timeline.entries if e.kind == "send" and e.data["type"] == "case"]
    assert len(sends) == 1  # one case sent, in two copies
    brain = b.brain
    assert isinstance(brain, CBRAttacker)
    assert brain.state == "EXECUTE" and brain.reuse is not None
    assert brain.reuse.fence == (1, "attack-1")


class Stopping:
    """A clock (monotonic seconds) that a brain's answer can stop for `away` seconds."""

    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


@pytest.mark.parametrize(
    ("away", "answered"),
    [(0.4, True), (0.6, False)],
    ids=["a-slow-answer-goes-out", "an-answer-stopped-for-longer-than-a-write-off-does-not"],
)
def test_an_answer_the_process_was_stopped_in_the_middle_of_is_not_sent(
    away: float, answered: bool
) -> None:
    hand = HandBus()
    base = case_base()
    clock = Stopping()
    brain = CBRAttacker("attack-1", base, FastRetriever(base))
    thinking = brain.on_percept

    def stopped_while_thinking(p: Percept) -> Tick:
        tick = thinking(p)
        clock.now += away
        return tick

    brain.on_percept = stopped_while_thinking  # type: ignore[method-assign]
    robot = RobotCore(spec(1), brain, hand.bus.transport("attack-1"), "inc-1", clock=clock)
    robot.start()
    heard: list[Message] = []
    hand.bus.transport("tap").subscribe("cbrsoccer/core/**", lambda _k, m: heard.append(m), Message)
    hand.drain()
    command = robot.answer(percept("attack-1", (-200.0, 0.0, 0.0), (0.0, 0.0), tick=1))
    hand.drain()
    sent = sorted({type(m).__name__ for m in heard})
    if answered:
        assert command is not None and command.tick == 1
        assert sent == ["Belief", "MotorCommand"]
    else:
        assert command is None and sent == []
        assert robot.transport.stats.dropped[(K.percept("attack-1"), "interrupted")] == 1


class Failing:
    """A brain whose every handler raises."""

    def __init__(self, name: str = "attack-1") -> None:
        self.name = name
        self.team: Team = "attack"

    def on_percept(self, percept: Percept) -> Tick:
        raise RuntimeError("a bug in the brain")

    def on_message(self, message: Message) -> list[Message]:
        raise KeyError("mates")

    def on_liveliness(self, robot: str, alive: bool) -> list[Message]:
        return []

    def belief(self) -> Belief | None:
        return None


@pytest.mark.usefixtures("lenient")  # it checks that the failure is survived
def test_every_time_the_brain_raises_is_an_error_entry() -> None:
    hand, timeline = HandBus(), ListTimeline()
    robot = core(hand, 1, Failing(), timeline)
    other = hand.bus.transport("other")
    hand.drain()
    for tick in (1, 2):
        command = robot.answer(percept("attack-1", (0.0, 0.0, 0.0), (0.0, 0.0), tick=tick))
        assert command == MotorCommand("attack-1", tick * 0.1, tick, "stop")
    other.publish(K.coord("attack"), CoordinatorElected("attack-2", 0.2, 1, "attack-2", "attack-2"))
    hand.drain()
    assert [(e.kind, e.tick, e.data) for e in timeline.entries] == [
        ("error", 1, {"where": "brain.on_percept", "error": "RuntimeError: a bug in the brain"}),
        ("error", 2, {"where": "brain.on_percept", "error": "RuntimeError: a bug in the brain"}),
        ("error", 2, {"where": "brain.on_message", "error": "KeyError: 'mates'"}),
    ]
    assert {e.incarnation for e in timeline.entries} == {"inc-1"}


@pytest.mark.parametrize(
    ("team", "robot_id", "make"),
    [
        ("attack", 1, lambda: ReactiveAttacker("attack-1")),
        ("defend", 2, lambda: Keeper("defend-2", "goalie")),
    ],
    ids=["reactive attacker", "goalie"],
)
def test_robots_without_a_protocol_record_nothing_but_errors(
    team: Team, robot_id: int, make: Callable[[], Brain]
) -> None:
    hand, timeline = HandBus(), ListTimeline()
    robot = core(hand, robot_id, make(), timeline)
    other = hand.bus.transport("other")
    other.declare_liveliness(K.alive(team, 3, "x"))
    hand.drain()
    mate = f"{team}-3"
    for tick in (1, 2, 3):
        robot.answer(percept(robot.name, (0.0, 0.0, 0.0), (0.0, 0.0), tick=tick))
        other.publish(K.coord(team), CoordinatorElected(mate, 0.1, tick, mate, mate))
        hand.drain()
    assert timeline.entries == []
