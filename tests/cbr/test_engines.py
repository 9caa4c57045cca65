"""The fast engine returns what the reference engine returns, on random bases and problems."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cbr.casebase import CaseBase
from cbr.fast import FastRetriever
from cbr.model import Problem
from cbr.reference import ReferenceRetriever
from cbr.retrieval import Retrieval
from cbr.synthetic import random_cases, random_problem


def _assert_same(fast: Retrieval, reference: Retrieval) -> None:
    assert [(c.id, c.restrictions, c.teammates, c.interval) for c in fast.candidates] == [
        (c.id, c.restrictions, c.teammates, c.interval) for c in reference.candidates
    ]
    for f, r in zip(fast.candidates, reference.candidates, strict=True):
        assert f.similarity == pytest.approx(r.similarity, rel=1e-12)
        assert f.cost == pytest.approx(r.cost, rel=1e-9)
    assert fast.correspondence == reference.correspondence
    assert fast.adapted == reference.adapted


@settings(max_examples=150, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    size=st.integers(1, 400),
    spread=st.sampled_from([300.0, 1200.0, 2700.0]),
    robots=st.integers(1, 4),
)
def test_fast_engine_ranks_like_the_reference(
    seed: int, size: int, spread: float, robots: int
) -> None:
    rng = np.random.default_rng(seed)
    base = CaseBase(random_cases(rng, size, spread))
    reference = ReferenceRetriever(base)
    vectorised = FastRetriever(base, scalar_cutoff=0)
    default = FastRetriever(base)
    for _ in range(5):
        problem = random_problem(rng, spread, robots)
        expected = reference.retrieve(problem)
        _assert_same(vectorised.retrieve(problem), expected)
        _assert_same(default.retrieve(problem), expected)


@settings(max_examples=100, deadline=None)
@given(
    ball=st.tuples(st.floats(-2700, 2700), st.floats(-1800, 1800)),
    team=st.lists(
        st.tuples(st.floats(-3000, 3000), st.floats(-2000, 2000)), min_size=1, max_size=4
    ),
    opponents=st.lists(st.tuples(st.floats(-3000, 3000), st.floats(-2000, 2000)), max_size=4),
    goal=st.sampled_from(["yellow", "cyan"]),
)
def test_fast_engine_agrees_on_the_packaged_base(
    packaged: CaseBase,
    ball: tuple[float, float],
    team: list[tuple[float, float]],
    opponents: list[tuple[float, float]],
    goal: str,
) -> None:
    problem = Problem.of(goal, ball, {str(i): p for i, p in enumerate(team)}, opponents)  # type: ignore[arg-type]
    expected = ReferenceRetriever(packaged).retrieve(problem)
    _assert_same(FastRetriever(packaged, scalar_cutoff=0).retrieve(problem), expected)
    _assert_same(FastRetriever(packaged).retrieve(problem), expected)
