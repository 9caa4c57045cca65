"""Events: line crossings at the exact boundaries, touches, goalie touches and their order."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bus.messages import MotorCommand, ScenarioSpec, SimEvent, StartPose
from field_sim import geometry
from field_sim.events import LineCrossing, ball_crossing
from field_sim.kick_model import KickModel
from field_sim.world import FieldSimulator

ROBOT = "attack-1"
GOALIE = "defend-2"


def command(action: str, robot: str = ROBOT, **fields: object) -> MotorCommand:
    return MotorCommand(sender=robot, time=0.0, tick=0, action=action, **fields)  # type: ignore[arg-type]


def summary(events: list[SimEvent]) -> list[tuple[str, str | None]]:
    return [(event.kind, event.robot) for event in events]


def run(sim: FieldSimulator, ticks: int) -> list[SimEvent]:
    events: list[SimEvent] = []
    for _ in range(ticks):
        events += sim.step({})
    return events


# --- crossings, pure -----------------------------------------------------------------


@pytest.mark.parametrize(
    ("start", "end", "expected"),
    [
        ((2650.0, 399.0), (2750.0, 399.0), LineCrossing("goal", 2700.0, 399.0, "cyan", 0.5)),
        ((2650.0, -399.0), (2750.0, -399.0), LineCrossing("goal", 2700.0, -399.0, "cyan", 0.5)),
        ((2650.0, 401.0), (2750.0, 401.0), LineCrossing("out", 2700.0, 401.0, "cyan", 0.5)),
        ((2650.0, -401.0), (2750.0, -401.0), LineCrossing("out", 2700.0, -401.0, "cyan", 0.5)),
        ((-2600.0, 0.0), (-2800.0, 200.0), LineCrossing("goal", -2700.0, 100.0, "yellow", 0.5)),
        ((-2690.0, 395.0), (-2710.0, 405.0), LineCrossing("out", -2700.0, 400.0, "yellow", 0.5)),
        ((2600.0, 600.0), (2800.0, 800.0), LineCrossing("out", 2700.0, 700.0, "cyan", 0.5)),
        ((0.0, 1700.0), (100.0, 1900.0), LineCrossing("out", 50.0, 1800.0, None, 0.5)),
        ((0.0, -1790.0), (40.0, -1830.0), LineCrossing("out", 10.0, -1800.0, None, 0.25)),
        ((2690.0, 1790.0), (2730.0, 1810.0), LineCrossing("out", 2700.0, 1795.0, "cyan", 0.25)),
        ((2700.0, 0.0), (2700.5, 0.0), LineCrossing("goal", 2700.0, 0.0, "cyan", 0.0)),
    ],
    ids=[
        "goal-just-inside-left-post",
        "goal-just-inside-right-post",
        "out-just-outside-left-post",
        "out-just-outside-right-post",
        "goal-yellow-diagonal",
        "post-centre-is-not-a-goal",
        "out-over-end-line",
        "out-over-side-line",
        "out-over-right-side-line",
        "corner-end-line-first",
        "from-on-the-line",
    ],
)
def test_a_crossing_names_kind_point_and_goal(
    start: tuple[float, float], end: tuple[float, float], expected: LineCrossing
) -> None:
    crossing = ball_crossing(start, end)
    assert crossing is not None
    assert (crossing.kind, crossing.goal) == (expected.kind, expected.goal)
    assert (crossing.x, crossing.y) == pytest.approx((expected.x, expected.y), abs=1e-9)
    assert crossing.fraction == pytest.approx(expected.fraction)


@pytest.mark.parametrize(
    ("start", "end"),
    [
        ((0.0, 0.0), (100.0, 100.0)),
        ((2600.0, 0.0), (2700.0, 0.0)),
        ((2750.0, 0.0), (2800.0, 0.0)),
        ((2800.0, 0.0), (2600.0, 0.0)),
        ((0.0, 1900.0), (0.0, 1950.0)),
    ],
    ids=["inside", "onto-the-line", "already-in-goal", "coming-back-in", "already-out"],
)
def test_no_crossing_without_leaving_the_field(
    start: tuple[float, float], end: tuple[float, float]
) -> None:
    assert ball_crossing(start, end) is None


# --- crossings through the world -----------------------------------------------------


def carried_to_the_end_line(y: float) -> tuple[FieldSimulator, list[SimEvent]]:
    """attack-1 grabs the ball and carries it straight at the cyan end line, centre at `y`."""
    x = 2400.0
    spec = ScenarioSpec(
        "carry", (x + geometry.HOLD_DISTANCE + 2.0, y), (StartPose(ROBOT, x, y, 0.0),)
    )
    sim = FieldSimulator(grab_failure_probability=0.0)
    sim.reset(spec, 1)
    events = sim.step({ROBOT: command("grab")})
    events += sim.step({ROBOT: command("walk", vx=200.0)})
    return sim, events + run(sim, 15)


@pytest.mark.parametrize(
    ("y", "kind"),
    [(0.0, "goal"), (-250.0, "goal"), (600.0, "out"), (-1000.0, "out")],
    ids=["goal-centre", "goal-off-centre", "out-left-of-post", "out-right-of-post"],
)
def test_carrying_the_ball_over_the_end_line_is_a_goal_or_an_out(y: float, kind: str) -> None:
    sim, events = carried_to_the_end_line(y)
    crossings = [e for e in events if e.kind in ("goal", "out")]
    assert [(e.kind, e.x, e.y, e.goal) for e in crossings] == [(kind, 2700.0, y, "cyan")]
    assert not sim.in_play
    assert not sim.percept(ROBOT).playing


@pytest.mark.parametrize("y", [399.0, -401.0], ids=["inside-post", "outside-post"])
def test_a_carried_ball_cannot_go_through_a_post(y: float) -> None:
    sim, events = carried_to_the_end_line(y)
    assert [e.kind for e in events] == ["grab"]
    ball = sim.snapshot().ball
    post_y = math.copysign(geometry.GOAL_HALF_WIDTH, y)
    distance = math.hypot(ball.x - geometry.FIELD_HALF_X, ball.y - post_y)
    assert distance >= geometry.BALL_RADIUS + geometry.POST_RADIUS - 1.0
    assert ball.x < geometry.FIELD_HALF_X


def exact_kick(x: float, y: float, heading: float, kind: str = "forward") -> FieldSimulator:
    spec = ScenarioSpec(
        "shot",
        (
            x + (geometry.HOLD_DISTANCE + 2.0) * math.cos(heading),
            y + (geometry.HOLD_DISTANCE + 2.0) * math.sin(heading),
        ),
        (StartPose(ROBOT, x, y, heading),),
    )
    sim = FieldSimulator(kick_model=KickModel(spread=0.0))
    sim.reset(spec, 1)
    return sim


def test_a_shot_between_the_posts_is_a_goal_and_the_ball_stays_in_the_goal() -> None:
    sim = exact_kick(1200.0, 100.0, 0.0)
    events = sim.step({ROBOT: command("kick", kick="forward")}) + run(sim, 40)
    assert summary(events) == [("kick", ROBOT), ("goal", None)]
    goal = events[1]
    assert (goal.x, goal.y, goal.goal) == (2700.0, pytest.approx(100.0), "cyan")
    ball = sim.snapshot().ball
    assert geometry.FIELD_HALF_X < ball.x < geometry.FIELD_HALF_X + geometry.GOAL_DEPTH
    assert abs(ball.y) < geometry.GOAL_HALF_WIDTH


def test_a_wide_shot_is_out_with_its_crossing_point() -> None:
    sim = exact_kick(-1200.0, 0.0, math.atan2(-650.0, -1500.0 + 192.0 + 2.0))
    events = sim.step({ROBOT: command("kick", kick="forward")}) + run(sim, 40)
    assert summary(events) == [("kick", ROBOT), ("out", None)]
    out = events[1]
    assert (out.x, out.goal) == (-2700.0, "yellow")
    assert -800.0 < out.y < -500.0


def test_a_ball_over_the_side_line_is_out_with_no_goal() -> None:
    sim = exact_kick(0.0, 1000.0, math.pi / 2)
    events = sim.step({ROBOT: command("kick", kick="forward")}) + run(sim, 40)
    assert summary(events) == [("kick", ROBOT), ("out", None)]
    out = events[1]
    assert (out.x, out.y, out.goal) == (pytest.approx(0.0, abs=1e-9), 1800.0, None)
    # The carpet's border stops the ball: it bounces back and rests on the carpet.
    ball = sim.snapshot().ball
    assert abs(ball.y) <= geometry.CARPET_HALF_Y - geometry.BALL_RADIUS


def test_nothing_is_reported_after_the_ball_left_play_until_the_reset() -> None:
    sim, _ = carried_to_the_end_line(0.0)
    assert sim.step({ROBOT: command("release")}) == []
    assert sim.step({ROBOT: command("grab")}) == []
    assert sim.step({ROBOT: command("kick", kick="forward")}) == []
    events = sim.reset(ScenarioSpec("again", (0.0, 0.0), (StartPose(ROBOT, -500.0, 0.0, 0.0),)), 2)
    assert summary(events) == [("reset", None)]
    assert (events[0].x, events[0].y, events[0].detail, events[0].tick) == (0.0, 0.0, "again", 0)
    assert sim.in_play


# --- touches -------------------------------------------------------------------------


def test_a_lasting_contact_is_one_touch() -> None:
    spec = ScenarioSpec(
        "resting", (-1000.0 + geometry.HOLD_DISTANCE, 0.0), (StartPose(ROBOT, -1000.0, 0.0, 0.0),)
    )
    sim = FieldSimulator()
    sim.reset(spec, 1)
    events = run(sim, 50)
    assert summary(events) == [("touch", ROBOT)]
    assert (events[0].tick, events[0].time) == (0, pytest.approx(0.01))


def test_a_ball_rolling_into_a_robot_touches_it_once() -> None:
    spec = ScenarioSpec(
        "pass",
        (-1000.0 + geometry.HOLD_DISTANCE + 2.0, 0.0),
        (StartPose(ROBOT, -1000.0, 0.0, 0.0), StartPose("attack-2", 0.0, 0.0, math.pi)),
    )
    sim = FieldSimulator(kick_model=KickModel(spread=0.0))
    sim.reset(spec, 1)
    events = sim.step({ROBOT: command("kick", kick="pass", kick_distance=1500.0)}) + run(sim, 30)
    assert summary(events) == [("kick", ROBOT), ("touch", "attack-2")]
    touch = events[1]
    assert touch.x == pytest.approx(-geometry.HOLD_DISTANCE, abs=30.0)


def test_the_goalie_touching_the_ball_is_a_goalie_touch() -> None:
    spec = ScenarioSpec(
        "save",
        (2000.0 - geometry.HOLD_DISTANCE - 2.0, 0.0),
        (StartPose(ROBOT, 1700.0, 0.0, 0.0), StartPose(GOALIE, 2450.0, 0.0, math.pi)),
    )
    sim = FieldSimulator()
    sim.reset(spec, 1)
    sim.step({GOALIE: command("walk", GOALIE, vx=300.0)})
    events = run(sim, 20)
    assert summary(events)[:2] == [("touch", GOALIE), ("goalie_touch", GOALIE)]
    assert events[1].detail == "touch"


def test_a_goalie_grab_is_a_grab_then_a_goalie_touch() -> None:
    spec = ScenarioSpec(
        "catch",
        (2450.0 - geometry.HOLD_DISTANCE - 2.0, 0.0),
        (StartPose(GOALIE, 2450.0, 0.0, math.pi),),
    )
    sim = FieldSimulator(grab_failure_probability=0.0)
    sim.reset(spec, 1)
    events = sim.step({GOALIE: command("grab", GOALIE)})
    assert [(e.kind, e.robot, e.detail) for e in events] == [
        ("grab", GOALIE, ""),
        ("goalie_touch", GOALIE, "grab"),
    ]


def test_one_shot_actions_come_first_in_robot_order_then_the_substeps() -> None:
    spec = ScenarioSpec(
        "busy",
        (-1000.0 + geometry.HOLD_DISTANCE + 2.0, 0.0),
        (
            StartPose(ROBOT, -1000.0, 0.0, 0.0),
            StartPose("attack-2", -1000.0, 900.0, 0.0),
            StartPose("defend-1", -250.0, 0.0, math.pi),
        ),
    )
    sim = FieldSimulator(kick_model=KickModel(spread=0.0))
    sim.reset(spec, 1)
    events = sim.step(
        {
            "defend-1": command("grab", "defend-1"),
            "attack-2": command("grab", "attack-2"),
            ROBOT: command("kick", kick="forward"),
        }
    )
    events += sim.step({})
    assert [(e.tick, e.kind, e.robot, e.detail) for e in events] == [
        (0, "kick", ROBOT, "forward"),
        (0, "grab_failed", "attack-2", "out of reach"),
        (0, "grab_failed", "defend-1", "out of reach"),
        (1, "touch", "defend-1", ""),
    ]
    assert [e.time for e in events] == sorted(e.time for e in events)
    assert events[-1].time > 0.1


# --- crossings, as properties --------------------------------------------------------

FIELD_X = st.floats(-geometry.FIELD_HALF_X, geometry.FIELD_HALF_X)
FIELD_Y = st.floats(-geometry.FIELD_HALF_Y, geometry.FIELD_HALF_Y)
CARPET_X = st.floats(-geometry.CARPET_HALF_X, geometry.CARPET_HALF_X)
CARPET_Y = st.floats(-geometry.CARPET_HALF_Y, geometry.CARPET_HALF_Y)


@settings(derandomize=True, max_examples=400, deadline=None)
@given(x0=FIELD_X, y0=FIELD_Y, x1=CARPET_X, y1=CARPET_Y)
def test_a_move_out_of_the_field_crosses_exactly_one_line_on_its_way(
    x0: float, y0: float, x1: float, y1: float
) -> None:
    crossing = ball_crossing((x0, y0), (x1, y1))
    if geometry.in_field(x1, y1):
        assert crossing is None
        return
    assert crossing is not None
    assert 0.0 <= crossing.fraction <= 1.0
    on_end_line = abs(crossing.x) == geometry.FIELD_HALF_X
    assert on_end_line or abs(crossing.y) == geometry.FIELD_HALF_Y
    assert min(x0, x1) - 1e-9 <= crossing.x <= max(x0, x1) + 1e-9
    assert min(y0, y1) - 1e-9 <= crossing.y <= max(y0, y1) + 1e-9
    if crossing.kind == "goal":
        assert on_end_line and abs(crossing.y) < geometry.GOAL_HALF_WIDTH
    expected_goal = ("cyan" if crossing.x > 0 else "yellow") if on_end_line else None
    assert crossing.goal == expected_goal
