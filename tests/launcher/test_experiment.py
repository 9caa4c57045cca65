"""`cbrsoccer experiment`: the in-process experiment into a real SQLite file."""

from __future__ import annotations

import sqlite3
import subprocess
import sys
from pathlib import Path

import pytest


def experiment(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "launcher", "experiment", *args],
        capture_output=True, text=True, timeout=240, check=False,
    )  # fmt: skip


def rows(db: Path) -> list[tuple[object, ...]]:
    with sqlite3.connect(db) as connection:
        return connection.execute(
            "SELECT scenario, approach, number, seed, outcome, duration, defender_possession,"
            " backups, single_cases, multiple_cases, aborts, detail FROM trials"
            " ORDER BY scenario, approach, number"
        ).fetchall()


COMMON = ("--scenarios", "3", "--approaches", "cbr,reactive", "--seed", "7", "--timeout", "20")


def test_the_same_seed_gives_the_same_rows_with_one_and_two_workers(tmp_path: Path) -> None:
    one, two = tmp_path / "one.db", tmp_path / "two.db"
    first = experiment(*COMMON, "--trials", "3", "--workers", "1", "--db", str(one), "--run", "r")
    second = experiment(*COMMON, "--trials", "3", "--workers", "2", "--db", str(two), "--run", "r")
    assert first.returncode == 0, first.stderr
    assert second.returncode == 0, second.stderr
    assert len(rows(one)) == 6
    assert rows(one) == rows(two)
    assert "Table 1." in first.stdout
    # Every trial has its trace, the same bytes whichever worker played it.
    assert [t[:3] for t in traces(one)] == [t[:3] for t in rows(one)]
    assert traces(one) == traces(two)


def traces(db: Path) -> list[tuple[object, ...]]:
    with sqlite3.connect(db) as connection:
        return connection.execute(
            "SELECT scenario, approach, number, format, trace FROM traces"
            " ORDER BY scenario, approach, number"
        ).fetchall()


def test_a_rerun_resumes_and_plays_only_the_missing_trials(tmp_path: Path) -> None:
    db = tmp_path / "e.db"
    assert experiment(*COMMON, "--trials", "1", "--workers", "1", "--db", str(db)).returncode == 0
    before = rows(db)
    again = experiment(*COMMON, "--trials", "2", "--workers", "2", "--db", str(db))
    assert again.returncode == 0, again.stderr
    assert "2 trials to play (2 already recorded)" in again.stderr
    after = rows(db)
    assert len(after) == 4 and set(before) <= set(after)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (("--approaches", "cbr,smart"), "cbrsoccer experiment: argument --approaches: unknown approach 'smart' (cbr or reactive)"),
        (("--trials", "0"), "cbrsoccer experiment: argument --trials: expected a whole number from 1 to 100000, got '0'"),
        (("--trials", "1", "--scenarios", "nope.toml"), "cbrsoccer experiment: nope.toml: no such scenario file (the packaged scenarios are 1, 2, 3 and 4)"),
    ],
    ids=["bad-approach", "zero-trials", "missing-scenario"],
)  # fmt: skip
def test_bad_input_is_one_line_and_exit_2(
    tmp_path: Path, args: tuple[str, ...], message: str
) -> None:
    db = tmp_path / "e.db"
    done = experiment(*args, "--db", str(db))
    assert done.returncode == 2
    assert done.stderr.splitlines() == [message]
    assert not db.exists()


def test_an_existing_run_with_another_seed_is_refused_and_left_alone(tmp_path: Path) -> None:
    db = tmp_path / "e.db"
    assert (
        experiment(
            *COMMON, "--trials", "1", "--workers", "1", "--db", str(db), "--run", "x"
        ).returncode
        == 0
    )
    before = rows(db)
    done = experiment(
        "--scenarios", "3", "--seed", "8", "--trials", "1", "--db", str(db), "--run", "x"
    )
    assert done.returncode == 2
    assert len(done.stderr.splitlines()) == 1 and "run 'x'" in done.stderr
    assert rows(db) == before


def test_a_bad_profile_is_one_line_and_exit_2(tmp_path: Path) -> None:
    db = tmp_path / "e.db"
    done = experiment("--trials", "1", "--profile", "nope", "--db", str(db))
    assert done.returncode == 2
    assert done.stderr.splitlines() == [
        "cbrsoccer experiment: nope: no such profile file (the packaged profiles are "
        "clear-forward, clear-side-line, clear-upfield, clear-zone, eager-defender, firm-grip, "
        "front-edge, instant-keepers, paper, pressed-side-line, slow-ball, tight-kicks, "
        "turnover)"
    ]
    assert not db.exists()


def test_a_run_is_never_resumed_under_another_profile(tmp_path: Path) -> None:
    db = tmp_path / "e.db"
    args = ("--scenarios", "4", "--approaches", "cbr", "--seed", "7", "--trials", "1")
    first = experiment(*args, "--workers", "1", "--db", str(db), "--run", "p")
    assert first.returncode == 0, first.stderr
    before = rows(db)
    # The profile is stored with the run, and each trial keeps both possession counts.
    with sqlite3.connect(db) as connection:
        (settings,) = connection.execute("SELECT settings FROM runs").fetchone()
    assert '"profile": {"digest": ' in settings and '"name": "paper"' in settings
    assert '"possession": {"turnover": ' in str(before[0][-1])
    again = experiment(
        *args, "--trials", "2", "--db", str(db), "--run", "p", "--profile", "turnover"
    )
    assert again.returncode == 2
    [line] = again.stderr.splitlines()
    assert line.startswith("cbrsoccer experiment: run 'p' exists with profile paper (")
    assert "not turnover (" in line
    assert rows(db) == before
