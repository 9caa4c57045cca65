"""The reactive attacker (CMDash'06 as in the paper) and the defender and goalie."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest

from agents import skills
from agents.opponents import (
    RegionKeeper,
    defender,
    defender_region,
    goal_line_spot,
    goalie,
    goalie_region,
)
from agents.players import Keeper
from agents.reactive import SHOOTING_RANGE, Mate, ReactivePlayer
from agents.skills import View, shot_target
from bus.messages import MotorCommand
from field_sim import geometry
from field_sim.profile import default_profile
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


@pytest.mark.parametrize(
    ("getter", "spot"),
    [
        ((-600.0, -200.0), (-500.0, 1200.0)),  # coming from behind on the middle's side
        ((-600.0, 1500.0), (-500.0, -200.0)),  # from the other side: the middle's spot
    ],
    ids=["the-getter-is-on-the-middles-side", "the-getter-is-on-the-other-side"],
)
def test_a_robot_supporting_a_case_stands_off_the_ball_out_of_its_getters_way(
    getter: tuple[float, float], spot: tuple[float, float]
) -> None:
    # The ball at (0, 500): the spot 500 mm behind it and 700 mm aside, towards the middle
    # (y -200) unless the teammate going for the ball is nearer that one.
    mate = [Mate("attack-2", getter, False)]
    command = ReactivePlayer().act(
        view((-1500.0, 0.0, 0.0), (0.0, 500.0)), mate, [], teammate_busy=True
    )
    assert command.action == "goto" and command.target is not None
    assert command.target[:2] == pytest.approx(spot)


def test_with_the_ball_and_the_way_clear_it_shoots_at_the_goal() -> None:
    player = ReactivePlayer()
    command = player.act(
        view((1000.0, 0.0, 0.0), (1192.5, 0.0), holding=True), [], [(-2000.0, 0.0)]
    )
    assert command.action == "kick" and command.kick == "forward"


@pytest.mark.parametrize(
    ("ball", "opponents", "defending", "aim"),
    [
        ((1200.0, 0.0), [(2450.0, 100.0)], "yellow", (2700.0, -220.0)),
        ((1200.0, 0.0), [(2450.0, -60.0)], "yellow", (2700.0, 240.0)),
        ((1200.0, 0.0), [(2530.0, 0.0)], "yellow", (2700.0, -280.0)),
        ((-1200.0, 0.0), [], "cyan", (-2700.0, 0.0)),
    ],
    ids=["goalie-left", "goalie-right", "goalie-middle", "open-goal"],
)
def test_a_shot_aims_where_the_goalie_leaves_the_goal_open(
    ball: tuple[float, float],
    opponents: list[tuple[float, float]],
    defending: str,
    aim: tuple[float, float],
) -> None:
    # The widest angle from the posts and the goalie's body; the middle when nothing is there.
    assert shot_target(ball, opponents, defending) == aim  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("ball_x", "shoots"),
    [(1400.0, True), (1350.0, True), (1300.0, False), (-500.0, False)],
    ids=["1300-from-goal", "1350-from-goal", "1400-from-goal", "own-half"],
)
def test_the_reactive_attacker_shoots_only_in_range(ball_x: float, shoots: bool) -> None:
    # Goalie in the middle of its line: a shot aims beside it; a kick out of range goes
    # forward at the goal centre (paper Fig. 13a), which is straight ahead here.
    pose = (ball_x - geometry.HOLD_DISTANCE, 0.0, 0.0)
    command = ReactivePlayer().act(view(pose, (ball_x, 0.0), holding=True), [], [(2530.0, 0.0)])
    if shoots:
        assert math.dist((ball_x, 0.0), (2700.0, 0.0)) <= SHOOTING_RANGE
        assert command.action == "walk" and command.omega != 0.0  # turning to aim beside it
    else:
        assert command.action == "kick" and command.kick == "forward"


@pytest.mark.parametrize(
    ("ball_x", "kick", "roll"),
    [(300.0, "pass", 1350.0), (600.0, "pass", 1050.0), (-200.0, "forward", None)],
    ids=["2400-from-goal", "2100-from-goal", "2900-from-goal"],
)
def test_out_of_range_the_ball_is_kicked_to_stop_in_front_of_the_goalies_area(
    ball_x: float, kick: str, roll: float | None
) -> None:
    # A forward kick from 2.05-2.7 m would come to rest in the goalie's area: the pass kick
    # stops it 400 mm in front (x 1650), within shooting range of the next grab, as the CBR
    # team's "move the ball forward" does (the same low-level kicks for both approaches).
    pose = (ball_x - geometry.HOLD_DISTANCE, 0.0, 0.0)
    command = ReactivePlayer().act(view(pose, (ball_x, 0.0), holding=True), [], [(2530.0, 0.0)])
    assert (command.action, command.kick, command.kick_distance) == ("kick", kick, roll)
    if roll is not None:
        assert math.dist((ball_x + roll, 0.0), (2700.0, 0.0)) <= SHOOTING_RANGE


def test_the_reactive_attacker_kicks_before_the_ball_holding_limit() -> None:
    player = ReactivePlayer()
    far = (-1500.0, 0.0)
    # Holding since tick 1, turning away from the goal (an opponent close in front).
    player.act(view((-1700.0, 0.0, 3.0), far, holding=True, tick=1), [], [(-1400.0, 100.0)])
    late = player.act(
        view((-1700.0, 0.0, 3.0), far, holding=True, tick=1 + 26), [], [(-1400.0, 100.0)]
    )
    assert (late.action, late.kick) == ("kick", "forward")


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
    # No dodge, and no aim round it either: "too far from the ball to be considered"
    # (§6.3.1), so the robot, facing the goal, shoots at once.
    assert (command.action, command.kick) == ("kick", "forward")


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
            # Others can shove a robot a little (an attacker carrying the ball into it); its
            # own walking never takes it out.
            assert math.dist(region.nearest((x, y)), (x, y)) < 300.0, (name, x, y)


def keeper_view(name: str, pose: tuple[float, float, float], ball: tuple[float, float]) -> View:
    return View.of(percept(name, pose, ball, tick=1))


def target_of(command: MotorCommand) -> tuple[float, float]:
    assert command.action == "goto" and command.target is not None
    return (command.target[0], command.target[1])


@pytest.mark.parametrize(
    ("stance", "ball", "spot"),
    [
        ("goal_line", (1000.0, 0.0), (2530.0, 0.0)),
        ("goal_line", (1300.0, -1100.0), (2530.0, -180.84674647691014)),
        ("goal_line", (2600.0, 1500.0), (2530.0, 400.0)),
        ("front_edge", (1000.0, 0.0), (2050.0, 0.0)),
        ("front_edge", (1300.0, -1100.0), (2050.0, -650.0)),
        ("front_edge", (2600.0, 1500.0), (2600.0, 650.0)),
    ],
    ids=["line-centre", "line-wing", "line-beside-goal", "edge-centre", "edge-wing",
         "edge-beside-goal"],
)  # fmt: skip
def test_the_goalie_waits_on_its_boundary_by_its_stance(
    stance: str, ball: tuple[float, float], spot: tuple[float, float]
) -> None:
    rules = replace(default_profile().goalie, stance=stance)  # type: ignore[arg-type]
    keeper = goalie("cyan", rules)
    command = keeper.act(keeper_view("defend-2", (2450.0, 0.0, math.pi), ball))
    assert target_of(command) == pytest.approx(spot)
    if stance == "goal_line":
        assert spot == pytest.approx(goal_line_spot(ball, "cyan", rules.line_depth))


def test_the_goalie_goes_for_a_ball_inside_its_area_and_only_then() -> None:
    keeper = goalie("cyan", replace(default_profile().goalie, reaction=0.0))
    inside = keeper.act(keeper_view("defend-2", (2530.0, 0.0, math.pi), (2300.0, 300.0)))
    # It walks to the ball (behind it, on the way to clearing it), not to its waiting spot.
    assert math.dist(target_of(inside), (2300.0, 300.0)) < 300.0
    outside = goalie("cyan").act(keeper_view("defend-2", (2530.0, 0.0, math.pi), (1900.0, 0.0)))
    assert target_of(outside) == pytest.approx((2530.0, 0.0))


@pytest.mark.parametrize(
    ("stance", "ball", "pose", "expected"),
    [
        # The ball outside its half: it waits on the half-way line, by its stance.
        ("nearest", (-1000.0, 1200.0), (200.0, 0.0, math.pi), (0.0, 1200.0)),
        ("goal_side", (-1000.0, 1200.0), (200.0, 0.0, math.pi), (0.0, 875.6756756756756)),
        # In its half but farther than it engages: between the ball and its goal, where it is.
        ("nearest", (1000.0, 0.0), (1650.0, 300.0, math.pi), (1650.0, 0.0)),
    ],
    ids=["waits-nearest", "waits-goal-side", "guards"],
)
def test_the_defender_waits_and_guards_in_its_home_region(
    stance: str,
    ball: tuple[float, float],
    pose: tuple[float, float, float],
    expected: tuple[float, float],
) -> None:
    rules = replace(default_profile().defender, stance=stance, reaction=0.0)  # type: ignore[arg-type]
    command = defender("cyan", rules).act(keeper_view("defend-1", pose, ball))
    assert target_of(command) == pytest.approx(expected)


def test_the_defender_engages_a_ball_within_its_distance_or_past_it() -> None:
    rules = replace(default_profile().defender, reaction=0.0)
    keeper: RegionKeeper = defender("cyan", rules)
    assert rules.engage_distance == 500.0
    near = keeper_view("defend-1", (1650.0, -1100.0, math.pi), (1300.0, -1100.0))
    far = keeper_view("defend-1", (1650.0, 0.0, math.pi), (1000.0, 0.0))
    past = keeper_view("defend-1", (1000.0, 0.0, math.pi), (1800.0, 600.0))
    assert keeper.engages(near) and not keeper.engages(far) and keeper.engages(past)


@pytest.mark.parametrize(
    ("clear", "ball", "direction"),
    [
        # Upfield is the line to the far goal's centre, 4.64 degrees off the x axis here;
        # "wide" turns 45 degrees from it towards the nearer side line, "side_line" 90.
        ("upfield", (1000.0, 300.0), 180.0 + 4.635),
        ("wide", (1000.0, 300.0), 180.0 + 4.635 - 45.0),
        ("side_line", (1000.0, -300.0), 180.0 - 4.635 + 90.0),
    ],
    ids=["upfield", "wide", "side-line"],
)
def test_the_defender_clears_by_its_policy(
    clear: str, ball: tuple[float, float], direction: float
) -> None:
    rules = replace(default_profile().defender, clear=clear)  # type: ignore[arg-type]
    got = math.degrees(defender("cyan", rules).clearing(ball))
    assert geometry.wrap_angle(math.radians(got - direction)) == pytest.approx(0.0, abs=0.01)


@pytest.mark.parametrize(
    ("changes", "attacker", "heading", "kick", "distance"),
    [
        ({}, (900.0, 900.0), 0.75 * math.pi, "pass", 1500.0 * math.sqrt(2.0) + 300.0),
        ({"clear_length": "forward"}, (900.0, 900.0), 0.75 * math.pi, "forward", None),
        ({"pressed": "side_line"}, (900.0, 900.0), 0.75 * math.pi, "pass",
         1500.0 * math.sqrt(2.0) + 300.0),
        ({"pressed": "side_line"}, (1300.0, 200.0), 0.5 * math.pi, "forward", None),
    ],
    ids=["out-of-its-half", "a-forward-kick", "pressed-but-far", "pressed"],
)  # fmt: skip
def test_the_defender_clears_by_its_profile(
    changes: dict[str, object],
    attacker: tuple[float, float],
    heading: float,
    kick: str,
    distance: float | None,
) -> None:
    # The ball held at (1500, 0): "wide" clears 45 degrees off upfield, towards +y; "half"
    # (the paper profile's) far enough to leave its half by 300 mm; "pressed" square to the
    # side line with an attacker within 400 mm of the ball (the side line comes first: the
    # forward kick).
    rules = replace(default_profile().defender, **changes)  # type: ignore[arg-type]
    keeper = Keeper("defend-1", "defender", profile=replace(default_profile(), defender=rules))
    pose = (1500.0 - geometry.HOLD_DISTANCE * math.cos(heading),
            -geometry.HOLD_DISTANCE * math.sin(heading), heading)  # fmt: skip
    command = keeper.on_percept(
        percept("defend-1", pose, (1500.0, 0.0), tick=1, holding=True, opponents=[attacker])
    ).command
    assert (command.action, command.kick) == ("kick", kick)
    if distance is None:
        assert command.kick_distance is None
    else:
        assert command.kick_distance == pytest.approx(distance)


@pytest.mark.parametrize(
    ("ball", "direction", "length"),
    [
        ((1500.0, 0.0), 0.75 * math.pi, 1500.0 * math.sqrt(2.0) + 300.0),
        ((2000.0, 0.0), math.pi, 2300.0),
        ((300.0, 0.0), 0.75 * math.pi, 1800.0),
        ((2500.0, 0.0), math.pi - 0.5, 3000.0),
        ((1500.0, 1000.0), 0.75 * math.pi, None),
    ],
    ids=["wide", "upfield", "at-least-a-forward-kick", "at-most-the-longest-pass",
         "side-line-first"],
)  # fmt: skip
def test_a_half_clearance_rolls_out_of_the_defenders_half(
    ball: tuple[float, float], direction: float, length: float | None
) -> None:
    # The cyan defender's half is x 0..2700; it clears towards -x. Past the half-way line
    # by 300 mm, between a forward kick (1800) and the longest pass (3000); a clearance that
    # would cross the side line first is the kick table's forward kick (None).
    rules = replace(default_profile().defender, clear_length="half")
    got = defender("cyan", rules).clearance(ball, direction)
    assert got == (None if length is None else pytest.approx(length))


def test_a_zone_clearance_rolls_over_whichever_edge_comes_first() -> None:
    # From (1500, 1000) at 135 degrees the side line (y 1800) comes after 1131 mm: 300 mm
    # past it, but at least a forward kick.
    rules = replace(default_profile().defender, clear_length="zone")
    assert defender("cyan", rules).clearance((1500.0, 1000.0), 0.75 * math.pi) == 1800.0
    assert defender("cyan", rules).clearance((1500.0, 0.0), 0.75 * math.pi) == pytest.approx(
        1500.0 * math.sqrt(2.0) + 300.0
    )


@pytest.mark.parametrize(
    ("attacker", "turns"),
    [((900.0, 900.0), False), ((1323.2233, 176.7767), True)],
    ids=["way-clear", "attacker-across"],
)
def test_the_defender_turns_past_an_attackers_body_before_clearing(
    attacker: tuple[float, float], turns: bool
) -> None:
    # Holding the ball at (1500, 0) facing its "wide" clearance (135 degrees): with an
    # attacker 250 mm along that line it turns on towards 180 degrees, the nearest heading
    # past the attacker whose kick stays on the field (90 degrees would go out), instead of
    # kicking the ball back off the attacker's body.
    heading = 0.75 * math.pi
    pose = (1500.0 - geometry.HOLD_DISTANCE * math.cos(heading),
            -geometry.HOLD_DISTANCE * math.sin(heading), heading)  # fmt: skip
    keeper = Keeper("defend-1", "defender")
    command = keeper.on_percept(
        percept("defend-1", pose, (1500.0, 0.0), tick=1, holding=True, opponents=[attacker])
    ).command
    if turns:
        assert (command.action, command.omega > 0.0) == ("walk", True)
    else:
        # Out of its half by 300 mm: the pass kick's adjustable strength.
        assert (command.action, command.kick) == ("kick", "pass")
        assert command.kick_distance == pytest.approx(1500.0 * math.sqrt(2.0) + 300.0)


@pytest.mark.parametrize(
    ("me", "mate", "mate_distance", "goes"),
    [
        ("attack-1", "attack-2", 800.0, False),  # the teammate is nearer by the margin
        ("attack-1", "attack-2", 950.0, True),  # about as near: the first name goes
        ("attack-2", "attack-1", 1050.0, False),  # about as near: the first name goes
        ("attack-2", "attack-1", 1200.0, True),  # this robot is nearer by the margin
    ],
    ids=["mate-nearer", "as-near-mine-first", "as-near-mates-first", "me-nearer"],
)
def test_of_two_robots_about_as_near_a_free_ball_one_goes_for_it(
    me: str, mate: str, mate_distance: float, goes: bool
) -> None:
    """Within YIELD_MARGIN of each other both would go for the ball and fight for it."""
    seen = View.of(percept(me, (-1000.0, 0.0, 0.0), (0.0, 0.0), tick=3))
    command = ReactivePlayer(name=me).act(seen, [Mate(mate, (0.0, -mate_distance), False)], [])
    towards = skills.heading_to(seen.ball, skills.goal_centre("yellow"))
    assert (command == skills.get_ball(seen, towards)) is goes
