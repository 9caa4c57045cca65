"""The paper's measures (§4.1–4.3) for one case against one problem, as plain Python.

Everything relative in a case is anchored at the *problem's* ball before it is compared:
adapted robot positions, opponent regions and ball-path segments (DESIGN.md §4).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

from cbr.model import Case, Problem, Vec
from field_sim.geometry import THRESHOLD, Segment

COST_THRESHOLD = 1500.0
# Matchings are enumerated up to this many case robots; beyond, an assignment solver.
ENUMERATION_LIMIT = 4


def gaussian(dx: float, dy: float, tx: float, ty: float) -> float:
    """G(x, y) = exp(-((x/τx)² + (y/τy)²)); equal to exp(-1) on the scope ellipse (Fig. 4)."""
    return math.exp(-((dx / tx) ** 2 + (dy / ty) ** 2))


def ball_similarity(problem_ball: Vec, case: Case) -> float:
    return gaussian(
        problem_ball[0] - case.ball[0], problem_ball[1] - case.ball[1], *case.ball_scope
    )


def anchor(offset: Vec, ball: Vec) -> Vec:
    return (ball[0] + offset[0], ball[1] + offset[1])


def adapted_positions(case: Case, problem_ball: Vec) -> tuple[Vec, ...]:
    return tuple(anchor(offset, problem_ball) for offset in case.robots)


def anchored_path(case: Case, problem_ball: Vec) -> tuple[Segment, ...]:
    return tuple(
        Segment(anchor(s.start, problem_ball), anchor(s.end, problem_ball), s.rmin, s.rmax)
        for s in case.ball_path
    )


@dataclass(frozen=True)
class Correspondence:
    """Which team robot plays which case role, and the summed distance (the cost)."""

    roles: tuple[tuple[str, int], ...]
    cost: float

    def as_dict(self) -> dict[str, int]:
        return dict(self.roles)


def correspondence(case: Case, problem: Problem) -> Correspondence | None:
    """The matching of case roles to team robots with the least summed distance, among
    those where every robot is within COST_THRESHOLD of its adapted position (§4.2).

    Ties go to the first matching in lexicographic order of (robot index per role), with
    robots sorted by id, so the answer is deterministic. None if no matching qualifies.
    """
    targets = adapted_positions(case, problem.ball)
    robots = problem.team
    if len(targets) > len(robots):
        return None
    if len(targets) == 1:  # the common single-robot case, without the enumeration machinery
        leg, robot = min((math.dist(pos, targets[0]), i) for i, (_, pos) in enumerate(robots))
        return Correspondence(((robots[robot][0], 0),), leg) if leg <= COST_THRESHOLD else None
    distances = [[math.dist(pos, target) for _, pos in robots] for target in targets]
    if len(targets) <= ENUMERATION_LIMIT:
        best: tuple[int, ...] | None = None
        best_cost = math.inf
        for choice in itertools.permutations(range(len(robots)), len(targets)):
            legs = [distances[role][robot] for role, robot in enumerate(choice)]
            if max(legs) > COST_THRESHOLD:
                continue
            cost = sum(legs)
            if cost < best_cost:
                best, best_cost = choice, cost
    else:
        best, best_cost = _assign(distances)
    if best is None:
        return None
    return Correspondence(
        tuple((robots[robot][0], role) for role, robot in enumerate(best)), best_cost
    )


def _assign(distances: Sequence[Sequence[float]]) -> tuple[tuple[int, ...] | None, float]:
    """Least-sum assignment with the threshold as a forbidden edge (many-robot teams)."""
    import numpy as np
    from scipy.optimize import linear_sum_assignment

    matrix = np.asarray(distances, dtype=float)
    forbidden = matrix > COST_THRESHOLD
    # A forbidden edge costs more than any feasible matching can, so the optimum avoids
    # it whenever a feasible matching exists.
    penalty = (COST_THRESHOLD + 1.0) * matrix.shape[0] * 2.0
    rows, cols = linear_sum_assignment(np.where(forbidden, penalty, matrix))
    if forbidden[rows, cols].any():
        return None, math.inf
    choice = tuple(int(c) for c in cols[np.argsort(rows)])
    return choice, sum(distances[role][robot] for role, robot in enumerate(choice))


@dataclass(frozen=True)
class Blocker:
    """The first opponent found on the ball path: which segment, where, and its µ."""

    segment: int
    opponent: Vec
    membership: float


def path_blocker(case: Case, problem: Problem) -> Blocker | None:
    """None if the ball path is free (§4.3.1): no opponent has µ > 0.367 on any segment."""
    bx, by = problem.ball
    for index, segment in enumerate(case.ball_path):
        for opponent in problem.opponents:
            # The segment anchored at the problem's ball, seen from the opponent: the same
            # as the ball-relative segment seen from the opponent's ball-relative position.
            mu = segment.membership(opponent[0] - bx, opponent[1] - by)
            if mu > THRESHOLD:
                return Blocker(index, opponent, mu)
    return None


def restrictions(case: Case, problem: Problem) -> int:
    """Opponent similarity (§4.3.2): how many of the case's regions hold an opponent."""
    count = 0
    for region in case.opponents:
        cx, cy = anchor(region.offset, problem.ball)
        if problem.opponents and any(
            gaussian(ox - cx, oy - cy, *region.scope) > THRESHOLD for ox, oy in problem.opponents
        ):
            count += 1
    return count


INTERVALS = ("H", "h", "l", "L")


def interval(similarity: float) -> str:
    """H = [0.8, 1], h = [0.6, 0.8), l = [0.4, 0.6), L = (0, 0.4)."""
    if similarity >= 0.8:
        return "H"
    if similarity >= 0.6:
        return "h"
    if similarity >= 0.4:
        return "l"
    return "L"
