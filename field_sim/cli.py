"""`cbrsoccer sim` (also `python -m field_sim`): the simulator process on a Zenoh router.

Prints one readiness line (`sim ready: match M, clock C, router R`) once it listens, runs
until SIGTERM or SIGINT, closes its session and exits 0. A bad flag or scenario file, or a
router that cannot be reached, is one line on stderr and exit status 2. With `--scenario`
(no referee) it plays at once and prints each event of play as a line (`event touch attack-1
trial=0 tick=12 time=1.2`).
With `--timeline` it also prints its part of the run's timeline (each control it obeys,
each event it publishes) as `timeline {json}` lines on stdout.
"""

from __future__ import annotations

import argparse
import asyncio
import logging
import signal
import sys
from typing import TYPE_CHECKING, cast

from bus.command import (
    add_connect_timeout,
    add_security_flags,
    add_timeline_flag,
    client_security,
    seconds,
    seed,
    stdout_timeline,
)
from bus.credentials import ClientSecurity
from bus.errors import BusError, TransportError
from bus.hooks import NO_HOOKS, ServiceHooks
from bus.keys import MatchKeys
from bus.messages import ScenarioSpec
from bus.timeline import Timeline, TimelineEntry
from bus.zenoh_transport import DEFAULT_ENDPOINT, ZenohTransport, check_endpoint
from field_sim.clock import CLOCK_MODES
from field_sim.errors import FieldSimError

if TYPE_CHECKING:
    from field_sim.percepts import NoiseModel


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--router",
        default=DEFAULT_ENDPOINT,
        metavar="ENDPOINT",
        help=f"the Zenoh router to connect to (default {DEFAULT_ENDPOINT})",
    )
    parser.add_argument(
        "--match",
        default="local",
        metavar="NAME",
        help="the match whose keys to use (default local)",
    )
    parser.add_argument(
        "--clock",
        choices=CLOCK_MODES,
        default="lockstep",
        help="lockstep: wait for every present robot's command; "
        "realtime: 10 Hz wall clock (default lockstep)",
    )
    parser.add_argument(
        "--scenario",
        metavar="N|FILE",
        help="reset to scenario 1-4 or a TOML file and play at once (no referee needed)",
    )
    parser.add_argument("--seed", type=seed, default=0, help="seed of that reset (default 0)")
    parser.add_argument(
        "--step-timeout",
        type=seconds,
        default=0.2,
        metavar="SECONDS",
        help="lockstep: longest wait for the robots' commands (default 0.2)",
    )
    add_connect_timeout(parser)
    add_security_flags(parser)
    parser.add_argument(
        "--profile",
        default=None,
        metavar="NAME|FILE",
        help="the world profile: a packaged name (paper, ...) or a TOML file (default paper)",
    )
    add_timeline_flag(parser)


def run(args: argparse.Namespace, *, hooks: ServiceHooks = NO_HOOKS) -> int:
    """The simulator service; `hooks` (the chaos harness) wrap its transport and add noise."""
    # The heavy imports (pymunk) wait until a command really runs.
    from field_sim.profile import load_profile
    from field_sim.scenarios import load_scenario

    try:
        keys = MatchKeys(args.match)
        check_endpoint(args.router)
        scenario = None if args.scenario is None else load_scenario(args.scenario)
        args.world = load_profile(args.profile)
        security = client_security(args)
    except (BusError, FieldSimError) as error:
        print(f"sim: {error}", file=sys.stderr)
        return 2
    logging.basicConfig(level=logging.WARNING, format="sim: %(name)s: %(message)s")
    return asyncio.run(_serve(args, keys, scenario, hooks, security))


async def _serve(
    args: argparse.Namespace,
    keys: MatchKeys,
    scenario: ScenarioSpec | None,
    hooks: ServiceHooks,
    security: ClientSecurity,
) -> int:
    from field_sim.process import SimSettings, SimulatorProcess
    from field_sim.world import FieldSimulator

    loop = asyncio.get_running_loop()
    stop = asyncio.Event()
    for signum in (signal.SIGTERM, signal.SIGINT):
        loop.add_signal_handler(signum, stop.set)
    try:
        # Handlers on Zenoh's threads (no loop hop: bus.inline), unless a fault plan's
        # wrapper delivers delayed messages on the loop: then everything stays on the loop.
        transport = await asyncio.to_thread(
            ZenohTransport.open,
            args.router,
            loop=loop,
            connect_timeout=args.connect_timeout,
            security=security,
            inline=hooks.wrap is None,
        )
    except TransportError as error:
        print(f"sim: {error}", file=sys.stderr)
        return 2  # a dependency that cannot be reached, as for every service
    try:
        settings = SimSettings(
            clock=args.clock, step_timeout=args.step_timeout, autostart=scenario, seed=args.seed
        )
        timeline = stdout_timeline(args.timeline)
        if scenario is not None:
            # Alone, nobody else tells what happened: say each event, one line each.
            timeline = EventLines(timeline)
        talk = hooks.transport(transport, keys, timeline)
        noise = cast("NoiseModel | None", hooks.noise)
        process = SimulatorProcess(
            talk,
            keys,
            FieldSimulator(profile=args.world, noise=noise),
            settings,
            timeline=timeline,
            hold=transport.hold,
            # Inline, the handler of a tick's last command steps it; else the loop does.
            call_soon=transport.call_soon if transport.inline else None,
            # Zenoh's own answer, from the subscriptions it knows of (it would not send a
            # frame nobody subscribes to either); a fault plan's wrapper sees every frame.
            heard=transport.subscribed if hooks.wrap is None else None,
        )
        ready = f"sim ready: match {keys.match}, clock {args.clock}, router {args.router}"
        with transport.hold():  # nothing is handled before the line is out
            process.open()
            print(ready, flush=True)
        await process.run(stop)
    finally:
        with transport.hold():  # not under a handler's feet
            transport.close()
    return 0


class EventLines:
    """A timeline that also prints each simulator event as a line on stdout:
    `event <kind> [<robot>] trial=<n> tick=<k> time=<seconds>`."""

    def __init__(self, inner: Timeline) -> None:
        self.inner = inner

    def record(self, entry: TimelineEntry) -> None:
        if entry.kind == "sim_event":
            robot = entry.data.get("robot")
            who = f" {robot}" if robot else ""
            time = f"{entry.time:.1f}" if entry.time is not None else "-"
            print(
                f"event {entry.data.get('kind')}{who} trial={entry.trial} tick={entry.tick} "
                f"time={time}",
                flush=True,
            )
        self.inner.record(entry)
