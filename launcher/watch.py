"""`cbrsoccer watch`: a live view of a running match in the browser.

    cbrsoccer watch --router tcp/127.0.0.1:7447 --match local [--http 127.0.0.1:8080]
        [--credentials FILE] [--tls-ca FILE --tls-cert FILE --tls-key FILE]

Subscribes to the match over Zenoh (read-only: it publishes nothing, and its session is
opened by `bus.zenoh_transport.ZenohTransport.open` like every service's: on a secured
router it proves who it is with the watcher's credentials, `--credentials` and/or the TLS
files, as any service does) and serves a page (`launcher/watch_page/`, plain
HTML, SVG and JavaScript, no build step) at the `--http` address: the field to scale, the
robots and the ball, each robot's FSM state, the current epoch, coordinator and case with
its adapted positions, the faults as they are seen, the last trial's outcome and the
running scoreboard. The page gets the state at once and then every change by server-sent
events (`/events`, at most `PUSH_HZ` a second); `/state` is the same state as JSON.
`cbrsoccer run --watch` serves the same page for the match it launches.

Prints `watch: http://HOST:PORT/ (match NAME on ENDPOINT)` once it serves (port 0 picks a
free one), and stops on SIGINT or SIGTERM (exit 0). A bad flag or an unreachable router is
one line and exit status 2.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import signal
import sys
from importlib import resources
from typing import TYPE_CHECKING, Any, Final

from bus.command import add_connect_timeout, add_security_flags
from bus.zenoh_transport import DEFAULT_ENDPOINT

if TYPE_CHECKING:
    from aiohttp import web

    from bus.timeline import TimelineEntry
    from launcher.live import LiveState

DEFAULT_HTTP: Final = "127.0.0.1:8080"
# How often the page may be sent a new state: the match ticks at 10 Hz of simulated time,
# far faster in lockstep; a person reads no more than this.
PUSH_HZ: Final = 20.0
KEEPALIVE: Final = 15.0
_STATE_MARK: Final = "/*STATE*/null"


def http_address(text: str) -> tuple[str, int]:
    """`HOST:PORT` for the page; an argparse type."""
    host, _, port = text.rpartition(":")
    if not host or not port.isdigit() or not 0 <= int(port) <= 65535:
        raise argparse.ArgumentTypeError(f"expected HOST:PORT (e.g. {DEFAULT_HTTP}), got {text!r}")
    return host.strip("[]"), int(port)


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--router", default=DEFAULT_ENDPOINT, metavar="ENDPOINT",
        help=f"the Zenoh router (default {DEFAULT_ENDPOINT})",
    )  # fmt: skip
    parser.add_argument("--match", default="local", metavar="NAME", help="default local")
    parser.add_argument(
        "--http", type=http_address, default=http_address(DEFAULT_HTTP), metavar="HOST:PORT",
        help=f"where to serve the page (default {DEFAULT_HTTP}; port 0: a free one)",
    )  # fmt: skip
    add_connect_timeout(parser)
    add_security_flags(parser)


def page() -> str:
    return resources.files("launcher").joinpath("watch_page/index.html").read_text("utf-8")


class WatchServer:
    """The page, `/state` and `/events` over one `LiveState`, on an aiohttp server."""

    def __init__(self, state: LiveState, host: str, port: int) -> None:
        self.state = state
        self.host, self.port = host, port
        self.url = ""
        self._changed = asyncio.Event()
        self._closing = asyncio.Event()
        self._runner: web.AppRunner | None = None
        self._page = page()
        state.on_change = self._changed.set

    async def start(self) -> str:
        from aiohttp import web

        app = web.Application()
        app.router.add_get("/", self._index)
        app.router.add_get("/state", self._state)
        app.router.add_get("/events", self._events)
        self._runner = web.AppRunner(app, handle_signals=False, access_log=None)
        await self._runner.setup()
        site = web.TCPSite(self._runner, self.host, self.port)
        await site.start()
        # The port the system gave (port 0 asks for a free one).
        addresses = self._runner.addresses
        port = int(addresses[0][1]) if addresses else self.port
        host = f"[{self.host}]" if ":" in self.host else self.host
        self.url = f"http://{host}:{port}/"
        return self.url

    async def close(self) -> None:
        self._closing.set()
        self._changed.set()
        if self._runner is not None:
            await self._runner.cleanup()

    async def _index(self, _request: web.Request) -> web.StreamResponse:
        from aiohttp import web

        # The state at the moment of the request is in the page itself: it draws at once.
        text = self._page.replace(_STATE_MARK, json.dumps(self.state.snapshot()))
        return web.Response(text=text, content_type="text/html")

    async def _state(self, _request: web.Request) -> web.StreamResponse:
        from aiohttp import web

        return web.json_response(self.state.snapshot())

    async def _events(self, request: web.Request) -> web.StreamResponse:
        from aiohttp import web

        response = web.StreamResponse(
            headers={"Content-Type": "text/event-stream", "Cache-Control": "no-cache"}
        )
        await response.prepare(request)
        sent = -1
        try:
            while not self._closing.is_set():
                if self.state.version != sent:
                    sent = self.state.version
                    payload = json.dumps(self.state.snapshot(), separators=(",", ":"))
                    await response.write(f"data: {payload}\n\n".encode())
                    await asyncio.sleep(1.0 / PUSH_HZ)
                    continue
                self._changed.clear()
                try:
                    await asyncio.wait_for(self._changed.wait(), KEEPALIVE)
                except TimeoutError:
                    await response.write(b": keepalive\n\n")
        except (ConnectionResetError, asyncio.CancelledError):
            pass
        return response


def run(args: argparse.Namespace) -> int:
    from bus.command import client_security
    from bus.errors import BusError
    from bus.keys import MatchKeys
    from bus.zenoh_transport import check_endpoint

    try:
        keys = MatchKeys(args.match)
        check_endpoint(args.router)
        security = client_security(args)
    except BusError as error:
        return _fail(str(error))
    return asyncio.run(_watch(args, keys, security))


async def _watch(args: argparse.Namespace, keys: object, security: object) -> int:
    from bus.credentials import ClientSecurity
    from bus.errors import TransportError
    from bus.keys import MatchKeys
    from bus.zenoh_transport import ZenohTransport
    from launcher.live import LiveState, follow

    assert isinstance(keys, MatchKeys) and isinstance(security, ClientSecurity)
    loop = asyncio.get_running_loop()
    stop = asyncio.Event()
    for signum in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(signum, stop.set)
    try:
        transport = await asyncio.to_thread(
            ZenohTransport.open,
            args.router,
            loop=loop,
            connect_timeout=args.connect_timeout,
            security=security,
        )
    except TransportError as error:
        return _fail(str(error))
    state = LiveState(keys.match)
    server = WatchServer(state, *args.http)
    try:
        follow(transport, keys, state)
        try:
            url = await server.start()
        except OSError as error:
            return _fail(f"cannot serve on {args.http[0]}:{args.http[1]}: {error.strerror}")
        print(f"watch: {url} (match {keys.match} on {args.router})", flush=True)
        await stop.wait()
    finally:
        with contextlib.suppress(Exception):
            await server.close()
        transport.close()
    return 0


def _fail(message: str) -> int:
    print(f"cbrsoccer watch: {message}", file=sys.stderr, flush=True)
    return 2


class MatchWatch:
    """The live view of a match the launcher runs (`cbrsoccer run --watch`): the same page,
    fed from the bus and from the launcher's own timeline, which has every fault injected."""

    def __init__(self, match: str, host: str, port: int) -> None:
        from launcher.live import LiveState

        self.keys_match = match
        self.state = LiveState(match)
        self.server = WatchServer(self.state, host, port)
        self._transport: object | None = None

    async def open(self, endpoint: str, **session: Any) -> str:
        """Follow the match at `endpoint` (`session`: ZenohTransport.open's options, such as
        the watcher's credentials) and serve the page; returns its address."""
        from bus.keys import MatchKeys
        from bus.zenoh_transport import ZenohTransport
        from launcher.live import follow

        loop = asyncio.get_running_loop()
        transport = await asyncio.to_thread(
            ZenohTransport.open, endpoint, loop=loop, connect_timeout=10.0, **session
        )
        self._transport = transport
        follow(transport, MatchKeys(self.keys_match), self.state)
        return await self.server.start()

    def observe(self, entry: TimelineEntry) -> None:
        self.state.on_timeline(entry)

    async def close(self) -> None:
        with contextlib.suppress(Exception):
            await self.server.close()
        transport = self._transport
        if transport is not None:
            from bus.zenoh_transport import ZenohTransport

            assert isinstance(transport, ZenohTransport)
            transport.close()
