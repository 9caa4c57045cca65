"""Field simulator core: control ticks per second, in process, with a busy field.

Scenario 3 (the four robots and the ball close together); each tick every robot gets a
fresh command: the attackers go for the ball and kick it when it is in reach, the defender
and the goalie walk to targets that change every 20 ticks. When the ball goes out the
world is reset with the next seed, as an experiment run would. Ten substeps per tick, all
in one process, no bus: this is the ceiling the simulator process can tick at.
"""

from __future__ import annotations

import math
import statistics
import time
from pathlib import Path

import numpy as np

from bus.messages import MotorCommand, Percept
from field_sim import geometry
from field_sim.scenarios import load_scenario
from field_sim.world import FieldSimulator

TICKS = 3000
REPEATS = 5
TARGET_TICKS_PER_SECOND = 2000.0
KICKS = ("forward", "left", "right", "pass")


def _command(view: Percept, tick: int, rng: np.random.Generator) -> MotorCommand:
    x, y, theta = view.pose
    ball = view.ball
    if view.robot.startswith("attack"):
        hx = x + geometry.HOLD_DISTANCE * math.cos(theta)
        hy = y + geometry.HOLD_DISTANCE * math.sin(theta)
        if math.hypot(ball.x - hx, ball.y - hy) <= geometry.GRAB_REACH:
            kind = KICKS[int(rng.integers(len(KICKS)))]
            return MotorCommand(
                sender=view.robot, time=view.time, tick=tick, action="kick", kick=kind,
                kick_distance=float(rng.uniform(500.0, 2500.0)),
            )  # fmt: skip
        heading = math.atan2(ball.y - y, ball.x - x)
        behind = (
            ball.x - geometry.HOLD_DISTANCE * math.cos(heading),
            ball.y - geometry.HOLD_DISTANCE * math.sin(heading),
            heading,
        )
        return MotorCommand(
            sender=view.robot, time=view.time, tick=tick, action="goto", target=behind
        )
    if tick % 20 == 0:
        target = (float(rng.uniform(0.0, 2500.0)), float(rng.uniform(-1500.0, 1500.0)), 0.0)
        return MotorCommand(
            sender=view.robot, time=view.time, tick=tick, action="goto", target=target
        )
    return MotorCommand(
        sender=view.robot, time=view.time, tick=tick, action="walk", vx=150.0, omega=0.5
    )


def _run(ticks: int, seed: int) -> tuple[float, int, int, float]:
    """Seconds taken, resets and kicks for `ticks` ticks starting from `seed`, and the
    thread's CPU seconds (which another process on the core does not add to)."""
    scenario = load_scenario("3")
    sim = FieldSimulator()
    rng = np.random.default_rng(seed)
    sim.reset(scenario, seed)
    resets = kicks = 0
    started, cpu = time.perf_counter(), time.thread_time()
    for _ in range(ticks):
        tick = sim.tick
        commands = {name: _command(sim.percept(name), tick, rng) for name in sim.robots}
        events = sim.step(commands)
        kicks += sum(1 for event in events if event.kind == "kick")
        if not sim.in_play:
            seed += 1
            resets += 1
            sim.reset(scenario, seed)
    return time.perf_counter() - started, resets, kicks, time.thread_time() - cpu


def main(out_dir: Path) -> dict[str, object]:
    del out_dir  # figures only; nothing to write beside the JSON the runner saves
    _run(200, 0)  # warm-up: imports, allocator, branch caches
    runs = [_run(TICKS, 1000 * repeat) for repeat in range(REPEATS)]
    rates = [TICKS / seconds for seconds, _, _, _ in runs]
    median = statistics.median(rates)
    cpu_us = statistics.median(1e6 * cpu / TICKS for _, _, _, cpu in runs)
    print(f"{'repeat':>6}  {'ticks/s':>9}  {'resets':>6}  {'kicks':>5}")
    for repeat, ((_seconds, resets, kicks, _cpu), rate) in enumerate(zip(runs, rates, strict=True)):
        print(f"{repeat:>6}  {rate:>9.0f}  {resets:>6}  {kicks:>5}")
    verdict = "ok" if median >= TARGET_TICKS_PER_SECOND else "BELOW TARGET"
    print(f"median {median:.0f} ticks/s (target >= {TARGET_TICKS_PER_SECOND:.0f}): {verdict}")
    print(f"per tick {1e6 / median:.0f} us, per substep {1e5 / median:.1f} us (incl. percepts)")
    print(f"CPU per tick (thread time, median) {cpu_us:.0f} us")
    return {
        "ticks_per_repeat": TICKS,
        "repeats": REPEATS,
        "ticks_per_second": rates,
        "median_ticks_per_second": median,
        "target_ticks_per_second": TARGET_TICKS_PER_SECOND,
        "median_cpu_us_per_tick": cpu_us,
        "resets": [resets for _, resets, _, _ in runs],
        "kicks": [kicks for _, _, kicks, _ in runs],
    }
