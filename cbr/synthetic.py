"""Random case bases and problems: for scaling experiments, the engine property tests and
the retrieval benchmark. Seeded: the same generator state gives the same base."""

from __future__ import annotations

import numpy as np

from cbr.model import Action, Case, OpponentRegion, Problem, Vec
from field_sim.geometry import GOALS, Segment


def _vec(rng: np.random.Generator, low: float, high: float) -> Vec:
    x, y = rng.uniform(low, high, size=2)
    return (float(x), float(y))


def random_case(rng: np.random.Generator, number: int, spread: float = 2700.0) -> Case:
    robots = tuple(_vec(rng, -1200, 1200) for _ in range(int(rng.integers(1, 4))))
    ball = (float(rng.uniform(-spread, spread)), float(rng.uniform(-spread, spread) * 2 / 3))
    path = []
    start = (0.0, 0.0)
    for _ in range(int(rng.integers(0, 3))):
        end = _vec(rng, -2000, 2000)
        rmin = float(rng.uniform(50, 200))
        path.append(Segment(start, end, rmin, rmin + float(rng.uniform(0, 300))))
        start = end
    return Case(
        id=f"s{number:06d}",
        source=f"s{number:06d}",
        defending_goal=GOALS[int(rng.integers(0, 2))],
        ball=ball,
        ball_scope=(float(rng.uniform(300, 900)), float(rng.uniform(200, 600))),
        robots=robots,
        actions=tuple((Action("get_ball"),) for _ in robots),
        opponents=tuple(
            OpponentRegion(_vec(rng, -800, 800), (float(rng.uniform(150, 500)),) * 2)
            for _ in range(int(rng.integers(0, 3)))
        ),
        ball_path=tuple(path),
    )


def random_cases(rng: np.random.Generator, count: int, spread: float = 2700.0) -> list[Case]:
    return [random_case(rng, i, spread) for i in range(count)]


def random_problem(rng: np.random.Generator, spread: float = 2700.0, robots: int = 3) -> Problem:
    ball = (float(rng.uniform(-spread, spread)), float(rng.uniform(-spread, spread) * 2 / 3))
    team = {
        str(i + 1): (
            ball[0] + float(rng.uniform(-1000, 1000)),
            ball[1] + float(rng.uniform(-1000, 1000)),
        )
        for i in range(robots)
    }
    opponents = [
        (ball[0] + float(rng.uniform(-1500, 1500)), ball[1] + float(rng.uniform(-1500, 1500)))
        for _ in range(int(rng.integers(0, 4)))
    ]
    return Problem.of(GOALS[int(rng.integers(0, 2))], ball, team, opponents)
