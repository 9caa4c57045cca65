"""The `cbrsoccer cases` commands end to end, as a user runs them (a subprocess)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

PROBLEM = {
    "defending_goal": "yellow",
    "ball": [900, 0],
    "team": {"1": [700, 0], "2": [1000, 800]},
    "opponents": [[1400, 0], [2450, 0]],
}


def cbrsoccer(*args: str, stdin: str | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "launcher", *args],
        input=stdin,
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )


def test_dump_prints_the_expanded_case_base() -> None:
    done = cbrsoccer("cases", "dump")
    assert done.returncode == 0, done.stderr
    cases = json.loads(done.stdout)["cases"]
    assert len(cases) == 156
    by_id = {c["id"]: c for c in cases}
    assert by_id["paper-fig3~y"] == {
        "id": "paper-fig3~y",
        "defending_goal": "yellow",
        "ball": [2240.0, -1470.0],
        "ball_scope": [609.0, 406.0],
        "robots": [[-250.0, 0.0]],
        "opponents": [],
        "ball_path": [
            {
                "start": [0.0, 0.0],
                "end": by_id["paper-fig3~y"]["ball_path"][0]["end"],
                "rmin": 100.0,
                "rmax": 400.0,
            }
        ],
        "actions": [[["get_ball"], ["kick", "left"]]],
        "source": "paper-fig3",
    }
    assert by_id["paper-fig3~y"]["ball_path"][0]["end"] == pytest.approx([0.0, 1560.0])
    assert set(by_id["pass-defender-ahead-centre"]) == {
        "id", "defending_goal", "ball", "ball_scope", "robots", "opponents", "ball_path", "actions", "source",
    }  # fmt: skip


def test_retrieve_one_problem_from_a_file(tmp_path: Path) -> None:
    path = tmp_path / "problem.json"
    path.write_text(json.dumps(PROBLEM))
    done = cbrsoccer("cases", "retrieve", str(path))
    assert done.returncode == 0, done.stderr
    result = json.loads(done.stdout)
    assert result["retrieved"] == "pass-defender-ahead-midfront"
    assert result["correspondence"] == {"1": 0, "2": 1}
    first = result["candidates"][0]
    assert first["id"] == "pass-defender-ahead-midfront"
    assert (first["restrictions"], first["teammates"], first["interval"]) == (1, 2, "H")
    assert first["cost"] == pytest.approx(200.0 + 100.0 * 2**0.5 + 0.0, abs=200)
    assert set(first) == {"id", "similarity", "cost", "restrictions", "teammates", "interval"}


def test_retrieve_a_list_from_standard_input_with_explain() -> None:
    far = {**PROBLEM, "ball": [-2600, 1700], "team": {"1": [0, 0]}, "opponents": []}
    done = cbrsoccer("cases", "retrieve", "-", "--explain", stdin=json.dumps([PROBLEM, far]))
    assert done.returncode == 0, done.stderr
    first, second = json.loads(done.stdout)
    assert first["retrieved"] == "pass-defender-ahead-midfront"
    assert second == {
        "retrieved": None,
        "correspondence": {},
        "candidates": [],
        "explain": second["explain"],
    }
    assert len(second["explain"]) == 78
    tests = {e["id"]: e["test"] for e in first["explain"]}
    assert tests["pass-defender-ahead-midfront"] == "candidate"
    assert tests["fwd-midfront-centre"] == "path"
    assert tests["fwd-back-centre"] == "ball"
    detail = {e["id"]: e["detail"] for e in first["explain"]}
    assert detail["fwd-midfront-centre"] == (
        "opponent at (1400, 0) on ball-path segment 0 (membership 1.000 > 0.367)"
    )


@pytest.mark.parametrize(
    ("stdin", "message"),
    [
        ("{", "cbrsoccer cases retrieve: standard input: not JSON: Expecting property name enclosed in double quotes at line 1 column 2"),
        ('{"ball": [0, 0], "team": {}}', "cbrsoccer cases retrieve: standard input: problem.defending_goal: missing"),
        ('{"defending_goal": "red", "ball": [0, 0], "team": {}}', "cbrsoccer cases retrieve: standard input: problem.defending_goal: 'red' is not one of yellow, cyan"),
        ('{"defending_goal": "cyan", "ball": [0], "team": {}}', "cbrsoccer cases retrieve: standard input: problem.ball: expected [x, y] numbers, got [0]"),
        ('[{"defending_goal": "cyan", "ball": [0, 0], "team": {"1": "here"}}]', 'cbrsoccer cases retrieve: standard input: problem[0].team.1: expected [x, y] numbers, got "here"'),
        ('{"defending_goal": "cyan", "ball": [0, 0], "team": {"1": [1e300, 0]}}', "cbrsoccer cases retrieve: standard input: problem.team.1: [1e+300, 0] is outside ±100000 mm"),
        ('{"defending_goal": "cyan", "ball": [0, 0], "team": {}, "speed": 1}', "cbrsoccer cases retrieve: standard input: problem.speed: unknown field"),
        ("3", "cbrsoccer cases retrieve: standard input: problem: expected an object, got int"),
    ],
    ids=["not-json", "missing-goal", "bad-goal", "short-ball", "bad-robot", "huge", "unknown-field", "not-object"],
)  # fmt: skip
def test_a_malformed_problem_is_one_line_and_exit_2(stdin: str, message: str) -> None:
    done = cbrsoccer("cases", "retrieve", "-", stdin=stdin)
    assert done.returncode == 2
    assert done.stdout == ""
    assert done.stderr.splitlines() == [message]


def test_a_missing_problem_file_is_one_line(tmp_path: Path) -> None:
    done = cbrsoccer("cases", "retrieve", str(tmp_path / "nope.json"))
    assert done.returncode == 2
    assert done.stderr.splitlines() == [
        f"cbrsoccer cases retrieve: cannot read {tmp_path / 'nope.json'}: "
        f"[Errno 2] No such file or directory: '{tmp_path / 'nope.json'}'"
    ]


def test_check_passes_on_the_packaged_files() -> None:
    done = cbrsoccer("cases", "check")
    assert done.returncode == 0, done.stderr
    assert done.stdout == "4 case file(s) valid: 156 cases with their symmetric versions\n"


def test_check_reports_every_error_and_exits_2(tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text(
        '[[case]]\nid = "x"\ndefending_goal = "yellow"\nball = [0, 0]\nball_scope = [1, 1]\n'
    )
    broken = tmp_path / "broken.toml"
    broken.write_text("[[case]\n")
    done = cbrsoccer("cases", "check", str(bad), str(broken))
    assert done.returncode == 2
    assert done.stderr.splitlines() == [
        f"{bad}: case x: role: missing",
        f"{broken}: invalid TOML: Expected ']]' at the end of an array declaration (at line 1, column 7)",
    ]


def test_retrieve_with_other_case_files(tmp_path: Path) -> None:
    own = tmp_path / "own.toml"
    own.write_text(
        '[[case]]\nid = "mine"\ndefending_goal = "yellow"\nball = [900, 0]\nball_scope = [500, 500]\n'
        '[[case.role]]\noffset = [-200, 0]\nactions = [["get_ball"], ["kick", "left"]]\n'
    )
    done = cbrsoccer("cases", "retrieve", "-", "--cases", str(own), stdin=json.dumps(PROBLEM))
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout)["retrieved"] == "mine"


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (("cases", "fetch"), "cbrsoccer cases: argument COMMAND: invalid choice: 'fetch' (choose from 'dump', 'retrieve', 'check', 'show')"),
        (("cases", "retrieve", "x.json", "--engine", "slow"), "cbrsoccer cases retrieve: argument --engine: invalid choice: 'slow' (choose from 'fast', 'reference')"),
    ],
    ids=["unknown-subcommand", "bad-engine"],
)  # fmt: skip
def test_a_wrong_flag_is_one_line_and_exit_2(args: tuple[str, ...], message: str) -> None:
    done = cbrsoccer(*args)
    assert done.returncode == 2
    assert done.stderr.splitlines() == [message]


OWN_CASE = (
    '[[case]]\nid = "mine"\ndefending_goal = "yellow"\nball = [900, 0]\nball_scope = [500, 500]\n'
    '[[case.role]]\noffset = [-200, 0]\nactions = [["get_ball"], ["kick", "left"]]\n'
)
# Ball 100 mm off the case's ball: similarity exp(-(100/500)²); robot 1 100 mm from (700, 100).
NEAR_OWN = {
    "defending_goal": "yellow",
    "ball": [900, 100],
    "team": {"1": [700, 0], "2": [1000, 800]},
    "opponents": [[1400, 0]],
}
NEAR_OWN_ANSWER = (
    '{"retrieved":"mine","correspondence":{"1":0},"candidates":['
    '{"id":"mine","similarity":0.9607894391523232,"cost":100.0,"restrictions":0,"teammates":1,"interval":"H"},'
    '{"id":"mine~y","similarity":0.9607894391523232,"cost":100.0,"restrictions":0,"teammates":1,"interval":"H"}]}'
)  # fmt: skip


@pytest.fixture
def own_cases(tmp_path: Path) -> Path:
    path = tmp_path / "own.toml"
    path.write_text(OWN_CASE)
    return path


def test_the_answer_is_one_compact_line(own_cases: Path) -> None:
    done = cbrsoccer(
        "cases", "retrieve", "-", "--cases", str(own_cases), stdin=json.dumps(NEAR_OWN, indent=2)
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout == NEAR_OWN_ANSWER + "\n"


def test_pretty_indents_the_answer(own_cases: Path) -> None:
    done = cbrsoccer(
        "cases", "retrieve", "-", "--pretty", "--cases", str(own_cases), stdin=json.dumps(NEAR_OWN)
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout == json.dumps(json.loads(NEAR_OWN_ANSWER), indent=2) + "\n"


@pytest.mark.parametrize(
    ("flags", "expected"),
    [
        ((), "[" + ",\n".join([NEAR_OWN_ANSWER] * 3) + "]\n"),
        (("--pretty",), json.dumps([json.loads(NEAR_OWN_ANSWER)] * 3, indent=2) + "\n"),
    ],
    ids=["compact", "pretty"],
)
def test_a_list_is_answered_with_a_list(
    own_cases: Path, flags: tuple[str, ...], expected: str
) -> None:
    done = cbrsoccer(
        "cases",
        "retrieve",
        "-",
        *flags,
        "--cases",
        str(own_cases),
        stdin=json.dumps([NEAR_OWN] * 3),
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout == expected


def test_an_empty_list_is_answered_with_an_empty_list() -> None:
    done = cbrsoccer("cases", "retrieve", "-", stdin="[]\n")
    assert (done.returncode, done.stdout) == (0, "[]\n")


def test_json_lines_are_answered_a_line_each(own_cases: Path) -> None:
    far = {**NEAR_OWN, "ball": [-2000, 0]}
    lines = f"{json.dumps(NEAR_OWN)}\n\n{json.dumps(far)}\n{json.dumps(NEAR_OWN)}\n"
    done = cbrsoccer("cases", "retrieve", "-", "--cases", str(own_cases), stdin=lines)
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines() == [
        NEAR_OWN_ANSWER,
        '{"retrieved":null,"correspondence":{},"candidates":[]}',
        NEAR_OWN_ANSWER,
    ]


@pytest.mark.parametrize(
    ("bad", "message"),
    [
        ('{"defending_goal": "cyan", "ball": [0, 0], "team": {}, "speed": 1}', "cbrsoccer cases retrieve: standard input: line 3: problem.speed: unknown field"),
        ('{"defending_goal": ', "cbrsoccer cases retrieve: standard input: line 3: not JSON: Expecting value at column 20"),
    ],
    ids=["bad-problem", "not-json"],
)  # fmt: skip
def test_a_bad_line_stops_the_batch_there(own_cases: Path, bad: str, message: str) -> None:
    lines = f"{json.dumps(NEAR_OWN)}\n\n{bad}\n{json.dumps(NEAR_OWN)}\n"
    done = cbrsoccer("cases", "retrieve", "-", "--cases", str(own_cases), stdin=lines)
    assert done.returncode == 2
    assert done.stdout == NEAR_OWN_ANSWER + "\n"
    assert done.stderr.splitlines() == [message]


@pytest.mark.timeout(60)
def test_json_lines_are_answered_as_they_arrive(own_cases: Path) -> None:
    """A pipe gets each answer before it sends the next problem."""
    with subprocess.Popen(
        [sys.executable, "-m", "launcher", "cases", "retrieve", "-", "--cases", str(own_cases)],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    ) as child:
        assert child.stdin is not None and child.stdout is not None
        for _ in range(3):
            child.stdin.write(json.dumps(NEAR_OWN) + "\n")
            child.stdin.flush()
            assert child.stdout.readline() == NEAR_OWN_ANSWER + "\n"
        child.stdin.close()
        assert child.stdout.read() == ""
        assert child.wait() == 0
