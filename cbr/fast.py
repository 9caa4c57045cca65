"""The fast engine: the same retrieval as `cbr.reference`, vectorised over the case base.

Per defending goal the cases are kept as struct-of-arrays sorted by ball x. A query
first cuts the slab of cases whose ball scope can reach the problem's ball (binary
search on x), then evaluates similarity, correspondence cost, free path and
restrictions for all survivors at once, and ranks them with one lexsort. When only a
handful of cases survive the similarity test, numpy's per-call overhead costs more than
it saves, so those go through the scalar measures the reference engine uses.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from functools import cache
from typing import overload

import numpy as np
from numpy.typing import NDArray

from cbr.casebase import CaseBase
from cbr.measures import COST_THRESHOLD, ENUMERATION_LIMIT, INTERVALS, correspondence
from cbr.model import Case, Problem
from cbr.reference import ReferenceRetriever
from cbr.retrieval import Candidate, Retrieval, finish
from field_sim.geometry import THRESHOLD

Floats = NDArray[np.float64]
Ints = NDArray[np.int64]

# sim > THRESHOLD  <=>  (dx/τx)² + (dy/τy)² < -ln(THRESHOLD): the slab half-width factor.
_REACH = math.sqrt(-math.log(THRESHOLD))
# Below this many similar cases the scalar measures are faster than array set-up.
SCALAR_CUTOFF = 12
_INTERVAL_EDGES = np.array([0.4, 0.6, 0.8])


class FastRetriever:
    def __init__(self, case_base: CaseBase, scalar_cutoff: int = SCALAR_CUTOFF) -> None:
        self.case_base = case_base
        self.scalar_cutoff = scalar_cutoff
        self._reference = ReferenceRetriever(case_base)
        self._index = {goal: _GoalIndex(case_base.for_goal(goal)) for goal in ("yellow", "cyan")}

    def retrieve(self, problem: Problem) -> Retrieval:
        index = self._index[problem.defending_goal]
        similar, similarity = index.similar(problem)
        if len(similar) <= self.scalar_cutoff:
            return self._reference.rank(problem, (index.cases[i] for i in similar))
        return finish(problem, index.rank(problem, similar, similarity))


class _GoalIndex:
    def __init__(self, cases: Sequence[Case]) -> None:
        order = sorted(range(len(cases)), key=lambda i: cases[i].ball[0])
        self.cases = [cases[i] for i in order]
        n = len(self.cases)
        self.ball = np.array([c.ball for c in self.cases], dtype=float).reshape(n, 2)
        self.scope = np.array([c.ball_scope for c in self.cases], dtype=float).reshape(n, 2)
        self.reach_x = float(self.scope[:, 0].max()) * _REACH * 1.000001 if n else 0.0
        self.robot_count = np.array([c.teammates for c in self.cases], dtype=np.int64)
        max_robots = int(self.robot_count.max()) if n else 0
        self.robots = np.zeros((n, max_robots, 2))
        for i, case in enumerate(self.cases):
            self.robots[i, : case.teammates] = case.robots
        max_regions = max((len(c.opponents) for c in self.cases), default=0)
        self.region_offset = np.zeros((n, max_regions, 2))
        self.region_scope = np.ones((n, max_regions, 2))
        self.region_valid = np.zeros((n, max_regions), dtype=bool)
        max_segments = max((len(c.ball_path) for c in self.cases), default=0)
        self.seg_start = np.zeros((n, max_segments, 2))
        self.seg_dir = np.zeros((n, max_segments, 2))
        self.seg_length = np.zeros((n, max_segments))
        self.seg_rmin = np.ones((n, max_segments))
        self.seg_rmax = np.ones((n, max_segments))
        for i, case in enumerate(self.cases):
            for j, region in enumerate(case.opponents):
                self.region_offset[i, j] = region.offset
                self.region_scope[i, j] = region.scope
                self.region_valid[i, j] = True
            for k, seg in enumerate(case.ball_path):
                dx, dy = seg.end[0] - seg.start[0], seg.end[1] - seg.start[1]
                length = math.hypot(dx, dy)
                self.seg_start[i, k] = seg.start
                self.seg_length[i, k] = length
                if length > 0:
                    self.seg_dir[i, k] = (dx / length, dy / length)
                self.seg_rmin[i, k], self.seg_rmax[i, k] = seg.rmin, seg.rmax
        ids = [c.id for c in self.cases]
        self.id_rank = np.empty(n, dtype=np.int64)
        self.id_rank[sorted(range(n), key=ids.__getitem__)] = np.arange(n)

    def similar(self, problem: Problem) -> tuple[Ints, Floats]:
        """Indices (and similarities) of the cases whose ball scope holds the problem's ball."""
        px = problem.ball[0]
        bx = self.ball[:, 0]
        lo = int(np.searchsorted(bx, px - self.reach_x, side="left"))
        hi = int(np.searchsorted(bx, px + self.reach_x, side="right"))
        d = (np.array(problem.ball) - self.ball[lo:hi]) / self.scope[lo:hi]
        sim = np.exp(-(d[:, 0] ** 2 + d[:, 1] ** 2))
        keep = np.flatnonzero(sim > THRESHOLD)
        return keep + lo, sim[keep]

    def rank(self, problem: Problem, idx: Ints, sim: Floats) -> RankedCandidates:
        ball = np.array(problem.ball)
        team = np.array([pos for _, pos in problem.team], dtype=float).reshape(-1, 2)
        cost = np.full(len(idx), np.inf)
        counts = self.robot_count[idx]
        for m in range(1, self.robots.shape[1] + 1):
            rows = np.flatnonzero(counts == m)
            if len(rows):
                cost[rows] = self._costs(idx[rows], m, ball, team, problem)
        ok = np.isfinite(cost)
        idx, sim, cost = idx[ok], sim[ok], cost[ok]
        if len(problem.opponents) and len(idx):
            opponents = np.array(problem.opponents, dtype=float)
            free = ~self._blocked(idx, ball, opponents)
            idx, sim, cost = idx[free], sim[free], cost[free]
            restrictions = self._restrictions(idx, ball, opponents)
        else:
            restrictions = np.zeros(len(idx), dtype=np.int64)
        code = 3 - np.searchsorted(_INTERVAL_EDGES, sim, side="right")
        order = np.lexsort((self.id_rank[idx], cost, code, -self.robot_count[idx], -restrictions))
        return RankedCandidates(
            self.cases, idx[order], sim[order], cost[order], restrictions[order], code[order]
        )

    def _costs(self, idx: Ints, m: int, ball: Floats, team: Floats, problem: Problem) -> Floats:
        n = len(team)
        if m > n:
            return np.full(len(idx), np.inf)
        if m > ENUMERATION_LIMIT:
            found = [correspondence(self.cases[int(i)], problem) for i in idx]
            return np.array([math.inf if c is None else c.cost for c in found])
        targets = ball + self.robots[idx, :m]  # (K, m, 2)
        diff = targets[:, :, None, :] - team[None, None, :, :]
        dist = np.sqrt(diff[..., 0] ** 2 + diff[..., 1] ** 2)  # (K, m, n)
        perms = _permutations(n, m)  # (P, m)
        legs = dist[:, np.arange(m)[None, :], perms]  # (K, P, m)
        feasible = (legs <= COST_THRESHOLD).all(axis=2)
        sums = np.where(feasible, legs.sum(axis=2), np.inf)
        result: Floats = sums.min(axis=1)
        return result

    def _blocked(self, idx: Ints, ball: Floats, opponents: Floats) -> NDArray[np.bool_]:
        start = ball + self.seg_start[idx]  # (K, S, 2)
        direction = self.seg_dir[idx]
        length = self.seg_length[idx]
        rel = opponents[None, None, :, :] - start[:, :, None, :]  # (K, S, O, 2)
        u = rel[..., 0] * direction[:, :, None, 0] + rel[..., 1] * direction[:, :, None, 1]
        v = -rel[..., 0] * direction[:, :, None, 1] + rel[..., 1] * direction[:, :, None, 0]
        safe_length = np.where(length > 0, length, 1.0)[:, :, None]
        rmin = self.seg_rmin[idx][:, :, None]
        rho = rmin + (self.seg_rmax[idx][:, :, None] - rmin) * u / safe_length
        inside = (u >= 0) & (u <= length[:, :, None]) & (length[:, :, None] > 0)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            mu = np.where(inside, np.exp(-((v / rho) ** 2)), 0.0)
        blocked = (mu > THRESHOLD).reshape(len(idx), -1).any(axis=1)
        return np.asarray(blocked, dtype=bool)

    def _restrictions(self, idx: Ints, ball: Floats, opponents: Floats) -> Ints:
        centre = ball + self.region_offset[idx]  # (K, R, 2)
        scope = self.region_scope[idx]
        d = (opponents[None, None, :, :] - centre[:, :, None, :]) / scope[:, :, None, :]
        g = np.exp(-(d[..., 0] ** 2 + d[..., 1] ** 2))  # (K, R, O)
        held = (g > THRESHOLD).any(axis=2) & self.region_valid[idx]
        result: Ints = held.sum(axis=1).astype(np.int64)
        return result


class RankedCandidates(Sequence[Candidate]):
    """Ranked candidates kept as arrays; a Candidate is built only when it is looked at,
    because a big base can have thousands of candidates and callers mostly want the first."""

    def __init__(
        self,
        cases: Sequence[Case],
        idx: Ints,
        sim: Floats,
        cost: Floats,
        restrictions: Ints,
        code: Ints,
    ) -> None:
        self._cases, self._idx, self._sim, self._cost = cases, idx, sim, cost
        self._restrictions, self._code = restrictions, code

    def __len__(self) -> int:
        return len(self._idx)

    @overload
    def __getitem__(self, k: int) -> Candidate: ...
    @overload
    def __getitem__(self, k: slice) -> list[Candidate]: ...
    def __getitem__(self, k: int | slice) -> Candidate | list[Candidate]:
        if isinstance(k, slice):
            return [self[i] for i in range(*k.indices(len(self)))]
        if k < 0:
            k += len(self)
        if not 0 <= k < len(self):
            raise IndexError(k)
        return Candidate(
            self._cases[int(self._idx[k])],
            float(self._sim[k]),
            float(self._cost[k]),
            int(self._restrictions[k]),
            INTERVALS[int(self._code[k])],
        )


@cache
def _permutations(n: int, m: int) -> Ints:
    return np.array(list(itertools.permutations(range(n), m)), dtype=np.int64).reshape(-1, m)
