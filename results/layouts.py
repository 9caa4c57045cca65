"""The paper's claims away from its four scenarios: seeded random layouts in the pattern of Fig. 11.

    .venv/bin/python results/layouts.py [--layouts 40] [--trials 10] [--seed 31] [--workers 2]
                                        [--profile NAME|FILE]

Half the layouts are as scenarios 1 and 2 (ball and attackers in the middle-back, A behind
the ball, B to its side, the defender waiting in its half, §6.1.2), half as scenarios 3 and 4
(ball and attackers in the middle-front, the defender "right in front of the ball", 550-750 mm
ahead of it). Each is written as a scenario file and played by both approaches with
`cbrsoccer experiment`; the script prints, pooled over all layouts and over each half, the
CBR and reactive to-goal and out rates with their two-proportion z, and the defender's
possession per trial. `results/sensitivity.py` asks the same of the four scenarios under every
profile.
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
CLI = [sys.executable, "-m", "launcher"]


def layout(rng: np.random.Generator, front: bool) -> dict[str, tuple[float, float]]:
    """One layout's positions (the attackers attack the cyan goal, +x)."""
    if front:
        ball = (rng.uniform(700, 1400), rng.uniform(-1200, 1200))
        a = (ball[0] - rng.uniform(250, 350), ball[1])
        b = (ball[0] - 350, ball[1] + math.copysign(900, -ball[1]))
        defender = (min(ball[0] + rng.uniform(550, 750), 1850.0), ball[1])
    else:
        ball = (rng.uniform(-1400, -600), rng.uniform(-1300, 1300))
        a = (ball[0] - 350, ball[1])
        b = (ball[0] - 300, ball[1] + math.copysign(rng.uniform(700, 1000), -ball[1]))
        defender = (rng.uniform(50, 500), ball[1] * rng.uniform(0.5, 1.0))
    b = (b[0], max(-1650.0, min(1650.0, b[1])))
    goalie = (2530.0, max(-400.0, min(400.0, 0.15 * ball[1])))
    return {"ball": ball, "A": a, "B": b, "defender": defender, "goalie": goalie}


def scenario_text(name: str, places: dict[str, tuple[float, float]]) -> str:
    lines = [f'name = "{name}"', "", "[ball]", f"x = {places['ball'][0]:.0f}.0"]
    lines.append(f"y = {places['ball'][1]:.0f}.0")
    for robot in ("A", "B", "defender", "goalie"):
        x, y = places[robot]
        theta = 0.0 if robot in ("A", "B") else 180.0
        lines += ["", f"[robots.{robot}]", f"x = {x:.0f}.0", f"y = {y:.0f}.0", f"theta = {theta}"]
    return "\n".join(lines) + "\n"


def run(args: list[str]) -> str:
    done = subprocess.run([*CLI, *args], cwd=REPO, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise SystemExit(f"cbrsoccer {' '.join(args)} failed: {done.stderr.strip()}")
    return done.stdout


def z_test(p1: float, n1: int, p2: float, n2: int) -> float:
    pooled = (p1 * n1 + p2 * n2) / (n1 + n2)
    spread = math.sqrt(pooled * (1.0 - pooled) * (1.0 / n1 + 1.0 / n2))
    return (p1 - p2) / spread if spread else 0.0


def main() -> None:
    parser = argparse.ArgumentParser(prog="results/layouts.py")
    parser.add_argument("--layouts", type=int, default=40)
    parser.add_argument("--trials", type=int, default=10)
    parser.add_argument("--seed", type=int, default=31)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--profile", default="paper")
    options = parser.parse_args()
    rng = np.random.default_rng(options.seed)
    with tempfile.TemporaryDirectory(prefix="layouts-") as scratch:
        files, halves = [], {}
        for number in range(options.layouts):
            front = number % 2 == 1
            path = Path(scratch) / f"layout{number:02d}.toml"
            path.write_text(scenario_text(f"layout {number}", layout(rng, front)))
            files.append(str(path))
            halves[f"layout {number}"] = "front" if front else "back"
        db = str(Path(scratch) / "layouts.db")
        run(
            [
                *("experiment", "--trials", str(options.trials), "--seed", str(options.seed)),
                *("--workers", str(options.workers), "--scenarios", ",".join(files)),
                *("--db", db, "--run", "layouts", "--profile", options.profile),
            ]
        )
        board = json.loads(run(["scoreboard", "--db", db, "--run", "layouts", "--json"]))
    pooled: dict[tuple[str, str], list[float]] = {}
    for row in board["outcomes"]:
        half = halves[row["scenario"].split("@")[0]]
        for part in ("all", half):
            sums = pooled.setdefault((part, row["approach"]), [0.0, 0.0, 0.0, 0.0])
            trials = row["trials"]
            sums[0] += trials
            sums[1] += row["to_goal_pct"] * trials / 100.0
            sums[2] += row["out_pct"] * trials / 100.0
            sums[3] += row["defender_possession_mean"] * trials
    for part in ("all", "back", "front"):
        cbr, reactive = pooled[(part, "cbr")], pooled[(part, "reactive")]
        n1, n2 = int(cbr[0]), int(reactive[0])
        goal = (cbr[1] / n1, reactive[1] / n2)
        out = (cbr[2] / n1, reactive[2] / n2)
        print(
            f"{part:5s} trials {n1}/{n2}: to goal {100 * goal[0]:.1f} vs {100 * goal[1]:.1f} %"
            f" (z {z_test(goal[0], n1, goal[1], n2):+.2f}), out {100 * out[0]:.1f} vs"
            f" {100 * out[1]:.1f} % (z {z_test(out[0], n1, out[1], n2):+.2f}), defender"
            f" possession {cbr[3] / n1:.2f} vs {reactive[3] / n2:.2f}"
        )


if __name__ == "__main__":
    main()
