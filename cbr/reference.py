"""The readable engine: Algorithms 1 and 2 of the paper, one case at a time.

It is the definition the fast engine (`cbr.fast`) is tested against, and it can say for
every case which test it failed and by how much (`explain`).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterable
from dataclasses import dataclass

from cbr.casebase import CaseBase
from cbr.measures import (
    COST_THRESHOLD,
    Correspondence,
    adapted_positions,
    ball_similarity,
    correspondence,
    interval,
    path_blocker,
    restrictions,
)
from cbr.model import Case, Problem
from cbr.retrieval import Candidate, Retrieval, finish, rank_key
from field_sim.geometry import THRESHOLD


@dataclass(frozen=True)
class Verdict:
    """Why a case is a candidate or not: the first failed test and the value that failed it."""

    case_id: str
    test: str  # "candidate", "ball", "robots", "cost" or "path"
    detail: str


class ReferenceRetriever:
    def __init__(self, case_base: CaseBase) -> None:
        self.case_base = case_base

    def is_candidate(self, problem: Problem, case: Case) -> Candidate | None:
        """Algorithm 1: ball within scope, every robot within reach, ball path free."""
        found = self.evaluate(problem, case)
        return found[0] if found else None

    def evaluate(self, problem: Problem, case: Case) -> tuple[Candidate, Correspondence] | None:
        """Algorithm 1, keeping the correspondence that the cost came from."""
        similarity = ball_similarity(problem.ball, case)
        if not similarity > THRESHOLD:
            return None
        matching = correspondence(case, problem)
        if matching is None:
            return None
        if path_blocker(case, problem) is not None:
            return None
        candidate = Candidate(
            case, similarity, matching.cost, restrictions(case, problem), interval(similarity)
        )
        return candidate, matching

    def retrieve(self, problem: Problem) -> Retrieval:
        """Algorithm 2: every case of the problem's defending goal, filtered, then ranked."""
        return self.rank(problem, self.case_base.for_goal(problem.defending_goal))

    def rank(self, problem: Problem, cases: Iterable[Case]) -> Retrieval:
        candidates = []
        matchings: dict[str, Correspondence] = {}
        for case in cases:
            found = self.evaluate(problem, case)
            if found is not None:
                candidates.append(found[0])
                matchings[case.id] = found[1]
        return finish(problem, sorted(candidates, key=rank_key), matchings)

    def explain(self, problem: Problem) -> list[Verdict]:
        return [_verdict(problem, c) for c in self.case_base.for_goal(problem.defending_goal)]


def _verdict(problem: Problem, case: Case) -> Verdict:
    similarity = ball_similarity(problem.ball, case)
    if not similarity > THRESHOLD:
        return Verdict(case.id, "ball", f"ball similarity {similarity:.3f} <= {THRESHOLD}")
    if case.teammates > len(problem.team):
        return Verdict(
            case.id, "robots", f"case needs {case.teammates} robots, team has {len(problem.team)}"
        )
    matching = correspondence(case, problem)
    if matching is None:
        targets = adapted_positions(case, problem.ball)
        best_worst_leg = min(
            max(math.dist(problem.team[r][1], t) for r, t in zip(choice, targets, strict=True))
            for choice in itertools.permutations(range(len(problem.team)), len(targets))
        )
        return Verdict(
            case.id,
            "cost",
            f"no matching with every robot within {COST_THRESHOLD:.0f} mm "
            f"(the best leaves one {best_worst_leg:.0f} mm from its adapted position)",
        )
    blocker = path_blocker(case, problem)
    if blocker is not None:
        ox, oy = blocker.opponent
        return Verdict(
            case.id,
            "path",
            f"opponent at ({ox:.0f}, {oy:.0f}) on ball-path segment {blocker.segment} "
            f"(membership {blocker.membership:.3f} > {THRESHOLD})",
        )
    return Verdict(
        case.id,
        "candidate",
        f"similarity {similarity:.3f}, cost {matching.cost:.0f}, "
        f"restrictions {restrictions(case, problem)}",
    )
