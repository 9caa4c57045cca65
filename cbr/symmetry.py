"""The field's symmetries (paper §3.4): each authored case stands for four.

Mirroring in y keeps the defending goal; mirroring in x swaps it (the field turns round).
Either mirror alone turns a left kick into a right one; both together keep the sides.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace

from cbr.model import Action, ArgValue, Case, OpponentRegion, Vec
from field_sim.geometry import Segment, other_goal

Mirror = tuple[str, float, float]  # (id suffix, sign on x, sign on y)
MIRRORS: tuple[Mirror, ...] = (("~y", 1.0, -1.0), ("~x", -1.0, 1.0), ("~xy", -1.0, -1.0))
_SWAP_SIDE = {"left": "right", "right": "left"}


def expand(case: Case) -> tuple[Case, Case, Case, Case]:
    """The case and its three symmetric versions, in the order of MIRRORS."""
    y, x, xy = (mirror(case, m) for m in MIRRORS)
    return case, y, x, xy


def mirror(case: Case, how: Mirror) -> Case:
    suffix, sx, sy = how

    def point(p: Vec) -> Vec:
        return (sx * p[0] + 0.0, sy * p[1] + 0.0)

    return replace(
        case,
        id=case.id + suffix,
        source=case.source,
        defending_goal=other_goal(case.defending_goal) if sx < 0 else case.defending_goal,
        ball=point(case.ball),
        robots=tuple(point(r) for r in case.robots),
        actions=tuple(tuple(_mirror_action(a, sx, sy, point) for a in seq) for seq in case.actions),
        opponents=tuple(OpponentRegion(point(o.offset), o.scope) for o in case.opponents),
        ball_path=tuple(
            Segment(point(s.start), point(s.end), s.rmin, s.rmax) for s in case.ball_path
        ),
    )


def _mirror_action(action: Action, sx: float, sy: float, point: Callable[[Vec], Vec]) -> Action:
    args = action.args
    swap_sides = sx * sy < 0
    if action.name == "kick" and swap_sides:
        return Action("kick", (_SWAP_SIDE.get(str(args[0]), str(args[0])),))
    if action.name in ("go_to", "dribble") or (action.name == "turn" and len(args) == 2):
        x, y = point((float(args[0]), float(args[1])))
        return Action(action.name, (x, y))
    if action.name == "turn":
        return Action("turn", (_mirror_heading(float(args[0]), sx, sy),))
    return action


def _mirror_heading(degrees: float, sx: float, sy: float) -> ArgValue:
    """A heading's direction vector mirrored, back in degrees in (-180, 180]."""
    theta = math.radians(degrees)
    mirrored = math.degrees(math.atan2(sy * math.sin(theta), sx * math.cos(theta)))
    rounded = round(mirrored, 9) + 0.0
    return 180.0 if rounded == -180.0 else rounded
