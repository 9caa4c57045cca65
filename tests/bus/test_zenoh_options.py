"""ZenohTransport's options for a lockstep process: handlers inline, no loopback."""

from __future__ import annotations

import asyncio
import threading

import pytest

from bus.keys import MatchKeys
from bus.messages import BallPercept, Belief, MotorCommand
from bus.zenoh_transport import ZenohTransport
from tests.support.processes import Service

pytestmark = pytest.mark.integration

K = MatchKeys("options")
WAIT = 10.0


async def ready(publisher: ZenohTransport, subscriber: ZenohTransport, name: str) -> None:
    """Until the publisher's side sees the subscriber's token (so its subscribers too)."""
    loop = asyncio.get_running_loop()
    seen: asyncio.Queue[bool] = asyncio.Queue()
    publisher.subscribe_liveliness(
        K.alive("test", name, "1"),
        lambda _k, alive: loop.call_soon_threadsafe(seen.put_nowait, alive),
    )
    subscriber.declare_liveliness(K.alive("test", name, "1"))
    assert await asyncio.wait_for(seen.get(), WAIT)


async def test_inline_handlers_run_off_the_loop_in_order(router: tuple[Service, str]) -> None:
    loop = asyncio.get_running_loop()
    sim = ZenohTransport.open(router[1], inline=True)
    robot = ZenohTransport.open(router[1])
    got: list[int] = []
    threads: set[int] = set()
    done = asyncio.Event()
    try:
        assert sim.inline and not robot.inline

        def on_command(_key: str, command: MotorCommand) -> None:
            got.append(command.tick)
            threads.add(threading.get_ident())
            if len(got) == 50:
                loop.call_soon_threadsafe(done.set)

        sim.subscribe(K.cmd_all, on_command, MotorCommand)
        await ready(robot, sim, "sim")
        for tick in range(50):
            command = MotorCommand(sender="attack-1", time=0.1 * tick, tick=tick, action="stop")
            robot.publish(K.cmd("attack-1"), command)
        await asyncio.wait_for(done.wait(), WAIT)
        assert got == list(range(50))
        assert threading.get_ident() not in threads
    finally:
        robot.close()
        sim.close()


def belief(robot_id: int, tick: int) -> Belief:
    ball = BallPercept(x=0.0, y=0.0, vx=0.0, vy=0.0, seen=True)
    return Belief(
        sender=f"attack-{robot_id}", time=0.1 * tick, tick=tick, trial=0,
        robot=f"attack-{robot_id}", pose=(0.0, 0.0, 0.0), ball=ball, has_ball=False,
        state="INITIAL", epoch=0, selector="",
    )  # fmt: skip


class Heard:
    """The ticks of the beliefs one session's handler got, handed to the loop in order."""

    def __init__(self) -> None:
        self._loop = asyncio.get_running_loop()
        self.ticks: asyncio.Queue[int] = asyncio.Queue()

    def __call__(self, _key: str, message: Belief) -> None:
        self._loop.call_soon_threadsafe(self.ticks.put_nowait, message.tick)

    async def next(self) -> int:
        return await asyncio.wait_for(self.ticks.get(), WAIT)


async def test_without_loopback_a_session_does_not_hear_itself(
    router: tuple[Service, str],
) -> None:
    robot = ZenohTransport.open(router[1], inline=True, loopback=False)
    mate = ZenohTransport.open(router[1], inline=True)
    try:
        at_robot, at_mate = Heard(), Heard()
        robot.subscribe(f"{K.team('attack')}/**", at_robot, Belief)
        mate.subscribe(f"{K.team('attack')}/**", at_mate, Belief)
        await ready(robot, mate, "mate")
        await ready(mate, robot, "robot")
        for tick in range(3):
            robot.publish(K.belief("attack", 1), belief(1, tick))
        assert [await at_mate.next() for _ in range(3)] == [0, 1, 2]
        mate.publish(K.belief("attack", 2), belief(2, 9))
        # The robot's own three went out before the mate's: it would have heard them first.
        assert await at_robot.next() == 9
        assert at_robot.ticks.empty()
    finally:
        robot.close()
        mate.close()
