from __future__ import annotations

from collections.abc import Sequence

import pytest

from cbr.casebase import CaseBase
from cbr.model import Action, Case, OpponentRegion, Vec
from field_sim.geometry import Goal, Segment


def make_case(
    case_id: str = "c",
    *,
    ball: Vec = (0.0, 0.0),
    scope: Vec = (500.0, 500.0),
    robots: Sequence[Vec] = ((-200.0, 0.0),),
    opponents: Sequence[tuple[Vec, Vec]] = (),
    path: Sequence[Segment] = (),
    goal: Goal = "yellow",
) -> Case:
    """A case built directly (no gameplay derivation), for measure and ranking tests."""
    actions = tuple(
        (Action("get_ball"), Action("kick", ("forward",))) if i == 0 else (Action("wait"),)
        for i in range(len(robots))
    )
    return Case(
        id=case_id,
        source=case_id,
        defending_goal=goal,
        ball=ball,
        ball_scope=scope,
        robots=tuple(robots),
        actions=actions,
        opponents=tuple(OpponentRegion(o, s) for o, s in opponents),
        ball_path=tuple(path),
    )


@pytest.fixture(scope="session")
def packaged() -> CaseBase:
    return CaseBase.load()
