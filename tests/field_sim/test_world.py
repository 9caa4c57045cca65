"""The world core: determinism, motion limits, the ball in hand, grabs, percepts and errors."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from bus.messages import MotorCommand, Percept, RobotReport, ScenarioSpec, StartPose
from field_sim import geometry
from field_sim.bodies import RELEASE_GAP
from field_sim.errors import CommandError, FieldSimError, ScenarioError
from field_sim.kick_model import KickModel
from field_sim.profile import default_profile
from field_sim.scenarios import load_scenario
from field_sim.world import FieldSimulator, WorldSnapshot

ROBOT = "attack-1"
KICKS = ("forward", "left", "right", "pass")
# The fraction of a second a body lags its new command: one substep of the legs' joint.
PHYSICS_LAG = geometry.PHYSICS_SUBSTEP


def no_grab_pauses() -> FieldSimulator:
    """A world whose robots may grab again at once and hold the ball as long as they like."""
    paper = default_profile()
    grab = dataclasses.replace(paper.grab, retry=0.0, hold_limit=3600.0)
    return FieldSimulator(profile=dataclasses.replace(paper, grab=grab))


def command(action: str, robot: str = ROBOT, **fields: object) -> MotorCommand:
    return MotorCommand(sender=robot, time=0.0, tick=0, action=action, **fields)  # type: ignore[arg-type]


def lone_robot(
    x: float = -1000.0, y: float = 0.0, theta: float = 0.0, ball: tuple[float, float] | None = None
) -> ScenarioSpec:
    """attack-1 alone; the ball 2 mm off its chest (in reach) unless placed elsewhere."""
    if ball is None:
        ball = (
            x + (geometry.HOLD_DISTANCE + 2.0) * math.cos(theta),
            y + (geometry.HOLD_DISTANCE + 2.0) * math.sin(theta),
        )
    return ScenarioSpec("lone", ball, (StartPose(ROBOT, x, y, theta),))


def scripted_game(seed: int, ticks: int, *, policy_seed: int = 99) -> WorldSnapshot:
    """Scenario 3 with every robot chasing, grabbing and kicking the ball by a seeded script."""
    sim = FieldSimulator()
    sim.reset(load_scenario("3"), seed)
    rng = np.random.default_rng(policy_seed)
    for _ in range(ticks):
        commands = {}
        for name in sim.robots:
            view = sim.percept(name)
            x, y, _ = view.pose
            bx, by = view.ball.x, view.ball.y
            distance = math.hypot(bx - x, by - y)
            if view.holding_ball:
                kind = KICKS[int(rng.integers(len(KICKS)))]
                commands[name] = command("kick", name, kick=kind, kick_distance=1000.0)
            elif distance < geometry.HOLD_DISTANCE + 60.0:
                commands[name] = command("grab", name)
            else:
                heading = math.atan2(by - y, bx - x)
                commands[name] = command("goto", name, target=(bx, by, heading))
        sim.step(commands)
        if not sim.in_play:
            sim.reset(load_scenario("3"), seed + sim.tick)
    return sim.snapshot()


# --- determinism ---------------------------------------------------------------------


def test_same_seed_and_commands_give_the_same_world_bit_for_bit() -> None:
    assert scripted_game(7, 1000) == scripted_game(7, 1000)


def test_a_different_seed_gives_a_different_world() -> None:
    assert scripted_game(7, 1000) != scripted_game(8, 1000)


def test_reset_rebuilds_the_world_from_nothing() -> None:
    sim = FieldSimulator()
    sim.reset(load_scenario("1"), 3)
    fresh = sim.snapshot()
    sim.step({ROBOT: command("walk", vx=300.0, omega=1.0)})
    sim.step({})
    sim.reset(load_scenario("1"), 3)
    assert sim.snapshot() == fresh
    assert (sim.tick, sim.time) == (0, 0.0)


# --- motion --------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("walk", "expected"),
    [
        ({"vx": 1000.0}, (300.0, 0.0, 0.0)),
        ({"vx": -1000.0}, (-300.0, 0.0, 0.0)),
        ({"vy": 1000.0}, (0.0, 200.0, 0.0)),
        ({"vx": 150.0}, (150.0, 0.0, 0.0)),
        ({"omega": 10.0}, (0.0, 0.0, 2.0)),
        ({"omega": -10.0}, (0.0, 0.0, -2.0)),
    ],
    ids=["forward", "backward", "sideways", "within-limit", "turn-left", "turn-right"],
)
def test_walking_is_clipped_to_the_robot_limits(
    walk: dict[str, float], expected: tuple[float, float, float]
) -> None:
    sim = FieldSimulator()
    sim.reset(lone_robot(ball=(2000.0, 1500.0)), 1)
    sim.step({ROBOT: command("walk", ROBOT, **walk)})
    for _ in range(9):
        sim.step({})  # no command: it keeps walking
    body = sim.snapshot().robots[0]
    vx, vy, omega = expected
    assert (body.vx, body.vy, body.omega) == pytest.approx((vx, vy, omega), abs=1e-9)
    # Over one second; the legs take one substep to get the body going.
    moved = math.hypot(body.x + 1000.0, body.y)
    assert math.hypot(vx, vy) * (1.0 - PHYSICS_LAG) - 1e-9 <= moved <= math.hypot(vx, vy) + 1e-9
    assert body.theta == pytest.approx(omega, abs=1e-9)


def test_walking_diagonally_is_no_faster_than_the_limits_allow() -> None:
    sim = FieldSimulator()
    sim.reset(lone_robot(ball=(2000.0, 1500.0)), 1)
    sim.step({ROBOT: command("walk", vx=1000.0, vy=1000.0)})
    body = sim.snapshot().robots[0]
    assert math.hypot(body.vx / 300.0, body.vy / 200.0) == pytest.approx(1.0, abs=1e-9)
    assert body.vx / body.vy == pytest.approx(1.0)


def test_holding_the_ball_slows_the_robot_and_carries_the_ball() -> None:
    sim = FieldSimulator(grab_failure_probability=0.0)
    sim.reset(lone_robot(), 1)
    events = sim.step({ROBOT: command("grab")})
    assert [e.kind for e in events] == ["grab"]
    assert sim.holder == ROBOT
    sim.step({ROBOT: command("walk", vx=1000.0, omega=0.5)})
    for _ in range(9):
        sim.step({})
        view = sim.percept(ROBOT)
        x, y, theta = view.pose
        assert view.holding_ball
        assert view.ball.x == pytest.approx(x + geometry.HOLD_DISTANCE * math.cos(theta), abs=1e-9)
        assert view.ball.y == pytest.approx(y + geometry.HOLD_DISTANCE * math.sin(theta), abs=1e-9)
    sim.step({ROBOT: command("walk", vx=1000.0)})
    sim.step({})
    start = sim.snapshot()
    sim.step({})
    moved = sim.snapshot()
    for before, after in ((start.robots[0], moved.robots[0]), (start.ball, moved.ball)):
        assert math.hypot(after.x - before.x, after.y - before.y) == pytest.approx(20.0, abs=1e-9)
        assert math.hypot(after.vx, after.vy) == pytest.approx(200.0, abs=1e-9)


def test_goto_reaches_its_target_pose() -> None:
    sim = FieldSimulator()
    sim.reset(lone_robot(ball=(2000.0, 1500.0)), 1)
    sim.step({ROBOT: command("goto", target=(0.0, 800.0, -math.pi / 2))})
    for _ in range(149):
        sim.step({})
    x, y, theta = sim.percept(ROBOT).pose
    assert (x, y, theta) == pytest.approx((0.0, 800.0, -math.pi / 2), abs=1.0)


@pytest.mark.parametrize(
    ("believed", "arrival"),
    [
        (None, (0.0, 800.0, -math.pi / 2)),
        ((-1000.0, 0.0, 0.0), (0.0, 800.0, -math.pi / 2)),
        # It believes it stands 100 mm further up the field: it arrives 100 mm short.
        ((-900.0, 0.0, 0.0), (-100.0, 800.0, -math.pi / 2)),
        # It believes it faces left (it faces up the field): the target it meant, 800 mm
        # ahead and 1000 mm to its right, is 800 mm up the field and 1000 mm towards -y.
        ((-1000.0, 0.0, math.pi / 2), (-200.0, -1000.0, -math.pi)),
    ],
    ids=["no-belief", "true-belief", "100mm-off", "facing-off"],
)
def test_goto_walks_the_offset_it_meant_from_where_it_truly_is(
    believed: tuple[float, float, float] | None, arrival: tuple[float, float, float]
) -> None:
    sim = FieldSimulator()
    sim.reset(lone_robot(ball=(2000.0, 1500.0)), 1)
    sim.step({ROBOT: command("goto", target=(0.0, 800.0, -math.pi / 2), believed=believed)})
    for _ in range(149):
        sim.step({})
    x, y, theta = sim.percept(ROBOT).pose
    assert (x, y, geometry.wrap_angle(theta - arrival[2])) == pytest.approx(
        (arrival[0], arrival[1], 0.0), abs=1.0
    )


def test_goto_respects_the_speed_limit() -> None:
    sim = FieldSimulator()
    sim.reset(lone_robot(theta=0.0, ball=(2000.0, 1500.0)), 1)
    sim.step({ROBOT: command("goto", target=(2000.0, 0.0, 0.0))})
    sim.step({})
    body = sim.snapshot().robots[0]
    assert (body.vx, body.vy) == pytest.approx((geometry.MAX_FORWARD_SPEED, 0.0), abs=1e-9)


def test_robots_stay_on_the_carpet() -> None:
    sim = FieldSimulator()
    sim.reset(lone_robot(x=2000.0, y=1000.0, ball=(0.0, 0.0)), 1)
    sim.step({ROBOT: command("walk", vx=300.0, vy=200.0)})
    for _ in range(100):
        sim.step({})
    x, y, _ = sim.percept(ROBOT).pose
    assert x <= geometry.CARPET_HALF_X - geometry.ROBOT_LENGTH / 2 + 1.0
    assert y <= geometry.CARPET_HALF_Y - geometry.ROBOT_WIDTH / 2 + 1.0


def test_a_robot_pushes_a_ball_in_its_way() -> None:
    sim = FieldSimulator()
    sim.reset(lone_robot(ball=(-700.0, 0.0)), 1)
    sim.step({ROBOT: command("walk", vx=300.0)})
    for _ in range(19):
        sim.step({})
    ball = sim.snapshot().ball
    robot_x = sim.percept(ROBOT).pose[0]
    # Ahead of the chest, give or take the solver's contact slop.
    assert ball.x >= robot_x + geometry.HOLD_DISTANCE - 5.0
    assert ball.x > -700.0
    assert ball.y == pytest.approx(0.0, abs=1e-6)


# --- grab, release, kick -------------------------------------------------------------


@pytest.mark.parametrize("probability", [0.0, 0.15, 0.5, 1.0], ids=lambda p: f"p={p:g}")
def test_grab_failure_rate_is_within_binomial_tolerance(probability: float) -> None:
    attempts = 2000
    sim = FieldSimulator(profile=no_grab_pauses().profile, grab_failure_probability=probability)
    sim.reset(lone_robot(), 42)
    failures = 0
    for _ in range(attempts):
        events = sim.step({ROBOT: command("grab")})
        kinds = [e.kind for e in events]
        assert kinds in (["grab"], ["grab_failed"])
        if kinds == ["grab_failed"]:
            assert events[0].detail == "slipped"
            failures += 1
        else:
            assert [e.kind for e in sim.step({ROBOT: command("release")})] == ["release"]
    tolerance = 4 * math.sqrt(probability * (1 - probability) / attempts)
    assert abs(failures / attempts - probability) <= tolerance


def test_a_grab_out_of_reach_fails_without_drawing() -> None:
    sim = FieldSimulator(grab_failure_probability=0.0)
    reach = geometry.HOLD_DISTANCE + geometry.GRAB_REACH
    sim.reset(lone_robot(ball=(-1000.0 + reach + 1.0, 0.0)), 1)
    events = sim.step({ROBOT: command("grab")})
    assert [(e.kind, e.detail) for e in events] == [("grab_failed", "out of reach")]
    assert sim.holder is None


def test_a_grab_at_the_edge_of_reach_succeeds() -> None:
    sim = FieldSimulator(grab_failure_probability=0.0)
    reach = geometry.HOLD_DISTANCE + geometry.GRAB_REACH
    sim.reset(lone_robot(ball=(-1000.0 + reach - 0.5, 0.0)), 1)
    assert [e.kind for e in sim.step({ROBOT: command("grab")})] == ["grab"]


def test_a_kick_needs_the_ball_in_reach() -> None:
    sim = FieldSimulator()
    sim.reset(lone_robot(ball=(0.0, 0.0)), 1)
    assert sim.step({ROBOT: command("kick", kick="forward")}) == []
    assert sim.snapshot().ball.vx == 0.0


def test_kicking_a_held_ball_lets_go_of_it() -> None:
    sim = FieldSimulator(grab_failure_probability=0.0)
    sim.reset(lone_robot(), 1)
    sim.step({ROBOT: command("grab")})
    events = sim.step({ROBOT: command("kick", kick="pass", kick_distance=800.0)})
    assert [(e.kind, e.robot, e.detail) for e in events] == [("kick", ROBOT, "pass")]
    assert sim.holder is None
    assert not sim.percept(ROBOT).holding_ball
    assert sim.snapshot().ball.vx > 0.0


def test_one_shot_actions_leave_the_robot_standing() -> None:
    sim = FieldSimulator(grab_failure_probability=0.0)
    sim.reset(lone_robot(ball=(1000.0, 0.0)), 1)
    sim.step({ROBOT: command("walk", vx=300.0)})
    sim.step({ROBOT: command("grab")})
    before = sim.percept(ROBOT).pose
    sim.step({})
    assert sim.percept(ROBOT).pose == pytest.approx(before)


def test_another_robot_can_take_a_held_ball() -> None:
    spec = ScenarioSpec(
        "steal",
        (-1000.0 + geometry.HOLD_DISTANCE, 0.0),
        (
            StartPose(ROBOT, -1000.0, 0.0, 0.0),
            StartPose("defend-1", -1000.0 + 2 * geometry.HOLD_DISTANCE, 0.0, math.pi),
        ),
    )
    sim = FieldSimulator(grab_failure_probability=0.0, steal_probability=1.0)
    sim.reset(spec, 1)
    sim.step({ROBOT: command("grab")})
    events = sim.step({"defend-1": command("grab", "defend-1")})
    # The ball, now at the defender's chest, is pressed against the attacker's: a touch.
    assert [(e.kind, e.robot, e.detail) for e in events] == [
        ("grab", "defend-1", "from attack-1"),
        ("touch", "attack-1", ""),
    ]
    assert sim.holder == "defend-1"
    assert sim.percept("defend-1").holding_ball
    assert not sim.percept(ROBOT).holding_ball


def test_a_carried_ball_bumps_into_other_robots_and_pushes_them() -> None:
    spec = ScenarioSpec(
        "blocked",
        (-1000.0 + geometry.HOLD_DISTANCE + 2.0, 0.0),
        (StartPose(ROBOT, -1000.0, 0.0, 0.0), StartPose("defend-1", -400.0, 0.0, math.pi / 2)),
    )
    sim = FieldSimulator(profile=no_grab_pauses().profile, grab_failure_probability=0.0)
    sim.reset(spec, 1)
    sim.step({ROBOT: command("grab")})
    events = sim.step({ROBOT: command("walk", vx=200.0)})
    for _ in range(30):
        events += sim.step({})
    assert [(e.kind, e.robot) for e in events] == [("touch", "defend-1")]
    world = sim.snapshot()
    defender = world.robots[1]
    # The ball stays against the defender's flank, and the two robots push each other: the
    # attacker walks on, slower, shoving the defender (who wants to stand) before it.
    defender_flank = defender.x - geometry.ROBOT_WIDTH / 2
    assert world.ball.x + geometry.BALL_RADIUS == pytest.approx(defender_flank, abs=1.0)
    assert 0.0 < defender.vx < 200.0
    assert defender.vx == pytest.approx(world.robots[0].vx)
    assert sim.holder == ROBOT


def test_letting_go_is_not_a_touch() -> None:
    sim = FieldSimulator(grab_failure_probability=0.0)
    sim.reset(lone_robot(), 1)
    events = sim.step({ROBOT: command("grab")})
    events += sim.step({ROBOT: command("release")})
    for _ in range(10):
        events += sim.step({})
    assert [e.kind for e in events] == ["grab", "release"]
    release = events[1]
    assert (release.x, release.y) == pytest.approx(
        (-1000.0 + geometry.HOLD_DISTANCE + RELEASE_GAP, 0.0)
    )


# --- percepts ------------------------------------------------------------------------


def test_a_percept_tells_the_truth_by_default() -> None:
    sim = FieldSimulator()
    sim.reset(load_scenario("3"), 5, trial=12)
    view = sim.percept("attack-2")
    assert view == Percept(
        sender="field_sim",
        time=0.0,
        tick=0,
        trial=12,
        robot="attack-2",
        pose=(650.0, -900.0, 0.0),
        ball=view.ball,
        holding_ball=False,
        opponents=(
            RobotReport("defend-1", 1650.0, 0.0, math.pi),
            RobotReport("defend-2", 2530.0, 0.0, math.pi),
        ),
        playing=True,
    )
    assert (view.ball.x, view.ball.y, view.ball.vx, view.ball.vy, view.ball.seen) == (
        1000.0,
        0.0,
        0.0,
        0.0,
        True,
    )
    assert sim.percept("attack-2") is view
    sim.step({})
    later = sim.percept("attack-2")
    assert later.tick == 1
    assert later.time == pytest.approx(0.1)


class ShiftedPose:
    """A noise model that misplaces the robot by a normal draw in x."""

    def perceive(self, truth: Percept, rng: np.random.Generator) -> Percept:
        x, y, theta = truth.pose
        return dataclasses.replace(truth, pose=(x + float(rng.normal(0.0, 50.0)), y, theta))


def test_noise_comes_from_its_own_stream_and_never_moves_the_world() -> None:
    def play(noise: ShiftedPose | None) -> tuple[WorldSnapshot, list[float]]:
        sim = FieldSimulator(noise=noise)
        sim.reset(lone_robot(), 9)
        seen = []
        for tick in range(30):
            seen.append(sim.percept(ROBOT).pose[0])
            action = command("kick", kick="forward") if tick == 3 else command("walk", vx=100.0)
            sim.step({ROBOT: action})
        return sim.snapshot(), seen

    quiet, truth = play(None)
    noisy, believed = play(ShiftedPose())
    _, believed_again = play(ShiftedPose())
    assert noisy == quiet
    assert believed == believed_again
    assert believed != truth


# --- errors --------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("commands", "message"),
    [
        ({"attack-9": command("stop", "attack-9")}, "command for unknown robot 'attack-9'"),
        (
            {ROBOT: command("dance")},
            "command for attack-1: unknown action 'dance' "
            "(expected one of goto, grab, kick, release, stop, walk)",
        ),
        (
            {ROBOT: command("kick", kick="chip")},
            "command for attack-1: unknown kick 'chip' (expected one of forward, left, right, pass)",
        ),
        (
            {ROBOT: command("kick", kick=None)},
            "command for attack-1: unknown kick None (expected one of forward, left, right, pass)",
        ),
        (
            {ROBOT: command("kick", kick="pass", kick_distance=math.inf)},
            "command for attack-1: kick_distance must be a finite number, got inf",
        ),
        (
            {ROBOT: command("goto")},
            "command for attack-1: goto needs a target (x, y, theta) of finite numbers, got None",
        ),
        (
            {ROBOT: command("goto", target=(1.0, 2.0))},
            "command for attack-1: goto needs a target (x, y, theta) of finite numbers, "
            "got (1.0, 2.0)",
        ),
        (
            {ROBOT: command("goto", target=(1.0, 2.0, 0.0), believed=(1.0, math.nan, 0.0))},
            "command for attack-1: believed must be a pose (x, y, theta) of finite numbers, "
            "got (1.0, nan, 0.0)",
        ),
        (
            {ROBOT: command("walk", vx=math.nan)},
            "command for attack-1: vx must be a finite number, got nan",
        ),
        (
            {ROBOT: command("walk", omega="fast")},
            "command for attack-1: omega must be a finite number, got 'fast'",
        ),
    ],
    ids=[
        "unknown-robot",
        "unknown-action",
        "unknown-kick",
        "kick-without-type",
        "infinite-pass",
        "goto-without-target",
        "goto-short-target",
        "goto-nan-belief",
        "nan-rate",
        "rate-not-a-number",
    ],
)
def test_a_bad_command_is_refused_whole_with_one_line(
    commands: dict[str, MotorCommand], message: str
) -> None:
    sim = FieldSimulator()
    sim.reset(lone_robot(), 1)
    before = sim.snapshot()
    with pytest.raises(CommandError) as raised:
        sim.step({ROBOT: command("walk", vx=300.0), **commands})
    assert str(raised.value) == message
    assert sim.snapshot() == before


@pytest.mark.parametrize(
    ("spec", "seed", "error", "message"),
    [
        (lone_robot(), -1, FieldSimError, "seed must be a non-negative integer, got -1"),
        (lone_robot(), 1.5, FieldSimError, "seed must be a non-negative integer, got 1.5"),
        (
            ScenarioSpec(
                "twins", (0.0, 0.0), (StartPose(ROBOT, 0, 500, 0), StartPose(ROBOT, 0, -500, 0))
            ),
            1,
            ScenarioError,
            "scenario 'twins': robot 'attack-1' appears twice",
        ),
        (
            ScenarioSpec("who", (0.0, 0.0), (StartPose("referee-1", 0, 500, 0),)),
            1,
            ScenarioError,
            "scenario 'who': robot name 'referee-1' is not '<attack|defend>-<n>'",
        ),
        (
            ScenarioSpec("far", (3100.0, 0.0), ()),
            1,
            ScenarioError,
            "scenario 'far': ball at (3100, 0) is outside the carpet (|x| <= 3000, |y| <= 2000)",
        ),
        (
            ScenarioSpec("lost", (0.0, 0.0), (StartPose(ROBOT, 0, math.nan, 0),)),
            1,
            ScenarioError,
            "scenario 'lost': robot 'attack-1' needs a finite pose",
        ),
    ],
    ids=[
        "negative-seed",
        "float-seed",
        "duplicate-robot",
        "bad-name",
        "ball-off-carpet",
        "nan-pose",
    ],
)
def test_a_bad_reset_is_refused_with_one_line(
    spec: ScenarioSpec, seed: int, error: type[Exception], message: str
) -> None:
    sim = FieldSimulator()
    with pytest.raises(error) as raised:
        sim.reset(spec, seed)
    assert str(raised.value) == message


def test_the_world_must_be_reset_before_use() -> None:
    sim = FieldSimulator()
    for use in (lambda: sim.step({}), sim.snapshot, lambda: sim.percept(ROBOT)):
        with pytest.raises(FieldSimError) as raised:
            use()
        assert str(raised.value) == "the world has not been reset to a scenario yet"


def test_a_percept_for_an_unknown_robot_is_refused() -> None:
    sim = FieldSimulator()
    sim.reset(lone_robot(), 1)
    with pytest.raises(FieldSimError) as raised:
        sim.percept("defend-2")
    assert str(raised.value) == "no robot named 'defend-2' in this scenario"


def test_a_grab_probability_outside_zero_one_is_refused() -> None:
    with pytest.raises(
        FieldSimError, match=r"^grab_failure_probability must be in \[0, 1\], got 1.5$"
    ):
        FieldSimulator(grab_failure_probability=1.5)


def test_exact_kick_model_can_be_injected() -> None:
    sim = FieldSimulator(kick_model=KickModel(spread=0.0))
    sim.reset(lone_robot(), 1)
    sim.step({ROBOT: command("kick", kick="forward")})
    ball = sim.snapshot().ball
    assert ball.vy == 0.0
    model = KickModel()  # ten substeps of the carpet's slowing after the launch
    assert ball.vx == pytest.approx(
        model.launch_speed(1800.0) - model.deceleration * model.substep * 10
    )


def test_a_held_ball_is_taken_only_with_the_steal_probability() -> None:
    spec = ScenarioSpec(
        "steal",
        (-1000.0 + geometry.HOLD_DISTANCE, 0.0),
        (
            StartPose(ROBOT, -1000.0, 0.0, 0.0),
            StartPose("defend-1", -1000.0 + 2 * geometry.HOLD_DISTANCE, 0.0, math.pi),
        ),
    )
    p, n, taken = 0.3, 1000, 0
    for seed in range(n):
        sim = FieldSimulator(grab_failure_probability=0.0, steal_probability=p)
        sim.reset(spec, seed)
        sim.step({ROBOT: command("grab")})
        events = sim.step({"defend-1": command("grab", "defend-1")})
        taken += sim.holder == "defend-1"
        if sim.holder == ROBOT:
            assert ("grab_failed", "defend-1", "attack-1 holds it") in [
                (e.kind, e.robot, e.detail) for e in events
            ]
    assert abs(taken / n - p) <= 4 * math.sqrt(p * (1 - p) / n)


def test_a_robot_lets_the_ball_go_at_the_ball_holding_limit() -> None:
    sim = FieldSimulator(grab_failure_probability=0.0)
    sim.reset(lone_robot(), 1)
    events = sim.step({ROBOT: command("grab")})
    limit = sim.profile.grab.hold_limit
    ticks = round(limit / geometry.CONTROL_PERIOD)
    for _ in range(ticks - 1):
        events += sim.step({})
    assert sim.holder == ROBOT
    events += sim.step({})
    assert [(e.kind, e.detail) for e in events] == [("grab", ""), ("release", "held too long")]
    assert sim.holder is None
    # And it may not grab it straight back: its next grab waits as after a failed one.
    assert sim.step({ROBOT: command("grab")}) == []


def test_a_failed_grab_is_a_motion_the_robot_must_finish_before_the_next() -> None:
    sim = FieldSimulator(grab_failure_probability=1.0)
    sim.reset(lone_robot(), 1)
    retry = sim.profile.grab.retry
    assert [e.detail for e in sim.step({ROBOT: command("grab")})] == ["slipped"]
    waited = [sim.step({ROBOT: command("grab")}) for _ in range(round(retry / 0.1) - 1)]
    assert waited == [[]] * (round(retry / 0.1) - 1)
    assert [e.detail for e in sim.step({ROBOT: command("grab")})] == ["slipped"]


def test_the_percepts_and_the_frame_of_a_tick_tell_the_same_poses() -> None:
    sim = FieldSimulator()
    sim.reset(load_scenario("3"), 4)
    walk = {
        name: MotorCommand(sender=name, time=0.0, tick=0, action="walk", vx=120.0, omega=0.4)
        for name in sim.robots
    }
    for _ in range(3):
        sim.step(walk)
    frame = sim.frame()
    truth = {
        name: frame.poses[3 * index : 3 * index + 3] for index, name in enumerate(frame.robots)
    }
    for name in sim.robots:
        percept = sim.percept(name)
        assert percept.pose == truth[name]
        assert {(r.name, r.x, r.y, r.theta) for r in percept.opponents} == {
            (other, *truth[other])
            for other in sim.robots
            if other.split("-")[0] != name.split("-")[0]
        }
        assert (percept.ball.x, percept.ball.y) == frame.ball
    sim.step(walk)
    moved = sim.frame()
    assert moved.tick == frame.tick + 1
    first = moved.robots.index("attack-1")
    now, before = moved.poses[3 * first : 3 * first + 3], frame.poses[3 * first : 3 * first + 3]
    assert sim.percept("attack-1").pose == now != before
