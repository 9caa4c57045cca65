"""The referee process: one trial's watch (sans-I/O), the process over the in-memory bus with
the real simulator process, then the `referee` command as a real process over Zenoh."""

from __future__ import annotations

import asyncio
import signal
import sqlite3
import subprocess
from collections.abc import AsyncIterator, Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest

from bus.keys import MatchKeys
from bus.memory import MemoryBus, MemoryTransport
from bus.messages import (
    Abort,
    BallPercept,
    Belief,
    CaseAssigned,
    Message,
    MotorCommand,
    Percept,
    RoleAssignment,
    SimEvent,
    SimStatus,
    TrialControl,
    TrialRecorded,
)
from bus.timeline import ListTimeline, TimelineEntry, parse_line
from field_sim.process import SimSettings, SimulatorProcess
from field_sim.scenarios import LINEUP, load_scenario
from field_sim.world import FieldSimulator
from launcher.cli import main as cbrsoccer
from referee.process import Attendance, MatchFailure, RefereeProcess, RefereeSettings
from referee.records import TrialRecord
from referee.seeds import trial_seed
from referee.store import Store
from referee.trace import decode
from referee.trial_watch import RESEND_AFTER, STOP_TRIES, TrialPlan, TrialWatch
from tests.support.processes import PYTHON, REPO, Service, Services

K = MatchKeys("t")
SCENARIO = load_scenario("3")
PLAN = TrialPlan("3", SCENARIO, "cbr", number=2, seed=99, wire=7)
ROBOTS = ("attack-1", "attack-2", "defend-1", "defend-2")
WAIT = 20.0


def event(kind: str, time: float = 0.0, trial: int = 7, **fields: Any) -> SimEvent:
    tick = round(time * 10)
    return SimEvent("field_sim", time, tick, trial, kind, **fields)  # type: ignore[arg-type]


def status(time: float, playing: bool, trial: int = 7) -> SimStatus:
    return SimStatus("field_sim", time, round(time * 10), trial, playing, "lockstep", ROBOTS)


def belief(robot: str, trial: int = 7, backups: int = 0) -> Belief:
    ball = BallPercept(1000.0, 0.0, 0.0, 0.0, True)
    pose = (0.0, 0.0, 0.0)
    return Belief(
        robot, 1.0, 10, trial, robot, pose, ball, False, "INITIAL", 1, robot, backups=backups
    )


def case(sender: str, roles: int, case_id: str = "shot", epoch: int = 1) -> CaseAssigned:
    assignments = tuple(RoleAssignment(f"attack-{i + 1}", i, 0.0, 0.0) for i in range(roles))
    return CaseAssigned(sender, 1.0, epoch, "attack-1", case_id, (1000.0, 0.0), assignments)


def playing_watch(**settings: Any) -> TrialWatch:
    watch = TrialWatch(PLAN, **settings)
    watch.begin(0.0)
    watch.on_event(event("reset"), 0.1)
    watch.on_event(event("start"), 0.2)
    return watch


# --- one trial ---------------------------------------------------------------------------


def test_a_trial_is_reset_started_judged_stopped_and_recorded() -> None:
    watch = TrialWatch(PLAN)
    reset = TrialControl(
        "referee", 0.0, "reset", 7, seed=99, scenario=SCENARIO, approach="cbr", number=2
    )
    start = TrialControl("referee", 0.0, "start", 7, approach="cbr", number=2)
    stop = TrialControl("referee", 0.0, "stop", 7, approach="cbr", number=2)
    assert watch.begin(0.0) == [reset]
    assert (watch.on_event(event("reset"), 0.1), watch.phase) == ([start], "starting")
    assert (watch.on_event(event("start"), 0.25), watch.phase) == ([], "playing")
    assert watch.on_status(status(0.1, True), 0.3) == []
    assert watch.on_event(event("touch", 1.5, robot="defend-1"), 0.4) == []
    assert watch.on_event(event("goal", 8.0, goal="cyan"), 1.25) == [stop]
    assert watch.on_event(event("out", 8.1, goal="cyan"), 1.3) == []
    assert watch.record() == TrialRecord(
        scenario="3",
        approach="cbr",
        number=2,
        seed=99,
        outcome="goal",
        duration=8.0,
        defender_possession=1,
        backups={},
        single_cases=0,
        multiple_cases=0,
        aborts=0,
        detail={
            "cases": [],
            "possession": {"window": 1, "turnover": 1},
            "wire_trial": 7,
            "clock": "lockstep",
            "wall_seconds": 1.0,
        },
    )


@pytest.mark.parametrize(
    ("feed", "phase"),
    [
        (lambda w: w.on_event(event("reset", trial=6), 0.1), "resetting"),
        (lambda w: w.on_status(status(0.0, False, trial=6), 0.1), "resetting"),
        (lambda w: w.on_event(event("goal", 3.0, trial=6, goal="cyan"), 0.1), "resetting"),
    ],
    ids=["reset-event", "status", "goal"],
)
def test_what_belongs_to_another_trial_is_ignored(
    feed: Callable[[TrialWatch], list[TrialControl]], phase: str
) -> None:
    watch = TrialWatch(PLAN)
    watch.begin(0.0)
    assert feed(watch) == []
    assert (watch.phase, watch.outcome) == (phase, None)


def test_a_status_of_the_trial_confirms_a_reset_whose_event_was_lost() -> None:
    watch = TrialWatch(PLAN)
    watch.begin(0.0)
    assert [c.command for c in watch.on_status(status(0.0, False), 0.1)] == ["start"]
    # The start event lost too: a playing status of the trial says it started.
    assert watch.on_status(status(0.0, True), 0.2) == []
    assert watch.phase == "playing"


def test_a_second_reset_event_is_the_answer_to_a_reset_sent_twice() -> None:
    watch = TrialWatch(PLAN)
    watch.begin(0.0)
    watch.on_event(event("reset"), 0.1)
    assert watch.on_event(event("reset"), 0.2) == []
    assert watch.phase == "starting"


def _playing(watch: TrialWatch) -> None:
    watch.begin(0.0)
    watch.on_event(event("reset"), 0.1)
    watch.on_event(event("start"), 0.2)
    watch.on_status(status(2.0, True), 0.3)
    assert watch.phase == "playing"


@pytest.mark.parametrize(
    ("paused_at", "restarted"),
    [(0.0, True), (2.0, False)],
    ids=["world-rebuilt", "world-stopped"],
)
def test_a_world_that_stands_still_while_the_trial_plays_is_started_again(
    paused_at: float, restarted: bool
) -> None:
    """Paused at its first tick, the world was rebuilt: the trial starts over from scratch.
    Paused later, it was stopped: it is started again where it stands."""
    watch = TrialWatch(PLAN)
    _playing(watch)
    watch.on_event(event("touch", 1.5, robot="defend-1"), 0.35)
    judge = watch.judge
    # One late status may say so before the truth: the contradiction must last.
    assert watch.on_status(status(paused_at, False), 1.0) == []
    assert watch.on_status(status(paused_at, False), 1.0 + RESEND_AFTER / 2) == []
    (start,) = watch.on_status(status(paused_at, False), 1.0 + RESEND_AFTER)
    assert (start.command, start.trial, watch.phase, watch.repairs) == ("start", 7, "starting", 1)
    assert (watch.judge is not judge) == restarted
    watch.on_status(status(paused_at + 0.1, True), 2.5)
    assert (watch.phase, watch.next_due()) == ("playing", None)


def test_a_late_paused_status_between_playing_ones_repairs_nothing() -> None:
    watch = TrialWatch(PLAN)
    _playing(watch)
    for at in range(30):
        playing = at % 2 == 1
        assert watch.on_status(status(2.0 + at / 10, playing), 0.4 + at / 10) == []
    assert (watch.phase, watch.repairs) == ("playing", 0)


@pytest.mark.parametrize(
    ("command", "prepare"),
    [
        ("reset", lambda w: None),
        ("start", lambda w: w.on_event(event("reset"), 0.0)),
    ],
    ids=["reset", "start"],
)
def test_an_unconfirmed_control_is_sent_again_every_second(
    command: str, prepare: Callable[[TrialWatch], object]
) -> None:
    watch = TrialWatch(PLAN)
    watch.begin(0.0)
    prepare(watch)
    assert watch.due(RESEND_AFTER - 0.01) == []
    assert [c.command for c in watch.due(RESEND_AFTER)] == [command]
    assert watch.due(RESEND_AFTER + 0.5) == []
    assert [c.command for c in watch.due(2 * RESEND_AFTER)] == [command]
    assert watch.next_due() == 3 * RESEND_AFTER


def test_the_stop_is_sent_until_confirmed_then_nothing_is_due() -> None:
    watch = playing_watch()
    watch.on_event(event("out", 4.0, goal="yellow"), 10.0)
    assert [c.command for c in watch.due(10.0 + RESEND_AFTER)] == ["stop"]
    assert watch.on_status(status(4.0, False), 11.1) == []
    assert (watch.stopped, watch.next_due(), watch.due(20.0)) == (True, None, [])


def test_an_unconfirmed_stop_is_given_up_after_a_few_tries() -> None:
    watch = playing_watch()
    watch.on_event(event("out", 4.0, goal="yellow"), 0.0)
    sent = [watch.due(t * RESEND_AFTER) for t in range(1, STOP_TRIES + 2)]
    assert [len(s) for s in sent] == [1] * (STOP_TRIES - 1) + [0, 0]
    assert (watch.stopped, watch.next_due()) == (False, None)


@pytest.mark.parametrize(
    ("timeout", "time", "ended"),
    [(60.0, 59.9, False), (60.0, 60.0, True), (5.0, 5.0, True)],
    ids=["before-the-limit", "at-the-limit", "a-shorter-limit"],
)
def test_the_simulated_time_of_the_status_ends_a_trial_as_unfinished(
    timeout: float, time: float, ended: bool
) -> None:
    watch = playing_watch(timeout=timeout)
    controls = watch.on_status(status(time, True), 3.0)
    assert [c.command for c in controls] == (["stop"] if ended else [])
    assert watch.outcome == ("unfinished" if ended else None)
    if ended:
        assert watch.record().duration == time


def test_cases_and_aborts_are_counted_once_and_only_from_robots_in_this_trial() -> None:
    watch = playing_watch()
    watch.on_coordination(case("attack-1", 1, "stale"))  # attack-1 is not in trial 7 yet
    watch.on_belief(belief("attack-1", trial=6))
    watch.on_coordination(case("attack-1", 1, "stale"))
    watch.on_belief(belief("attack-1"))
    watch.on_coordination(case("attack-1", 1, "shot", epoch=1))
    watch.on_coordination(case("attack-1", 1, "shot", epoch=1))  # heard twice
    watch.on_coordination(case("attack-1", 2, "pass", epoch=2))
    abort = Abort("attack-1", 2.0, 2, "attack-1", "attack-1", "ball moved")
    watch.on_coordination(abort)
    watch.on_coordination(abort)
    watch.on_event(event("goal", 9.0, goal="cyan"), 1.0)
    watch.on_coordination(case("attack-1", 2, "late", epoch=3))
    record = watch.record()
    assert (record.single_cases, record.multiple_cases, record.aborts) == (1, 1, 1)
    assert record.detail["cases"] == ["shot", "pass"]


def test_each_attackers_last_belief_of_the_trial_gives_its_backups() -> None:
    watch = playing_watch()
    watch.on_belief(belief("attack-1", backups=1))
    watch.on_belief(belief("attack-1", backups=3))
    watch.on_belief(belief("attack-2", trial=6, backups=9))
    watch.on_belief(belief("attack-2", backups=2))
    watch.on_event(event("goal", 9.0, goal="cyan"), 1.0)
    watch.on_belief(belief("attack-2", backups=5))
    assert watch.record().backups == {"attack-1": 3, "attack-2": 2}


@pytest.mark.parametrize(
    ("tokens", "with_status", "missing"),
    [
        (
            [],
            False,
            "no status from the simulator; robots missing: attack-1, attack-2, defend-1, defend-2",
        ),
        ([], True, "robots missing: attack-1, attack-2, defend-1, defend-2"),
        ([(r, "1", True) for r in ROBOTS], False, "no status from the simulator"),
        ([(r, "1", True) for r in ROBOTS], True, None),
        (
            [*((r, "1", True) for r in ROBOTS), ("defend-2", "1", False)],
            True,
            "robots missing: defend-2",
        ),
        (
            [*((r, "1", True) for r in ROBOTS), ("attack-2", "2", True), ("attack-2", "1", False)],
            True,
            None,
        ),
    ],
    ids=["nobody", "only-the-sim", "only-robots", "everyone", "one-left", "one-restarted"],
)
def test_attendance_names_who_is_missing(
    tokens: list[tuple[str, str, bool]], with_status: bool, missing: str | None
) -> None:
    attendance = Attendance(K, ROBOTS)
    attendance.on_liveliness("cbrsoccer/t/team/attack/alive/not-a-token", True)
    for robot, incarnation, alive in tokens:
        team, number = robot.split("-")
        attendance.on_liveliness(K.alive(team, number, incarnation), alive)
        attendance.on_lineup(K.lineup(team, number, incarnation, LINEUP[robot]), alive)
    if with_status:
        attendance.on_status(status(0.0, False, trial=0))
    assert attendance.missing() == missing


# --- the process over the in-memory bus, with the real simulator process ---------------------


@dataclass
class StillRobot:
    """Answers every percept with `stop`: a trial without play ends as a timeout."""

    transport: MemoryTransport
    name: str

    def join(self) -> None:
        self.transport.subscribe(K.percept(self.name), self.on_percept, Percept)
        team, number = self.name.split("-")
        cbr = ("cbr", "dependent") if team == "attack" else ()
        role = LINEUP[self.name]
        self.transport.declare_liveliness(K.lineup(team, number, "1", role, *cbr))
        self.transport.declare_liveliness(K.alive(team, number, "1"))

    def on_percept(self, _key: str, percept: Percept) -> None:
        command = MotorCommand(self.name, percept.time, percept.tick, "stop")
        self.transport.publish(K.cmd(self.name), command)


class DropFirst:
    """A transport that loses the first `count` messages published on `key`."""

    def __init__(self, inner: MemoryTransport, key: str, count: int) -> None:
        self.inner, self.key, self.count = inner, key, count
        self.stats = inner.stats

    def publish(self, key: str, message: Message) -> None:
        if key == self.key and self.count > 0:
            self.count -= 1
            return
        self.inner.publish(key, message)

    def __getattr__(self, name: str) -> Any:
        return getattr(self.inner, name)


@dataclass
class Match:
    bus: MemoryBus
    records: list[TrialRecord] = field(default_factory=list)
    traces: list[bytes] = field(default_factory=list)
    lines: list[str] = field(default_factory=list)
    told: list[TrialRecorded] = field(default_factory=list)
    timeline: ListTimeline = field(default_factory=ListTimeline)
    # What the store answers: False as if the trial were already there.
    written: bool = True

    def referee(self, trials: int = 3, transport: Any = None, **settings: Any) -> RefereeProcess:
        options: dict[str, Any] = {"timeout": 2.0, "ready_timeout": 5.0, "stall_timeout": 5.0}
        options.update(settings)
        referee = RefereeProcess(
            transport or self.bus.transport("referee"),
            K,
            RefereeSettings("r", "3", SCENARIO, "cbr", trials, 1, **options),
            self.record,
            emit=self.lines.append,
            timeline=self.timeline,
        )
        referee.open()
        return referee

    def record(self, record: TrialRecord, trace: bytes) -> bool:
        self.records.append(record)
        self.traces.append(trace)
        return self.written


@pytest.fixture
async def match() -> AsyncIterator[Match]:
    bus = MemoryBus()
    sim = SimulatorProcess(
        bus.transport("sim"), K, FieldSimulator(), SimSettings(step_timeout=5.0, period=0.01)
    )
    stop = asyncio.Event()
    task = asyncio.ensure_future(sim.run(stop))
    for name in ROBOTS:
        StillRobot(bus.transport(name), name).join()
    played = Match(bus)
    bus.transport("tap").subscribe(
        K.referee_trial, lambda k, m: played.told.append(m), TrialRecorded
    )
    try:
        yield played
    finally:
        stop.set()
        await asyncio.wait_for(task, WAIT)


async def test_the_referee_plays_and_records_each_trial_in_turn(match: Match) -> None:
    recorded = await asyncio.wait_for(match.referee().run([0, 1, 2], asyncio.Event()), WAIT)
    assert recorded == 3
    assert match.lines == [
        "referee ready: match t, run r, scenario 3, cbr, 3 of 3 trials to play",
        "trial 1/3 unfinished 2.0s possession 0",
        "trial 2/3 unfinished 2.0s possession 0",
        "trial 3/3 unfinished 2.0s possession 0",
    ]
    got = [(r.number, r.seed, r.outcome, r.duration, r.detail["wire_trial"]) for r in match.records]
    assert got == [(n, trial_seed(1, "3", "cbr", n), "unfinished", 2.0, n + 1) for n in range(3)]
    assert [(m.trial, m.number, m.outcome, m.recorded) for m in match.told] == [
        (1, 0, "unfinished", True),
        (2, 1, "unfinished", True),
        (3, 2, "unfinished", True),
    ]
    steps = ("begin", "reset", "start", "end", "stop", "recording", "recorded")
    told = [(e.trial, e.data.get("event", e.data.get("command"))) for e in match.timeline.entries]
    assert told == [(wire, step) for wire in (1, 2, 3) for step in steps]


async def test_the_referee_records_each_trials_trace_of_the_true_world(match: Match) -> None:
    await asyncio.wait_for(match.referee().run([0, 1], asyncio.Event()), WAIT)
    traces = [decode(blob) for blob in match.traces]
    # Each trace is its trial's: the same number and outcome as the row recorded with it.
    assert [(t.scenario, t.approach, t.number, t.outcome) for t in traces] == [
        ("3", "cbr", r.number, r.outcome) for r in match.records
    ]
    assert [r.number for r in match.records] == [0, 1]
    for trace in traces:
        assert trace.robots == ROBOTS
        ticks = [frame.tick for frame in trace.frames]
        # Every tick from the start to the 2 s timeout (and maybe the tick it stopped at).
        assert ticks[:21] == list(range(21))
        assert ticks == list(range(len(ticks)))
        start = {pose.name: (pose.x, pose.y) for pose in SCENARIO.robots}
        first = trace.frames[0]
        assert first.ball == SCENARIO.ball
        assert {r: trace.pose(first, r)[:2] for r in ROBOTS} == start
        assert trace.cases == () and trace.events == ()


def referee_entry(
    kind: str, when: tuple[float, int] | None, trial: int = 1, **data: Any
) -> TimelineEntry:
    time, tick = when if when is not None else (None, None)
    return TimelineEntry(kind, "referee", "", None, time, tick, trial, data)  # type: ignore[arg-type]


def trial_entry(
    event: str, when: tuple[float, int] | None, outcome: str | None = None, **extra: Any
) -> TimelineEntry:
    return referee_entry(
        "trial", when, event=event, number=0, run="r", scenario="3", approach="cbr",
        outcome=outcome, **extra,
    )  # fmt: skip


@pytest.mark.parametrize(
    ("written", "note"), [(True, ""), (False, " (already recorded)")], ids=["new", "already-there"]
)
async def test_the_referee_tells_its_timeline_each_trial_and_each_control(
    match: Match, written: bool, note: str
) -> None:
    match.written = written
    await asyncio.wait_for(match.referee(trials=1).run([0], asyncio.Event()), WAIT)
    assert match.lines[-1] == f"trial 1/1 unfinished 2.0s possession 0{note}"
    # The reset before any word of the trial, the start at its reset, the rest at its end.
    end = (2.0, 20)
    assert match.timeline.entries == [
        trial_entry("begin", None),
        referee_entry("control", None, command="reset", number=0),
        referee_entry("control", (0.0, 0), command="start", number=0),
        trial_entry("end", end, "unfinished"),
        referee_entry("control", end, command="stop", number=0),
        trial_entry("recording", end, "unfinished"),
        trial_entry("recorded", end, "unfinished", recorded=written),
    ]


async def test_a_later_referee_numbers_its_trials_above_those_already_played(match: Match) -> None:
    await asyncio.wait_for(match.referee(trials=5).run([0, 1], asyncio.Event()), WAIT)
    await asyncio.wait_for(match.referee(trials=5).run([3], asyncio.Event()), WAIT)
    assert [(r.number, r.detail["wire_trial"]) for r in match.records] == [(0, 1), (1, 2), (3, 3)]


async def test_lost_controls_are_sent_again(match: Match) -> None:
    lossy = DropFirst(match.bus.transport("referee"), K.referee_control, count=1)
    referee = match.referee(trials=1, transport=lossy)
    await asyncio.wait_for(referee.run([0], asyncio.Event()), WAIT)
    assert [r.outcome for r in match.records] == ["unfinished"]
    assert lossy.count == 0


async def test_a_referee_stopped_mid_trial_records_nothing_of_it(match: Match) -> None:
    stop = asyncio.Event()
    started = asyncio.Event()

    def on_event(_key: str, event: SimEvent) -> None:
        if event.kind == "start":
            started.set()

    match.bus.transport("tap").subscribe(K.sim_event, on_event, SimEvent)
    referee = match.referee(trials=1, timeout=60.0)
    playing = asyncio.ensure_future(referee.run([0], stop))
    await asyncio.wait_for(started.wait(), WAIT)
    stop.set()
    assert await asyncio.wait_for(playing, WAIT) == 0
    assert match.records == []


@pytest.mark.parametrize(
    ("robots", "with_sim", "message"),
    [
        (ROBOTS[:3], True, "not ready after 0.2 s: robots missing: defend-2"),
        (
            (),
            False,
            "not ready after 0.2 s: no status from the simulator; robots missing: "
            "attack-1, attack-2, defend-1, defend-2",
        ),
    ],
    ids=["a-robot-missing", "nobody-there"],
)
async def test_a_referee_that_waits_in_vain_names_who_is_missing(
    robots: tuple[str, ...], with_sim: bool, message: str
) -> None:
    bus = MemoryBus()
    for name in robots:
        StillRobot(bus.transport(name), name).join()
    referee = Match(bus).referee(ready_timeout=0.2)
    if with_sim:
        bus.transport("sim").publish(K.sim_status, status(0.0, False, trial=0))
    with pytest.raises(MatchFailure) as failure:
        await asyncio.wait_for(referee.run([0], asyncio.Event()), WAIT)
    assert str(failure.value) == message


async def test_a_simulator_that_falls_silent_stops_the_referee() -> None:
    bus = MemoryBus()
    for name in ROBOTS:
        StillRobot(bus.transport(name), name).join()
    referee = Match(bus).referee(stall_timeout=0.3)
    # One status, then nothing: the simulator hung or died without its token.
    bus.transport("sim").publish(K.sim_status, status(0.0, False, trial=0))
    with pytest.raises(MatchFailure) as failure:
        await asyncio.wait_for(referee.run([0], asyncio.Event()), WAIT)
    assert str(failure.value) == "the simulator sent no status of trial 0 for 0.3 s"


# --- the command, as real processes over Zenoh -------------------------------------------------


def referee_argv(endpoint: str, db: Path, trials: int, *extra: str) -> list[str]:
    return [
        *(PYTHON, "-m", "referee", "--router", endpoint, "--match", "t", "--db", str(db)),
        *("--run", "r", "--scenario", "3", "--approach", "cbr", "--seed", "1"),
        *("--trials", str(trials), "--timeout", "3", *extra),
    ]


def start_world(services: Services, endpoint: str) -> None:
    """The simulator and four scripted robots, once each one is ready."""
    sim = services.start("sim", [PYTHON, "-m", "field_sim", "--router", endpoint, "--match", "t"])
    script = str(REPO / "tests" / "support" / "scripted_robot.py")
    robots = [
        services.start(
            name, [PYTHON, script, "--router", endpoint, "--match", "t", "--robot", name]
        )
        for name in ROBOTS
    ]
    sim.wait_for(r"^sim ready: ")
    for robot in robots:
        robot.wait_for(rf"^robot {robot.name} ready$")


def rows(db: Path) -> list[tuple[int, int, str]]:
    with sqlite3.connect(db) as connection:
        query = "SELECT number, seed, outcome FROM trials ORDER BY number"
        return [(int(n), int(s), str(o)) for n, s, o in connection.execute(query)]


def trial_lines(referee: Service) -> list[int]:
    """The trials (1-based) a referee printed, in order."""
    return [
        int(line.split()[1].split("/")[0]) for line in referee.lines if line.startswith("trial ")
    ]


@pytest.mark.integration
def test_the_referee_command_records_trials_over_zenoh(
    services: Services, router: tuple[Service, str], tmp_path: Path
) -> None:
    _, endpoint = router
    start_world(services, endpoint)
    db = tmp_path / "results.db"
    referee = services.start("referee", referee_argv(endpoint, db, 3, "--timeline"))
    referee.wait_for(r"^referee ready: match t, run r, scenario 3, cbr, 3 of 3 trials to play$")
    referee.wait_for(r"^referee done: run r, 3 trials recorded$", timeout=60.0)
    assert referee.wait() == 0
    assert trial_lines(referee) == [1, 2, 3]
    got = rows(db)
    assert [(n, s) for n, s, _ in got] == [(n, trial_seed(1, "3", "cbr", n)) for n in range(3)]
    assert all(o in ("goal", "close", "block", "out", "unfinished") for _, _, o in got)
    # --timeline: its entries as lines among the others, each trial's story told in order.
    entries = [e for e in map(parse_line, referee.lines) if e is not None]
    assert all(e.process == "referee" and e.wall is not None for e in entries)
    trials = [(e.trial, e.data["event"], e.data["outcome"]) for e in entries if e.kind == "trial"]
    assert trials == [
        (n + 1, event, None if event == "begin" else outcome)
        for n, _, outcome in got
        for event in ("begin", "end", "recording", "recorded")
    ]
    for wire in (1, 2, 3):
        sent = {e.data["command"] for e in entries if e.kind == "control" and e.trial == wire}
        assert sent == {"reset", "start", "stop"}


@pytest.mark.integration
def test_a_referee_killed_mid_run_resumes_and_records_each_trial_once(
    services: Services, router: tuple[Service, str], tmp_path: Path
) -> None:
    _, endpoint = router
    start_world(services, endpoint)
    db = tmp_path / "results.db"
    first = services.start("referee-1", referee_argv(endpoint, db, 6))
    first.wait_for(r"^trial 1/6 ", timeout=60.0)
    first.signal(signal.SIGKILL)
    assert first.wait() == -signal.SIGKILL
    before = {n for n, _, _ in rows(db)}
    # Every trial it printed is in the database (it may have recorded one more, unprinted).
    assert {line - 1 for line in trial_lines(first)} <= before < set(range(6))
    second = services.start("referee-2", referee_argv(endpoint, db, 6))
    second.wait_for(rf"^referee ready: .*, {6 - len(before)} of 6 trials to play$")
    second.wait_for(r"^referee done: run r, 6 trials recorded$", timeout=60.0)
    assert second.wait() == 0
    assert trial_lines(second) == sorted(n + 1 for n in set(range(6)) - before)
    assert [n for n, _, _ in rows(db)] == [0, 1, 2, 3, 4, 5]
    assert not any("already recorded" in line for line in second.lines)
    with Store.open(db, create=False) as store:
        assert store.run_named("r").finished is not None


@pytest.mark.integration
def test_a_referee_without_a_world_names_who_is_missing_and_exits_2(
    services: Services, router: tuple[Service, str], tmp_path: Path
) -> None:
    _, endpoint = router
    argv = referee_argv(endpoint, tmp_path / "results.db", 2, "--ready-timeout", "0.5")
    referee = services.start("referee", argv)
    assert referee.wait(timeout=WAIT) == 2
    assert referee.stderr().splitlines() == [
        "referee: not ready after 0.5 s: no status from the simulator; "
        "robots missing: attack-1, attack-2, defend-1, defend-2"
    ]


def test_python_m_referee_refuses_a_bad_flag_in_one_line(tmp_path: Path) -> None:
    argv = referee_argv("tcp/127.0.0.1:9", tmp_path / "x.db", 0)
    done = subprocess.run(argv, capture_output=True, text=True, timeout=WAIT, cwd=REPO)
    assert (done.returncode, done.stdout) == (2, "")
    assert done.stderr.splitlines() == [
        "python -m referee: argument --trials: expected a whole number from 1 to 1000000"
    ]


def garbage(tmp_path: Path) -> Path:
    path = tmp_path / "garbage.db"
    path.write_bytes(b"this is not a database at all" * 100)
    return path


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (
            lambda tmp: ["--db", str(tmp / "nowhere" / "x.db")],
            "referee: cannot create {tmp}/nowhere/x.db: there is no directory {tmp}/nowhere",
        ),
        (
            lambda tmp: ["--db", str(garbage(tmp))],
            "referee: {tmp}/garbage.db is not an SQLite database",
        ),
        (
            lambda tmp: ["--scenario", "9"],
            "referee: 9: no such scenario file (the packaged scenarios are 1, 2, 3 and 4)",
        ),
        (
            lambda tmp: ["--router", "localhost"],
            "referee: endpoint 'localhost' is not <proto>/<host>:<port>",
        ),
        (lambda tmp: ["--match", "a/b"], "referee: match name 'a/b' must not contain '/'"),
        (
            lambda tmp: ["--seed", "2"],
            "referee: run 'r' exists with seed 1, not 2 (a run's settings are fixed: choose "
            "another --run name)",
        ),
        (
            lambda tmp: ["--approach", "random"],
            "cbrsoccer referee: argument --approach: invalid choice: 'random' (choose from 'cbr', 'reactive')",
        ),
        (
            lambda tmp: ["--timeout", "-1"],
            "cbrsoccer referee: argument --timeout: expected a positive number of seconds, got '-1'",
        ),
    ],
    ids=[
        "missing-db-dir",
        "not-a-database",
        "bad-scenario",
        "bad-router",
        "bad-match",
        "other-seed",
        "bad-approach",
        "bad-timeout",
    ],
)
def test_bad_input_is_one_line_and_exit_status_2(
    change: Callable[[Path], list[str]],
    message: str,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    db = tmp_path / "results.db"
    with Store.open(db) as store:
        store.start_run("r", seed=1, settings={})
    base = {"--router": "tcp/127.0.0.1:9", "--match": "t", "--db": str(db), "--run": "r",
            "--scenario": "3", "--approach": "cbr", "--seed": "1"}  # fmt: skip
    changed = change(tmp_path)
    base.update(zip(changed[::2], changed[1::2], strict=True))
    argv = ["referee", *(item for pair in base.items() for item in pair)]
    assert cbrsoccer(argv) == 2
    out, err = capsys.readouterr()
    assert (out, err.splitlines()) == ("", [message.format(tmp=tmp_path)])
