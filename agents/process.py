"""The robot process: the asyncio/Zenoh shell around the robot core (DESIGN.md §1, §5, §10).

Everything a robot does with its inputs is `agents.robot_core.RobotCore`, which the
in-process runner runs too; this shell only adds the event loop (percepts are answered
once the loop's current batch of deliveries is in, so the newest of several is the one
answered), the Zenoh session and the signals.

Nothing goes on the wire beyond DESIGN.md §10, but the process prints (stdout, one line
each, flushed) the milestones a test or an operator waits on:

    robot attack-1 ready (cbr, dependent) on tcp/127.0.0.1:7447
    peer attack-1 attack-2 joined                   (or left: its last token went)
    state attack-1 ADAPT epoch=(3,attack-1) case=pass-x coordinator=attack-2 trial=0 tick=41
    abort attack-1 epoch=(3,attack-1) ball 700 mm from the case's
    control attack-1 reset trial=4
    robot attack-1 stopping

`case=-` / `coordinator=-` mean none; `trial=-1 tick=-1` that no percept came yet. With a
timeline (`cbrsoccer robot --timeline`) it also prints its part of the run's timeline as
`timeline {json}` lines (see bus.timeline).
"""

from __future__ import annotations

import asyncio
import signal
import time
from collections.abc import Callable

from agents.brain import Brain
from agents.robot_core import RobotCore
from agents.spec import (
    DEFAULT_MATCH,
    ROLES_OF_TEAM,
    Approach,
    RobotProcessError,
    RobotSpec,
    Role,
    build_brain,
    load_case_base,
)
from bus.credentials import NO_CREDENTIALS, ClientSecurity
from bus.hooks import NO_HOOKS, ServiceHooks
from bus.keys import MatchKeys
from bus.staleness import Backlog
from bus.timeline import NullTimeline, Timeline
from bus.transport import Transport
from bus.zenoh_transport import ZenohTransport

__all__ = [
    "DEFAULT_MATCH",
    "ROLES_OF_TEAM",
    "Approach",
    "RobotProcess",
    "RobotProcessError",
    "RobotSpec",
    "Role",
    "build_brain",
    "load_case_base",
    "serve",
]


class RobotProcess(RobotCore):
    """The core on the running asyncio loop: a percept from the bus is answered after the
    loop's current batch of callbacks, so that the newest of a burst is the one answered
    (or after the transport's current batch: `call_soon`, for a transport that delivers on
    its own threads)."""

    def __init__(
        self,
        spec: RobotSpec,
        brain: Brain,
        transport: Transport,
        incarnation: str,
        *,
        emit: Callable[[str], None] | None = None,
        observe: Callable[[RobotProcess], None] | None = None,
        timeline: Timeline | None = None,
        loop: asyncio.AbstractEventLoop | None = None,
        cases: str | None = None,
        call_soon: Callable[[Callable[[], None]], object] | None = None,
        team_messages: bool = True,
        clock: Callable[[], float] | None = None,
        heard: Callable[[str], bool] | None = None,
    ) -> None:
        self._loop = loop
        watch = None if observe is None else (lambda _core: observe(self))
        super().__init__(
            spec,
            brain,
            transport,
            incarnation,
            emit=emit,
            observe=watch,
            timeline=timeline,
            call_soon=call_soon or self._soon,
            cases=cases,
            team_messages=team_messages,
            clock=clock,
            heard=heard,
        )

    def _soon(self, callback: Callable[[], None]) -> object:
        loop = self._loop if self._loop is not None else asyncio.get_running_loop()
        return loop.call_soon(callback)


async def serve(
    spec: RobotSpec,
    brain: Brain,
    router: str,
    incarnation: str,
    *,
    emit: Callable[[str], None],
    connect_timeout: float = 0.0,
    security: ClientSecurity = NO_CREDENTIALS,
    timeline: Timeline | None = None,
    hooks: ServiceHooks = NO_HOOKS,
    cases: str | None = None,
) -> None:
    """Run `brain` as robot `spec` over the router at `router` until SIGTERM or SIGINT.

    The session is opened here, inside the running loop, so after any fork; it is closed
    (its liveliness token withdrawn at once) however this returns. TransportError if the
    router cannot be reached. `timeline` gets the robot's part of the run's timeline;
    `cases` is the digest of a CBR attacker's case base, which its line-up token states.
    """
    loop = asyncio.get_running_loop()
    # The brain runs on Zenoh's threads (no loop hop: bus.inline) and the robot does not hear
    # its own belief and coordination messages (it ignores them), unless a fault plan's
    # wrapper is there (it delivers delayed messages on the loop, and its faults may fall on
    # those): then all is as on the loop.
    plain = hooks.wrap is None
    # What reached the robot while it was stopped is not acted on (bus.staleness): back
    # from a stop it hears the present, and its brain sees from the percepts' time how
    # long it was away.
    transport = ZenohTransport.open(
        router,
        connect_timeout=connect_timeout,
        security=security,
        inline=plain,
        loopback=not plain,
        backlog=Backlog(),
    )
    # Only now: until there is a session to close, the default SIGTERM (die) is right, and
    # a robot still waiting for its router must not hold off the signal for the timeout.
    stop = asyncio.Event()
    for signum in (signal.SIGTERM, signal.SIGINT):
        loop.add_signal_handler(signum, stop.set)
    try:
        talk = hooks.transport(transport, MatchKeys(spec.match), timeline or NullTimeline())
        robot = RobotProcess(
            spec,
            brain,
            talk,
            incarnation,
            emit=emit,
            timeline=timeline,
            loop=loop,
            cases=cases,
            call_soon=transport.call_soon,
            # The defender and the goalie play no protocol (agents.players.Keeper ignores
            # every team message): a teammate's belief each tick would only cost them.
            team_messages=spec.role == "attacker" or not plain,
            clock=time.monotonic,
            # Zenoh's own answer, from the subscriptions it knows of (it would not send a
            # sample nobody subscribes to either); a fault plan's wrapper sees every belief.
            heard=transport.subscribed if plain else None,
        )
        # Nothing reaches the brain before it is on the bus and has said so.
        with transport.hold():
            robot.start()
            emit(f"robot {spec.name} ready ({spec.describe()}) on {router}")
        await stop.wait()
        with transport.hold():
            emit(f"robot {spec.name} stopping")
            transport.close()
    finally:
        transport.close()
