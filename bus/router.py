"""`cbrsoccer router`: a Zenoh router for the local launcher (a Python session in router mode).

It listens on one endpoint with multicast scouting off, prints one readiness line
(`router listening on <endpoint>`) once it accepts connections, and runs until SIGTERM or
SIGINT, when it closes its session and exits 0. A bad or busy endpoint is one line on
stderr and exit status 2.
"""

from __future__ import annotations

import argparse
import asyncio
import signal
import sys
from collections.abc import Callable

from bus.errors import TransportError
from bus.zenoh_transport import DEFAULT_ENDPOINT, check_endpoint, open_session, session_config


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--listen",
        default=DEFAULT_ENDPOINT,
        metavar="ENDPOINT",
        help=f"where to accept sessions (default {DEFAULT_ENDPOINT})",
    )


def run(args: argparse.Namespace) -> int:
    endpoint: str = args.listen
    try:
        check_endpoint(endpoint)
        session = open_session(
            session_config("router", listen=(endpoint,)), f"router: cannot listen on {endpoint}"
        )
    except TransportError as error:
        message = str(error)
        print(message if message.startswith("router:") else f"router: {message}", file=sys.stderr)
        return 2
    close: Callable[[], object] = session.close
    try:
        print(f"router listening on {endpoint}", flush=True)
        asyncio.run(_until_signalled())
    finally:
        close()
    return 0


async def _until_signalled() -> None:
    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    for signum in (signal.SIGTERM, signal.SIGINT):
        loop.add_signal_handler(signum, stop.set)
    await stop.wait()
