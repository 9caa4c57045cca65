"""The robot process: wiring over the in-memory bus, then a real process on a real router."""

from __future__ import annotations

import asyncio
import logging
import math
import re
import signal
import subprocess
from collections.abc import Callable
from pathlib import Path
from typing import Any

import msgpack
import numpy as np
import pytest

from agents.brain import Tick
from agents.process import RobotProcess, RobotProcessError, RobotSpec, build_brain
from bus import codec
from bus.keys import MatchKeys
from bus.memory import MemoryBus, MemoryTransport
from bus.messages import (
    BallPercept,
    Belief,
    CaseAssigned,
    CoordinatorElected,
    Message,
    MotorCommand,
    Percept,
    Ready,
    SimStatus,
    Team,
    TrialControl,
)
from bus.timeline import parse_line
from bus.zenoh_transport import ZenohTransport
from tests.support.processes import PYTHON, REPO, Service, Services, free_endpoint
from tests.support.robots import Timeline, robot_argv, start_robot

K = MatchKeys("proc")
WAIT = 10.0
ME = RobotSpec(1, "attack", "attacker", match="proc")


def percept(
    tick: int, *, robot: str = "attack-1", trial: int = 0, x: float = 0.0, playing: bool = True
) -> Percept:
    return Percept(
        sender="field_sim",
        time=tick * 0.1,
        tick=tick,
        trial=trial,
        robot=robot,
        pose=(x, 0.0, 0.0),
        ball=BallPercept(1000.0, 0.0, 0.0, 0.0, True),
        holding_ball=False,
        playing=playing,
    )


def belief(robot: str, tick: int = 0, *, key_robot: str | None = None) -> Belief:
    return Belief(
        sender=key_robot or robot,
        time=tick * 0.1,
        tick=tick,
        trial=0,
        robot=robot,
        pose=(0.0, 0.0, 0.0),
        ball=BallPercept(1000.0, 0.0, 0.0, 0.0, True),
        has_ball=False,
        state="INITIAL",
        epoch=0,
        selector="",
    )


class RecordingBrain:
    """A brain that remembers its inputs and answers with a fixed command and messages."""

    def __init__(self, name: str = "attack-1", *, fail: bool = False) -> None:
        self.name = name
        self.team: Team = "attack"
        self.fail = fail
        self.percepts: list[Percept] = []
        self.messages: list[Message] = []
        self.liveliness: list[tuple[str, bool]] = []
        self.saw = asyncio.Event()
        self.say: list[Message] = []
        self.vx: Any = 10.0

    def on_percept(self, percept: Percept) -> Tick:
        self.percepts.append(percept)
        self.saw.set()
        if self.fail:
            raise RuntimeError("a bug in the brain")
        # A wrong tick on purpose: the process must answer for the percept's tick.
        command = MotorCommand(self.name, percept.time, 0, "walk", vx=self.vx)
        return Tick(command, list(self.say))

    def on_message(self, message: Message) -> list[Message]:
        self.messages.append(message)
        self.saw.set()
        if self.fail:
            raise RuntimeError("a bug in the brain")
        return []

    def on_liveliness(self, robot: str, alive: bool) -> list[Message]:
        self.liveliness.append((robot, alive))
        self.saw.set()
        return []

    def belief(self) -> Belief | None:
        return belief(self.name, self.percepts[-1].tick) if self.percepts else None


class Tap:
    """Everything published in the match, in delivery order."""

    def __init__(self, transport: MemoryTransport) -> None:
        self.got: list[tuple[str, Message]] = []
        self.arrived = asyncio.Event()
        transport.subscribe(K.everything, self._on, Message)

    def _on(self, key: str, message: Message) -> None:
        self.got.append((key, message))
        self.arrived.set()

    async def until(self, condition: Callable[[], bool]) -> None:
        while not condition():
            self.arrived.clear()
            await asyncio.wait_for(self.arrived.wait(), WAIT)


class Rig:
    """One RobotProcess with a RecordingBrain on a MemoryBus, and a second transport to talk."""

    def __init__(self, *, fail: bool = False) -> None:
        self.bus = MemoryBus()
        self.brain = RecordingBrain(fail=fail)
        self.lines: list[str] = []
        self.robot = RobotProcess(
            ME, self.brain, self.bus.transport("robot"), "inc-1", emit=self.lines.append
        )
        self.robot.start()
        self.other = self.bus.transport("test")
        self.tap = Tap(self.other)

    @property
    def dropped(self) -> dict[tuple[str, str], int]:
        return dict(self.robot.transport.stats.dropped)

    async def answered(self, tick: int) -> MotorCommand:
        def done() -> bool:
            return any(isinstance(m, MotorCommand) and m.tick == tick for _, m in self.tap.got)

        await self.tap.until(done)
        return next(m for _, m in self.tap.got if isinstance(m, MotorCommand) and m.tick == tick)

    async def brain_heard(self, count: int) -> None:
        while len(self.brain.messages) < count:
            self.brain.saw.clear()
            await asyncio.wait_for(self.brain.saw.wait(), WAIT)


# --- wiring (in-memory bus) --------------------------------------------------------------


async def test_a_percept_is_answered_command_first_then_coordination_then_belief() -> None:
    rig = Rig()
    rig.brain.say = [Ready("attack-1", 0.5, 1, "attack-1", "attack-1")]
    rig.other.publish(K.percept("attack-1"), percept(5))
    await rig.tap.until(lambda: len([k for k, _ in rig.tap.got if "/sim/percept/" not in k]) == 3)
    answers = [(k, m) for k, m in rig.tap.got if "/sim/percept/" not in k]
    assert [k for k, _ in answers] == [K.cmd("attack-1"), K.coord("attack"), K.belief("attack", 1)]
    command, _, sent_belief = (m for _, m in answers)
    assert command == MotorCommand("attack-1", 0.5, 5, "walk", vx=10.0)
    assert isinstance(sent_belief, Belief) and sent_belief.incarnation == "inc-1"


async def test_a_belief_nobody_would_hear_is_not_made() -> None:
    bus = MemoryBus()
    brain = RecordingBrain()
    listeners: set[str] = set()
    robot = RobotProcess(ME, brain, bus.transport("robot"), "inc-1", heard=listeners.__contains__)
    robot.start()
    other = bus.transport("test")
    tap = Tap(other)
    other.publish(K.percept("attack-1"), percept(5))
    await tap.until(lambda: any(isinstance(m, MotorCommand) for _, m in tap.got))
    listeners.add(K.belief("attack", 1))
    other.publish(K.percept("attack-1"), percept(6))
    await tap.until(lambda: any(isinstance(m, Belief) for _, m in tap.got))
    sent = [
        (type(m).__name__, getattr(m, "tick", None)) for k, m in tap.got if "/percept/" not in k
    ]
    assert sent == [("MotorCommand", 5), ("MotorCommand", 6), ("Belief", 6)]


async def test_only_the_newest_of_queued_percepts_is_answered_and_never_a_stale_one() -> None:
    rig = Rig()
    for tick in (1, 2, 3):
        rig.other.publish(K.percept("attack-1"), percept(tick))
    await rig.answered(3)
    rig.other.publish(K.percept("attack-1"), percept(2))
    rig.other.publish(K.belief("attack", 2), belief("attack-2"))
    await rig.brain_heard(1)
    rig.other.publish(K.percept("attack-1"), percept(4))
    await rig.answered(4)
    assert [p.tick for p in rig.brain.percepts] == [3, 4]
    key = K.percept("attack-1")
    assert rig.dropped == {(key, "superseded"): 2, (key, "stale_tick"): 1}
    # A new trial starts its ticks again.
    rig.other.publish(K.percept("attack-1"), percept(0, trial=1))
    await rig.answered(0)
    assert [(p.trial, p.tick) for p in rig.brain.percepts] == [(0, 3), (0, 4), (1, 0)]


async def test_the_first_playing_percept_is_answered_though_paused_ones_shared_its_tick() -> None:
    rig = Rig()
    rig.other.publish(K.percept("attack-1"), percept(0, playing=False))
    await rig.answered(0)
    rig.other.publish(K.percept("attack-1"), percept(0, playing=False))  # paused: repeated
    rig.other.publish(K.belief("attack", 2), belief("attack-2"))
    await rig.brain_heard(1)
    rig.other.publish(K.percept("attack-1"), percept(0, playing=True))  # the trial starts
    rig.other.publish(K.belief("attack", 2), belief("attack-2", 1))
    await rig.brain_heard(2)
    assert [(p.tick, p.playing) for p in rig.brain.percepts] == [(0, False), (0, True)]


@pytest.mark.usefixtures("lenient")  # it checks that the failure is survived
async def test_a_failing_brain_is_logged_once_and_the_robot_still_answers(
    caplog: pytest.LogCaptureFixture,
) -> None:
    rig = Rig(fail=True)
    with caplog.at_level(logging.ERROR, logger="agents.process"):
        rig.other.publish(K.percept("attack-1"), percept(1))
        await rig.answered(1)
        rig.other.publish(K.percept("attack-1"), percept(2))
        command = await rig.answered(2)
        rig.other.publish(K.belief("attack", 2), belief("attack-2"))
        rig.other.publish(K.belief("attack", 2), belief("attack-2", 1))
        await rig.brain_heard(2)
    assert command == MotorCommand("attack-1", 0.2, 2, "stop")
    assert [r.getMessage() for r in caplog.records] == [
        "attack-1: the brain's on_percept failed (logged once)",
        "attack-1: the brain's on_message failed (logged once)",
    ]
    assert rig.dropped == {("on_percept", "brain_error"): 2, ("on_message", "brain_error"): 2}


async def test_a_command_the_codec_cannot_carry_becomes_a_stop() -> None:
    rig = Rig()
    rig.brain.vx = np.float32(1.0)  # a brain's bug: msgpack carries no numpy scalars
    rig.other.publish(K.percept("attack-1"), percept(3))
    assert await rig.answered(3) == MotorCommand("attack-1", percept(3).time, 3, "stop")
    assert rig.dropped == {(K.cmd("attack-1"), "encode_error"): 1}


async def test_a_restarted_teammate_stays_present_while_its_old_token_lingers() -> None:
    rig = Rig()
    old = rig.other.declare_liveliness(K.alive("attack", 2, "old"))
    new = rig.other.declare_liveliness(K.alive("attack", 2, "new"))
    old.close()
    new.close()
    while len(rig.brain.liveliness) < 2:
        rig.brain.saw.clear()
        await asyncio.wait_for(rig.brain.saw.wait(), WAIT)
    assert rig.brain.liveliness == [("attack-2", True), ("attack-2", False)]
    assert rig.lines == ["peer attack-1 attack-2 joined", "peer attack-1 attack-2 left"]


def _elect(sender: str, epoch: int = 1) -> CoordinatorElected:
    return CoordinatorElected(sender, 0.0, epoch, sender, sender)


BAD_INPUTS: list[tuple[str, str, Message, str]] = [
    (K.percept("attack-1"), "bad_percept", percept(1, robot="attack-2"), "another's percept"),
    (K.percept("attack-1"), "bad_percept", percept(1, x=math.nan), "a NaN pose"),
    (K.belief("attack", 2), "bad_belief", belief("attack-3"), "a belief on another's key"),
    (K.belief("attack", "x"), "bad_belief", belief("attack-x"), "an unparsable robot id"),
    (K.coord("attack"), "bad_sender", _elect("intruder"), "a sender of no team"),
    (K.coord("attack"), "bad_sender", _elect("defend-1"), "a sender of the other team"),
    (K.coord("attack"), "unexpected_type", belief("attack-2"), "a belief on the coord key"),
    (K.belief("attack", 2), "unexpected_type", _elect("attack-2"), "coordination on a belief key"),
    (K.team("attack") + "/chat", "unknown_key", _elect("attack-2"), "a key of no use"),
]


@pytest.mark.parametrize(
    ("key", "reason", "message"),
    [case[:3] for case in BAD_INPUTS],
    ids=[case[3] for case in BAD_INPUTS],
)
async def test_a_message_that_does_not_fit_never_reaches_the_brain(
    key: str, reason: str, message: Message
) -> None:
    rig = Rig()
    rig.other.publish(key, message)
    rig.other.publish(key, message)
    # What comes after it on the team's keys still does: publication order is kept.
    rig.other.publish(K.belief("attack", 2), belief("attack-2"))
    await rig.brain_heard(1)
    assert rig.brain.messages == [belief("attack-2")]
    assert rig.brain.percepts == []
    assert rig.dropped == {(key, reason): 2}


async def test_a_token_that_names_no_teammate_is_dropped() -> None:
    rig = Rig()
    rig.other.declare_liveliness(K.alive("attack", "x", "1"))
    rig.other.declare_liveliness(K.alive("attack", 2, "1"))
    while not rig.brain.liveliness:
        rig.brain.saw.clear()
        await asyncio.wait_for(rig.brain.saw.wait(), WAIT)
    assert rig.brain.liveliness == [("attack-2", True)]
    assert rig.dropped == {(K.alive("attack", "x", "1"), "bad_liveliness"): 1}


async def test_own_messages_do_not_come_back_to_the_brain() -> None:
    rig = Rig()
    rig.other.publish(K.coord("attack"), _elect("attack-1"))
    rig.other.publish(K.belief("attack", 1), belief("attack-1"))
    rig.other.publish(K.belief("attack", 2), belief("attack-2"))
    await rig.brain_heard(1)
    assert rig.brain.messages == [belief("attack-2")]


class Lines(list[str]):
    """Milestone lines, with an event for whoever waits on them."""

    def __init__(self, changed: asyncio.Event) -> None:
        super().__init__()
        self.changed = changed

    def append(self, line: str) -> None:
        super().append(line)
        self.changed.set()

    def starting(self, word: str) -> list[str]:
        return [line for line in self if line.startswith(word + " ")]


async def test_two_cbr_robots_print_the_same_epoch_case_and_coordinator() -> None:
    bus = MemoryBus()
    tap = Tap(bus.transport("tap"))
    lines = Lines(tap.arrived)
    robots = []
    for robot_id in (1, 2):
        spec = RobotSpec(robot_id, "attack", "attacker", match="proc")
        robot = RobotProcess(
            spec, build_brain(spec), bus.transport(spec.name), "i", emit=lines.append
        )
        robot.start()
        robots.append(robot)
    await tap.until(lambda: len(lines.starting("peer")) == 2)
    poses = {"attack-1": 500.0, "attack-2": 400.0}
    for robot in robots:
        robot.answer(percept(0, robot=robot.name, x=poses[robot.name], playing=False))
    await tap.until(lambda: sum(isinstance(m, Belief) for _, m in tap.got) == 2)
    robots[0].answer(percept(1, x=poses["attack-1"]))
    await tap.until(lambda: any(isinstance(m, CaseAssigned) for _, m in tap.got))
    case = next(m for _, m in tap.got if isinstance(m, CaseAssigned))
    expected = f"epoch=(1,attack-1) case={case.case_id} coordinator=attack-1"
    await tap.until(lambda: sum(expected in line for line in lines.starting("state")) == 2)
    assert list(lines) == [
        "peer attack-2 attack-1 joined",
        "state attack-2 INITIAL epoch=(0,-) case=- coordinator=- trial=-1 tick=-1",
        "peer attack-1 attack-2 joined",
        "state attack-1 INITIAL epoch=(0,-) case=- coordinator=- trial=-1 tick=-1",
        f"state attack-1 ADAPT {expected} trial=0 tick=1",
        # attack-2 hears the election and the case before its next percept (tick 0 still).
        "state attack-2 INITIAL epoch=(1,attack-1) case=- coordinator=attack-1 trial=0 tick=0",
        f"state attack-2 ADAPT {expected} trial=0 tick=0",
    ]
    assert len(case.roles) == 2


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        (
            dict(robot_id=0, team="attack", role="attacker"),
            "robot id must be a positive integer, got 0",
        ),
        (
            dict(robot_id=1, team="attack", role="goalie"),
            "a robot of team attack plays attacker, not goalie",
        ),
        (
            dict(robot_id=1, team="defend", role="attacker"),
            "a robot of team defend plays defender or goalie, not attacker",
        ),
    ],
    ids=["id 0", "attack goalie", "defend attacker"],
)
def test_a_spec_that_does_not_fit_together_is_refused(spec: dict[str, Any], message: str) -> None:
    with pytest.raises(RobotProcessError) as raised:
        RobotSpec(**spec)
    assert str(raised.value) == message


# --- a real process on a real router -----------------------------------------------------


def _run(argv: list[str]) -> subprocess.CompletedProcess[str]:
    return subprocess.run(argv, cwd=REPO, capture_output=True, text=True, timeout=30)


def _bad_toml(tmp_path: Path) -> str:
    path = tmp_path / "broken.toml"
    path.write_text("[[case]\n", encoding="utf-8")
    return str(path)


BAD_FLAGS: list[tuple[str, Callable[[Path], list[str]], str]] = [
    (
        "missing team",
        lambda _: ["--id", "1", "--role", "attacker"],
        "python -m agents: the following arguments are required: --team",
    ),
    (
        "id not a number",
        lambda _: ["--id", "one", "--team", "attack", "--role", "attacker"],
        "python -m agents: argument --id: robot id must be a positive integer, got 'one'",
    ),
    (
        "unknown approach",
        lambda _: ["--id", "1", "--team", "attack", "--role", "attacker", "--approach", "magic"],
        "python -m agents: argument --approach: invalid choice: 'magic' (choose from 'cbr', 'reactive')",
    ),
    (
        "goalie in the attack",
        lambda _: ["--id", "2", "--team", "attack", "--role", "goalie"],
        "robot: a robot of team attack plays attacker, not goalie",
    ),
    (
        "bad endpoint",
        lambda _: ["--id", "1", "--team", "defend", "--role", "defender", "--router", "localhost"],
        "robot: endpoint 'localhost' is not <proto>/<host>:<port>",
    ),
    (
        "bad match name",
        lambda _: ["--id", "1", "--team", "defend", "--role", "defender", "--match", "a/b"],
        "robot: match name 'a/b' must not contain '/'",
    ),
    (
        "missing case file",
        lambda tmp: [
            "--id",
            "1",
            "--team",
            "attack",
            "--role",
            "attacker",
            "--cases",
            str(tmp / "none.toml"),
        ],
        "robot: {tmp}/none.toml: cannot read: No such file or directory",
    ),
]


@pytest.mark.parametrize(
    ("flags", "expected"), [case[1:] for case in BAD_FLAGS], ids=[case[0] for case in BAD_FLAGS]
)
def test_bad_flags_are_one_line_and_exit_2(
    tmp_path: Path, flags: Callable[[Path], list[str]], expected: str
) -> None:
    done = _run([PYTHON, "-m", "agents", *flags(tmp_path)])
    assert (done.returncode, done.stdout) == (2, "")
    assert done.stderr == expected.format(tmp=tmp_path) + "\n"


def test_a_broken_case_file_is_one_line_and_exit_2(tmp_path: Path) -> None:
    broken = _bad_toml(tmp_path)
    done = _run(
        [
            PYTHON,
            "-m",
            "launcher",
            "robot",
            "--id",
            "1",
            "--team",
            "attack",
            "--role",
            "attacker",
            "--cases",
            broken,
        ]
    )
    assert (done.returncode, done.stdout) == (2, "")
    assert re.fullmatch(rf"robot: {re.escape(broken)}: .+\n", done.stderr), done.stderr


def test_an_unreachable_router_is_one_line_and_exit_2() -> None:
    endpoint = free_endpoint()
    done = _run(robot_argv(endpoint, "proc", 1, "defend", "defender"))
    assert (done.returncode, done.stdout) == (2, "")
    assert done.stderr.startswith(f"robot: cannot connect to the router at {endpoint}: ")
    assert done.stderr.count("\n") == 1


class LiveTap:
    """The test's own Zenoh session: what it hears goes to a Timeline."""

    def __init__(self, endpoint: str, timeline: Timeline) -> None:
        self.transport = ZenohTransport.open(endpoint)
        self.timeline = timeline

    def alive(self, team: str) -> None:
        self.transport.subscribe_liveliness(
            K.alive_all(team), lambda key, alive: self.timeline.add("alive", (key, alive))
        )

    def close(self) -> None:
        self.transport.close()


async def _wait(timeline: Timeline, condition: Callable[[Any], bool], what: str) -> Any:
    entry = await asyncio.to_thread(timeline.wait, lambda e: condition(e.item), WAIT, what)
    return entry.item


@pytest.mark.integration
async def test_a_keeper_makes_its_belief_once_someone_subscribes_to_it(
    services: Services, router: tuple[Service, str]
) -> None:
    """Nobody hears a keeper's belief but a live view: it is made once one subscribes."""
    _, endpoint = router
    robot = await asyncio.to_thread(
        start_robot, services, endpoint, "proc", 1, "defend", "defender"
    )
    timeline = Timeline()
    tap = LiveTap(endpoint, timeline)
    try:
        tap.transport.subscribe(K.cmd("defend-1"), timeline.tap("cmd"), MotorCommand)
        tap.transport.subscribe(K.belief("defend", 1), timeline.tap("belief"), Belief)
        # The keeper hears of the new subscriber within a tick or so: each tick waits for its
        # command, and a belief follows one of the first.
        for tick in range(1, 51):
            tap.transport.publish(K.percept("defend-1"), percept(tick, robot="defend-1"))
            await _wait(
                timeline,
                lambda m, tick=tick: isinstance(m, MotorCommand) and m.tick == tick,
                f"the command for tick {tick}",
            )
            beliefs = [e.item for e in timeline.entries if e.source == "belief"]
            if beliefs:
                break
        assert beliefs, "no belief in 50 ticks with a subscriber"
        assert beliefs[0].robot == "defend-1" and beliefs[0].tick <= tick
    finally:
        tap.close()
    robot.signal(signal.SIGTERM)
    assert await asyncio.to_thread(robot.wait, WAIT) == 0


@pytest.mark.integration
async def test_garbage_on_every_key_it_reads_does_not_stop_the_robot(
    services: Services, router: tuple[Service, str]
) -> None:
    _, endpoint = router
    robot = await asyncio.to_thread(
        start_robot, services, endpoint, "proc", 1, "attack", "attacker"
    )
    timeline = Timeline()
    timeline.follow(robot)
    tap = LiveTap(endpoint, timeline)
    try:
        tap.alive("attack")
        tap.transport.subscribe(K.cmd("attack-1"), timeline.tap("cmd"), MotorCommand)
        await _wait(timeline, lambda item: _is_token(item, "attack-1", True), "its token")
        tap.transport.declare_liveliness(K.alive("attack", "x", "1"))
        rng = np.random.default_rng(42)
        garbage: list[bytes] = [
            b"",
            b"\xc1",
            rng.bytes(64),
            msgpack.packb([1, 2, 3]),
            msgpack.packb({"v": 99, "type": "percept"}),
            msgpack.packb({"v": 1, "type": "no-such-type"}),
            codec.encode(SimStatus("sim", 0.0, 0, 0, True, "lockstep")),
        ]
        wrong: dict[str, list[Message]] = {
            K.percept("attack-1"): [
                percept(1, robot="attack-2"),
                percept(1, x=math.inf),
                belief("attack-2"),
            ],
            K.coord("attack"): [_elect("intruder"), belief("attack-2")],
            K.belief("attack", 2): [belief("attack-3"), _elect("attack-2")],
            K.belief("attack", 1): [belief("attack-1")],
            K.referee_control: [percept(1)],
        }
        for _ in range(2):
            for key, messages in wrong.items():
                for payload in garbage:
                    tap.transport.publish_raw(key, payload)
                for message in messages:
                    tap.transport.publish(key, message)
        # Each key's good message comes after its garbage (one publisher, one key, in order).
        tap.transport.publish(K.referee_control, TrialControl("referee", 0.0, "reset", 3))
        tap.transport.publish(K.coord("attack"), _elect("attack-2", epoch=9))
        tap.transport.publish(K.percept("attack-1"), percept(7))
        command = await _wait(timeline, lambda m: isinstance(m, MotorCommand), "command")
        assert (command.sender, command.tick) == ("attack-1", 7)
        await _wait(timeline, lambda line: line == "control attack-1 reset trial=3", "control line")
        assert robot.process.poll() is None
    finally:
        tap.close()
    robot.signal(signal.SIGTERM)
    assert await asyncio.to_thread(robot.wait, WAIT) == 0
    stderr = robot.stderr()
    assert "Traceback" not in stderr
    dropped = [line for line in stderr.splitlines() if "dropped a message" in line]
    assert len(dropped) == len(set(dropped)), "a kind of drop was logged twice"
    kinds = {re.sub(r"\): .*", ")", line.split("dropped a message on ", 1)[1]) for line in dropped}
    assert {
        f"{K.percept('attack-1')} (bad_percept)",
        f"{K.percept('attack-1')} (unexpected_type)",
        f"{K.percept('attack-1')} (not_msgpack)",
        f"{K.coord('attack')} (not_msgpack)",
        f"{K.coord('attack')} (bad_sender)",
        f"{K.coord('attack')} (unexpected_type)",
        f"{K.belief('attack', 2)} (bad_belief)",
        f"{K.referee_control} (unexpected_type)",
        f"{K.alive('attack', 'x', '1')} (bad_liveliness)",
    } <= kinds


def _is_token(item: object, robot: str, alive: bool) -> bool:
    return isinstance(item, tuple) and K.parse_alive(item[0]).robot == robot and item[1] == alive


@pytest.mark.integration
@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
async def test_a_signal_stops_the_robot_with_status_0_and_withdraws_its_token(
    services: Services, router: tuple[Service, str], signum: int
) -> None:
    _, endpoint = router
    timeline = Timeline()
    tap = LiveTap(endpoint, timeline)
    try:
        tap.alive("defend")
        robot = await asyncio.to_thread(
            start_robot, services, endpoint, "proc", 2, "defend", "goalie"
        )
        key, _ = await _wait(timeline, lambda item: _is_token(item, "defend-2", True), "token")
        assert re.fullmatch(rf"[0-9a-f]{{16}}-{robot.pid}", K.parse_alive(key).incarnation)
        robot.signal(signum)
        assert await asyncio.to_thread(robot.wait, WAIT) == 0
        gone = await _wait(timeline, lambda item: _is_token(item, "defend-2", False), "token gone")
        assert gone == (key, False)
    finally:
        tap.close()
    await asyncio.to_thread(robot.wait_for, r"^robot defend-2 stopping$", WAIT)
    assert robot.lines == [
        f"robot defend-2 ready (goalie) on {endpoint}",
        "robot defend-2 stopping",
    ]
    assert robot.stderr() == ""


@pytest.mark.integration
async def test_with_timeline_the_robot_prints_its_entries_as_timeline_lines(
    services: Services, router: tuple[Service, str]
) -> None:
    _, endpoint = router
    robot = await asyncio.to_thread(
        start_robot,
        services,
        endpoint,
        "proc",
        1,
        "attack",
        "attacker",
        extra=("--timeline", "--incarnation", "00000000000000aa-7"),
    )
    tap = ZenohTransport.open(endpoint)
    try:
        tap.publish(K.percept("attack-1"), percept(4, trial=2, playing=False))
        found = await asyncio.to_thread(robot.wait_for, r"^timeline .*", WAIT)
    finally:
        tap.close()
    entry = parse_line(found.group(0))
    assert entry is not None and entry.wall is not None
    assert (entry.kind, entry.process, entry.incarnation) == (
        "state",
        "attack-1",
        "00000000000000aa-7",
    )
    assert (entry.time, entry.tick, entry.trial) == (0.4, 4, 2)
    assert entry.data == {
        "state": "INITIAL",
        "epoch": [0, ""],
        "case": None,
        "coordinator": None,
        "role": None,
        "target": None,
        "timeout": None,
    }
    robot.signal(signal.SIGTERM)
    assert await asyncio.to_thread(robot.wait, WAIT) == 0
