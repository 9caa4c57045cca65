"""The kick model and the carpet's roll, alone and through the world.

The end-point test is the link between the simulator and the case base: most simulated
kicks must come to rest inside the fuzzy trajectory (geometry.kick_segment) that the cases
use for the same kick.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bus.messages import MotorCommand, ScenarioSpec, StartPose
from field_sim import geometry
from field_sim.kick_model import KickModel
from field_sim.world import FieldSimulator

KICKER = "attack-1"


def kick_command(kind: str, distance: float | None = None) -> MotorCommand:
    return MotorCommand(
        sender=KICKER, time=0.0, tick=0, action="kick", kick=kind, kick_distance=distance
    )


def ball_at_chest(x: float, y: float, heading: float) -> ScenarioSpec:
    """One robot alone on the carpet with the ball resting against its chest (in reach)."""
    ball = (
        x + geometry.HOLD_DISTANCE * math.cos(heading),
        y + geometry.HOLD_DISTANCE * math.sin(heading),
    )
    return ScenarioSpec("kick range", ball, (StartPose(KICKER, x, y, heading),))


def kick_to_rest(
    sim: FieldSimulator, spec: ScenarioSpec, seed: int, kind: str, distance: float | None
) -> tuple[tuple[float, float], tuple[float, float], int]:
    """(where the ball was kicked from, where it came to rest, ticks it rolled)."""
    sim.reset(spec, seed)
    events = sim.step({KICKER: kick_command(kind, distance)})
    kicks = [event for event in events if event.kind == "kick"]
    assert len(kicks) == 1
    for ticks in range(1, 100):
        ball = sim.snapshot().ball
        if ball.vx == 0.0 and ball.vy == 0.0:
            return (kicks[0].x, kicks[0].y), (ball.x, ball.y), ticks
        sim.step({})
    raise AssertionError("the ball never came to rest")


# --- the model alone -----------------------------------------------------------------


@pytest.mark.parametrize(
    "distance",
    [0.5, 17.3, 300.0, 1200.0, 1500.0, 1800.0, 2222.2, 3000.0],
    ids=lambda d: f"{d:g}mm",
)
def test_launch_speed_inverts_the_discrete_roll(distance: float) -> None:
    model = KickModel()
    assert model.roll_distance(model.launch_speed(distance)) == pytest.approx(distance, rel=1e-12)


@settings(derandomize=True, max_examples=300, deadline=None)
@given(
    distance=st.floats(0.0, 6000.0),
    deceleration=st.floats(100.0, 5000.0),
)
def test_launch_speed_inverts_the_roll_for_any_carpet(distance: float, deceleration: float) -> None:
    model = KickModel(deceleration=deceleration)
    assert model.roll_distance(model.launch_speed(distance)) == pytest.approx(
        distance, rel=1e-9, abs=1e-9
    )


def test_a_zero_distance_kick_does_not_move_the_ball() -> None:
    assert KickModel().launch_speed(0.0) == 0.0
    assert KickModel().roll_distance(0.0) == 0.0


@pytest.mark.parametrize(
    ("kind", "requested", "expected"),
    [
        ("forward", None, 1800.0),
        ("forward", 500.0, 1800.0),
        ("left", None, 1200.0),
        ("right", 2000.0, 1200.0),
        ("pass", None, 1500.0),
        ("pass", 1000.0, 1000.0),
        ("pass", 100.0, geometry.PASS_MIN_DISTANCE),
        ("pass", 9000.0, geometry.PASS_MAX_DISTANCE),
    ],
    ids=[
        "forward",
        "forward-ignores-distance",
        "left",
        "right-ignores-distance",
        "pass-default",
        "pass-asked",
        "pass-too-short",
        "pass-too-long",
    ],
)
def test_nominal_distance(kind: str, requested: float | None, expected: float) -> None:
    assert KickModel().nominal_distance(kind, requested) == expected


def test_exact_kicks_still_draw_so_the_stream_does_not_depend_on_the_spread() -> None:
    exact, noisy = np.random.default_rng(5), np.random.default_rng(5)
    launch = KickModel(spread=0.0).launch("left", 0.25, None, exact)
    KickModel().launch("left", 0.25, None, noisy)
    assert launch.direction == pytest.approx(0.25 + math.pi / 2, abs=1e-15)
    assert launch.distance == 1200.0
    assert exact.random() == noisy.random()


@pytest.mark.parametrize("kind", ["forward", "left", "right", "pass"], ids=str)
def test_drawn_kicks_follow_the_table(kind: str) -> None:
    spec = geometry.KICKS[kind]
    rng = np.random.default_rng(11)
    model = KickModel()
    draws = [model.launch(kind, 0.0, None, rng) for _ in range(4000)]
    offsets = np.array([geometry.wrap_angle(d.direction - spec.angle) for d in draws])
    distances = np.array([d.distance for d in draws])
    # Five standard errors: a wrong table entry misses by far more.
    n = len(draws)
    assert abs(offsets.mean()) < 5 * spec.angle_sd / math.sqrt(n)
    assert offsets.std() == pytest.approx(spec.angle_sd, rel=5 / math.sqrt(2 * n))
    assert abs(distances.mean() - spec.distance) < 5 * spec.distance_sd * spec.distance / math.sqrt(
        n
    )
    assert distances.std() == pytest.approx(
        spec.distance_sd * spec.distance, rel=5 / math.sqrt(2 * n)
    )


# --- through the world ---------------------------------------------------------------


@pytest.mark.parametrize(
    ("kind", "requested", "expected"),
    [
        ("forward", None, 1800.0),
        ("left", None, 1200.0),
        ("right", None, 1200.0),
        ("pass", 300.0, 300.0),
        ("pass", 1500.0, 1500.0),
        ("pass", 2500.0, 2500.0),
    ],
    ids=["forward", "left", "right", "pass-300", "pass-1500", "pass-2500"],
)
def test_an_exact_kick_rolls_its_distance_and_stops(
    kind: str, requested: float | None, expected: float
) -> None:
    sim = FieldSimulator(kick_model=KickModel(spread=0.0))
    heading = 0.0 if kind != "right" else math.pi
    start, rest, ticks = kick_to_rest(
        sim, ball_at_chest(-1200.0, -600.0, heading), 3, kind, requested
    )
    rolled = math.hypot(rest[0] - start[0], rest[1] - start[1])
    assert rolled == pytest.approx(expected, rel=0.01)
    assert rolled == pytest.approx(expected, abs=1e-6)  # the roll is inverted exactly
    direction = math.atan2(rest[1] - start[1], rest[0] - start[0])
    assert direction == pytest.approx(heading + geometry.KICKS[kind].angle, abs=1e-9)
    # It stops within its continuous roll time (and a tick of rounding), not asymptotically.
    assert ticks <= math.ceil(math.sqrt(2 * expected / geometry.BALL_DECELERATION) * 10) + 1


def _kick_pose(
    rng: np.random.Generator, kind: str, distance: float | None
) -> tuple[float, float, float]:
    """A kicker pose whose whole fuzzy trajectory lies clear of every wall and goal box."""
    spec = geometry.KICKS[kind]
    length = spec.segment_length(distance)
    margin_x = geometry.FIELD_HALF_X - 50.0 - spec.rmax - geometry.BALL_RADIUS
    margin_y = geometry.CARPET_HALF_Y - 50.0 - spec.rmax - geometry.BALL_RADIUS
    while True:
        direction = rng.uniform(-math.pi, math.pi)
        sx, sy = rng.uniform(-margin_x, margin_x), rng.uniform(-margin_y, margin_y)
        ex, ey = sx + length * math.cos(direction), sy + length * math.sin(direction)
        heading = direction - spec.angle
        rx = sx - geometry.HOLD_DISTANCE * math.cos(heading)
        ry = sy - geometry.HOLD_DISTANCE * math.sin(heading)
        if (
            abs(ex) <= margin_x
            and abs(ey) <= margin_y
            and abs(rx) <= geometry.CARPET_HALF_X - 200.0
            and abs(ry) <= geometry.CARPET_HALF_Y - 200.0
        ):
            return rx, ry, heading


@pytest.mark.parametrize(
    ("kind", "distance"),
    [
        ("forward", None),
        ("left", None),
        ("right", None),
        ("pass", 400.0),
        ("pass", 1500.0),
        ("pass", 3000.0),
    ],
    ids=["forward", "left", "right", "pass-400", "pass-1500", "pass-3000"],
)
def test_most_kicks_end_inside_the_case_trajectory(kind: str, distance: float | None) -> None:
    kicks = 1000
    sim = FieldSimulator()
    rng = np.random.default_rng(2024)
    inside = 0
    for n in range(kicks):
        x, y, heading = _kick_pose(rng, kind, distance)
        start, rest, _ = kick_to_rest(sim, ball_at_chest(x, y, heading), n, kind, distance)
        direction = heading + geometry.KICKS[kind].angle
        segment = geometry.kick_segment(kind, start, direction, distance)
        inside += segment.membership(*rest) > geometry.THRESHOLD
    assert inside / kicks >= 0.90


@pytest.mark.parametrize("kind", ["forward", "left", "right", "pass"], ids=str)
def test_a_kicks_nominal_end_strays_sideways_half_its_trajectorys_radius(kind: str) -> None:
    spec = geometry.KICKS[kind]
    segment = geometry.kick_segment(kind, (0.0, 0.0), 0.0)
    radius_at_end = spec.rmin + (spec.rmax - spec.rmin) * spec.distance / segment.end[0]
    assert math.tan(spec.angle_sd) * spec.distance == pytest.approx(radius_at_end / 2.0)


@pytest.mark.parametrize("distance", [400.0, 1500.0, 3000.0], ids=["400", "1500", "3000"])
def test_a_pass_of_any_length_strays_sideways_as_far_at_its_end(distance: float) -> None:
    spec = geometry.KICKS["pass"]
    spread = spec.direction_sd(distance)
    assert distance * math.tan(spread) == pytest.approx(spec.distance * math.tan(spec.angle_sd))
    rng = np.random.default_rng(29)
    draws = [KickModel().launch("pass", 0.0, distance, rng) for _ in range(4000)]
    directions = np.array([d.direction for d in draws])
    assert directions.std() == pytest.approx(spread, rel=5 / math.sqrt(2 * len(draws)))
