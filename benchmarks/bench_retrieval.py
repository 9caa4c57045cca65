"""Retrieval latency: the fast engine against the reference loop and CBRkit, same run.

Bases: the packaged case base and synthetic bases of 10 000 and 100 000 cases (seeded).
For every base the same seeded problems go through each engine; each query is timed on
its own (perf_counter_ns) and we report the median and p99. CBRkit runs the part of the
retrieval it can express with the same cases: the ball-similarity Gaussian, the 0.367
filter and a ranking by similarity.
"""

from __future__ import annotations

import math
import statistics
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from cbr.casebase import CaseBase
from cbr.fast import FastRetriever
from cbr.model import Case, Problem
from cbr.reference import ReferenceRetriever
from cbr.synthetic import random_cases, random_problem
from field_sim.geometry import THRESHOLD


def _time(
    query: Callable[[Problem], object], problems: Sequence[Problem], repeat: int
) -> list[float]:
    samples = []
    for _ in range(repeat):
        for problem in problems:
            start = time.perf_counter_ns()
            query(problem)
            samples.append((time.perf_counter_ns() - start) / 1000.0)
    return samples


def _summary(samples: list[float]) -> dict[str, float]:
    ordered = sorted(samples)
    p99 = ordered[min(len(ordered) - 1, math.ceil(0.99 * len(ordered)) - 1)]
    return {"median_us": statistics.median(ordered), "p99_us": p99, "n": len(ordered)}


def _cbrkit(base: CaseBase) -> Callable[[Problem], object] | None:
    try:
        import cbrkit
    except ImportError:
        return None

    def similarity(case: Case, problem: Problem) -> float:
        dx = (problem.ball[0] - case.ball[0]) / case.ball_scope[0]
        dy = (problem.ball[1] - case.ball[1]) / case.ball_scope[1]
        return math.exp(-(dx * dx + dy * dy))

    retriever = cbrkit.retrieval.build(similarity, min_similarity=THRESHOLD)
    by_goal = {goal: {case.id: case for case in base.for_goal(goal)} for goal in ("yellow", "cyan")}

    def query(problem: Problem) -> object:
        return cbrkit.retrieval.apply(by_goal[problem.defending_goal], problem, retriever)

    return query


def main(out_dir: Path) -> dict[str, Any]:
    rng = np.random.default_rng(20070407)
    bases = {"packaged": CaseBase.load()}
    for size in (10_000, 100_000):
        bases[f"synthetic-{size}"] = CaseBase(random_cases(rng, size))
    results: dict[str, Any] = {}
    header = (
        f"{'base':>18} {'cases':>7} {'engine':>10} {'median µs':>11} {'p99 µs':>10} {'vs fast':>8}"
    )
    print(header)
    for name, base in bases.items():
        problems = [random_problem(rng, 2700.0, 2) for _ in range(200)]
        big = len(base) > 1000
        engines: dict[str, tuple[Callable[[Problem], object], Sequence[Problem], int]] = {
            "fast": (FastRetriever(base).retrieve, problems, 3 if big else 20),
            "reference": (
                ReferenceRetriever(base).retrieve,
                problems[: 20 if big else 200],
                1 if big else 3,
            ),
        }
        kit = _cbrkit(base)
        if kit is not None:
            engines["cbrkit"] = (kit, problems[: 20 if big else 200], 1 if big else 3)
        row: dict[str, Any] = {"cases": len(base)}
        for engine, (query, chosen, repeat) in engines.items():
            query(chosen[0])  # warm caches
            row[engine] = _summary(_time(query, chosen, repeat))
        fast_median = row["fast"]["median_us"]
        for engine in engines:
            ratio = row[engine]["median_us"] / fast_median
            row[engine]["ratio_to_fast"] = ratio
            print(
                f"{name:>18} {len(base):>7} {engine:>10} {row[engine]['median_us']:>11.1f} "
                f"{row[engine]['p99_us']:>10.1f} {ratio:>7.1f}x"
            )
        results[name] = row
    return results
