"""Trials per minute of `cbrsoccer experiment`: one worker (per core) and every core.

The same 160 seeded trials (4 scenarios x 2 approaches x 20) are played in process with one
worker and then with one worker per core; the projection is for the paper's 4 000 trials.
Trials are played to their end, so their length varies with the play: medians of 3 rounds,
and beside them the mean simulated length of a trial, to set against the paper
experiment's (21.6 s at 500 trials a cell, seed 7321). With 5 trials a cell the sample's
trials were longer than the experiment's (24.9 s) and each round's worker start-up weighed
on 40 trials: 424 trials a minute where 20 a cell gave 473 in the same session.
"""

from __future__ import annotations

import os
import statistics
import time
from pathlib import Path
from typing import Any

from field_sim.scenarios import load_scenario
from launcher.experiment import Settings, jobs, run_jobs

ROUNDS = 3
TRIALS_PER_CELL = 20
PAPER_TRIALS = 4000


def _round(workers: int, settings: Settings) -> tuple[float, float, float]:
    todo = jobs(["1", "2", "3", "4"], ["cbr", "reactive"], TRIALS_PER_CELL, 20070407, {})
    start = time.perf_counter()
    simulated = sum(float(fields["duration"]) for fields in run_jobs(todo, settings, workers))  # type: ignore[arg-type,misc]
    wall = time.perf_counter() - start
    return len(todo) / wall * 60.0, simulated / wall, simulated / len(todo)


def main(out_dir: Path) -> dict[str, Any]:
    settings = Settings(
        scenarios={name: load_scenario(name) for name in ("1", "2", "3", "4")},
        case_files=(),
        positioning="dependent",
        timeout=None,
    )
    cores = os.cpu_count() or 1
    figures: dict[str, Any] = {}
    print(
        f"{'workers':>8} {'trials/min':>11} {'sim s / wall s':>15} {'mean trial s':>13}"
        f" {'4000 trials in':>15}"
    )
    for workers in sorted({1, cores}):
        rounds = [_round(workers, settings) for _ in range(ROUNDS)]
        rate = statistics.median(r[0] for r in rounds)
        speed = statistics.median(r[1] for r in rounds)
        length = rounds[0][2]  # the same trials every round
        minutes = PAPER_TRIALS / rate
        figures[f"workers_{workers}"] = {
            "trials_per_minute": rate,
            "trials_per_minute_per_core": rate / workers,
            "simulated_per_wall_second": speed,
            "mean_trial_seconds": length,
            "paper_experiment_minutes": minutes,
        }
        print(f"{workers:>8} {rate:>11.0f} {speed:>15.0f} {length:>13.1f} {minutes:>12.1f} min")
    return figures
