"""`cbrsoccer run` in lockstep: trials per minute and simulated time per real time.

Each of RUNS runs is the whole command as a user types it (router, simulator, four robot
processes with their real brains, the referee; scenario 3, cbr, TRIALS trials), into a
fresh database. Figures per run:

- trials per minute of the whole command (start-up and shut-down included);
- trials per minute of play: from the referee's readiness to its last trial line;
- simulated/real time while a trial plays: the trials' simulated durations over the wall
  time the referee measured between each trial's start and its outcome.
"""

from __future__ import annotations

import queue
import sqlite3
import statistics
import subprocess
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

from tests.support.processes import PYTHON, REPO

RUNS = 3
TRIALS = 5
SEED = 1
TARGET_SPEED_UP = 20.0
TIMEOUT = 300.0


def main(out_dir: Path) -> dict[str, Any]:
    runs = []
    with tempfile.TemporaryDirectory(prefix="bench-run-") as scratch:
        for index in range(RUNS):
            runs.append(_one_run(Path(scratch) / f"run{index}.db", f"bench-{index}"))
    figures = {
        "scenario": "3",
        "approach": "cbr",
        "clock": "lockstep",
        "trials_per_run": TRIALS,
        "runs": runs,
        "median_trials_per_minute": statistics.median(r["trials_per_minute"] for r in runs),
        "median_play_trials_per_minute": statistics.median(
            r["play_trials_per_minute"] for r in runs
        ),
        "median_sim_to_real": statistics.median(r["sim_to_real"] for r in runs),
        "median_startup_seconds": statistics.median(r["startup_seconds"] for r in runs),
        "target_sim_to_real": TARGET_SPEED_UP,
    }
    _print(figures)
    return figures


def _one_run(db: Path, name: str) -> dict[str, Any]:
    argv = [
        *(PYTHON, "-m", "launcher", "run", "--scenario", "3", "--approach", "cbr"),
        *("--trials", str(TRIALS), "--seed", str(SEED), "--db", str(db), "--run", name),
        *("--clock", "lockstep", "--match", name),
    ]
    began = time.monotonic()
    launcher = subprocess.Popen(
        argv, cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True
    )
    lines: queue.Queue[tuple[float, str]] = queue.Queue()

    def read() -> None:
        assert launcher.stderr is not None
        for line in launcher.stderr:
            lines.put((time.monotonic(), line))

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    try:
        status = launcher.wait(timeout=TIMEOUT)
    finally:
        if launcher.poll() is None:
            launcher.kill()
            launcher.wait()
    ended = time.monotonic()
    reader.join(timeout=10.0)
    stamped = list(lines.queue)
    if status != 0:
        raise RuntimeError(f"{' '.join(argv)} exited with {status}: {[t for _, t in stamped]}")
    ready = next(at for at, text in stamped if "started referee" in text)
    last = [at for at, text in stamped if f"{TRIALS}/{TRIALS}" in text][-1]
    with sqlite3.connect(db) as connection:
        rows = connection.execute(
            "SELECT duration, json_extract(detail, '$.wall_seconds') FROM trials"
        ).fetchall()
    simulated = sum(float(d) for d, _ in rows)
    played = sum(float(w) for _, w in rows)
    return {
        "wall_seconds": ended - began,
        "startup_seconds": ready - began,
        "trials_per_minute": 60.0 * len(rows) / (ended - began),
        "play_trials_per_minute": 60.0 * len(rows) / (last - ready),
        "simulated_seconds": simulated,
        "playing_wall_seconds": played,
        "sim_to_real": simulated / played,
    }


def _print(figures: dict[str, Any]) -> None:
    print(f"{'measure (cbrsoccer run, scenario 3, cbr, lockstep)':<52}{'median':>10}")
    rows = [
        ("trials per minute, whole command", "median_trials_per_minute", ".1f"),
        ("trials per minute, play only", "median_play_trials_per_minute", ".1f"),
        ("simulated / real time while playing", "median_sim_to_real", ".1f"),
        ("start-up until the referee starts (s)", "median_startup_seconds", ".2f"),
    ]
    for label, key, form in rows:
        print(f"{label:<52}{figures[key]:>10{form}}")
    ratios = ", ".join(f"{run['sim_to_real']:.1f}" for run in figures["runs"])
    print(f"runs: {ratios} x real time; target >= {TARGET_SPEED_UP:.0f} x")
