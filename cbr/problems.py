"""Retrieval problems as JSON, the format of `cbrsoccer cases retrieve` (one or a list):

{"defending_goal": "yellow", "ball": [x, y], "team": {"<robot id>": [x, y], ...},
 "opponents": [[x, y], ...]}
"""

from __future__ import annotations

import json
import math
from typing import Any, cast

from cbr.errors import ProblemError
from cbr.model import Problem, Vec
from field_sim.geometry import GOALS, Goal

_FIELDS = {"defending_goal", "ball", "team", "opponents"}
# mm: 100 m either way, far beyond any field (the wire's bound on a position too); past it
# the similarity's Gaussians overflow.
COORDINATE_LIMIT = 1e5


def parse_problems(text: str) -> tuple[list[Problem], bool]:
    """The problems in `text` and whether it held a list; ProblemError on anything malformed."""
    try:
        document = json.loads(text)
    except json.JSONDecodeError as error:
        raise ProblemError(
            f"not JSON: {error.msg} at line {error.lineno} column {error.colno}"
        ) from None
    if isinstance(document, list):
        return [problem_from_json(item, f"problem[{i}]") for i, item in enumerate(document)], True
    return [problem_from_json(document, "problem")], False


def problem_from_json(data: object, where: str = "problem") -> Problem:
    if not isinstance(data, dict):
        raise ProblemError(f"{where}: expected an object, got {_kind(data)}")
    unknown = sorted(set(data) - _FIELDS)
    if unknown:
        raise ProblemError(f"{where}.{unknown[0]}: unknown field")
    for key in ("defending_goal", "ball", "team"):
        if key not in data:
            raise ProblemError(f"{where}.{key}: missing")
    goal = data["defending_goal"]
    if goal not in GOALS:
        raise ProblemError(f"{where}.defending_goal: {goal!r} is not one of yellow, cyan")
    ball = _point(data["ball"], f"{where}.ball")
    team_data = data["team"]
    if not isinstance(team_data, dict):
        raise ProblemError(f"{where}.team: expected an object of robot id -> [x, y]")
    team = {str(k): _point(v, f"{where}.team.{k}") for k, v in team_data.items()}
    opponents_data = data.get("opponents", [])
    if not isinstance(opponents_data, list):
        raise ProblemError(f"{where}.opponents: expected a list of [x, y]")
    opponents = [_point(o, f"{where}.opponents[{i}]") for i, o in enumerate(opponents_data)]
    return Problem.of(cast(Goal, goal), ball, team, opponents)


def problem_to_json(problem: Problem) -> dict[str, Any]:
    return {
        "defending_goal": problem.defending_goal,
        "ball": list(problem.ball),
        "team": {robot: list(pos) for robot, pos in problem.team},
        "opponents": [list(o) for o in problem.opponents],
    }


def _point(value: object, where: str) -> Vec:
    # Written out, not with all(...) over generators: a batch checks five points a problem.
    if isinstance(value, list) and len(value) == 2:
        x, y = value
        if (
            isinstance(x, int | float)
            and isinstance(y, int | float)
            and not isinstance(x, bool)
            and not isinstance(y, bool)
        ):
            try:
                fx, fy = float(x), float(y)
            except OverflowError:  # an integer too big for a float
                fx = fy = math.inf
            if -math.inf < fx < math.inf and -math.inf < fy < math.inf:
                if abs(fx) <= COORDINATE_LIMIT and abs(fy) <= COORDINATE_LIMIT:
                    return (fx, fy)
                raise ProblemError(
                    f"{where}: {json.dumps(value)} is outside ±{COORDINATE_LIMIT:.0f} mm"
                )
    raise ProblemError(f"{where}: expected [x, y] numbers, got {json.dumps(value)}")


def _kind(value: object) -> str:
    return {list: "a list", str: "a string", type(None): "null"}.get(
        type(value), type(value).__name__
    )
