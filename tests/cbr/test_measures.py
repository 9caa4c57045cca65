from __future__ import annotations

import itertools
import math

import pytest

from cbr.measures import (
    ball_similarity,
    correspondence,
    gaussian,
    interval,
    path_blocker,
    restrictions,
)
from cbr.model import Problem
from field_sim.geometry import THRESHOLD, Segment
from tests.cbr.conftest import make_case


@pytest.mark.parametrize(
    ("dx", "dy"),
    [(450.0, 0.0), (0.0, 250.0), (-450.0, 0.0), (450 * math.cos(1.0), 250 * math.sin(1.0))],
    ids=["x-radius", "y-radius", "negative-x", "on-ellipse"],
)
def test_gaussian_is_exp_minus_one_on_the_scope_ellipse(dx: float, dy: float) -> None:
    # Paper Fig. 4: tau_x = 450, tau_y = 250; the solid ellipse is G = 0.367.
    value = gaussian(dx, dy, 450.0, 250.0)
    assert value == pytest.approx(math.exp(-1.0), rel=1e-12)
    assert value > THRESHOLD


def test_gaussian_is_one_at_the_centre_and_falls_off() -> None:
    assert gaussian(0.0, 0.0, 450.0, 250.0) == 1.0
    assert gaussian(460.0, 0.0, 450.0, 250.0) < THRESHOLD


def test_ball_similarity_uses_the_case_scope() -> None:
    case = make_case(ball=(1000.0, 200.0), scope=(400.0, 200.0))
    assert ball_similarity((1400.0, 200.0), case) == pytest.approx(math.exp(-1.0))
    assert ball_similarity((1000.0, 400.0), case) == pytest.approx(math.exp(-1.0))


def test_fig6_trapezoid_sum_and_max_choose_differently_and_sum_is_used() -> None:
    # Robots 1 and 2, adapted positions A and B: a = |1A| = 100, b = |2B| = 1300,
    # diagonals D1 = |1B| = D2 = |2A| = 860 are shorter than b, but a + b < D1 + D2.
    a_pos, b_pos = (100.0, 0.0), (700.0, 500.0)
    robots = {"1": (0.0, 0.0), "2": (-600.0, 500.0)}
    case = make_case(robots=(a_pos, b_pos))
    problem = Problem.of("yellow", (0.0, 0.0), robots)
    by_max = min(
        itertools.permutations(["1", "2"]),
        key=lambda order: max(
            math.dist(robots[r], t) for r, t in zip(order, (a_pos, b_pos), strict=True)
        ),
    )
    assert by_max == ("2", "1")  # the max criterion crosses the paths
    found = correspondence(case, problem)
    assert found is not None
    assert found.as_dict() == {"1": 0, "2": 1}
    assert found.cost == pytest.approx(1400.0)


def test_correspondence_rejects_a_robot_farther_than_1500() -> None:
    case = make_case(robots=((-800.0, 0.0), (0.0, 1400.0)))
    near = Problem.of("yellow", (0.0, 0.0), {"1": (-800.0, 0.0), "2": (0.0, -100.0)})
    far = Problem.of("yellow", (0.0, 0.0), {"1": (-800.0, 0.0), "2": (0.0, -101.0)})
    matched = correspondence(case, near)
    assert matched is not None and matched.cost == pytest.approx(1500.0)
    assert correspondence(case, far) is None


def test_correspondence_needs_enough_robots() -> None:
    case = make_case(robots=((-200.0, 0.0), (0.0, 500.0)))
    assert correspondence(case, Problem.of("yellow", (0.0, 0.0), {"1": (0.0, 0.0)})) is None


@pytest.mark.parametrize("seed", range(20), ids=lambda s: f"seed{s}")
def test_assignment_solver_matches_enumeration_for_five_robots(seed: int) -> None:
    import numpy as np

    rng = np.random.default_rng(seed)
    offsets = [tuple(map(float, p)) for p in rng.uniform(-900, 900, size=(5, 2))]
    team = {str(i): tuple(map(float, p)) for i, p in enumerate(rng.uniform(-900, 900, size=(6, 2)))}
    case = make_case(robots=offsets)  # type: ignore[arg-type]
    problem = Problem.of("yellow", (0.0, 0.0), team)  # type: ignore[arg-type]
    best = math.inf
    for choice in itertools.permutations(sorted(team), 5):
        legs = [math.dist(team[r], offsets[k]) for k, r in enumerate(choice)]
        if max(legs) <= 1500:
            best = min(best, sum(legs))
    found = correspondence(case, problem)
    if best == math.inf:
        assert found is None
    else:
        assert found is not None and found.cost == pytest.approx(best)


# Paper Fig. 7: rmin = 100, rmax = 300, l = 500.
FIG7 = Segment((0.0, 0.0), (500.0, 0.0), 100.0, 300.0)


@pytest.mark.parametrize(
    ("point", "expected"),
    [
        ((0.0, 100.0), math.exp(-1.0)),
        ((0.0, -100.0), math.exp(-1.0)),
        ((500.0, 300.0), math.exp(-1.0)),
        ((250.0, 200.0), math.exp(-1.0)),
        ((250.0, 0.0), 1.0),
        ((-1.0, 0.0), 0.0),
        ((501.0, 0.0), 0.0),
    ],
    ids=["rmin", "rmin-below", "rmax", "middle-radius", "axis", "behind-start", "past-end"],
)
def test_fig7_membership(point: tuple[float, float], expected: float) -> None:
    assert FIG7.membership(*point) == pytest.approx(expected, abs=1e-12)


def test_membership_is_rotation_invariant() -> None:
    turned = Segment((0.0, 0.0), (0.0, 500.0), 100.0, 300.0)
    assert turned.membership(-300.0, 500.0) == pytest.approx(math.exp(-1.0))


def test_path_blocker_finds_an_opponent_on_the_pass_line() -> None:
    case = make_case(path=[Segment((0.0, 0.0), (1000.0, 0.0), 100.0, 300.0)])
    on_line = Problem.of("yellow", (500.0, 500.0), {"1": (0.0, 0.0)}, [(1000.0, 520.0)])
    beside = Problem.of("yellow", (500.0, 500.0), {"1": (0.0, 0.0)}, [(1000.0, 900.0)])
    blocker = path_blocker(case, on_line)
    assert blocker is not None and blocker.segment == 0 and blocker.opponent == (1000.0, 520.0)
    assert path_blocker(case, beside) is None


def test_restrictions_count_regions_not_opponents() -> None:
    case = make_case(
        opponents=[((500.0, 0.0), (300.0, 300.0)), ((0.0, 800.0), (200.0, 200.0))],
    )
    two_in_one = Problem.of("yellow", (0.0, 0.0), {"1": (0.0, 0.0)}, [(500.0, 0.0), (600.0, 0.0)])
    both = Problem.of("yellow", (0.0, 0.0), {"1": (0.0, 0.0)}, [(500.0, 0.0), (0.0, 850.0)])
    none = Problem.of("yellow", (0.0, 0.0), {"1": (0.0, 0.0)}, [(-500.0, 0.0)])
    assert restrictions(case, two_in_one) == 1
    assert restrictions(case, both) == 2
    assert restrictions(case, none) == 0


@pytest.mark.parametrize(
    ("similarity", "expected"),
    [(1.0, "H"), (0.8, "H"), (0.7999, "h"), (0.6, "h"), (0.5999, "l"), (0.4, "l"), (0.39, "L")],
    ids=["one", "H-edge", "below-H", "h-edge", "below-h", "l-edge", "L"],
)
def test_similarity_intervals(similarity: float, expected: str) -> None:
    assert interval(similarity) == expected
