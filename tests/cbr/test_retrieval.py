from __future__ import annotations

from collections.abc import Callable, Sequence

import pytest

from cbr.casebase import CaseBase
from cbr.fast import FastRetriever
from cbr.model import Case, Problem
from cbr.reference import ReferenceRetriever
from cbr.retrieval import Retriever
from field_sim.geometry import Segment
from tests.cbr.conftest import make_case

Engine = Callable[[CaseBase], Retriever]
ENGINES: list[Engine] = [
    ReferenceRetriever,
    FastRetriever,
    lambda base: FastRetriever(base, scalar_cutoff=0),
]
ENGINE_IDS = ["reference", "fast", "fast-vectorised"]


def _ranked(engine: Engine, cases: Sequence[Case], problem: Problem) -> list[str]:
    return [c.id for c in engine(CaseBase(cases)).retrieve(problem).candidates]


TEAM = {"1": (-200.0, 0.0), "2": (300.0, 900.0)}


@pytest.mark.parametrize("engine", ENGINES, ids=ENGINE_IDS)
def test_ball_outside_the_scope_is_not_a_candidate(engine: Engine) -> None:
    inside = make_case("inside", ball=(0.0, 0.0), scope=(500.0, 300.0))
    outside = make_case("outside", ball=(0.0, 400.0), scope=(500.0, 300.0))
    assert _ranked(engine, [inside, outside], Problem.of("yellow", (0.0, 0.0), TEAM)) == ["inside"]


@pytest.mark.parametrize("engine", ENGINES, ids=ENGINE_IDS)
def test_a_robot_farther_than_1500_rejects_the_case(engine: Engine) -> None:
    reachable = make_case("reach", robots=((-200.0, 0.0), (300.0, 900.0)))
    too_far = make_case("far", robots=((-200.0, 0.0), (1500.0, -600.0)))
    problem = Problem.of("yellow", (0.0, 0.0), {"1": (-200.0, 0.0), "2": (300.0, 900.0)})
    assert _ranked(engine, [reachable, too_far], problem) == ["reach"]


@pytest.mark.parametrize("engine", ENGINES, ids=ENGINE_IDS)
def test_an_opponent_on_the_pass_line_rejects_the_case(engine: Engine) -> None:
    pass_line = Segment((0.0, 0.0), (300.0, 900.0), 100.0, 300.0)
    passing = make_case("pass", robots=((-200.0, 0.0), (300.0, 900.0)), path=[pass_line])
    dribble = make_case("single")
    blocked = Problem.of("yellow", (0.0, 0.0), TEAM, [(150.0, 450.0)])
    free = Problem.of("yellow", (0.0, 0.0), TEAM, [(500.0, 0.0)])
    assert _ranked(engine, [passing, dribble], blocked) == ["single"]
    assert _ranked(engine, [passing, dribble], free) == ["pass", "single"]


@pytest.mark.parametrize("engine", ENGINES, ids=ENGINE_IDS)
def test_more_restrictions_win_over_more_teammates(engine: Engine) -> None:
    justified = make_case("justified", opponents=[((500.0, 0.0), (300.0, 300.0))])
    team_play = make_case("team", robots=((-200.0, 0.0), (300.0, 900.0)))
    problem = Problem.of("yellow", (0.0, 0.0), TEAM, [(500.0, 0.0)])
    assert _ranked(engine, [team_play, justified], problem) == ["justified", "team"]


@pytest.mark.parametrize("engine", ENGINES, ids=ENGINE_IDS)
def test_more_teammates_win_over_a_better_interval(engine: Engine) -> None:
    close_single = make_case("single", ball=(0.0, 0.0))
    far_pair = make_case("pair", ball=(400.0, 0.0), robots=((-600.0, 0.0), (-100.0, 900.0)))
    problem = Problem.of("yellow", (0.0, 0.0), TEAM)
    assert _ranked(engine, [close_single, far_pair], problem) == ["pair", "single"]


@pytest.mark.parametrize("engine", ENGINES, ids=ENGINE_IDS)
def test_the_interval_beats_cost(engine: Engine) -> None:
    # Similarity H but a 1000 mm walk, against similarity h with no walk at all.
    similar = make_case("similar", ball=(0.0, 0.0), robots=((-1200.0, 0.0),))
    cheap = make_case("cheap", ball=(300.0, 0.0), robots=((-200.0, 0.0),))
    problem = Problem.of("yellow", (0.0, 0.0), {"1": (-200.0, 0.0)})
    result = engine(CaseBase([cheap, similar])).retrieve(problem)
    assert [(c.id, c.interval, round(c.cost)) for c in result.candidates] == [
        ("similar", "H", 1000),
        ("cheap", "h", 0),
    ]


@pytest.mark.parametrize("engine", ENGINES, ids=ENGINE_IDS)
def test_lower_cost_then_id_break_ties(engine: Engine) -> None:
    far = make_case("a-far", robots=((-600.0, 0.0),))
    near_b = make_case("b-near", robots=((-300.0, 0.0),))
    near_a = make_case("a-near", robots=((-300.0, 0.0),))
    problem = Problem.of("yellow", (0.0, 0.0), {"1": (-200.0, 0.0)})
    assert _ranked(engine, [far, near_b, near_a], problem) == ["a-near", "b-near", "a-far"]


@pytest.mark.parametrize("engine", ENGINES, ids=ENGINE_IDS)
def test_only_cases_of_the_defending_goal_are_evaluated(engine: Engine) -> None:
    yellow = make_case("yellow")
    cyan = make_case("cyan", goal="cyan")
    assert _ranked(engine, [yellow, cyan], Problem.of("cyan", (0.0, 0.0), TEAM)) == ["cyan"]


@pytest.mark.parametrize("engine", ENGINES, ids=ENGINE_IDS)
def test_retrieval_gives_the_correspondence_and_adapted_positions(engine: Engine) -> None:
    pair = make_case("pair", ball=(100.0, 0.0), robots=((-200.0, 0.0), (300.0, 900.0)))
    problem = Problem.of("yellow", (0.0, 0.0), {"7": (300.0, 800.0), "3": (-100.0, 0.0)})
    result = engine(CaseBase([pair])).retrieve(problem)
    assert result.retrieved is not None and result.retrieved.id == "pair"
    assert result.correspondence == {"3": 0, "7": 1}
    assert result.adapted == {"3": (-200.0, 0.0), "7": (300.0, 900.0)}
    assert result.retrieved.cost == pytest.approx(100.0 + 100.0)


@pytest.mark.parametrize("engine", ENGINES, ids=ENGINE_IDS)
def test_no_candidate_means_no_case(engine: Engine) -> None:
    result = engine(CaseBase([make_case()])).retrieve(Problem.of("yellow", (2000.0, 0.0), TEAM))
    assert (
        result.retrieved is None and list(result.candidates) == [] and result.correspondence == {}
    )


@pytest.mark.parametrize("engine", ENGINES, ids=ENGINE_IDS)
@pytest.mark.parametrize(
    ("problem", "expected"),
    [
        (
            Problem.of("yellow", (900.0, 0.0), {"1": (700.0, 0.0), "2": (1000.0, 800.0)},
                       [(1400.0, 0.0), (2450.0, 0.0)]),
            "pass-defender-ahead-midfront",
        ),
        (
            Problem.of("yellow", (900.0, 0.0), {"1": (700.0, 0.0), "2": (-1000.0, -800.0)},
                       [(1400.0, 0.0), (2450.0, 0.0)]),
            "defender-ahead-dribble-midfront",
        ),
        (
            Problem.of("yellow", (2200.0, 50.0), {"1": (2000.0, 0.0), "2": (1500.0, -900.0)},
                       [(2520.0, 30.0)]),
            "goalie-ahead-side-kick",
        ),
        (
            Problem.of("cyan", (-900.0, 0.0), {"1": (-700.0, 0.0), "2": (-1000.0, -800.0)},
                       [(-1400.0, 0.0)]),
            "pass-defender-ahead-midfront~xy",
        ),
    ],
    ids=["defender-ahead-pass", "defender-ahead-alone-dribble", "goalie-ahead-side-kick",
         "mirrored-for-cyan"],
)  # fmt: skip
def test_packaged_case_base_answers_the_paper_situations(
    engine: Engine, packaged: CaseBase, problem: Problem, expected: str
) -> None:
    result = engine(packaged).retrieve(problem)
    assert result.retrieved is not None and result.retrieved.id == expected
