"""The brain's filtered estimates: exact without noise, much better than a sample with it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from agents.estimate import BallFilter, NoiseLevel, OpponentFilter, PoseFilter
from bus.messages import Abort, BallPercept, MotorCommand, RobotReport
from field_sim.geometry import CONTROL_PERIOD, goto_rates, wrap_angle
from field_sim.motion import target_from_belief
from tests.agents.harness import Team

DT = 0.1


def rolling(tick: int) -> BallPercept:
    """A ball kicked at 1500 mm/s along +x at tick 0, slowing at the carpet's 800 mm/s²."""
    t = tick * DT
    speed = max(0.0, 1500.0 - 800.0 * t)
    x = 1500.0 * t - 400.0 * t * t if speed > 0 else 1500.0**2 / 1600.0
    return BallPercept(x, 100.0, speed, 0.0, True)


def test_without_noise_the_ball_estimate_is_the_percept_exactly() -> None:
    ball = BallFilter()
    for tick in range(40):
        seen = rolling(tick) if tick != 20 else BallPercept(3000.0, -500.0, 0.0, 0.0, True)
        estimate = ball.update(seen, tick * DT)
        assert (estimate.position, estimate.velocity) == ((seen.x, seen.y), (seen.vx, seen.vy))
        assert (estimate.sigma, estimate.seen, estimate.age) == (0.0, True, 0.0)


def test_without_noise_the_pose_estimate_is_the_pose_exactly() -> None:
    pose = PoseFilter()
    for tick in range(40):
        # Walking and turning through the ±π seam.
        truth = (-1000.0 + 30.0 * tick, 5.0 * tick, wrap_angle(3.0 + 0.08 * tick))
        estimate = pose.update(truth, tick * DT)
        assert estimate.pose == truth and (estimate.sigma, estimate.heading_sigma) == (0.0, 0.0)


@pytest.mark.parametrize("sigma", [100.0, 250.0], ids=["100mm", "250mm"])
def test_the_noise_level_is_measured_from_the_stream(sigma: float) -> None:
    rng = np.random.default_rng(3)
    level = NoiseLevel(floor=10.0, median_per_sigma=math.sqrt(6.0) * math.sqrt(2 * math.log(2)))
    estimates = []
    for tick in range(400):
        level.add(tick * DT, tuple(rng.normal(0.0, sigma, 2)))
        estimates.append(level.sigma)
    assert estimates[:4] == [0.0] * 4  # not enough samples yet: no noise assumed
    assert abs(np.mean(estimates[50:]) / sigma - 1.0) < 0.1


@pytest.mark.parametrize(
    ("sigma", "seed"),
    [(250.0, 5), (100.0, 1), (100.0, 2), (100.0, 3)],
    ids=["250mm-seed5", "100mm-seed1", "100mm-seed2", "100mm-seed3"],
)
def test_a_noisy_still_ball_is_known_four_times_better_than_one_sample(
    sigma: float, seed: int
) -> None:
    # Its percept says it is at rest, so only a push could move it: the filter averages.
    rng = np.random.default_rng(seed)
    ball = BallFilter()
    errors, sigmas = [], []
    for tick in range(200):
        x, y = rng.normal(0.0, sigma, 2)
        estimate = ball.update(BallPercept(x, y, 0.0, 0.0, True), tick * DT)
        if tick >= 50:
            errors.append(math.hypot(*estimate.position))
            sigmas.append(estimate.sigma)
    rms = math.sqrt(np.mean(np.square(errors)) / 2.0)  # per axis, as σ is
    assert rms < sigma / 4.0
    # It says how good it is, erring on the safe side (its model lets the ball move).
    assert 1.0 < np.mean(sigmas) / rms < 2.0


@pytest.mark.parametrize("seed", [1, 2, 3, 4], ids=["seed1", "seed2", "seed3", "seed4"])
def test_the_samples_taken_before_the_noise_is_measured_are_not_trusted(seed: int) -> None:
    # The first few pass through as they are (no noise is known yet); once it is, the
    # estimate they made is one sample's worth, not exact: a stray one is soon forgotten.
    rng = np.random.default_rng(seed)
    ball = BallFilter()
    for tick in range(9):
        x, y = (400.0, 0.0) if tick == 3 else rng.normal(0.0, 100.0, 2)
        estimate = ball.update(BallPercept(x, y, 0.0, 0.0, True), tick * DT)
    assert math.hypot(*estimate.position) < 200.0


@pytest.mark.parametrize("seed", [1, 2, 4, 5], ids=["seed1", "seed2", "seed4", "seed5"])
def test_a_still_ball_that_is_kicked_is_followed_within_a_few_ticks(seed: int) -> None:
    # Its velocity changed: the prediction made with the old one doubts itself by as much.
    rng = np.random.default_rng(seed)
    ball = BallFilter()
    for tick in range(30):
        x, y = rng.normal(0.0, 100.0, 2)
        ball.update(BallPercept(x, y, 0.0, 0.0, True), tick * DT)
    errors = []
    for tick in range(1, 9):
        truth = rolling(tick)
        dx, dy = rng.normal(0.0, 100.0, 2)
        seen = BallPercept(truth.x + dx, truth.y + dy, truth.vx, truth.vy, True)
        estimate = ball.update(seen, 3.0 + tick * DT)
        errors.append(math.dist(estimate.position, (truth.x, truth.y)))
    assert np.mean(errors[2:]) < 100.0


def test_a_ball_unseen_at_first_is_estimated_from_its_first_sightings() -> None:
    rng = np.random.default_rng(6)
    ball = BallFilter()
    ball.update(BallPercept(0.0, 0.0, 0.0, 0.0, False, 0.0), 0.0)
    for tick in range(1, 60):
        x, y = rng.normal(500.0, 100.0, 2)
        estimate = ball.update(BallPercept(x, y, 0.0, 0.0, True), tick * DT)
    assert math.isfinite(estimate.sigma) and 0.0 < estimate.sigma < 50.0
    assert math.dist(estimate.position, (500.0, 500.0)) < 100.0


def test_a_missed_ball_rolls_on_in_the_estimate_and_grows_uncertain() -> None:
    rng = np.random.default_rng(8)
    ball = BallFilter()
    for tick in range(30):  # a still ball first: the filter learns the noise
        x, y = rng.normal(0.0, 100.0, 2)
        ball.update(BallPercept(x, y, 0.0, 0.0, True), tick * DT)
    settled = ball.update(BallPercept(0.0, 0.0, 1000.0, 0.0, True), 3.0)
    last = settled
    for tick in range(1, 9):  # 8 ticks unseen: the percept repeats the last sighting
        last = ball.update(BallPercept(0.0, 0.0, 1000.0, 0.0, False, tick * DT), 3.0 + tick * DT)
        assert last.sigma > settled.sigma and not last.seen
    assert last.age == pytest.approx(0.8)
    # 1000 mm/s slowing at 1800 mm/s² (the carpet's): it stops after 0.56 s, 278 mm on.
    assert last.position[0] - settled.position[0] == pytest.approx(277.8, abs=1.0)


def test_a_kicked_ball_is_followed_at_once_not_smoothed_away() -> None:
    rng = np.random.default_rng(9)
    ball = BallFilter()
    for tick in range(30):
        x, y = rng.normal(0.0, 100.0, 2)
        ball.update(BallPercept(x, y, 0.0, 0.0, True), tick * DT)
    # Grabbed and carried off 1.5 m between two ticks: far outside the prediction.
    estimate = ball.update(BallPercept(1500.0, 0.0, 0.0, 0.0, True), 3.0)
    assert estimate.position == (1500.0, 0.0)


def stop(tick: int) -> MotorCommand:
    return MotorCommand("attack-1", tick * DT, tick, "stop")


def turn(tick: int, omega: float) -> MotorCommand:
    return MotorCommand("attack-1", tick * DT, tick, "walk", omega=omega)


def test_a_noisy_still_pose_is_smoothed_and_its_heading_wraps() -> None:
    rng = np.random.default_rng(11)
    pose = PoseFilter()
    errors, headings = [], []
    for tick in range(200):
        dx, dy = rng.normal(0.0, 250.0, 2)
        theta = wrap_angle(math.pi + rng.normal(0.0, 0.1))
        estimate = pose.update((dx, dy, theta), tick * DT, stop(tick - 1) if tick else None)
        if tick >= 50:
            errors.append(math.hypot(*estimate.pose[:2]))
            headings.append(abs(wrap_angle(estimate.pose[2] - math.pi)))
    assert math.sqrt(np.mean(np.square(errors)) / 2.0) < 250.0 / 2.0
    # One raw sample is off by 0.08 rad on average; across the seam by 2π if it did not wrap.
    assert max(headings) < 0.3 and np.mean(headings) < 0.065


def _scrum(tick: int) -> tuple[float, float]:
    """Where a ball (or a robot) pushed back and forth in a scrum is at `tick`: jerks whose
    second differences read as 12 mm of noise, the most the simulator's scrums made."""
    return (
        1000.0 + 15.0 * math.sin(1.9 * tick) + 3.0 * tick,
        -200.0 + 10.0 * math.cos(2.3 * tick),
    )


def test_a_ball_pushed_about_in_a_scrum_is_no_noise_it_is_passed_through_exactly() -> None:
    ball = BallFilter()
    for tick in range(60):
        x, y = _scrum(tick)
        nx, ny = _scrum(tick + 1)
        seen = BallPercept(x, y, (nx - x) / DT, (ny - y) / DT, True)
        estimate = ball.update(seen, tick * DT)
        assert (estimate.position, estimate.sigma) == ((x, y), 0.0)


def test_an_opponent_pushed_about_in_a_scrum_is_no_noise_it_is_passed_through_exactly() -> None:
    opponents = OpponentFilter()
    for tick in range(60):
        x, y = _scrum(tick)
        report = RobotReport("defend-1", x, y, 0.0)
        assert opponents.update((report,), tick * DT) == [(x, y)]
        assert opponents.sigma == 0.0


def test_a_turning_robots_heading_is_no_noise_it_is_passed_through_exactly() -> None:
    # Turning on the spot at a rate that changes every tick (as a turn to the ball does):
    # the heading's second differences are large, but the command says the turn.
    pose = PoseFilter()
    theta, omega = 0.0, 0.0
    for tick in range(60):
        estimate = pose.update((100.0, 200.0, theta), tick * DT, turn(tick - 1, omega))
        assert estimate.pose == (100.0, 200.0, theta) and estimate.heading_sigma == 0.0
        omega = 2.0 * math.sin(0.7 * tick)  # rad/s, within the turn limit
        theta = wrap_angle(theta + omega * DT)


def _standing_error(commanded: bool, seed: int) -> tuple[float, float]:
    """The position error and σ after 2 s of walking then 1 s standing, 100 mm of noise."""
    rng = np.random.default_rng(seed)
    pose = PoseFilter()
    estimate = None
    for tick in range(30):
        x = min(tick, 20) * 30.0  # walks 600 mm at 300 mm/s, then stands
        command = stop(tick - 1) if commanded and tick > 20 else None
        sample = (x + rng.normal(0.0, 100.0), rng.normal(0.0, 100.0), 0.0)
        estimate = pose.update(sample, tick * DT, command)
    assert estimate is not None
    return math.dist(estimate.pose[:2], (600.0, 0.0)), estimate.sigma


def test_a_robot_that_says_it_stands_knows_where_it_stands_better_each_tick() -> None:
    told = [_standing_error(True, seed) for seed in range(200)]
    guessed = [_standing_error(False, seed) for seed in range(200)]
    rms_told = math.sqrt(np.mean([e * e for e, _ in told]) / 2.0)
    rms_guessed = math.sqrt(np.mean([e * e for e, _ in guessed]) / 2.0)
    assert rms_told < 0.75 * rms_guessed
    # Its σ says so, and stays honest (within a factor of 1.5 of the error it makes).
    sigma_told = float(np.mean([s for _, s in told]))
    assert sigma_told < float(np.mean([s for _, s in guessed]))
    assert 1 / 1.5 < sigma_told / rms_told < 1.5


def test_opponents_are_filtered_one_by_one_and_exact_without_noise() -> None:
    rng = np.random.default_rng(13)
    exact, noisy = OpponentFilter(), OpponentFilter()
    errors = []
    for tick in range(120):
        truth = (RobotReport("defend-1", 500.0 + 10.0 * tick, 0.0, 0.0),
                 RobotReport("defend-2", 2400.0, -100.0, 3.1))  # fmt: skip
        assert exact.update(truth, tick * DT) == [(r.x, r.y) for r in truth]
        seen = tuple(
            RobotReport(r.name, r.x + rng.normal(0.0, 100.0), r.y + rng.normal(0.0, 100.0), 0.0)
            for r in truth
        )
        estimates = noisy.update(seen, tick * DT)
        if tick >= 40:
            errors += [math.dist(e, (r.x, r.y)) for e, r in zip(estimates, truth, strict=True)]
    assert math.sqrt(np.mean(np.square(errors)) / 2.0) < 100.0 / 1.5


def _drift_aborts(filtered: bool, seed: int) -> list[str]:
    """15 s of a two-robot case waiting in ADAPT for its getter, the ball still, every robot
    seeing it with 250 mm of noise of its own each tick."""
    team = Team.of()
    if not filtered:
        for brain in team.brains.values():
            brain.ball_filter.noise.floor = math.inf  # a level never reached: raw samples
    rng = np.random.default_rng(seed)
    poses = {"attack-1": (-900.0, 0.0, 0.0), "attack-2": (300.0, 900.0, 0.0)}
    for _ in range(150):
        balls = {name: (rng.normal(0.0, 250.0), rng.normal(0.0, 250.0)) for name in poses}
        team.step(poses, (0.0, 0.0), opponents=[(500.0, 0.0)], balls=balls)
    return [m.reason for m in team.sent(Abort) if m.reason.startswith("ball ")]


@pytest.mark.parametrize("seed", [0, 1, 2], ids=["seed0", "seed1", "seed2"])
def test_with_250mm_of_noise_the_filter_keeps_the_case_the_raw_samples_abort(seed: int) -> None:
    assert _drift_aborts(filtered=True, seed=seed) == []
    assert len(_drift_aborts(filtered=False, seed=seed)) >= 20


def _walking_error(commanded: bool, seed: int) -> float:
    """The mean position error over 3 s of go-tos under 100 mm of noise (a new target every
    0.6 s, as a robot's plans change), the robot walked by the simulator's walk engine from
    where it believes it stands."""
    rng = np.random.default_rng(seed)
    pose = PoseFilter()
    true = (-1500.0, -500.0, 0.3)
    command: MotorCommand | None = None
    errors = []
    for tick in range(150):
        if tick % 30 == 0:
            target = (rng.uniform(-2000, 2000), rng.uniform(-1200, 1200), rng.uniform(-3, 3))
        sample = (true[0] + rng.normal(0.0, 100.0), true[1] + rng.normal(0.0, 100.0), true[2])
        estimate = pose.update(sample, tick * CONTROL_PERIOD, command if commanded else None)
        if tick >= 25:
            errors.append(math.dist(estimate.pose[:2], true[:2]))
        command = MotorCommand(
            "attack-1", tick * CONTROL_PERIOD, tick, "goto", target=target, believed=estimate.pose
        )
        goal = target_from_belief(target, estimate.pose, true)
        rates = goto_rates(true, goal, holding_ball=False)
        c, s = math.cos(true[2]), math.sin(true[2])
        true = (
            true[0] + (c * rates.vx - s * rates.vy) * CONTROL_PERIOD,
            true[1] + (s * rates.vx + c * rates.vy) * CONTROL_PERIOD,
            wrap_angle(true[2] + rates.omega * CONTROL_PERIOD),
        )
    return float(np.mean(errors))


def test_a_walking_robot_knows_where_it_is_from_the_walk_it_commanded() -> None:
    told = np.mean([_walking_error(True, seed) for seed in range(40)])
    guessed = np.mean([_walking_error(False, seed) for seed in range(40)])
    assert told < 0.8 * guessed  # 50 mm against 69
