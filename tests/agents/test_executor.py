"""How the executor judges an opponent in the way of a kick or a pass."""

from __future__ import annotations

from dataclasses import replace

import pytest

from agents.executor import _blocked
from agents.skills import View
from field_sim.geometry import kick_segment
from tests.agents.harness import percept

LANE = kick_segment("pass", (0.0, 0.0), 0.0, 1500.0)
# The lane's half width 700 mm along it (the paper's Fig. 7 radius ρ(u)).
RHO = LANE.rmin + (LANE.rmax - LANE.rmin) * 700.0 / 1500.0


def view(opponent_sigma: float) -> View:
    seen = View.of(percept("attack-1", (-200.0, 0.0, 0.0), (0.0, 0.0), tick=3))
    return replace(seen, opponent_sigma=opponent_sigma)


@pytest.mark.parametrize(
    ("side", "sigma", "blocked"),
    [
        (0.9, 0.0, True),  # seen as it is: inside the lane
        (0.9, 0.2, False),  # inside by less than its estimate's doubt: not beyond doubt
        (-0.9, 0.2, False),  # the same on the other side
        (0.0, 0.5, True),  # on the line: in the way whatever the doubt
        (1.1, 0.0, False),  # outside the lane
    ],
    ids=["inside-exact", "inside-by-less-than-sigma", "other-side", "on-the-line", "outside"],
)
def test_an_opponent_is_in_the_way_only_beyond_the_doubt_of_its_estimate(
    side: float, sigma: float, blocked: bool
) -> None:
    opponent = (700.0, side * RHO)
    found = _blocked(LANE, [opponent], view(sigma * RHO))
    assert (found == opponent) is blocked
