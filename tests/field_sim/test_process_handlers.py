"""The simulator process when the handler of a tick's last command steps it (`call_soon`):
what a transport that delivers on its own threads gets (`bus.inline`), over the memory bus."""

from __future__ import annotations

import asyncio
from collections.abc import AsyncIterator

import pytest

from bus.memory import MemoryBus
from bus.timeline import ListTimeline
from field_sim.process import SimSettings, SimulatorProcess
from field_sim.world import FieldSimulator
from tests.field_sim.test_process import SCENARIO, WAIT, K, Rig, Watch


class Calls:
    """`call_soon` that counts what the simulator asked for."""

    def __init__(self) -> None:
        self.count = 0

    def __call__(self, callback: object) -> object:
        self.count += 1
        assert callable(callback)
        return asyncio.get_running_loop().call_soon(callback)


@pytest.fixture(params=[5.0, 0.01], ids=["patient", "quick"])
async def handled(request: pytest.FixtureRequest) -> AsyncIterator[tuple[Rig, Calls]]:
    async for rig in _rig(request.param):
        yield rig


@pytest.fixture
async def handled_quick() -> AsyncIterator[tuple[Rig, Calls]]:
    async for rig in _rig(0.01):
        yield rig


async def _rig(step_timeout: float) -> AsyncIterator[tuple[Rig, Calls]]:
    bus = MemoryBus()
    timeline = ListTimeline()
    calls = Calls()
    process = SimulatorProcess(
        bus.transport("sim"),
        K,
        FieldSimulator(),
        SimSettings(autostart=SCENARIO, step_timeout=step_timeout),
        timeline=timeline,
        call_soon=calls,
    )
    rig = Rig(bus, process, Watch(bus.transport("watch")), bus.transport("referee"), timeline)
    stop = asyncio.Event()
    task = asyncio.ensure_future(process.run(stop))
    try:
        yield rig, calls
    finally:
        stop.set()
        await asyncio.wait_for(task, WAIT)


async def test_each_tick_is_stepped_by_the_handler_of_its_last_command(
    handled: tuple[Rig, Calls],
) -> None:
    rig, calls = handled
    first, second = rig.robot("attack-1"), rig.robot("attack-2")
    joined = await rig.watch.status(lambda s: s.robots == ("attack-1", "attack-2"))
    before = calls.count
    last = await rig.watch.status(lambda s: s.tick == joined.tick + 20)
    assert last.missed == () and last.playing
    for robot in (first, second):
        answered = [tick for tick in robot.ticks if tick >= joined.tick][:20]
        assert answered == list(range(joined.tick, joined.tick + 20))
    # One step asked for per tick, by the handler that completed it.
    assert calls.count - before == 20


async def test_a_silent_robot_is_stepped_past_at_its_timeout(
    handled_quick: tuple[Rig, Calls],
) -> None:
    rig, calls = handled_quick
    rig.robot("attack-1")
    rig.robot("attack-2", answering=False)
    joined = await rig.watch.status(lambda s: s.robots == ("attack-1", "attack-2"))
    after = await rig.watch.status(lambda s: s.tick == joined.tick + 3)
    assert after.missed == ("attack-2",)
    assert calls.count == 0  # never complete: the loop stepped each tick at its timeout


async def test_a_robot_that_leaves_is_not_waited_for(handled: tuple[Rig, Calls]) -> None:
    rig, _ = handled
    rig.robot("attack-1")
    silent = rig.robot("defend-1", answering=False)
    joined = await rig.watch.status(lambda s: s.robots == ("attack-1", "defend-1"))
    silent.transport.close()
    after = await rig.watch.status(lambda s: s.robots == ("attack-1",) and s.tick > joined.tick)
    later = await rig.watch.status(lambda s: s.tick == after.tick + 5)
    assert later.missed == ()


async def test_stop_and_start_between_ticks_replay_the_tick_that_was_waiting(
    handled: tuple[Rig, Calls],
) -> None:
    rig, _ = handled
    rig.robot("attack-1")
    await rig.watch.status(lambda s: s.robots == ("attack-1",) and s.tick >= 3)
    rig.control("stop", 0)
    stop = await rig.watch.event("stop")
    paused = await rig.watch.status(lambda s: not s.playing)
    assert paused.tick == stop.tick
    assert (await rig.watch.status()).tick == stop.tick
    rig.control("start", 0)
    start = await rig.watch.event("start")
    assert start.tick == stop.tick
    resumed = await rig.watch.status(lambda s: s.playing)
    assert resumed.tick == stop.tick
    await rig.watch.status(lambda s: s.tick == stop.tick + 3)
