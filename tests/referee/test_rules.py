"""Outcome rules and trial metrics (paper §6.1.3) from hand-written event streams."""

from __future__ import annotations

import pytest

from bus.messages import SimEvent
from referee.records import TrialRecord
from referee.rules import OUTCOMES, SAFETY_LIMIT, TrialJudge, classify_exit


def event(kind: str, time: float = 1.0, robot: str | None = None, x: float = 0.0,
          y: float = 0.0, goal: str | None = None) -> SimEvent:  # fmt: skip
    return SimEvent(sender="sim", time=time, tick=int(time * 10), trial=0, kind=kind,  # type: ignore[arg-type]
                    robot=robot, x=x, y=y, goal=goal)  # fmt: skip


@pytest.mark.parametrize(
    ("sim_event", "outcome"),
    [
        (event("goal", x=2700.0, y=0.0, goal="cyan"), "goal"),
        (event("goal", x=-2700.0, y=0.0, goal="yellow"), "out"),
        (event("out", x=2700.0, y=650.0, goal="cyan"), "close"),
        (event("out", x=2700.0, y=-650.0, goal="cyan"), "close"),
        (event("out", x=2700.0, y=400.0, goal="cyan"), "close"),
        (event("out", x=2700.0, y=650.001, goal="cyan"), "out"),
        (event("out", x=2700.0, y=-1200.0, goal="cyan"), "out"),
        (event("out", x=-2700.0, y=500.0, goal="yellow"), "out"),
        (event("out", x=2000.0, y=1800.0), "out"),
        (event("goalie_touch", robot="defend-2"), "block"),
        (event("touch", robot="defend-1"), None),
        (event("kick", robot="attack-1"), None),
    ],
    ids=["goal", "own-goal", "close-at-250-left", "close-at-250-right", "close-at-post",
         "just-beyond-250", "wide", "own-end-line", "side-line", "goalie", "touch", "kick"],
)  # fmt: skip
def test_exits_are_classified_at_the_exact_boundaries(
    sim_event: SimEvent, outcome: str | None
) -> None:
    assert classify_exit(sim_event, "cyan") == outcome


def test_a_trial_ends_at_its_first_outcome_and_ignores_what_follows() -> None:
    judge = TrialJudge()
    assert judge.observe(event("kick", 2.0, "attack-1")) is None
    assert judge.observe(event("goalie_touch", 3.5, "defend-2")) == "block"
    assert judge.observe(event("goal", 3.6, goal="cyan")) is None
    assert (judge.outcome, judge.ended_at) == ("block", 3.5)


def test_a_trial_that_would_have_timed_out_at_60_s_ends_by_the_papers_rules() -> None:
    # The old limit stopped trials at 60 s; now only a goal, an out or a goalie touch ends one.
    judge = TrialJudge()
    assert judge.timeout == SAFETY_LIMIT == 300.0
    assert judge.tick(60.0) is None and judge.tick(299.9) is None
    assert judge.observe(event("goalie_touch", 143.2, "defend-2")) == "block"
    assert (judge.outcome, judge.ended_at) == ("block", 143.2)


def test_the_safety_net_stops_a_trial_as_unfinished() -> None:
    judge = TrialJudge(timeout=300.0)
    assert judge.tick(299.9) is None
    assert judge.tick(300.0) == "unfinished"
    assert (judge.outcome, judge.ended_at) == ("unfinished", 300.0)
    assert judge.observe(event("goal", 300.1, goal="cyan")) is None
    assert "unfinished" in OUTCOMES and "timeout" not in OUTCOMES


def test_an_older_runs_timeout_reads_back_as_unfinished() -> None:
    record = TrialRecord(
        scenario="1", approach="cbr", number=0, seed=1, outcome="timeout",  # type: ignore[arg-type]
        duration=60.0, defender_possession=0, backups={}, single_cases=0, multiple_cases=0,
    )  # fmt: skip
    assert record.outcome == "unfinished"


def test_defender_possession_counts_contacts_a_second_apart() -> None:
    judge = TrialJudge()
    stream = [
        event("touch", 1.0, "defend-1"),
        event("touch", 1.2, "defend-1"),  # the same push
        event("kick", 1.4, "defend-1"),  # the kick of that contact
        event("touch", 5.0, "defend-1"),  # a new possession
        event("grab", 9.0, "defend-1"),
        event("kick", 9.5, "defend-1"),
    ]
    for e in stream:
        judge.observe(e)
    assert judge.defender_possession == 3


@pytest.mark.parametrize("held", [0.5, 2.5], ids=["a-short-hold", "a-hold-past-the-window"])
def test_a_grab_and_the_kick_that_ends_its_hold_are_one_possession(held: float) -> None:
    judge = TrialJudge()
    for e in [
        event("grab", 1.0, "defend-1"),
        event("kick", 1.0 + held, "defend-1"),  # the ball touched all along, then cleared
        event("touch", 2.0 + held, "defend-1"),  # it caught up with its own clearance
        event("touch", 6.0, "defend-1"),  # a new possession
    ]:
        judge.observe(e)
    assert judge.possession_counts == {"window": 2, "turnover": 1}


def test_touching_a_ball_an_attacker_holds_is_not_possession() -> None:
    judge = TrialJudge()
    for e in [
        event("grab", 1.0, "attack-1"),
        event("touch", 2.0, "defend-1"),
        event("touch", 4.0, "defend-1"),
        event("kick", 5.0, "attack-1"),
        event("touch", 7.0, "defend-1"),
        event("grab", 9.0, "attack-2"),
        event("grab", 10.5, "defend-1"),  # a steal is possession
    ]:
        judge.observe(e)
    assert judge.defender_possession == 2
    assert judge.touches == {"defend-1": 3}


# Bumps back and forth while nobody plays the ball, a clearance, an attacker's kick, a steal.
SCRAMBLE = [
    event("touch", 1.0, "defend-1"),
    event("touch", 1.1, "attack-1"),
    event("touch", 1.8, "defend-1"),  # the same push (less than a second on)
    event("kick", 2.0, "defend-1"),
    event("touch", 3.5, "defend-1"),  # the window: a new one; no attacker played it between
    event("kick", 6.0, "attack-2"),  # an attacker plays it: the next contact is a turnover
    event("touch", 6.5, "defend-1"),
    event("grab", 8.0, "attack-1"),
    event("grab", 9.5, "defend-1"),  # a steal
    event("kick", 9.7, "defend-1"),
]


@pytest.mark.parametrize(
    ("rule", "expected"), [("window", 4), ("turnover", 3)], ids=["window", "turnover"]
)
def test_both_possession_rules_are_counted_and_the_chosen_one_reported(
    rule: str, expected: int
) -> None:
    judge = TrialJudge(possession=rule)  # type: ignore[arg-type]
    for e in SCRAMBLE:
        judge.observe(e)
    assert judge.possession_counts == {"window": 4, "turnover": 3}
    assert judge.defender_possession == expected


def test_an_unknown_possession_rule_is_refused() -> None:
    with pytest.raises(ValueError, match="possession rule must be window or turnover, not 'x'"):
        TrialJudge(possession="x")  # type: ignore[arg-type]
