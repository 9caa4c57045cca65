"""The motion skills' commands: a go-to says which pose it was chosen from."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest

from agents import skills
from agents.opponents import defender
from agents.players import Keeper, ReactiveAttacker
from agents.skills import View
from bus.messages import MotorCommand
from field_sim.profile import default_profile, load_profile
from tests.agents.harness import Team, percept

POSE = (-1000.0, 250.0, 0.3)


def view(pose: tuple[float, float, float] = POSE, ball: tuple[float, float] = (500.0, 0.0)) -> View:
    return View.of(percept("attack-1", pose, ball, tick=7))


@pytest.mark.parametrize(
    "command",
    [
        skills.go_to(view(), (0.0, 0.0)),
        skills.go_to(view(), (0.0, 0.0), heading=1.0),
        skills.get_ball(view(), 0.0),
        view().command("goto", target=(1.0, 2.0, 3.0)),
    ],
    ids=["go-to", "go-to-heading", "get-ball", "command"],
)
def test_a_goto_carries_the_pose_the_robot_believes(command: MotorCommand) -> None:
    assert command.action == "goto"
    assert command.believed == POSE


def test_a_goto_may_name_another_believed_pose() -> None:
    command = view().command("goto", target=(1.0, 2.0, 3.0), believed=(0.0, 0.0, 0.0))
    assert command.believed == (0.0, 0.0, 0.0)


@pytest.mark.parametrize(
    "command",
    [
        skills.turn_to(view(), 1.0),
        skills.stand(view()),
        view().command("kick", kick="forward"),
        view().command("grab"),
        view().command("stop"),
    ],
    ids=["turn", "stand", "kick", "grab", "stop"],
)
def test_other_commands_carry_no_believed_pose(command: MotorCommand) -> None:
    assert command.believed is None


def test_the_defender_engaging_the_ball_goes_from_its_believed_pose() -> None:
    # Its own target clamped into its region: the command it builds, not get_ball's.
    rules = replace(default_profile().defender, reaction=0.0)
    pose = (1500.0, 300.0, math.pi)
    command = defender("cyan", rules).act(View.of(percept("defend-1", pose, (900.0, 0.0), tick=1)))
    assert (command.action, command.believed) == ("goto", pose)


@pytest.mark.parametrize(
    ("brain", "pose", "ball"),
    [
        (ReactiveAttacker("attack-1"), (-1000.0, 250.0, 0.3), (500.0, 0.0)),
        (Keeper("defend-2", "goalie"), (2450.0, 100.0, math.pi), (1000.0, 0.0)),
    ],
    ids=["reactive-attacker", "goalie"],
)
def test_the_players_without_filters_believe_their_percept(
    brain: ReactiveAttacker | Keeper, pose: tuple[float, float, float], ball: tuple[float, float]
) -> None:
    command = brain.on_percept(percept(brain.name, pose, ball, tick=1)).command
    assert (command.action, command.believed) == ("goto", pose)


def test_the_cbr_attacker_goes_from_its_filtered_pose_not_the_percept() -> None:
    team = Team.of(["attack-1"])
    jitter = [(100.0 * (-1) ** i, -60.0 * (-1) ** (i // 2), 0.05 * (-1) ** i) for i in range(30)]
    for dx, dy, dtheta in jitter:
        seen = (-1000.0 + dx, 250.0 + dy, 0.3 + dtheta)
        command = team.step({"attack-1": seen}, (500.0, 0.0))["attack-1"]
    belief = team.brains["attack-1"].belief()
    assert isinstance(command, MotorCommand) and belief is not None
    assert command.action == "goto"
    assert command.believed == belief.pose
    assert math.dist(belief.pose[:2], seen[:2]) > 50.0  # the filter, not the last percept


@pytest.mark.parametrize(
    ("missed", "action", "rates"),
    [(False, "grab", None), (True, "walk", (0.0, 0.0, 0.0))],
    ids=["first-try", "after-a-miss"],
)
def test_a_grab_that_missed_is_followed_by_standing_still_not_the_same_grab(
    missed: bool, action: str, rates: tuple[float, float, float] | None
) -> None:
    # The ball seems 40 mm in front of the hold point: in reach, if the estimate is right.
    # After a miss the robot stands a tick (its filters average) before it grabs again.
    near = view(pose=(0.0, 0.0, 0.0), ball=(skills.HOLD_DISTANCE + 40.0, 0.0))
    command = skills.get_ball(replace(near, grab_missed=missed), 0.0)
    assert command.action == action
    if rates is not None:
        assert (command.vx, command.vy, command.omega) == rates


@pytest.mark.parametrize(
    ("velocity", "action"),
    [((150.0, 0.0), "grab"), ((0.0, 0.0), "goto"), ((0.0, 150.0), "goto")],
    ids=["pushed-ahead", "still", "rolling-across"],
)
def test_a_ball_rolling_ahead_at_a_walking_pace_is_being_pushed_and_is_grabbed(
    velocity: tuple[float, float], action: str
) -> None:
    # Seen 130 mm in front of the hold point: out of reach by the estimate, but a ball rolling
    # along the robot's heading at a walking pace rides on its chest.
    seen = view(pose=(0.0, 0.0, 0.0), ball=(skills.HOLD_DISTANCE + 130.0, 0.0))
    command = skills.get_ball(replace(seen, ball_velocity=velocity), 0.0)
    assert command.action == action


@pytest.mark.parametrize(
    ("carpet", "rest_x"),
    [(1800.0, 500.0 + 1800.0**2 / 3600.0), (800.0, 500.0 + 1800.0**2 / 1600.0)],
    ids=["paper-carpet", "slow-carpet"],
)
def test_a_rolling_ball_stops_where_the_robots_carpet_says(carpet: float, rest_x: float) -> None:
    rolling = replace(view(), ball_velocity=(1800.0, 0.0), carpet=carpet)
    assert skills.ball_rest(rolling) == pytest.approx((rest_x, 0.0))


@pytest.mark.parametrize("profile", ["paper", "slow-ball"], ids=["paper", "slow-ball"])
def test_every_brain_is_calibrated_to_the_profiles_carpet(profile: str) -> None:
    from agents.cbr_attacker import CBRAttacker
    from launcher.inprocess import brain_factory
    from launcher.match import ROBOT_NAMES

    rules = load_profile(profile)
    for approach in ("cbr", "reactive"):
        make = brain_factory(approach, profile=rules)
        for name in ROBOT_NAMES:
            brain = make(name)
            if isinstance(brain, CBRAttacker):
                assert brain.ball_filter.carpet == rules.ball_deceleration
            else:
                assert isinstance(brain, ReactiveAttacker | Keeper)
                assert brain.carpet == rules.ball_deceleration


# The ball at (1500, 0), kicked along 135 degrees; an opponent's centre 250 mm along that
# line stands across it, and so does one 30 degrees off it (125 mm aside); 45 degrees off,
# 177 mm aside, it leaves the ball room.
BALL = (1500.0, 0.0)
ACROSS = (1500.0 + 250.0 * math.cos(0.75 * math.pi), 250.0 * math.sin(0.75 * math.pi))


@pytest.mark.parametrize(
    ("opponents", "facing", "expected"),
    [
        ([], 0.75 * math.pi, 0.75 * math.pi),
        ([(900.0, 900.0)], 0.75 * math.pi, 0.75 * math.pi),
        # 45 degrees either side passes it; 90 degrees would roll out over the side line.
        ([ACROSS], 0.7 * math.pi, math.pi),
        ([ACROSS], 0.8 * math.pi, math.pi),
        # Bodies all round the ball: no heading within 90 degrees passes them.
        (
            [(BALL[0] + 200.0 * math.cos(a), 200.0 * math.sin(a)) for a in (2.0, 2.4, 2.8, 3.2)],
            0.75 * math.pi,
            None,
        ),
    ],
    ids=["nobody", "far-off", "across-facing-left", "across-facing-right", "surrounded"],
)
def test_turning_before_kicking_finds_the_nearest_heading_past_a_body(
    opponents: list[tuple[float, float]], facing: float, expected: float | None
) -> None:
    got = skills.heading_past(BALL, 0.75 * math.pi, opponents, facing)
    if expected is None:
        assert got is None
    else:
        assert got == pytest.approx(expected)


@pytest.mark.parametrize(
    ("body", "slack", "across"),
    [((1250.0, 0.0), 0.0, False), ((1700.0, 0.0), 0.0, True), ((1700.0, 172.0), 0.0, True),
     ((1700.0, 173.0), 0.0, False), ((2300.0, 0.0), 0.0, False),
     ((1700.0, 122.0), 50.0, True), ((1700.0, 123.0), 50.0, False)],
    ids=["behind", "ahead", "just-across", "just-aside", "beyond-the-first-stretch",
         "just-across-taken-50-mm-off", "just-aside-taken-50-mm-off"],
)  # fmt: skip
def test_a_body_is_across_a_kick_within_its_first_stretch(
    body: tuple[float, float], slack: float, across: bool
) -> None:
    assert skills.body_across(BALL, 0.0, body, slack) is across


@pytest.mark.parametrize(
    ("facing", "expected"), [(0.3, math.pi / 4), (-0.3, -math.pi / 4)], ids=["left", "right"]
)
def test_of_two_headings_past_a_body_the_one_nearer_the_robots_heading_is_taken(
    facing: float, expected: float
) -> None:
    assert skills.heading_past((0.0, 0.0), 0.0, [(250.0, 0.0)], facing) == pytest.approx(expected)
