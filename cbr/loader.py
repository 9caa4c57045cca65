"""Reads case files (TOML) and validates every field, with errors that name where.

A case file holds `[[case]]` tables:

    [[case]]
    id = "pass-defender-ahead"
    defending_goal = "yellow"
    ball = [0, 0]                 # global position of the case's ball
    ball_scope = [600, 400]       # (τx, τy) of the ball's scope
    [[case.role]]                 # role 0 is the reference robot
    offset = [-200, 0]            # relative to the case's ball
    actions = [["get_ball"], ["pass_ball", 1]]
    [[case.role]]
    offset = [300, 900]
    actions = [["receive_ball", 0], ["kick", "forward"]]
    [[case.opponent]]
    offset = [500, 0]
    scope = [350, 350]

Every problem is reported as one line `FILE: case ID: FIELD: what is wrong`.
"""

from __future__ import annotations

import re
import tomllib
from collections.abc import Iterable
from pathlib import Path
from typing import Any, cast

from cbr.errors import CaseFileError
from cbr.gameplay import GameplayError, derive_kicks
from cbr.model import ACTION_NAMES, Action, ActionName, ArgValue, Case, OpponentRegion, Vec
from field_sim.geometry import (
    CARPET_HALF_X,
    CARPET_HALF_Y,
    FIELD_HALF_X,
    FIELD_HALF_Y,
    GOALS,
    Goal,
)

CASES_DIR = Path(__file__).parent / "cases"
MAX_ROBOTS = 4
_ID = re.compile(r"^[A-Za-z0-9_.-]+$")
_CASE_FIELDS = {"id", "defending_goal", "ball", "ball_scope", "role", "opponent", "description"}
_ROLE_FIELDS = {"offset", "actions"}
_OPPONENT_FIELDS = {"offset", "scope"}
_KICK_ACTION_TYPES = ("forward", "left", "right")


class _Invalid(Exception):
    def __init__(self, field: str, message: str) -> None:
        super().__init__(f"{field}: {message}")


def default_case_files() -> list[Path]:
    return sorted(CASES_DIR.glob("*.toml"))


def load_authored(paths: Iterable[Path]) -> list[Case]:
    """The authored cases of `paths`, validated; raises CaseFileError listing every error."""
    cases, errors = _read_all(paths)
    if errors:
        raise CaseFileError(errors)
    return cases


def check_files(paths: Iterable[Path]) -> list[str]:
    """Every error of the case files, one line each; empty when all are valid."""
    return _read_all(paths)[1]


def _read_all(paths: Iterable[Path]) -> tuple[list[Case], list[str]]:
    cases: list[Case] = []
    errors: list[str] = []
    seen: dict[str, Path] = {}
    for path in paths:
        file_cases, file_errors = _read_file(path)
        errors.extend(file_errors)
        for case in file_cases:
            if case.id in seen:
                errors.append(
                    f"{path}: case {case.id}: id: duplicate of the case in {seen[case.id]}"
                )
                continue
            seen[case.id] = path
            cases.append(case)
    return cases, errors


def cases_from_text(text: str, name: str = "<text>") -> list[Case]:
    """The cases of one file's worth of TOML `text`; CaseFileError naming `name` if invalid."""
    cases, errors = _parse_text(text, name)
    if errors:
        raise CaseFileError(errors)
    return cases


def _read_file(path: Path) -> tuple[list[Case], list[str]]:
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as error:
        return [], [f"{path}: cannot read: {error.strerror or error}"]
    except UnicodeDecodeError:
        return [], [f"{path}: not UTF-8 text"]
    return _parse_text(text, str(path))


def _parse_text(text: str, path: str) -> tuple[list[Case], list[str]]:
    try:
        document = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        return [], [f"{path}: invalid TOML: {error}"]
    unknown = sorted(set(document) - {"case"})
    if unknown:
        return [], [f"{path}: {unknown[0]}: unknown field (a case file holds [[case]] tables)"]
    tables = document.get("case")
    if not isinstance(tables, list) or not tables:
        return [], [f"{path}: case: missing: a case file holds at least one [[case]] table"]
    cases: list[Case] = []
    errors: list[str] = []
    for number, table in enumerate(tables):
        raw_id = table.get("id") if isinstance(table, dict) else None
        label = raw_id if isinstance(raw_id, str) and raw_id else f"#{number + 1}"
        try:
            cases.append(_parse_case(cast(dict[str, Any], table)))
        except _Invalid as error:
            errors.append(f"{path}: case {label}: {error}")
    return cases, errors


def _parse_case(table: dict[str, Any]) -> Case:
    _no_unknown(table, _CASE_FIELDS, "")
    case_id = _string(table, "id", "id")
    if not _ID.match(case_id):
        raise _Invalid("id", f"{case_id!r} may only hold letters, digits, '_', '-' and '.'")
    goal = _string(table, "defending_goal", "defending_goal")
    if goal not in GOALS:
        raise _Invalid("defending_goal", f"{goal!r} is not one of yellow, cyan")
    ball = _vec(table, "ball", "ball")
    if not (abs(ball[0]) <= FIELD_HALF_X and abs(ball[1]) <= FIELD_HALF_Y):
        raise _Invalid("ball", f"{_fmt(ball)} is outside the field |x| <= 2700, |y| <= 1800")
    ball_scope = _positive_vec(table, "ball_scope", "ball_scope")
    roles = _tables(table, "role", "role")
    if not 1 <= len(roles) <= MAX_ROBOTS:
        raise _Invalid("role", f"a case needs 1 to {MAX_ROBOTS} robots, got {len(roles)}")
    robots: list[Vec] = []
    actions: list[tuple[Action, ...]] = []
    for i, role in enumerate(roles):
        where = f"role[{i}]"
        _no_unknown(role, _ROLE_FIELDS, where)
        offset = _vec(role, "offset", f"{where}.offset")
        _on_carpet(ball, offset, f"{where}.offset")
        robots.append(offset)
        actions.append(_actions(role, where, ball, len(roles), i))
    _check_pass_pairs(actions)
    opponents = []
    for j, region in enumerate(_tables(table, "opponent", "opponent", required=False)):
        where = f"opponent[{j}]"
        _no_unknown(region, _OPPONENT_FIELDS, where)
        offset = _vec(region, "offset", f"{where}.offset")
        _on_carpet(ball, offset, f"{where}.offset")
        opponents.append(OpponentRegion(offset, _positive_vec(region, "scope", f"{where}.scope")))
    description = table.get("description", "")
    if not isinstance(description, str):
        raise _Invalid("description", f"expected a string, got {_type(description)}")
    goal_: Goal = goal
    try:
        kicks = derive_kicks(robots, actions, goal_)
    except GameplayError as error:
        raise _Invalid(error.field, error.message) from None
    return Case(
        id=case_id,
        source=case_id,
        defending_goal=goal_,
        ball=ball,
        ball_scope=ball_scope,
        robots=tuple(robots),
        actions=tuple(actions),
        opponents=tuple(opponents),
        ball_path=tuple(segment for segment, _ in kicks),
        description=description,
        kickers=tuple(kicker for _, kicker in kicks),
    )


def _actions(
    role: dict[str, Any], where: str, ball: Vec, n_roles: int, me: int
) -> tuple[Action, ...]:
    field = f"{where}.actions"
    if "actions" not in role:
        raise _Invalid(field, "missing")
    raw = role["actions"]
    if not isinstance(raw, list) or not raw:
        raise _Invalid(field, "expected a non-empty list of actions")
    return tuple(_action(item, f"{field}[{k}]", ball, n_roles, me) for k, item in enumerate(raw))


def _action(item: object, field: str, ball: Vec, n_roles: int, me: int) -> Action:
    if not isinstance(item, list) or not item or not isinstance(item[0], str):
        raise _Invalid(field, 'expected an action like ["kick", "forward"]')
    name, args = item[0], item[1:]
    if name not in ACTION_NAMES:
        raise _Invalid(field, f"unknown action {name!r} (one of {', '.join(ACTION_NAMES)})")
    action_name: ActionName = name
    if name in ("get_ball", "wait"):
        _arity(field, name, args, (0,))
    elif name == "kick":
        _arity(field, name, args, (1,))
        if args[0] not in _KICK_ACTION_TYPES:
            raise _Invalid(field, f"kick type {args[0]!r} is not one of forward, left, right")
    elif name in ("pass_ball", "receive_ball"):
        _arity(field, name, args, (1,))
        other = args[0]
        if not isinstance(other, int) or isinstance(other, bool):
            raise _Invalid(field, f"{name} takes a role index, got {other!r}")
        if not 0 <= other < n_roles:
            raise _Invalid(field, f"{name} names role {other}, which does not exist")
        if other == me:
            raise _Invalid(field, f"{name} names the robot's own role {me}")
    elif name in ("go_to", "dribble"):
        _arity(field, name, args, (2,))
        point = _number_pair(args, field, name)
        _on_carpet(ball, point, field)
    else:  # turn
        _arity(field, name, args, (1, 2))
        if len(args) == 1:
            if not _is_number(args[0]):
                raise _Invalid(field, f"turn takes a heading in degrees, got {args[0]!r}")
        else:
            _number_pair(args, field, name)
    values: tuple[ArgValue, ...] = tuple(
        float(a) if isinstance(a, int) and name not in ("pass_ball", "receive_ball") else a
        for a in args
    )
    return Action(action_name, values)


def _check_pass_pairs(actions: list[tuple[Action, ...]]) -> None:
    for passer, sequence in enumerate(actions):
        for k, action in enumerate(sequence):
            if action.name != "pass_ball":
                continue
            receiver = int(action.args[0])
            if Action("receive_ball", (passer,)) not in actions[receiver]:
                raise _Invalid(
                    f"role[{passer}].actions[{k}]",
                    f"pass_ball({receiver}) but role {receiver} has no receive_ball({passer})",
                )


def _arity(field: str, name: str, args: list[object], allowed: tuple[int, ...]) -> None:
    if len(args) not in allowed:
        wanted = " or ".join(str(n) for n in allowed)
        raise _Invalid(field, f"{name} takes {wanted} argument(s), got {len(args)}")


def _number_pair(args: list[object], field: str, name: str) -> Vec:
    if not all(_is_number(a) for a in args):
        raise _Invalid(field, f"{name} takes two numbers (dx, dy), got {args!r}")
    return (float(cast(float, args[0])), float(cast(float, args[1])))


def _on_carpet(ball: Vec, offset: Vec, field: str) -> None:
    x, y = ball[0] + offset[0], ball[1] + offset[1]
    if not (abs(x) <= CARPET_HALF_X and abs(y) <= CARPET_HALF_Y):
        raise _Invalid(
            field, f"{_fmt((x, y))} (ball + offset) is off the carpet |x| <= 3000, |y| <= 2000"
        )


def _no_unknown(table: dict[str, Any], allowed: set[str], where: str) -> None:
    for key in table:
        if key not in allowed:
            raise _Invalid(f"{where}.{key}" if where else key, "unknown field")


def _string(table: dict[str, Any], key: str, field: str) -> str:
    if key not in table:
        raise _Invalid(field, "missing")
    value = table[key]
    if not isinstance(value, str) or not value:
        raise _Invalid(field, f"expected a non-empty string, got {_type(value)}")
    return value


def _vec(table: dict[str, Any], key: str, field: str) -> Vec:
    if key not in table:
        raise _Invalid(field, "missing")
    value = table[key]
    if not (isinstance(value, list) and len(value) == 2 and all(_is_number(v) for v in value)):
        raise _Invalid(field, f"expected two numbers [x, y], got {value!r}")
    return (float(value[0]), float(value[1]))


def _positive_vec(table: dict[str, Any], key: str, field: str) -> Vec:
    value = _vec(table, key, field)
    if value[0] <= 0 or value[1] <= 0:
        raise _Invalid(field, f"radii must be positive, got {_fmt(value)}")
    return value


def _tables(
    table: dict[str, Any], key: str, field: str, *, required: bool = True
) -> list[dict[str, Any]]:
    if key not in table:
        if required:
            raise _Invalid(field, "missing")
        return []
    value = table[key]
    if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
        raise _Invalid(field, f"expected [[case.{key}]] tables, got {_type(value)}")
    return cast(list[dict[str, Any]], value)


def _is_number(value: object) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _type(value: object) -> str:
    return type(value).__name__


def _fmt(point: Vec) -> str:
    return f"({point[0]:g}, {point[1]:g})"
