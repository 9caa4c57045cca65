"""A listener process: how late, and how complete, the messages on some keys reach it.

    python tests/support/bus_listener.py --router tcp/127.0.0.1:7447 --match m \\
        --name healthy --since 1234.5 cbrsoccer/m/team/attack/coord cbrsoccer/m/sim/percept/*

It subscribes to each key expression, then declares the liveliness token
`keys.alive("listener", <name>, <pid>)` (in that order: once a publisher hears the token,
the router routes to the subscribers) and prints `listener <name> ready`. Publishers stamp
each message's `time` with `time.monotonic() - since` (one clock for every process of the
machine), so each arrival gives a delay. A message whose sender is `end` closes its key
expression; once every one is closed it prints one line, `listener <name> heard {json}`:
per key expression the messages heard (`count`, the `end` ones left out), the largest and
the median delay and the largest gap between the stamps of consecutive messages heard (ms;
a stall or a lost stretch of messages shows in both), and with `--backlog` the samples its
transport dropped as the backlog of a stop (`stale`, `bus.staleness`). With `--each` it also
prints `listener <name> got <time>` for every message it hears. Runs until SIGTERM or SIGINT.
"""

from __future__ import annotations

import argparse
import asyncio
import itertools
import json
import os
import signal
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from bus.keys import MatchKeys, matches
from bus.messages import Message
from bus.staleness import Backlog
from bus.transport import TransportStats
from bus.zenoh_transport import ZenohTransport

END_SENDER = "end"
LISTENER_TEAM = "listener"


def parse(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="bus_listener")
    parser.add_argument("--router", required=True)
    parser.add_argument("--match", required=True)
    parser.add_argument("--name", required=True)
    parser.add_argument("--since", type=float, required=True, help="the stamps' time.monotonic()")
    parser.add_argument("--backlog", action="store_true", help="drop a stop's backlog")
    parser.add_argument("--each", action="store_true", help="print each message's time")
    parser.add_argument("--lease-ms", type=int, default=1000, help="the session's lease")
    parser.add_argument("key_exprs", nargs="+", metavar="KEYEXPR")
    return parser.parse_args(argv)


class Heard:
    """What one key expression brought: (stamp, delay) per message, and whether it ended."""

    def __init__(
        self, since: float, on_end: Callable[[], None], each: Callable[[float], None] | None
    ) -> None:
        self.since = since
        self._each = each
        self.stamps: list[float] = []
        self.delays: list[float] = []
        self.ended = False
        self._on_end = on_end

    def __call__(self, _key: str, message: Message) -> None:
        if message.sender == END_SENDER:
            self.ended = True
            self._on_end()
            return
        self.stamps.append(message.time)
        self.delays.append(time.monotonic() - self.since - message.time)
        if self._each is not None:
            self._each(message.time)

    def summary(self, key_expr: str, stats: TransportStats) -> dict[str, float | int]:
        ordered = sorted(self.stamps)
        gaps = [later - earlier for earlier, later in itertools.pairwise(ordered)]
        stale = sum(
            n
            for (key, why), n in stats.dropped.items()
            if why == "stale" and matches(key_expr, key)
        )
        return {
            "count": len(self.delays),
            "max_delay_ms": round(1000.0 * max(self.delays, default=0.0), 2),
            "median_delay_ms": round(1000.0 * statistics.median(self.delays or [0.0]), 2),
            "max_gap_ms": round(1000.0 * max(gaps, default=0.0), 2),
            "stale": stale,
        }


async def serve(args: argparse.Namespace) -> None:
    loop = asyncio.get_running_loop()
    stop = asyncio.Event()
    for signum in (signal.SIGTERM, signal.SIGINT):
        loop.add_signal_handler(signum, stop.set)
    keys = MatchKeys(args.match)
    backlog = Backlog() if args.backlog else None
    transport = ZenohTransport.open(args.router, loop=loop, backlog=backlog, lease_ms=args.lease_ms)
    done = asyncio.Event()

    def on_end() -> None:
        if all(h.ended for h in heard.values()):
            done.set()

    def each(stamp: float) -> None:
        print(f"listener {args.name} got {stamp!r}", flush=True)

    heard = {
        key_expr: Heard(args.since, on_end, each if args.each else None)
        for key_expr in args.key_exprs
    }
    try:
        for key_expr, handler in heard.items():
            transport.subscribe(key_expr, handler, Message)
        transport.declare_liveliness(keys.alive(LISTENER_TEAM, args.name, os.getpid()))
        print(f"listener {args.name} ready", flush=True)
        waits = {asyncio.ensure_future(done.wait()), asyncio.ensure_future(stop.wait())}
        await asyncio.wait(waits, return_when=asyncio.FIRST_COMPLETED)
        if done.is_set():
            figures = {
                key_expr: h.summary(key_expr, transport.stats) for key_expr, h in heard.items()
            }
            print(f"listener {args.name} heard {json.dumps(figures)}", flush=True)
        await stop.wait()
        for pending in waits:
            pending.cancel()
    finally:
        transport.close()


if __name__ == "__main__":
    asyncio.run(serve(parse()))
