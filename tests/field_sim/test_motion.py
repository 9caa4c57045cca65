"""The walking engine alone: the limits, the go-to controller, the believed frame and
command checking."""

from __future__ import annotations

import math
from dataclasses import astuple

import pytest

from bus.messages import MotorCommand
from field_sim.geometry import BodyRates, clip_rates, goto_rates
from field_sim.motion import command_problem, target_from_belief


@pytest.mark.parametrize(
    ("rates", "holding", "expected"),
    [
        ((100.0, 50.0, 1.0), False, BodyRates(100.0, 50.0, 1.0)),
        ((1000.0, 0.0, 0.0), False, BodyRates(300.0, 0.0, 0.0)),
        ((0.0, -1000.0, 0.0), False, BodyRates(0.0, -200.0, 0.0)),
        ((0.0, 0.0, -9.0), False, BodyRates(0.0, 0.0, -2.0)),
        ((1000.0, 0.0, 0.0), True, BodyRates(200.0, 0.0, 0.0)),
        ((0.0, 1000.0, 3.0), True, BodyRates(0.0, 200.0, 2.0)),
        ((150.0, 0.0, 0.0), True, BodyRates(150.0, 0.0, 0.0)),
    ],
    ids=[
        "within",
        "forward",
        "sideways",
        "turn",
        "forward-with-ball",
        "sideways-with-ball",
        "within-with-ball",
    ],
)
def test_clip_rates(rates: tuple[float, float, float], holding: bool, expected: BodyRates) -> None:
    assert astuple(clip_rates(*rates, holding_ball=holding)) == pytest.approx(astuple(expected))


@pytest.mark.parametrize("holding", [False, True], ids=["free", "with-ball"])
def test_clipping_keeps_the_direction_and_stays_inside_the_ellipse(holding: bool) -> None:
    rates = clip_rates(900.0, 900.0, 0.0, holding_ball=holding)
    limits = (200.0, 200.0) if holding else (300.0, 200.0)
    assert math.hypot(rates.vx / limits[0], rates.vy / limits[1]) == pytest.approx(1.0)
    assert rates.vx == pytest.approx(rates.vy)


def test_goto_far_away_faces_where_it_walks() -> None:
    rates = goto_rates((0.0, 0.0, 0.0), (0.0, 2000.0, 0.0), holding_ball=False)
    assert rates.omega == 2.0  # turning left, towards the target, at the limit
    assert (rates.vx, rates.vy) == pytest.approx((0.0, 200.0))


def test_goto_close_by_turns_to_the_target_heading() -> None:
    rates = goto_rates((0.0, 0.0, 0.0), (100.0, 0.0, -0.5), holding_ball=False)
    assert astuple(rates) == pytest.approx((200.0, 0.0, -1.5))


def test_goto_on_target_stands() -> None:
    assert goto_rates((5.0, 6.0, 1.0), (5.0, 6.0, 1.0), holding_ball=True) == BodyRates()


def test_goto_errors_are_taken_in_the_body_frame() -> None:
    rates = goto_rates((0.0, 0.0, math.pi / 2), (0.0, 50.0, math.pi / 2), holding_ball=False)
    assert astuple(rates) == pytest.approx((100.0, 0.0, 0.0), abs=1e-9)


def test_a_robot_that_knows_where_it_is_walks_to_the_target_itself() -> None:
    target = (1234.5, -678.9, 2.5)
    pose = (-1000.0, 300.0, 0.7)
    assert target_from_belief(target, pose, pose) is target


Pose = tuple[float, float, float]


@pytest.mark.parametrize(
    ("target", "believed", "pose", "expected"),
    [
        # It believes it is 100 mm further up the field: it stops 100 mm short.
        ((1000.0, 500.0, 0.5), (100.0, 0.0, 0.0), (0.0, 0.0, 0.0), (900.0, 500.0, 0.5)),
        # The same, facing left: a translation error stays a translation in the field.
        ((100.0, 1050.0, math.pi / 2), (100.0, 50.0, math.pi / 2), (0.0, 0.0, math.pi / 2),
         (0.0, 1000.0, math.pi / 2)),
        # It believes it faces up the field but faces left: the walk turns with it.
        ((1000.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, math.pi / 2), (0.0, 1000.0, math.pi / 2)),
        # Both: 500 mm to its believed right becomes 500 mm ahead of where it is.
        ((1000.0, 500.0, math.pi), (1000.0, 0.0, math.pi / 2), (0.0, 0.0, 0.0),
         (500.0, 0.0, math.pi / 2)),
        # The target heading keeps its offset from the robot's, wrapped to [-pi, pi].
        ((0.0, 0.0, 3.0), (0.0, 0.0, -3.0), (0.0, 0.0, 3.0), (0.0, 0.0, 9.0 - 2 * math.pi)),
    ],
    ids=["translation", "translation-facing-left", "heading", "both", "heading-wraps"],
)  # fmt: skip
def test_the_target_is_the_believed_offset_laid_out_from_the_true_pose(
    target: Pose, believed: Pose, pose: Pose, expected: Pose
) -> None:
    assert target_from_belief(target, believed, pose) == pytest.approx(expected, abs=1e-9)


def cmd(action: str, **fields: object) -> MotorCommand:
    return MotorCommand(sender="attack-1", time=0.0, tick=0, action=action, **fields)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    "command",
    [
        cmd("walk", vx=1.0, vy=-2, omega=0.5),
        cmd("goto", target=(1.0, 2.0, 3.0)),
        cmd("goto", target=[1, 2, 3]),
        cmd("goto", target=(1.0, 2.0, 3.0), believed=(-5.0, 6.0, 0.1)),
        cmd("kick", kick="pass", kick_distance=1200.0),
        cmd("kick", kick="left"),
        cmd("grab"),
        cmd("release"),
        cmd("stop"),
    ],
    ids=["walk", "goto", "goto-list", "goto-believed", "pass", "kick", "grab", "release", "stop"],
)
def test_good_commands_have_no_problem(command: MotorCommand) -> None:
    assert command_problem(command) is None


@pytest.mark.parametrize(
    ("command", "problem"),
    [
        (cmd("fly"), "unknown action 'fly' (expected one of goto, grab, kick, release, stop, walk)"),
        (cmd("walk", vy=True), "vy must be a finite number, got True"),
        (cmd("walk", omega=-math.inf), "omega must be a finite number, got -inf"),
        (cmd("goto", target=(1.0, math.nan, 0.0)),
         "goto needs a target (x, y, theta) of finite numbers, got (1.0, nan, 0.0)"),
        (cmd("goto", target="home"),
         "goto needs a target (x, y, theta) of finite numbers, got 'home'"),
        (cmd("goto", target=(1.0, 2.0, 0.0), believed=(1.0, 2.0, math.inf)),
         "believed must be a pose (x, y, theta) of finite numbers, got (1.0, 2.0, inf)"),
        (cmd("goto", target=(1.0, 2.0, 0.0), believed=(1.0, 2.0)),
         "believed must be a pose (x, y, theta) of finite numbers, got (1.0, 2.0)"),
        (cmd("kick", kick="pass", kick_distance="far"),
         "kick_distance must be a finite number, got 'far'"),
    ],
    ids=["unknown-action", "bool-rate", "infinite-rate", "nan-target", "target-a-string",
         "infinite-belief", "short-belief", "distance-a-string"],
)  # fmt: skip
def test_bad_commands_say_what_is_wrong(command: MotorCommand, problem: str) -> None:
    assert command_problem(command) == problem
