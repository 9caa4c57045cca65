"""A scripted robot client: its own process, answering every percept with a command.

    python tests/support/scripted_robot.py --router tcp/127.0.0.1:7447 --match m --robot attack-1

It subscribes to its percepts, then declares its liveliness token (in that order, so
that once the simulator sees the token the router already routes percepts to it), prints
`robot attack-1 ready`, and answers each percept of tick k with a walk command for tick k,
on the Zenoh thread that brings it (an inline transport, as the robot process's).

`--echo` makes it a bare Zenoh echo instead (no codec): every sample on
`cbrsoccer/<match>/bench/ping` is put back on `.../bench/pong`; benchmarks time the round
trip with it. Runs until SIGTERM or SIGINT.
"""

from __future__ import annotations

import argparse
import asyncio
import os
import signal
import sys
from collections.abc import Callable
from pathlib import Path

if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

import zenoh

from bus.command import add_security_flags, client_security
from bus.keys import MatchKeys
from bus.messages import MotorCommand, Percept
from bus.zenoh_transport import ZenohTransport
from field_sim.scenarios import LINEUP


def parse(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="scripted_robot")
    parser.add_argument("--router", required=True)
    parser.add_argument("--match", required=True)
    parser.add_argument("--robot", default="attack-1", help="<team>-<id>")
    parser.add_argument("--incarnation", default=str(os.getpid()))
    parser.add_argument("--echo", action="store_true", help="bare Zenoh ping/pong echo")
    add_security_flags(parser)
    return parser.parse_args(argv)


async def serve(args: argparse.Namespace) -> None:
    loop = asyncio.get_running_loop()
    stop = asyncio.Event()
    for signum in (signal.SIGTERM, signal.SIGINT):
        loop.add_signal_handler(signum, stop.set)
    keys = MatchKeys(args.match)
    # Inline, as the real robot's: percepts answered on Zenoh's thread (bus.inline).
    transport = ZenohTransport.open(
        args.router, loop=loop, security=client_security(args), inline=True
    )
    declared: list[object] = []
    try:
        if args.echo:
            declared = echo(transport, keys)
            print("echo ready", flush=True)
        else:
            answer(transport, keys, args.robot, args.incarnation)
            print(f"robot {args.robot} ready", flush=True)
        await stop.wait()
        del declared
    finally:
        transport.close()


def answer(transport: ZenohTransport, keys: MatchKeys, robot: str, incarnation: str) -> None:
    cmd_key = keys.cmd(robot)

    def on_percept(key: str, percept: Percept) -> None:
        command = MotorCommand(
            sender=robot,
            time=percept.time,
            tick=percept.tick,
            action="walk",
            vx=150.0,
            omega=0.3,
        )
        transport.publish(cmd_key, command)

    transport.subscribe(keys.percept(robot), on_percept, Percept)
    team, robot_id = robot.rsplit("-", 1)
    # What it plays, as a real robot says it (the referee checks it): CBR if it attacks.
    role = LINEUP.get(robot, "attacker")
    cbr = ("cbr", "dependent") if role == "attacker" else ()
    transport.declare_liveliness(keys.lineup(team, robot_id, incarnation, role, *cbr))
    transport.declare_liveliness(keys.alive(team, robot_id, incarnation))


def echo(transport: ZenohTransport, keys: MatchKeys) -> list[object]:
    """Declare the echo; the caller keeps what it returns alive as long as it serves."""
    session = transport.session
    pong = session.declare_publisher(
        f"{keys.root}/bench/pong", congestion_control=zenoh.CongestionControl.BLOCK
    )
    put: Callable[[bytes], object] = pong.put
    ping = session.declare_subscriber(
        f"{keys.root}/bench/ping", lambda sample: put(sample.payload.to_bytes())
    )
    transport.declare_liveliness(keys.alive("bench", "echo", "1"))
    return [pong, ping]


if __name__ == "__main__":
    asyncio.run(serve(parse()))
