"""Brains playing real trials in process: the simulator core, the in-memory bus, a seeded
scheduler. These are the issue's end-to-end plays without the network."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import pytest

from agents.players import ReactiveAttacker
from bus.membership import make_incarnation, newer
from bus.memory import MemoryBus
from bus.messages import (
    Belief,
    CaseAssigned,
    CoordinatorElected,
    EpochEnded,
    Message,
    Percept,
    ScenarioSpec,
    SimEvent,
    StartPose,
)
from bus.timeline import ListTimeline, TimelineEntry
from bus.transport import Transport
from field_sim.scenarios import load_scenario
from field_sim.world import FieldSimulator
from launcher.inprocess import (
    LEASE,
    ROBOTS,
    InProcessTrial,
    ProcessFaultError,
    brain_factory,
    make_brains,
    play_trial,
)
from referee.rules import OUTCOMES, SAFETY_LIMIT
from tests.agents.harness import case_base

PASS_ONLY = """
[[case]]
id = "pass-up"
defending_goal = "yellow"
ball = [-800, 0]
ball_scope = [700, 500]
[[case.role]]
offset = [-200, 0]
actions = [["get_ball"], ["pass_ball", 1]]
[[case.role]]
offset = [300, 900]
actions = [["receive_ball", 0], ["kick", "forward"]]
"""

OPEN_FIELD = ScenarioSpec(
    name="open field",
    ball=(-800.0, 0.0),
    robots=(
        StartPose("attack-1", -1150.0, 0.0, 0.0),
        StartPose("attack-2", -500.0, 900.0, 0.0),
        StartPose("defend-1", 600.0, -1500.0, 3.14159),
        StartPose("defend-2", 2500.0, 0.0, 3.14159),
    ),
)


def test_a_two_robot_pass_case_is_played_end_to_end_and_the_team_elects_again() -> None:
    trial = InProcessTrial(OPEN_FIELD, make_brains("cbr", case_base(PASS_ONLY)), seed=3)
    ended = None
    for _ in range(400):
        trial.step()
        ended = next((m for m in trial.coordination if isinstance(m, EpochEnded)), None)
        if ended is not None and any(
            isinstance(m, CoordinatorElected) and m.fence > ended.fence for m in trial.coordination
        ):
            break
    assert ended is not None, [type(m).__name__ for m in trial.coordination]
    case = next(m for m in trial.coordination if isinstance(m, CaseAssigned))
    assert case.case_id == "pass-up" and case.fence == ended.fence
    plays = [
        (e.kind, e.robot, e.detail)
        for e in trial.events
        if e.kind in ("grab", "kick") and e.time <= ended.time
    ]
    assert plays[0][:2] == ("grab", "attack-1")
    # The pass is a pass kick, or a side kick when it is about as long as one rolls.
    passes = [p for p in plays if p[:2] == ("kick", "attack-1") and p[2] in ("pass", "left")]
    assert passes, plays
    passed = plays.index(passes[0])
    assert ("grab", "attack-2", "") in plays[passed:]
    assert plays[-1] == ("kick", "attack-2", "forward")
    assert all(robot in ("attack-1", "attack-2") for _, robot, _ in plays)


@pytest.mark.parametrize("approach", ["cbr", "reactive"])
def test_a_trial_plays_to_an_outcome(approach: str) -> None:
    result = play_trial(load_scenario("3"), approach, seed=11)
    # One of the paper's ends (goal, close, block, out), well before the safety net.
    assert result.outcome in OUTCOMES and result.outcome != "unfinished"
    assert 0.0 < result.duration < SAFETY_LIMIT
    assert set(result.backups) == {"attack-1", "attack-2"}
    if approach == "reactive":
        assert result.single_cases == result.multiple_cases == 0
    else:
        assert result.single_cases + result.multiple_cases >= 1


@pytest.mark.parametrize("approach", ["cbr", "reactive"])
def test_the_same_seed_replays_the_same_trial(approach: str) -> None:
    spec = load_scenario("1")
    first = play_trial(spec, approach, seed=5, timeout=20.0)
    again = play_trial(spec, approach, seed=5, timeout=20.0)
    other = play_trial(spec, approach, seed=6, timeout=20.0)
    assert first.events == again.events
    assert (first.outcome, first.cases, first.backups) == (
        again.outcome,
        again.cases,
        again.backups,
    )
    assert first.events != other.events


def test_a_delayed_bus_still_coordinates() -> None:
    trial = InProcessTrial(
        OPEN_FIELD, make_brains("cbr", case_base(PASS_ONLY)), seed=3, delay_ticks=2
    )
    for _ in range(300):
        trial.step()
        if any(isinstance(m, EpochEnded) for m in trial.coordination):
            break
    assert any(isinstance(m, EpochEnded) for m in trial.coordination)


@pytest.mark.parametrize("approach", ["cbr", "reactive"])
def test_teammates_hear_each_others_beliefs(approach: str) -> None:
    brains = make_brains(approach)
    trial = InProcessTrial(load_scenario("3"), brains, seed=4)
    for _ in range(5):
        trial.step()
    now = trial.sim.time
    for name, mate in (("attack-1", "attack-2"), ("attack-2", "attack-1")):
        heard = [b.robot for b in brains[name].mates.teammates(now)]  # type: ignore[attr-defined]
        assert heard == [mate]
    assert all(t.stats.dropped_total() == 0 for t in trial.transports.values())


# --- the runner drives the robot cores; process faults in simulated time -----------------

ALONE_TOO = (
    PASS_ONLY
    + """
[[case]]
id = "alone"
defending_goal = "yellow"
ball = [-800, 0]
ball_scope = [900, 700]
[[case.role]]
offset = [-200, 0]
actions = [["get_ball"], ["kick", "forward"]]
"""
)


def play(trial: InProcessTrial, ticks: int) -> None:
    for _ in range(ticks):
        trial.step()


def cbr_trial(text: str = PASS_ONLY, **settings: Any) -> InProcessTrial:
    base = case_base(text)
    make = brain_factory("cbr", base)
    brains = {name: make(name) for name in ROBOTS}
    return InProcessTrial(
        OPEN_FIELD, brains, seed=3, timeline=ListTimeline(), make_brain=make, **settings
    )


def entries(trial: InProcessTrial) -> list[TimelineEntry]:
    timeline = trial.timeline
    assert isinstance(timeline, ListTimeline)
    return timeline.entries


def test_the_same_seed_replays_the_same_trial_entry_for_entry() -> None:
    def once(seed: int) -> tuple[list[SimEvent], list[dict[str, Any]]]:
        timeline = ListTimeline()
        trial = InProcessTrial(
            load_scenario("2"), make_brains("cbr"), seed=seed, timeout=15.0, timeline=timeline
        )
        trial.run()
        return trial.events, [e.to_dict() for e in timeline.entries]

    first, again, other = once(8), once(8), once(9)
    assert first == again
    assert {e["kind"] for e in first[1]} >= {"process", "state", "send", "recv"}
    assert first != other


def test_every_robot_starts_as_a_process_entry_and_runs_its_own_core() -> None:
    trial = cbr_trial()
    starts = [(e.process, e.incarnation, e.data) for e in entries(trial) if e.kind == "process"]
    first = make_incarnation(0, 0)
    assert starts == [
        (name, first, {"event": "start", "pid": None, "status": None, "planned": True})
        for name in ROBOTS
    ]
    play(trial, 2)
    for name in ROBOTS:
        assert trial.cores[name].brain is trial.brains[name]
        assert trial.cores[name].answered == (0, 1, True)
    mates = trial.cores["attack-1"].membership
    assert mates.robots == {"attack-2"} and mates.newest("attack-2") == first


def _epoch(entry: TimelineEntry) -> tuple[int, str]:
    number, selector = entry.data["epoch"]
    return (number, selector)


def test_a_crashed_coordinator_leaves_and_the_survivor_coordinates_alone_in_a_newer_epoch() -> None:
    trial = cbr_trial(ALONE_TOO)
    for _ in range(100):
        trial.step()
        if trial.cases:
            break
    first = trial.cases[0]
    assert (first.sender, first.case_id) == ("attack-1", "pass-up")
    trial.crash("attack-1")
    crashed_at = len(entries(trial))
    play(trial, 30)
    assert trial.state("attack-1") == "down"
    assert "attack-1" not in trial.cores["attack-2"].membership
    after = entries(trial)[crashed_at:]
    assert [e.process for e in after if e.process == "attack-1"] == []
    sent = [e for e in after if e.kind == "send" and e.data["type"] in ("elect", "case")]
    elect, case = sent[0], sent[1]
    assert elect.data["coordinator"] == "attack-2" and _epoch(elect) > first.fence
    assert _epoch(elect)[1] == "attack-2"
    assert case.data["case"] == "alone" and _epoch(case) == _epoch(elect)
    assert list(case.data["roles"]) == ["attack-2"]
    kill = entries(trial)[crashed_at - 1]
    assert (kill.kind, kill.process, kill.data["event"]) == ("process", "attack-1", "kill")


def test_a_restarted_robot_is_a_new_incarnation_with_a_new_brain_and_transport() -> None:
    trial = cbr_trial()
    play(trial, 5)
    old_core, old_transport = trial.cores["attack-2"], trial.transports["attack-2"]
    trial.crash("attack-2")
    play(trial, 3)
    assert "attack-2" not in trial.cores["attack-1"].membership
    trial.restart("attack-2")
    play(trial, 2)
    core = trial.cores["attack-2"]
    assert core is not old_core and core.brain is not old_core.brain
    assert trial.transports["attack-2"] is not old_transport
    assert core.incarnation == make_incarnation(round(0.8 * 1e9), 1)
    assert newer(core.incarnation, old_core.incarnation)
    assert trial.cores["attack-1"].membership.incarnations("attack-2") == (core.incarnation,)
    assert core.answered == (0, 9, True)
    process = [(e.process, e.incarnation, e.tick, e.data["event"]) for e in entries(trial)
               if e.kind == "process" and e.process == "attack-2"]  # fmt: skip
    assert process == [
        ("attack-2", old_core.incarnation, 0, "start"),
        ("attack-2", old_core.incarnation, 5, "kill"),
        ("attack-2", core.incarnation, 8, "restart"),
    ]


class Listening(ReactiveAttacker):
    """A reactive attacker that notes every belief it is given: (sender, tick)."""

    def __init__(self, name: str) -> None:
        super().__init__(name)
        self.heard: list[tuple[str, int]] = []

    def on_message(self, message: Message) -> list[Message]:
        if isinstance(message, Belief):
            self.heard.append((message.robot, message.tick))
        return super().on_message(message)


def test_a_paused_robot_hears_the_held_messages_in_order_on_resume_and_its_token_lapses() -> None:
    brains = make_brains("reactive")
    listener = brains["attack-2"] = Listening("attack-2")
    trial = InProcessTrial(OPEN_FIELD, brains, seed=3, timeline=ListTimeline())
    play(trial, 3)
    assert listener.heard[-1] == ("attack-1", 2)
    trial.pause("attack-2")
    heard_before = list(listener.heard)
    # A 1 s lease is 10 ticks: the token outlives the pause by that much, not a tick more.
    play(trial, 9)
    assert "attack-2" in trial.cores["attack-1"].membership
    play(trial, 1)
    assert "attack-2" not in trial.cores["attack-1"].membership
    play(trial, 2)
    assert listener.heard == heard_before
    assert trial.cores["attack-2"].answered == (0, 2, True)
    assert trial.transports["attack-2"].held >= 12
    trial.resume("attack-2")
    # Attack-1's beliefs of ticks 3-14, in order, the moment it resumes.
    assert listener.heard[len(heard_before) :] == [("attack-1", tick) for tick in range(3, 15)]
    assert trial.transports["attack-2"].held == 0
    play(trial, 1)
    assert "attack-2" in trial.cores["attack-1"].membership
    assert trial.cores["attack-2"].answered == (0, 15, True)
    events = [(e.process, e.tick, e.data["event"]) for e in entries(trial) if e.kind == "process"]
    assert events[-2:] == [("attack-2", 3, "pause"), ("attack-2", 15, "resume")]


@pytest.mark.parametrize(
    ("faults", "message"),
    [
        (["crash attack-1", "crash attack-1"], "cannot crash attack-1: it is down already"),
        (["crash attack-1", "pause attack-1"], "cannot pause attack-1: it is down"),
        (["pause attack-1", "pause attack-1"], "cannot pause attack-1: it is paused"),
        (["resume attack-1"], "cannot resume attack-1: it is running"),
        (["crash attack-9"], "no robot 'attack-9' in this trial"),
    ],
    ids=["crash twice", "pause the dead", "pause twice", "resume the running", "unknown robot"],
)
def test_a_process_fault_that_does_not_fit_the_robots_state_is_refused(
    faults: list[str], message: str
) -> None:
    trial = cbr_trial()
    *before, last = [fault.split() for fault in faults]
    for verb, robot in before:
        getattr(trial, verb)(robot)
    with pytest.raises(ProcessFaultError) as raised:
        getattr(trial, last[0])(last[1])
    assert str(raised.value) == message


def test_a_restart_needs_a_way_to_make_brains() -> None:
    trial = InProcessTrial(OPEN_FIELD, make_brains("reactive"), seed=1)
    with pytest.raises(ProcessFaultError) as raised:
        trial.restart("attack-1")
    assert str(raised.value) == "cannot restart attack-1: the trial has no make_brain"


def test_a_restart_of_a_running_robot_kills_it_first() -> None:
    trial = cbr_trial()
    play(trial, 2)
    trial.restart("defend-1")
    events = [e.data["event"] for e in entries(trial) if e.process == "defend-1"]
    assert events == ["start", "kill", "restart"]
    assert trial.state("defend-1") == "running"


class Shifted:
    """Localisation noise: every robot believes it stands 100 mm further along x."""

    def perceive(self, truth: Percept, rng: np.random.Generator) -> Percept:
        x, y, theta = truth.pose
        return dataclasses.replace(truth, pose=(x + 100.0, y, theta))


def test_the_noise_model_shapes_what_every_robot_perceives() -> None:
    trial = InProcessTrial(OPEN_FIELD, make_brains("reactive"), seed=1, noise=Shifted())
    trial.step()
    believed = trial.last_beliefs["attack-1"].pose
    assert believed[0] == pytest.approx(-1150.0 + 100.0)
    with pytest.raises(ValueError) as raised:
        InProcessTrial(
            OPEN_FIELD, make_brains("reactive"), seed=1, noise=Shifted(), simulator=FieldSimulator()
        )
    assert str(raised.value) == "give the simulator its noise model, or no simulator"


def test_every_process_talks_through_the_transport_factory() -> None:
    made: list[str] = []

    def factory(name: str, bus: MemoryBus) -> Transport:
        made.append(name)
        return bus.transport(name)

    trial = cbr_trial(transport_factory=factory)
    play(trial, 1)
    trial.restart("attack-1")
    play(trial, 1)
    assert made == [*ROBOTS, "referee", "attack-1"]
    assert all(t.stats.published for t in trial.transports.values())


@pytest.mark.parametrize("wrapped", [False, True], ids=["plain-bus", "fault-wrapper"])
def test_the_keepers_beliefs_are_made_only_where_someone_could_hear_them(wrapped: bool) -> None:
    # As the robot process on a plain transport: nobody subscribes to the keepers' beliefs
    # (they play no protocol); a fault plan's wrapper sees every message, so there they go.
    factory = (lambda name, bus: bus.transport(name)) if wrapped else None
    trial = cbr_trial(transport_factory=factory)
    play(trial, 5)
    keys = trial.keys
    for name in ("defend-1", "defend-2"):
        published = trial.transports[name].stats.published
        belief_key = keys.belief("defend", int(name[-1]))
        assert published[belief_key] == (5 if wrapped else 0)
        assert published[keys.cmd(name)] == 5
    assert trial.transports["attack-1"].stats.published[keys.belief("attack", 1)] == 5


def test_the_pause_lease_is_the_zenoh_sessions() -> None:
    from bus.zenoh_transport import LEASE_MS

    assert LEASE == LEASE_MS / 1000


def _by_the_wall(ball: tuple[float, float], robot: tuple[float, float, float]) -> ScenarioSpec:
    return ScenarioSpec(
        name="by the wall",
        ball=ball,
        robots=(
            StartPose("attack-1", -2000.0, 1200.0, 0.0),
            StartPose("attack-2", *robot),
            StartPose("defend-1", 0.0, 1500.0, 3.14159),
            StartPose("defend-2", 2650.0, 0.0, 3.14159),
        ),
    )


@pytest.mark.parametrize(
    ("ball", "robot"),
    [
        # Seed 197 of scenario 3 once ended here after 300 s: the ball by the side line,
        # behind a robot pressed on the wall by its way round to the ball's far side.
        ((826.0, -1676.0), (925.0, -1832.0, 0.73)),
        # In the corner by the attacked goal: its far side towards the goal is in the wall.
        ((2600.0, -1750.0), (2300.0, -1500.0, 0.0)),
    ],
    ids=["side-line", "corner"],
)
@pytest.mark.parametrize("approach", ["cbr", "reactive"])
def test_a_ball_by_the_wall_is_taken_not_pushed_against(
    approach: str, ball: tuple[float, float], robot: tuple[float, float, float]
) -> None:
    trial = InProcessTrial(_by_the_wall(ball, robot), make_brains(approach), seed=5)
    for _ in range(200):  # 20 s
        trial.step()
        if any(e.kind == "grab" and e.robot.startswith("attack") for e in trial.events):
            break
    grabs = [(e.kind, e.robot) for e in trial.events if e.kind in ("grab", "kick")]
    assert grabs and grabs[0][1].startswith("attack"), grabs
