"""Brains playing real trials in process: the simulator core, the in-memory bus, a seeded
scheduler. These are the issue's end-to-end plays without the network."""

from __future__ import annotations

import pytest

from bus.messages import CaseAssigned, CoordinatorElected, EpochEnded, ScenarioSpec, StartPose
from field_sim.scenarios import load_scenario
from launcher.inprocess import InProcessTrial, make_brains, play_trial
from referee.rules import OUTCOMES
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
    assert ("kick", "attack-1", "pass") in plays
    passed = plays.index(("kick", "attack-1", "pass"))
    assert ("grab", "attack-2", "") in plays[passed:]
    assert plays[-1] == ("kick", "attack-2", "forward")
    assert all(robot in ("attack-1", "attack-2") for _, robot, _ in plays)


@pytest.mark.parametrize("approach", ["cbr", "reactive"])
def test_a_trial_plays_to_an_outcome(approach: str) -> None:
    result = play_trial(load_scenario("3"), approach, seed=11)
    assert result.outcome in OUTCOMES
    assert 0.0 < result.duration <= 60.0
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
