"""What a retrieval returns, and the ranking both engines share (paper §4.4, Algorithm 2)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Protocol

from cbr.measures import INTERVALS, Correspondence, adapted_positions, correspondence
from cbr.model import Case, Problem, Vec


@dataclass(frozen=True)
class Candidate:
    """A case that passed the filter of Algorithm 1, with the measures that rank it."""

    case: Case
    similarity: float
    cost: float
    restrictions: int
    interval: str

    @property
    def id(self) -> str:
        return self.case.id

    @property
    def teammates(self) -> int:
        return self.case.teammates


def rank_key(candidate: Candidate) -> tuple[int, int, int, float, str]:
    """Best first: more restrictions, more robots, better interval, lower cost, then id."""
    return (
        -candidate.restrictions,
        -candidate.teammates,
        INTERVALS.index(candidate.interval),
        candidate.cost,
        candidate.id,
    )


@dataclass(frozen=True)
class Retrieval:
    """The ranked candidates; the first is the retrieved case, played by `correspondence`."""

    candidates: Sequence[Candidate]
    correspondence: dict[str, int] = field(default_factory=dict)
    adapted: dict[str, Vec] = field(default_factory=dict)

    @property
    def retrieved(self) -> Candidate | None:
        return self.candidates[0] if self.candidates else None


def finish(
    problem: Problem,
    ranked: Sequence[Candidate],
    matchings: Mapping[str, Correspondence] | None = None,
) -> Retrieval:
    """Attach the retrieved case's correspondence (from `matchings` if already known) and
    adapted positions."""
    if not ranked:
        return Retrieval(())
    best = ranked[0]
    known = matchings.get(best.id) if matchings else None
    matching = known or correspondence(best.case, problem)
    assert matching is not None, "a candidate always has a correspondence"
    roles = matching.as_dict()
    targets = adapted_positions(best.case, problem.ball)
    return Retrieval(ranked, roles, {robot: targets[role] for robot, role in roles.items()})


class Retriever(Protocol):
    def retrieve(self, problem: Problem) -> Retrieval: ...
