from __future__ import annotations

from pathlib import Path

import pytest

from cbr.errors import CaseFileError
from cbr.loader import cases_from_text, check_files, default_case_files, load_authored

VALID = """
[[case]]
id = "pass"
defending_goal = "yellow"
ball = [0, 0]
ball_scope = [700, 500]
[[case.role]]
offset = [-200, 0]
actions = [["get_ball"], ["pass_ball", 1]]
[[case.role]]
offset = [300, 900]
actions = [["receive_ball", 0], ["kick", "forward"]]
[[case.opponent]]
offset = [500, 0]
scope = [350, 350]
"""


def test_a_valid_case_loads_with_its_derived_ball_path() -> None:
    (case,) = cases_from_text(VALID, "cases.toml")
    assert case.id == "pass" and case.teammates == 2 and case.getter_role == 0
    pass_segment, kick_segment = case.ball_path
    assert pass_segment.start == (0.0, 0.0)
    assert (pass_segment.rmin, pass_segment.rmax) == (100.0, 300.0)
    assert kick_segment.start == pytest.approx((300.0, 900.0))
    assert kick_segment.end == pytest.approx((300.0 + 1800 * 1.21, 900.0))


def _single(
    body: str,
    head: str = 'id = "k"\ndefending_goal = "yellow"\nball = [0, 0]\nball_scope = [500, 400]\n',
) -> str:
    return "[[case]]\n" + head + body


ROLE = '[[case.role]]\noffset = [-200, 0]\nactions = [["get_ball"], ["kick", "forward"]]\n'

INVALID = [
    (
        "not-toml",
        "[[case]\n",
        "cases.toml: invalid TOML: Expected ']]' at the end of an array declaration (at line 1, column 7)",
    ),
    (
        "top-level-field",
        "cases = 1\n",
        "cases.toml: cases: unknown field (a case file holds [[case]] tables)",
    ),
    ("no-cases", "", "cases.toml: case: missing: a case file holds at least one [[case]] table"),
    (
        "missing-id",
        "[[case]]\n" + 'defending_goal = "yellow"\nball = [0, 0]\nball_scope = [1, 1]\n' + ROLE,
        "cases.toml: case #1: id: missing",
    ),
    (
        "bad-id",
        _single(ROLE, 'id = "a b"\n'),
        "cases.toml: case a b: id: 'a b' may only hold letters, digits, '_', '-' and '.'",
    ),
    (
        "unknown-field",
        _single(ROLE + "colour = 3\n"),
        "cases.toml: case k: role[0].colour: unknown field",
    ),
    (
        "unknown-case-field",
        _single("speed = 3\n" + ROLE),
        "cases.toml: case k: speed: unknown field",
    ),
    (
        "bad-goal",
        _single(ROLE, 'id = "k"\ndefending_goal = "blue"\nball = [0, 0]\nball_scope = [1, 1]\n'),
        "cases.toml: case k: defending_goal: 'blue' is not one of yellow, cyan",
    ),
    (
        "ball-type",
        _single(ROLE, 'id = "k"\ndefending_goal = "cyan"\nball = "centre"\nball_scope = [1, 1]\n'),
        "cases.toml: case k: ball: expected two numbers [x, y], got 'centre'",
    ),
    (
        "ball-outside",
        _single(ROLE, 'id = "k"\ndefending_goal = "cyan"\nball = [2800, 0]\nball_scope = [1, 1]\n'),
        "cases.toml: case k: ball: (2800, 0) is outside the field |x| <= 2700, |y| <= 1800",
    ),
    (
        "scope-negative",
        _single(ROLE, 'id = "k"\ndefending_goal = "cyan"\nball = [0, 0]\nball_scope = [500, -1]\n'),
        "cases.toml: case k: ball_scope: radii must be positive, got (500, -1)",
    ),
    ("no-roles", _single(""), "cases.toml: case k: role: missing"),
    (
        "offset-off-carpet",
        _single('[[case.role]]\noffset = [0, 2500]\nactions = [["get_ball"]]\n'),
        "cases.toml: case k: role[0].offset: (0, 2500) (ball + offset) is off the carpet |x| <= 3000, |y| <= 2000",
    ),
    (
        "unknown-action",
        _single('[[case.role]]\noffset = [0, 0]\nactions = [["get_ball"], ["kik", "forward"]]\n'),
        "cases.toml: case k: role[0].actions[1]: unknown action 'kik' (one of get_ball, kick, pass_ball, receive_ball, go_to, turn, wait, dribble)",
    ),
    (
        "kick-type",
        _single('[[case.role]]\noffset = [0, 0]\nactions = [["get_ball"], ["kick", "up"]]\n'),
        "cases.toml: case k: role[0].actions[1]: kick type 'up' is not one of forward, left, right",
    ),
    (
        "arity",
        _single('[[case.role]]\noffset = [0, 0]\nactions = [["get_ball", 1]]\n'),
        "cases.toml: case k: role[0].actions[0]: get_ball takes 0 argument(s), got 1",
    ),
    (
        "missing-role",
        _single('[[case.role]]\noffset = [0, 0]\nactions = [["get_ball"], ["pass_ball", 1]]\n'),
        "cases.toml: case k: role[0].actions[1]: pass_ball names role 1, which does not exist",
    ),
    (
        "own-role",
        _single('[[case.role]]\noffset = [0, 0]\nactions = [["get_ball"], ["pass_ball", 0]]\n'),
        "cases.toml: case k: role[0].actions[1]: pass_ball names the robot's own role 0",
    ),
    (
        "empty-actions",
        _single("[[case.role]]\noffset = [0, 0]\nactions = []\n"),
        "cases.toml: case k: role[0].actions: expected a non-empty list of actions",
    ),
    (
        "no-getter",
        _single('[[case.role]]\noffset = [0, 0]\nactions = [["wait"], ["get_ball"]]\n'),
        "cases.toml: case k: role: no robot's first action is get_ball",
    ),
    (
        "two-getters",
        _single(ROLE + ROLE),
        "cases.toml: case k: role: roles 0 and 1 both start with get_ball: only one robot may control the ball at a time",
    ),
    (
        "kick-without-ball",
        _single(
            ROLE + '[[case.role]]\noffset = [0, 500]\nactions = [["wait"], ["kick", "left"]]\n'
        ),
        "cases.toml: case k: role[1].actions[1]: kick without controlling the ball",
    ),
    (
        "receive-no-pass",
        _single(
            '[[case.role]]\noffset = [0, 0]\nactions = [["get_ball"], ["kick", "forward"]]\n[[case.role]]\noffset = [0, 900]\nactions = [["receive_ball", 0]]\n'
        ),
        "cases.toml: case k: role[1].actions[0]: receive_ball(0) waits for a pass that never comes",
    ),
    (
        "pass-no-receive",
        _single(
            '[[case.role]]\noffset = [0, 0]\nactions = [["get_ball"], ["pass_ball", 1]]\n[[case.role]]\noffset = [0, 900]\nactions = [["wait"]]\n'
        ),
        "cases.toml: case k: role[0].actions[1]: pass_ball(1) but role 1 has no receive_ball(0)",
    ),
    (
        "pass-too-short",
        _single(
            '[[case.role]]\noffset = [0, 0]\nactions = [["get_ball"], ["pass_ball", 1]]\n[[case.role]]\noffset = [100, 100]\nactions = [["receive_ball", 0]]\n'
        ),
        "cases.toml: case k: role[0].actions[1]: pass of 141 mm is outside [300, 3000]",
    ),
    (
        "go-to-with-ball",
        _single('[[case.role]]\noffset = [0, 0]\nactions = [["get_ball"], ["go_to", 300, 0]]\n'),
        "cases.toml: case k: role[0].actions[1]: go_to while controlling the ball (use dribble)",
    ),
    (
        "turn-args",
        _single(
            '[[case.role]]\noffset = [0, 0]\nactions = [["get_ball"], ["turn", "left"], ["kick", "forward"]]\n'
        ),
        "cases.toml: case k: role[0].actions[1]: turn takes a heading in degrees, got 'left'",
    ),
    (
        "opponent-scope",
        _single(ROLE + "[[case.opponent]]\noffset = [400, 0]\nscope = [0, 100]\n"),
        "cases.toml: case k: opponent[0].scope: radii must be positive, got (0, 100)",
    ),
    (
        "too-many-robots",
        _single(ROLE + '[[case.role]]\noffset = [0, 100]\nactions = [["wait"]]\n' * 4),
        "cases.toml: case k: role: a case needs 1 to 4 robots, got 5",
    ),
]


@pytest.mark.parametrize(
    ("text", "message"), [(t, m) for _, t, m in INVALID], ids=[i for i, _, _ in INVALID]
)
def test_every_validation_error_is_one_line_naming_file_case_and_field(
    text: str, message: str
) -> None:
    with pytest.raises(CaseFileError) as raised:
        cases_from_text(text, "cases.toml")
    assert raised.value.errors == [message]


def test_duplicate_ids_across_files_name_both(tmp_path: Path) -> None:
    first, second = tmp_path / "a.toml", tmp_path / "b.toml"
    first.write_text(VALID)
    second.write_text(VALID)
    assert check_files([first, second]) == [
        f"{second}: case pass: id: duplicate of the case in {first}"
    ]


def test_every_error_of_a_file_is_reported(tmp_path: Path) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(
        _single(ROLE, 'id = "x"\ndefending_goal = "blue"\nball = [0, 0]\nball_scope = [1, 1]\n')
        + _single(
            ROLE, 'id = "y"\ndefending_goal = "cyan"\nball = [0, 9000]\nball_scope = [1, 1]\n'
        )
    )
    assert check_files([path]) == [
        f"{path}: case x: defending_goal: 'blue' is not one of yellow, cyan",
        f"{path}: case y: ball: (0, 9000) is outside the field |x| <= 2700, |y| <= 1800",
    ]


def test_unreadable_file_is_one_line(tmp_path: Path) -> None:
    missing = tmp_path / "missing.toml"
    assert check_files([missing]) == [f"{missing}: cannot read: No such file or directory"]


def test_packaged_case_files_are_valid() -> None:
    files = default_case_files()
    assert check_files(files) == []
    assert len(load_authored(files)) >= 34
