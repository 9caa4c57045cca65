"""The reactive attacker (CMDash'06 as in the paper) and the defender and goalie."""

from __future__ import annotations

import math

import pytest

from agents.opponents import defender_region, goalie_region
from agents.reactive import Mate, ReactivePlayer
from agents.skills import View, shot_target
from field_sim.scenarios import load_scenario
from launcher.inprocess import InProcessTrial, make_brains
from tests.agents.harness import percept


def view(
    pose: tuple[float, float, float],
    ball: tuple[float, float],
    holding: bool = False,
    tick: int = 1,
) -> View:
    return View.of(percept("attack-1", pose, ball, tick=tick, holding=holding))


def test_a_robot_whose_teammate_has_the_ball_backs_up_once_per_possession() -> None:
    player = ReactivePlayer()
    mate = [Mate("attack-2", (0.0, 0.0), True)]
    first = player.act(view((-300.0, 100.0, 0.0), (190.0, 0.0)), mate, [])
    player.act(view((-320.0, 110.0, 0.0), (190.0, 0.0), tick=2), mate, [])
    assert first.action == "goto" and player.backups == 1
    # Away from the holder, out to the back-up distance.
    assert math.dist(first.target[:2], (0.0, 0.0)) == pytest.approx(900.0)  # type: ignore[index]
    player.act(
        view((-320.0, 110.0, 0.0), (190.0, 0.0), tick=3), [Mate("attack-2", (0.0, 0.0), False)], []
    )
    player.act(view((-320.0, 110.0, 0.0), (190.0, 0.0), tick=4), mate, [])
    assert player.backups == 2


def test_with_the_ball_and_the_way_clear_it_shoots_at_the_goal() -> None:
    player = ReactivePlayer()
    command = player.act(
        view((1000.0, 0.0, 0.0), (1192.5, 0.0), holding=True), [], [(-2000.0, 0.0)]
    )
    assert command.action == "kick" and command.kick == "forward"


def test_it_shoots_at_the_side_of_the_goal_away_from_the_goalie() -> None:
    assert shot_target((1200.0, 0.0), [(2450.0, 100.0)], "yellow") == (2700.0, -330.0)
    assert shot_target((1200.0, 0.0), [(2450.0, -60.0)], "yellow") == (2700.0, 330.0)
    assert shot_target((-1200.0, 0.0), [], "cyan") == (-2700.0, 0.0)


def test_an_opponent_within_40cm_ahead_is_dodged_diagonally() -> None:
    player = ReactivePlayer()
    command = player.act(
        view((1000.0, 0.0, 0.0), (1192.5, 0.0), holding=True), [], [(1500.0, 50.0)]
    )
    assert command.action == "goto"
    _, _, heading = command.target  # type: ignore[misc]
    # Opponent slightly left of the way: dodge to the right, 45 degrees.
    assert heading == pytest.approx(-math.pi / 4, abs=0.05)
    far = player.act(
        view((1000.0, 0.0, 0.0), (1192.5, 0.0), holding=True, tick=2), [], [(1700.0, 0.0)]
    )
    assert far.action == "goto"  # still finishing the dodge it started


def test_opponents_farther_than_40cm_are_ignored() -> None:
    command = ReactivePlayer().act(
        view((1000.0, 0.0, 0.0), (1192.5, 0.0), holding=True), [], [(1700.0, 0.0)]
    )
    # No dodge: it turns to shoot past the opponent (aiming beside it), then kicks.
    assert command.action == "walk" and command.omega != 0.0


@pytest.mark.parametrize(
    ("point", "inside", "nearest"),
    [
        ((1000.0, 0.0), True, (1000.0, 0.0)),
        ((-500.0, 300.0), False, (0.0, 300.0)),
        ((2400.0, 100.0), False, (2050.0, 100.0)),
        ((2400.0, 600.0), False, (2400.0, 650.0)),
        ((1000.0, 2500.0), False, (1000.0, 1800.0)),
    ],
    ids=["inside", "own-half", "penalty-area-front", "penalty-area-side", "beyond-side-line"],
)
def test_the_defender_region_is_its_half_without_the_penalty_area(
    point: tuple[float, float], inside: bool, nearest: tuple[float, float]
) -> None:
    region = defender_region("cyan")
    assert region.contains(point) is inside
    assert region.nearest(point) == pytest.approx(nearest)


def test_the_goalie_region_is_the_penalty_area() -> None:
    region = goalie_region("cyan")
    assert region.contains((2400.0, 0.0)) and not region.contains((2000.0, 0.0))
    assert region.nearest((0.0, 1000.0)) == (2050.0, 650.0)


@pytest.mark.parametrize("scenario", ["1", "3"])
def test_defender_and_goalie_never_leave_their_home_regions(scenario: str) -> None:
    trial = InProcessTrial(load_scenario(scenario), make_brains("reactive"), seed=2, timeout=30.0)
    regions = {"defend-1": defender_region("cyan"), "defend-2": goalie_region("cyan")}
    while trial.judge.outcome is None:
        trial.step()
        for name, region in regions.items():
            x, y, _ = trial.sim.percept(name).pose
            # Others can shove a robot a little; its own walking never takes it out.
            assert math.dist(region.nearest((x, y)), (x, y)) < 250.0, (name, x, y)
