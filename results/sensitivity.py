"""How `results/sensitivity-<seed>.*` are made: the paper's experiment under every shipped profile.

    .venv/bin/python results/sensitivity.py [--trials 100] [--seed 8888] [--workers 2]

For each profile in `field_sim/profiles/` (`paper` first) it runs `cbrsoccer experiment`
into one database, one run per profile named after it, then writes beside this file the
scoreboard of every run (`.txt`), all of them as one JSON object (`.json`), and the claims
table the README shows (`.md`): per scenario, whether the CBR team sends more balls to goal
(with the two-proportion test's p), loses fewer out and concedes less defender possession
than the reactive team, each with the two figures.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
CLI = [sys.executable, "-m", "launcher"]
SCENARIOS = ("1", "2", "3", "4")


def profiles() -> list[str]:
    names = sorted(path.stem for path in (REPO / "field_sim" / "profiles").glob("*.toml"))
    return ["paper", *(name for name in names if name != "paper")]


def run(args: list[str]) -> str:
    done = subprocess.run([*CLI, *args], cwd=REPO, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise SystemExit(f"cbrsoccer {' '.join(args)} failed: {done.stderr.strip()}")
    return done.stdout


def claims_row(profile: str, board: dict[str, Any]) -> str:
    mine = [row for row in board["outcomes"] if row["run"] == profile]
    outcomes = {(row["scenario"], row["approach"]): row for row in mine}
    tests = {
        (row["scenario"], row["measure"]): row
        for row in board["significance"]
        if row["run"] == profile
    }
    cells = []
    for scenario in SCENARIOS:
        cbr, reactive = outcomes[(scenario, "cbr")], outcomes[(scenario, "reactive")]
        to_goal = tests[(scenario, "to_goal")]
        goal_ok = cbr["to_goal_pct"] > reactive["to_goal_pct"]
        out_ok = cbr["out_pct"] < reactive["out_pct"]
        possession = (cbr["defender_possession_mean"], reactive["defender_possession_mean"])
        cells.append(
            f"{_mark(goal_ok)} {cbr['to_goal_pct']:.0f}/{reactive['to_goal_pct']:.0f}"
            f" (p {to_goal['p_value']:.2g})"
            f" · {_mark(out_ok)} {cbr['out_pct']:.0f}/{reactive['out_pct']:.0f}"
            f" · {_mark(possession[0] < possession[1])} {possession[0]:.1f}/{possession[1]:.1f}"
        )
    return f"| `{profile}` | " + " | ".join(cells) + " |"


def _mark(holds: bool) -> str:
    return "✓" if holds else "✗"


def main() -> None:
    parser = argparse.ArgumentParser(prog="results/sensitivity.py")
    parser.add_argument("--trials", type=int, default=100)
    parser.add_argument("--seed", type=int, default=8888)
    parser.add_argument("--workers", type=int, default=2)
    options = parser.parse_args()
    names = profiles()
    with tempfile.TemporaryDirectory(prefix="sensitivity-") as scratch:
        db = str(Path(scratch) / "sensitivity.db")
        for name in names:
            print(f"profile {name}", flush=True)
            trials, seed, workers = str(options.trials), str(options.seed), str(options.workers)
            run(
                [
                    *("experiment", "--trials", trials, "--seed", seed, "--workers", workers),
                    *("--db", db, "--run", name, "--profile", name),
                ]
            )
        text = [run(["scoreboard", "--db", db, "--run", name]) for name in names]
        board = json.loads(run(["scoreboard", "--db", db, "--json"]))
    stem = HERE / f"sensitivity-{options.seed}"
    stem.with_suffix(".txt").write_text("\n".join(text))
    stem.with_suffix(".json").write_text(json.dumps(board, indent=1) + "\n")
    header = "| profile | " + " | ".join(f"scenario {s}" for s in SCENARIOS) + " |"
    rule = "| --- |" + " --- |" * len(SCENARIOS)
    rows = [claims_row(name, board) for name in names]
    stem.with_suffix(".md").write_text("\n".join([header, rule, *rows]) + "\n")
    print(stem.with_suffix(".md").read_text())


if __name__ == "__main__":
    main()
