from __future__ import annotations

import pytest

from cbr.casebase import CaseBase
from cbr.gameplay import derive_ball_path
from cbr.loader import default_case_files, load_authored
from cbr.model import Action, Case
from cbr.symmetry import MIRRORS, expand, mirror

AUTHORED = load_authored(default_case_files())


def _geometry(case: Case) -> tuple[object, ...]:
    path = tuple((s.start, s.end, s.rmin, s.rmax) for s in case.ball_path)
    return (case.defending_goal, case.ball, case.ball_scope, case.robots, case.opponents, path)


def test_paper_fig3_case_and_its_three_symmetric_versions(packaged: CaseBase) -> None:
    # Paper Fig. 3: B = (2240, 1470), R = (-250, 0), yellow, get the ball and kick right,
    # ball scope (609, 406); situations 2, 3, 4 mirror it.
    expected = {
        "paper-fig3": ("yellow", (2240.0, 1470.0), (-250.0, 0.0), "right", (0.0, -1560.0)),
        "paper-fig3~y": ("yellow", (2240.0, -1470.0), (-250.0, 0.0), "left", (0.0, 1560.0)),
        "paper-fig3~x": ("cyan", (-2240.0, 1470.0), (250.0, 0.0), "left", (0.0, -1560.0)),
        "paper-fig3~xy": ("cyan", (-2240.0, -1470.0), (250.0, 0.0), "right", (0.0, 1560.0)),
    }
    for case_id, (goal, ball, robot, kick, path_end) in expected.items():
        case = packaged[case_id]
        assert case.source == "paper-fig3"
        assert case.defending_goal == goal
        assert case.ball == ball
        assert case.ball_scope == (609.0, 406.0)
        assert case.robots == (robot,)
        assert case.actions == ((Action("get_ball"), Action("kick", (kick,))),)
        (segment,) = case.ball_path
        assert segment.start == (0.0, 0.0)
        assert segment.end == pytest.approx(path_end, abs=1e-9)
        reference_robot = (ball[0] + robot[0], ball[1] + robot[1])
        assert abs(reference_robot[0]) == 1990.0 and abs(reference_robot[1]) == 1470.0


@pytest.mark.parametrize("how", MIRRORS, ids=[m[0] for m in MIRRORS])
@pytest.mark.parametrize("case", AUTHORED, ids=[c.id for c in AUTHORED])
def test_mirroring_twice_is_the_identity(case: Case, how: tuple[str, float, float]) -> None:
    twice = mirror(mirror(case, how), how)
    assert _geometry(twice) == _geometry(case)
    assert twice.actions == case.actions


@pytest.mark.parametrize("case", AUTHORED, ids=[c.id for c in AUTHORED])
def test_symmetric_ball_paths_are_the_paths_of_the_symmetric_gameplays(case: Case) -> None:
    # Mirroring the geometry and replaying the mirrored gameplay must agree: left/right
    # swaps and heading mirrors are consistent with the attacking direction.
    for version in expand(case):
        replayed = derive_ball_path(version.robots, version.actions, version.defending_goal)
        assert len(replayed) == len(version.ball_path)
        for got, want in zip(replayed, version.ball_path, strict=True):
            assert got.start == pytest.approx(want.start, abs=1e-6)
            assert got.end == pytest.approx(want.end, abs=1e-6)
            assert (got.rmin, got.rmax) == (want.rmin, want.rmax)


@pytest.mark.parametrize(
    ("how", "kick", "expected"),
    [
        (MIRRORS[0], "left", "right"),
        (MIRRORS[1], "left", "right"),
        (MIRRORS[2], "left", "left"),
        (MIRRORS[0], "forward", "forward"),
    ],
    ids=["y-swaps", "x-swaps", "both-keep", "forward-stays"],
)
def test_mirrors_swap_left_and_right(
    how: tuple[str, float, float], kick: str, expected: str
) -> None:
    (case,) = [c for c in AUTHORED if c.id == "paper-fig3"]
    left = case.__class__(
        **{**case.__dict__, "actions": ((Action("get_ball"), Action("kick", (kick,))),)}
    )
    assert mirror(left, how).actions[0][1] == Action("kick", (expected,))


def test_case_base_has_every_authored_case_four_times(packaged: CaseBase) -> None:
    assert len(AUTHORED) >= 34
    assert len(packaged) == 4 * len(AUTHORED)
    assert len(packaged.for_goal("yellow")) == len(packaged.for_goal("cyan")) == 2 * len(AUTHORED)
    assert {c.source for c in packaged} == {c.id for c in AUTHORED}
