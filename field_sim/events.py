"""When the ball leaves the field of play: the end lines, the goal mouths and the side lines.

The ball is out when its centre crosses a field line; over an end line between the posts
(|y| < GOAL_HALF_WIDTH at the crossing) it is a goal. The crossing point is interpolated
along the ball's move during one substep, so the referee can tell a close miss (at most
CLOSE_MARGIN outside a post) from any other out.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from field_sim import geometry

CrossingKind = Literal["out", "goal"]

END_LINES: tuple[tuple[float, geometry.Goal], ...] = (
    (geometry.FIELD_HALF_X, "cyan"),
    (-geometry.FIELD_HALF_X, "yellow"),
)
SIDE_LINES: tuple[float, ...] = (geometry.FIELD_HALF_Y, -geometry.FIELD_HALF_Y)


@dataclass(frozen=True)
class LineCrossing:
    """Where the ball's centre left the field of play during one move."""

    kind: CrossingKind
    x: float
    y: float
    # The goal whose end line was crossed; None over a side line.
    goal: geometry.Goal | None
    # How far along the move (0 at its start, 1 at its end) the line was crossed.
    fraction: float


def ball_crossing(start: tuple[float, float], end: tuple[float, float]) -> LineCrossing | None:
    """The first field line the ball's centre crosses moving from `start` to `end`, if any.

    Only a move from on or inside a line to beyond it crosses it, so a ball already out
    (or placed out) does not produce one crossing per move.
    """
    x0, y0 = start
    x1, y1 = end
    first: LineCrossing | None = None
    for line, goal in END_LINES:
        fraction = _fraction_across(x0, x1, line)
        if fraction is None or (first is not None and fraction >= first.fraction):
            continue
        y = y0 + (y1 - y0) * fraction
        kind: CrossingKind = "goal" if abs(y) < geometry.GOAL_HALF_WIDTH else "out"
        first = LineCrossing(kind, line, y, goal, fraction)
    for line in SIDE_LINES:
        fraction = _fraction_across(y0, y1, line)
        if fraction is None or (first is not None and fraction >= first.fraction):
            continue
        x = x0 + (x1 - x0) * fraction
        first = LineCrossing("out", x, line, None, fraction)
    return first


def _fraction_across(a0: float, a1: float, line: float) -> float | None:
    """Where a move from a0 to a1 goes from this side of `line` (inclusive) to beyond it."""
    outward = 1.0 if line > 0.0 else -1.0
    if outward * a0 <= outward * line < outward * a1:
        return (line - a0) / (a1 - a0)
    return None
