"""How the executor judges an opponent in the way of a kick or a pass."""

from __future__ import annotations

from dataclasses import replace

import pytest

from agents.executor import Play, SequenceExecutor, _blocked, shot_shut
from agents.skills import HoldClock, Point, View
from field_sim.geometry import HOLD_DISTANCE, kick_segment
from tests.agents.harness import SHOT_CASE, case_base, percept

LANE = kick_segment("pass", (0.0, 0.0), 0.0, 1500.0)
# The lane's half width 700 mm along it (the paper's Fig. 7 radius ρ(u)).
RHO = LANE.rmin + (LANE.rmax - LANE.rmin) * 700.0 / 1500.0


def view(opponent_sigma: float) -> View:
    seen = View.of(percept("attack-1", (-200.0, 0.0, 0.0), (0.0, 0.0), tick=3))
    return replace(seen, opponent_sigma=opponent_sigma)


@pytest.mark.parametrize(
    ("side", "sigma", "blocked"),
    [
        (0.9, 0.0, True),  # seen as it is: inside the lane
        (0.9, 0.2, False),  # inside by less than its estimate's doubt: not beyond doubt
        (-0.9, 0.2, False),  # the same on the other side
        (0.0, 0.5, True),  # on the line: in the way whatever the doubt
        (1.1, 0.0, False),  # outside the lane
    ],
    ids=["inside-exact", "inside-by-less-than-sigma", "other-side", "on-the-line", "outside"],
)
def test_an_opponent_is_in_the_way_only_beyond_the_doubt_of_its_estimate(
    side: float, sigma: float, blocked: bool
) -> None:
    opponent = (700.0, side * RHO)
    found = _blocked(LANE, [opponent], view(sigma * RHO))
    assert (found == opponent) is blocked


DRIBBLE_CASE = """
[[case]]
id = "carry"
defending_goal = "yellow"
ball = [0, 0]
ball_scope = [700, 500]
[[case.role]]
offset = [-200, 0]
actions = [["get_ball"], ["dribble", 1500, 0], ["kick", "forward"]]
"""


@pytest.mark.parametrize(
    ("held_for", "action"),
    [(1.0, "goto"), (2.7, "kick")],
    ids=["dribbling", "held-as-long-as-allowed"],
)
def test_a_dribble_ends_when_the_ball_has_been_held_as_long_as_the_league_allows(
    held_for: float, action: str
) -> None:
    case = case_base(DRIBBLE_CASE)["carry"]
    play = Play(case, 0, {"attack-1": 0}, (0.0, 0.0), "yellow")
    executor = SequenceExecutor(play, "attack-1", started=0.0)
    pose = (-200.0, 0.0, 0.0)
    mouth = (-200.0 + HOLD_DISTANCE, 0.0)
    for tick in (10, 10 + round(held_for * 10)):  # grabbed at 1 s, then held `held_for`
        seen = View.of(percept("attack-1", pose, mouth, tick=tick, holding=True))
        outcome = executor.step(seen, {}, [])
    assert outcome.abort is None and outcome.command.action == action


@pytest.mark.parametrize(
    ("shared", "action"),
    [(True, "kick"), (False, "goto")],
    ids=["the-robots-clock", "a-clock-of-its-own"],
)
def test_the_league_limit_counts_from_the_grab_not_from_the_case_now_played(
    shared: bool, action: str
) -> None:
    # Grabbed at 1 s under one case, which was then given up; the next case's executor
    # starts at 3.6 s with the ball still held: 2.6 s held, the limit is near.
    case = case_base(DRIBBLE_CASE)["carry"]
    play = Play(case, 0, {"attack-1": 0}, (0.0, 0.0), "yellow")
    held = HoldClock()
    pose = (-200.0, 0.0, 0.0)
    mouth = (-200.0 + HOLD_DISTANCE, 0.0)
    first = SequenceExecutor(play, "attack-1", started=1.0, held=held)
    first.step(View.of(percept("attack-1", pose, mouth, tick=10, holding=True)), {}, [])
    later = View.of(percept("attack-1", pose, mouth, tick=37, holding=True))
    held.update(later)  # the brain's, every tick
    executor = SequenceExecutor(play, "attack-1", started=3.6, held=held if shared else None)
    assert executor.step(later, {}, []).command.action == action


SHOT_BALL = (1500.0, 600.0)
GOALIE = (2530.0, 0.0)


@pytest.mark.parametrize(
    ("defender", "sigma", "shut"),
    [
        ((1812.0, 441.0), 0.0, True),  # 35 cm up every shot's line from here, off the case's
        ((1812.0, 441.0), 20.0, True),  # the same, beyond twice a small doubt
        ((1812.0, 441.0), 60.0, False),  # within twice its doubt of clear: not beyond doubt
        ((1812.0, 900.0), 0.0, False),  # beside the ball, not across the shot
        ((2000.0, 250.0), 0.0, False),  # across it, but farther than 40 cm from the ball
    ],
    ids=["across", "across-beyond-doubt", "across-within-doubt", "beside", "beyond-40-cm"],
)
def test_a_shot_that_a_body_stands_across_is_given_up_and_passed_over(
    defender: Point, sigma: float, shut: bool
) -> None:
    """The case's own trajectory (straight up the field from this ball) is free of the
    defender; the shot the kick skill aims at the open goal is not."""
    case = case_base(SHOT_CASE)["shoot"]
    opponents = [GOALIE, defender]
    assert shot_shut(case, SHOT_BALL, opponents, "yellow", sigma) is shut
    play = Play(case, 0, {"attack-1": 0}, SHOT_BALL, "yellow")
    executor = SequenceExecutor(play, "attack-1", started=0.0)
    pose = (SHOT_BALL[0] - HOLD_DISTANCE, SHOT_BALL[1], 0.0)
    seen = View.of(percept("attack-1", pose, SHOT_BALL, tick=5, holding=True))
    outcome = executor.step(replace(seen, opponent_sigma=sigma), {}, opponents)
    assert outcome.abort == ("opponent on the path of kick(forward)" if shut else None)


@pytest.mark.parametrize(
    "actions",
    [
        [["get_ball"], ["kick", "left"]],  # not at the goal
        [["get_ball"], ["dribble", 300, 0], ["kick", "forward"]],  # the shot is from elsewhere
    ],
    ids=["a-side-kick", "a-shot-after-a-dribble"],
)
def test_only_a_case_opening_with_a_shot_from_the_ball_is_shut_at_retrieval(
    actions: list[list[object]],
) -> None:
    text = SHOT_CASE.replace('[["get_ball"], ["kick", "forward"]]', repr(actions))
    case = case_base(text.replace("'", '"'))["shoot"]
    assert not shot_shut(case, SHOT_BALL, [GOALIE, (1812.0, 441.0)], "yellow", 0.0)
