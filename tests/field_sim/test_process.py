"""The simulator process: over the in-memory bus, then as a real process over Zenoh."""

from __future__ import annotations

import asyncio
import dataclasses
import math
import re
import signal
import subprocess
import time
from collections.abc import AsyncIterator, Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest

from bus.keys import MatchKeys
from bus.memory import MemoryBus, MemoryTransport
from bus.messages import (
    MotorCommand,
    Percept,
    ScenarioSpec,
    SimEvent,
    SimStatus,
    TrialControl,
    WorldFrame,
)
from bus.timeline import ListTimeline, TimelineEntry, parse_line
from bus.zenoh_transport import ZenohTransport
from field_sim.process import SimSettings, SimulatorProcess
from field_sim.scenarios import load_scenario
from field_sim.world import FieldSimulator
from tests.support.processes import PYTHON, REPO, ServiceError, Services, free_endpoint

K = MatchKeys("t")
SCENARIO = load_scenario("1")
WAIT = 10.0


def walk(robot: str, tick: int, vx: float = 200.0) -> MotorCommand:
    return MotorCommand(sender=robot, time=tick * 0.1, tick=tick, action="walk", vx=vx)


class Watch:
    """What a bystander on the bus sees: statuses, events and percepts, in order."""

    def __init__(self, transport: MemoryTransport | ZenohTransport) -> None:
        self.statuses: asyncio.Queue[SimStatus] = asyncio.Queue()
        self.events: asyncio.Queue[SimEvent] = asyncio.Queue()
        self.percepts: list[Percept] = []
        transport.subscribe(K.sim_status, lambda k, m: self.statuses.put_nowait(m), SimStatus)
        transport.subscribe(K.sim_event, lambda k, m: self.events.put_nowait(m), SimEvent)
        transport.subscribe(K.percept_all, lambda k, m: self.percepts.append(m), Percept)

    async def status(self, until: Callable[[SimStatus], bool] = lambda s: True) -> SimStatus:
        while True:
            status = await asyncio.wait_for(self.statuses.get(), WAIT)
            if until(status):
                return status

    async def event(self, kind: str) -> SimEvent:
        while True:
            event = await asyncio.wait_for(self.events.get(), WAIT)
            if event.kind == kind:
                return event


@dataclass
class Robot:
    """An in-memory robot answering each percept (or not, when `answering` is False)."""

    transport: MemoryTransport
    name: str
    answering: bool = True
    vx: float = 200.0
    ticks: list[int] = field(default_factory=list)

    def on_percept(self, key: str, percept: Percept) -> None:
        self.ticks.append(percept.tick)
        if self.answering:
            self.transport.publish(K.cmd(self.name), walk(self.name, percept.tick, self.vx))

    def join(self) -> None:
        self.transport.subscribe(K.percept(self.name), self.on_percept, Percept)
        team, robot_id = self.name.rsplit("-", 1)
        self.transport.declare_liveliness(K.alive(team, robot_id, "1"))


@dataclass
class Rig:
    bus: MemoryBus
    process: SimulatorProcess
    watch: Watch
    referee: MemoryTransport
    timeline: ListTimeline

    def robot(self, name: str, *, answering: bool = True) -> Robot:
        robot = Robot(self.bus.transport(name), name, answering)
        robot.join()
        return robot

    def control(self, command: str, trial: int = 0, **fields: Any) -> None:
        message = TrialControl("referee", 0.0, command, trial, **fields)  # type: ignore[arg-type]
        self.referee.publish(K.referee_control, message)


def rig_fixture(**settings: Any) -> Callable[[], AsyncIterator[Rig]]:
    async def make() -> AsyncIterator[Rig]:
        bus = MemoryBus()
        timeline = ListTimeline()
        process = SimulatorProcess(
            bus.transport("sim"), K, FieldSimulator(), SimSettings(**settings), timeline=timeline
        )
        watch = Watch(bus.transport("watch"))
        rig = Rig(bus, process, watch, bus.transport("referee"), timeline)
        stop = asyncio.Event()
        task = asyncio.ensure_future(process.run(stop))
        try:
            yield rig
        finally:
            stop.set()
            await asyncio.wait_for(task, WAIT)

    return make


lockstep = pytest.fixture(rig_fixture(autostart=SCENARIO, step_timeout=5.0))
lockstep_quick = pytest.fixture(rig_fixture(autostart=SCENARIO, step_timeout=0.01))
lockstep_alone = pytest.fixture(rig_fixture(autostart=SCENARIO, step_timeout=5.0, period=0.01))
realtime = pytest.fixture(rig_fixture(autostart=SCENARIO, clock="realtime", period=0.01))
refereed = pytest.fixture(rig_fixture(step_timeout=5.0, period=0.01))


async def test_lockstep_steps_once_each_present_robot_answered(lockstep: Rig) -> None:
    robot = lockstep.robot("attack-1")
    joined = await lockstep.watch.status(lambda s: s.robots == ("attack-1",))
    last = await lockstep.watch.status(lambda s: s.tick == joined.tick + 30)
    assert last.missed == () and last.playing and last.clock == "lockstep"
    # One percept per tick, none skipped: the sim waited for every answer.
    answered = [tick for tick in robot.ticks if tick >= joined.tick][:30]
    assert answered == list(range(joined.tick, joined.tick + 30))


async def test_the_commands_drive_the_world(lockstep: Rig) -> None:
    lockstep.robot("attack-1")
    await lockstep.watch.status(lambda s: s.robots == ("attack-1",))
    start = [p for p in lockstep.watch.percepts if p.robot == "attack-1"][-1]
    await lockstep.watch.status(lambda s: s.tick >= start.tick + 20)
    now = [p for p in lockstep.watch.percepts if p.robot == "attack-1"][-1]
    # Walking forward (+x) at 200 mm/s for 2 simulated seconds, less the start-up lag.
    assert now.pose[0] - start.pose[0] == pytest.approx(400.0, abs=40.0)
    assert now.time - start.time == pytest.approx((now.tick - start.tick) * 0.1)


async def test_a_silent_robot_is_reported_missing_and_does_not_stall(lockstep_quick: Rig) -> None:
    lockstep_quick.robot("attack-2", answering=False)
    joined = await lockstep_quick.watch.status(lambda s: s.robots == ("attack-2",))
    after = await lockstep_quick.watch.status(lambda s: s.tick == joined.tick + 3)
    assert after.missed == ("attack-2",)


async def test_a_robot_that_leaves_is_not_waited_for(lockstep: Rig) -> None:
    silent = lockstep.robot("defend-1", answering=False)
    joined = await lockstep.watch.status(lambda s: s.robots == ("defend-1",))
    # The step timeout is 5 s and the test's bound 10 s: it steps because the robot left.
    silent.transport.close()
    after = await lockstep.watch.status(lambda s: s.tick == joined.tick + 1)
    assert after.robots == ()
    assert after.missed == ()


async def test_lockstep_with_nobody_present_follows_the_wall_clock(lockstep_alone: Rig) -> None:
    first = await lockstep_alone.watch.status()
    later = await lockstep_alone.watch.status(lambda s: s.tick == first.tick + 5)
    assert (later.clock, later.playing, later.robots, later.missed) == ("lockstep", True, (), ())


async def test_realtime_applies_the_newest_command(realtime: Rig) -> None:
    robot = realtime.robot("attack-1")
    robot.vx = 300.0
    first = await realtime.watch.status(lambda s: s.tick > 2)
    await realtime.watch.status(lambda s: s.tick >= first.tick + 10)
    poses = [p.pose[0] for p in realtime.watch.percepts if p.robot == "attack-1"]
    assert poses[-1] > poses[0] + 100.0


def sim_entry(kind: str, at: SimEvent, data: dict[str, Any]) -> TimelineEntry:
    """A simulator entry of trial 4 at the time and tick of the event `at`."""
    return TimelineEntry(kind, "sim", time=at.time, tick=at.tick, trial=4, data=data)  # type: ignore[arg-type]


async def test_reset_start_stop_from_the_referee(refereed: Rig) -> None:
    idle = await refereed.watch.status()
    assert (idle.playing, idle.tick, idle.trial) == (False, 0, 0)
    refereed.control("reset", 4, seed=7, scenario=SCENARIO, number=3)
    reset = await refereed.watch.event("reset")
    assert (reset.trial, reset.tick, reset.detail) == (4, 0, "scenario 1")
    paused = await refereed.watch.status(lambda s: s.trial == 4)
    assert not paused.playing
    await refereed.watch.status(lambda s: s.trial == 4)
    assert refereed.watch.percepts and not refereed.watch.percepts[-1].playing
    refereed.control("start", 4, number=3)
    start = await refereed.watch.event("start")
    assert (start.trial, start.tick) == (4, 0)
    playing = await refereed.watch.status(lambda s: s.playing and s.tick >= 3)
    assert refereed.watch.percepts[-1].playing
    refereed.control("stop", 4, number=3)
    stop = await refereed.watch.event("stop")
    assert stop.trial == 4 and stop.tick >= playing.tick
    stopped = await refereed.watch.status(lambda s: not s.playing)
    assert (await refereed.watch.status()).tick == stopped.tick
    # Each control obeyed, then the event it caused; nobody on the field touched the ball.
    assert refereed.timeline.entries == [
        sim_entry("control", reset, {"command": "reset", "number": 3}),
        sim_entry("sim_event", reset, {"kind": "reset", "robot": None}),
        sim_entry("control", start, {"command": "start", "number": 3}),
        sim_entry("sim_event", start, {"kind": "start", "robot": None}),
        sim_entry("control", stop, {"command": "stop", "number": 3}),
        sim_entry("sim_event", stop, {"kind": "stop", "robot": None}),
    ]


async def test_the_events_of_play_are_in_the_timeline_touches_too(lockstep: Rig) -> None:
    # Scenario 1: attack-1 walks straight into the ball 350 mm ahead of it.
    lockstep.robot("attack-1")
    touch = await lockstep.watch.event("touch")
    entries = [(e.kind, e.process, e.trial, e.tick, e.data) for e in lockstep.timeline.entries]
    # Autostart is no control: only the events it caused.
    assert entries == [
        ("sim_event", "sim", 0, 0, {"kind": "reset", "robot": None}),
        ("sim_event", "sim", 0, 0, {"kind": "start", "robot": None}),
        ("sim_event", "sim", 0, touch.tick, {"kind": "touch", "robot": "attack-1"}),
    ]


async def test_a_reset_rebuilds_the_same_world(refereed: Rig) -> None:
    snapshots = []
    for trial in (1, 2):
        refereed.control("reset", trial, seed=3, scenario=SCENARIO)
        await refereed.watch.event("reset")
        snapshots.append(refereed.process.core.snapshot())
    assert snapshots[0] == dataclasses.replace(snapshots[1], trial=1)


@pytest.mark.parametrize(
    ("control", "reason"),
    [
        (("start", 9), "bad_control"),
        (("stop", 9), "bad_control"),
        (("reset", 1), "bad_control"),
    ],
    ids=["start-unknown-trial", "stop-unknown-trial", "reset-without-scenario"],
)
async def test_controls_that_make_no_sense_are_counted(
    refereed: Rig, control: tuple[str, int], reason: str
) -> None:
    refereed.control(*control)
    await refereed.watch.status()
    await refereed.watch.status()
    assert dict(refereed.process.rejected) == {reason: 1}
    assert not refereed.process.playing
    assert refereed.timeline.entries == []  # not obeyed: only counted


async def test_a_reset_to_an_impossible_scenario_is_refused(refereed: Rig) -> None:
    off_the_carpet = ScenarioSpec("far", (90_000.0, 0.0), ())
    refereed.control("reset", 1, scenario=off_the_carpet)
    await refereed.watch.status()
    await refereed.watch.status()
    assert refereed.process.rejected["bad_control"] == 1
    assert refereed.timeline.entries == []


@pytest.mark.parametrize(
    ("robot", "command", "reason"),
    [
        ("attack-9", walk("attack-9", 0), "unknown_robot"),
        ("attack-1", MotorCommand("attack-1", 0.0, 0, "kick", kick="banana"), "bad_command"),
        ("attack-1", MotorCommand("attack-1", 0.0, 0, "walk", vx=math.inf), "bad_command"),
        ("attack-1", walk("attack-1", 10_000), "stale_command"),
    ],
    ids=["unknown-robot", "unknown-kick", "infinite-speed", "future-tick"],
)
async def test_commands_the_world_cannot_run_are_dropped(
    lockstep: Rig, robot: str, command: MotorCommand, reason: str
) -> None:
    lockstep.referee.publish(K.cmd(robot), command)
    await lockstep.watch.status()
    await lockstep.watch.status()
    assert dict(lockstep.process.rejected) == {reason: 1}


async def test_a_command_signed_by_another_robot_is_dropped(lockstep: Rig) -> None:
    # The router lets each robot put only its own command; the simulator checks it again.
    lockstep.referee.publish(K.cmd("attack-1"), walk("defend-1", 0))
    await lockstep.watch.status()
    await lockstep.watch.status()
    assert dict(lockstep.process.rejected) == {"wrong_sender": 1}


async def test_controls_only_from_the_referee_and_never_for_an_older_trial(
    refereed: Rig,
) -> None:
    forged = TrialControl("defend-1", 0.0, "reset", 4, scenario=SCENARIO)
    refereed.referee.publish(K.referee_control, forged)
    refereed.control("reset", 2, scenario=SCENARIO)
    await refereed.watch.status()
    refereed.control("reset", 1, scenario=SCENARIO)
    await refereed.watch.status()
    await refereed.watch.status()
    assert dict(refereed.process.rejected) == {"wrong_sender": 1, "stale_control": 1}
    assert refereed.process.core.trial == 2


async def test_a_reset_sent_again_is_confirmed_but_never_rebuilds_a_started_world(
    refereed: Rig,
) -> None:
    """The referee resends a reset whose event it missed, and a bus may double one: before
    the start the simulator confirms it again; after, a rebuilt world would replay the
    trial from its first tick, so it is refused and the world plays on."""
    refereed.control("reset", 2, scenario=SCENARIO, seed=5)
    await refereed.watch.event("reset")
    refereed.control("reset", 2, scenario=SCENARIO, seed=5)
    again = await refereed.watch.event("reset")
    assert (again.trial, again.tick, dict(refereed.process.rejected)) == (2, 0, {})
    refereed.control("start", 2)
    await refereed.watch.status(lambda s: s.playing and s.tick >= 3)
    refereed.control("reset", 2, scenario=SCENARIO, seed=5)
    later = await refereed.watch.status(lambda s: s.tick >= 6)
    assert (later.trial, later.playing) == (2, True)
    assert dict(refereed.process.rejected) == {"stale_control": 1}


def test_the_step_timeout_must_be_positive() -> None:
    with pytest.raises(ValueError) as raised:
        SimSettings(step_timeout=0.0)
    assert str(raised.value) == "step_timeout must be positive, got 0.0"


# --- the real process ------------------------------------------------------------------


def sim_argv(endpoint: str, *args: str) -> list[str]:
    return [PYTHON, "-m", "launcher", "sim", "--router", endpoint, "--match", "t", *args]


def robot_argv(endpoint: str, robot: str) -> list[str]:
    script = str(REPO / "tests" / "support" / "scripted_robot.py")
    return [PYTHON, script, "--router", endpoint, "--match", "t", "--robot", robot]


@pytest.mark.integration
async def test_lockstep_over_zenoh_with_a_robot_that_gets_killed(services: Services) -> None:
    router, endpoint = services.router()
    watcher = ZenohTransport.open(endpoint)
    try:
        watch = Watch(watcher)
        sim = services.start(
            "sim", sim_argv(endpoint, "--scenario", "1", "--seed", "5", "--step-timeout", "5")
        )
        sim.wait_for("^sim ready: match t, clock lockstep, router ")
        robot = services.start("robot", robot_argv(endpoint, "attack-1"))
        robot.wait_for("^robot attack-1 ready$")
        joined = await watch.status(lambda s: s.robots == ("attack-1",))
        window = [await watch.status() for _ in range(50)]
        assert [s.tick for s in window] == list(range(joined.tick + 1, joined.tick + 51))
        assert all(s.robots == ("attack-1",) and s.missed == () for s in window)
        # Its commands (150 mm/s forward, turning at 0.3 rad/s) drove it along an arc.
        mine = {p.tick: p for p in watch.percepts if p.robot == "attack-1"}
        start, end = mine[joined.tick + 1], mine[joined.tick + 50]
        seconds = end.time - start.time
        assert seconds == pytest.approx(4.9)
        chord = math.dist(start.pose[:2], end.pose[:2])
        assert chord == pytest.approx(2 * 150.0 / 0.3 * math.sin(0.3 * seconds / 2), abs=10.0)
        assert {p.robot for p in watch.percepts} == set(SCENARIO_ROBOTS)
        robot.kill()
        gone = await watch.status(lambda s: s.robots == ())
        after = await watch.status(lambda s: s.tick >= gone.tick + 5)
        assert after.playing and after.robots == ()
    finally:
        watcher.close()
    sim.signal(signal.SIGTERM)
    assert sim.wait() == 0
    assert "Traceback" not in sim.stderr()
    # Without --timeline, no timeline line in all it printed.
    with pytest.raises(ServiceError, match="exited before printing a line matching"):
        sim.wait_for("^timeline ")
    router.stop()


SCENARIO_ROBOTS = ("attack-1", "attack-2", "defend-1", "defend-2")


@pytest.mark.integration
async def test_the_referee_drives_the_real_process(services: Services) -> None:
    _, endpoint = services.router()
    watcher = ZenohTransport.open(endpoint)
    try:
        watch = Watch(watcher)
        before = time.time()
        sim = services.start("sim", sim_argv(endpoint, "--clock", "realtime", "--timeline"))
        sim.wait_for("^sim ready: match t, clock realtime")
        await watch.status()
        control = TrialControl("referee", 0.0, "reset", 2, seed=1, scenario=SCENARIO)
        watcher.publish(K.referee_control, control)
        assert (await watch.event("reset")).trial == 2
        watcher.publish(K.referee_control, TrialControl("referee", 0.0, "start", 2))
        assert (await watch.event("start")).trial == 2
        moving = await watch.status(lambda s: s.playing and s.tick >= 2)
        assert moving.clock == "realtime"
        watcher.publish_raw(K.referee_control, b"garbage")
        # Same session, same key: the sim handles the stop after the garbage.
        watcher.publish(K.referee_control, TrialControl("referee", 0.0, "stop", 2))
        assert (await watch.event("stop")).trial == 2
    finally:
        watcher.close()
    sim.wait_for('^timeline .*"data":{"kind":"stop"')
    sim.signal(signal.SIGINT)
    assert sim.wait() == 0
    # Its timeline lines, stamped with the wall clock, among its other lines.
    told = [parse_line(line) for line in sim.lines]
    story = [(e.kind, e.trial, *e.data.values()) for e in told if e is not None]
    assert story == [
        ("control", 2, "reset", -1),
        ("sim_event", 2, "reset", None),
        ("control", 2, "start", -1),
        ("sim_event", 2, "start", None),
        ("control", 2, "stop", -1),
        ("sim_event", 2, "stop", None),
    ]
    walls = [e.wall for e in told if e is not None and e.wall is not None]
    assert len(walls) == len(story)
    assert before <= walls[0] and walls == sorted(walls) and walls[-1] <= time.time()
    assert sim.lines[0].startswith("sim ready: ")
    assert sim.stderr() == (
        "sim: bus: dropped a message on cbrsoccer/t/referee/control (not_msgpack): "
        "not msgpack: extra bytes after the message\n"
    )


def run_sim(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [PYTHON, "-m", "launcher", "sim", *args],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=60,
    )


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--scenario", "/nonexistent.toml"],
         "sim: /nonexistent.toml: no such scenario file (the packaged scenarios are 1, 2, 3 and 4)"),
        (["--match", "a/b"], "sim: match name 'a/b' must not contain '/'"),
        (["--router", "localhost"], "sim: endpoint 'localhost' is not <proto>/<host>:<port>"),
        (["--clock", "fast"],
         "cbrsoccer sim: argument --clock: invalid choice: 'fast' (choose from 'lockstep', 'realtime')"),
        (["--step-timeout", "0"],
         "cbrsoccer sim: argument --step-timeout: expected a positive number of seconds, got '0'"),
        (["--step-timeout", "soon"],
         "cbrsoccer sim: argument --step-timeout: expected a positive number of seconds, got 'soon'"),
        (["--seed", "-1"], "cbrsoccer sim: argument --seed: expected a whole number from 0 to 2^63-1, got '-1'"),
    ],
    ids=["missing-scenario", "bad-match", "bad-endpoint", "bad-clock", "zero-timeout",
         "word-timeout", "negative-seed"],
)  # fmt: skip
def test_bad_input_is_one_line_and_status_2(args: list[str], message: str) -> None:
    result = run_sim(*args)
    assert (result.returncode, result.stdout, result.stderr) == (2, "", message + "\n")


def test_a_bad_scenario_file_names_the_file(tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "x"\n[ball]\nx = "far"\ny = 0.0\n')
    result = run_sim("--scenario", str(bad))
    assert result.returncode == 2
    assert result.stderr.startswith(f"sim: {bad}: ")
    assert result.stderr.count("\n") == 1


@pytest.mark.integration
def test_an_unreachable_router_is_one_line_and_status_2() -> None:
    # Status 2 as for a robot and the referee: a dependency that cannot be reached.
    endpoint = free_endpoint()
    result = run_sim("--router", endpoint, "--connect-timeout", "0.2")
    assert result.returncode == 2
    assert result.stderr.startswith(f"sim: cannot connect to the router at {endpoint}: ")
    assert result.stderr.count("\n") == 1


@pytest.mark.integration
def test_a_simulator_playing_a_scenario_alone_prints_its_events(services: Services) -> None:
    _, endpoint = services.router()
    script = str(REPO / "tests" / "support" / "scripted_robot.py")
    robot = services.start(
        "attack-1", [PYTHON, script, "--router", endpoint, "--match", "ev", "--robot", "attack-1"]
    )
    robot.wait_for(r"^robot attack-1 ready$")
    argv = [PYTHON, "-m", "field_sim", "--router", endpoint, "--match", "ev", "--scenario", "3"]
    sim = services.start("sim", argv)
    assert sim.wait_for(r"^event \w+").group(0) == "event reset"
    assert sim.lines[0] == "event reset trial=0 tick=0 time=0.0"
    assert sim.wait_for(r"^event start ").string == "event start trial=0 tick=0 time=0.0"
    # The scripted robot walks forward into the ball in front of it: a touch, by it.
    touch = sim.wait_for(r"^event touch ", timeout=30.0).string
    assert re.fullmatch(r"event touch attack-1 trial=0 tick=\d+ time=\d+\.\d", touch)


async def test_no_frame_is_made_while_nobody_subscribes_to_the_trace() -> None:
    # `heard` is the transport's answer (ZenohTransport.subscribed): with no referee's trace
    # and no live view, the frame Zenoh would not send is not made; once one listens, it is.
    bus = MemoryBus()
    listening = {K.sim_trace: False}
    process = SimulatorProcess(
        bus.transport("sim"),
        K,
        FieldSimulator(),
        SimSettings(autostart=SCENARIO, step_timeout=5.0, period=0.01),
        heard=lambda key: listening.get(key, True),
    )
    watch = Watch(bus.transport("watch"))
    frames: list[WorldFrame] = []
    bus.transport("trace").subscribe(K.sim_trace, lambda _k, m: frames.append(m), WorldFrame)
    stop = asyncio.Event()
    task = asyncio.ensure_future(process.run(stop))
    try:
        first = await watch.status(lambda s: s.playing)
        await watch.status(lambda s: s.tick >= first.tick + 3)
        assert frames == []
        assert process.transport.stats.published[K.percept("attack-1")] > 0
        listening[K.sim_trace] = True
        # From the next view on, one frame a tick.
        await watch.status(lambda s: len(frames) >= 3)
        ticks = [frame.tick for frame in frames]
        assert ticks == list(range(ticks[0], ticks[0] + len(ticks)))
        assert ticks[0] > first.tick + 3
    finally:
        stop.set()
        await asyncio.wait_for(task, WAIT)
