"""The nemesis over real processes: when a process fault lands, and where it is placed."""

from __future__ import annotations

import asyncio
import time

import pytest

from bus.messages import SimStatus
from bus.timeline import TimelineEntry
from chaos.plan import parse_plan
from launcher.nemesis import Nemesis
from launcher.procs import Child, ProcessTable, ServiceSpec

KILL_AT_4S = """
name = "kill-attack-1"
description = "SIGKILL attack-1 4 s into every trial"
seed = 1

[[fault]]
kind = "kill"
target = "attack-1"
at = 4.0
"""


def status(trial: int, tick: int, *, playing: bool = True) -> SimStatus:
    return SimStatus("sim", tick / 10, tick=tick, trial=trial, playing=playing, clock="lockstep")


async def _run(
    statuses: list[SimStatus],
) -> tuple[int | None, list[TimelineEntry], dict[str, int]]:
    """Hand the nemesis `statuses` in one batch, as a loaded machine delivers them, with a
    real process as attack-1; then let the loop run what they scheduled."""
    table = ProcessTable()
    child = await table.start(ServiceSpec("attack-1", ("sleep", "30"), ready="never"))
    entries: list[TimelineEntry] = []

    async def restart(name: str) -> Child:
        raise AssertionError(f"no restart in this plan ({name})")

    nemesis = Nemesis(
        parse_plan(KILL_AT_4S, "kill.toml"),
        robots=("attack-1", "attack-2"),
        table=table,
        proxies={},
        restart=restart,
        record=entries.append,
        wall_clock=time.time,
    )
    for one in statuses:
        nemesis._on_status("sim/status", one)
    await asyncio.sleep(0)  # the callbacks the batch scheduled
    applied = nemesis.applied()
    if "kill" in applied:  # signalled: its exit follows
        await child.process.wait()
    status_then = child.process.returncode
    child.signal(9)
    await child.process.wait()
    return status_then, entries, applied


@pytest.mark.timeout(20)
def test_a_kill_is_placed_at_the_newest_status_delivered_with_the_one_that_made_it_due() -> None:
    killed, entries, applied = asyncio.run(_run([status(1, 40), status(1, 41), status(1, 42)]))
    assert applied == {"kill": 1}
    assert killed == -9
    (kill,) = [e for e in entries if e.kind == "process"]
    assert (kill.process, kill.data["event"], kill.trial, kill.tick) == ("attack-1", "kill", 1, 42)


@pytest.mark.timeout(20)
def test_a_kill_due_in_a_trial_that_ended_before_it_landed_is_not_carried_into_the_next() -> None:
    late = [status(1, 40), status(1, 45, playing=False), status(2, 0), status(2, 17)]
    running, entries, applied = asyncio.run(_run(late))
    assert applied == {"late": 1}
    assert [e for e in entries if e.kind == "process"] == []
    assert running is None  # attack-1 plays trial 2 untouched
