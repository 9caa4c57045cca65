"""`cbrsoccer router`: a Zenoh router for the local launcher (a Python session in router mode).

    cbrsoccer router --listen tcp/127.0.0.1:7447 --users USERS --acl ACL.json
    cbrsoccer router --listen tls/0.0.0.0:7447 --acl ACL.json --tls-ca ca.pem \\
        --tls-cert router.pem --tls-key router.key
    cbrsoccer router --listen tcp/127.0.0.1:7447 --insecure

Secured (the default), it refuses every session without valid credentials — a user and
password from the `--users` dictionary (one `user:password` a line), or with TLS a
certificate signed by `--tls-ca` (mutual TLS) — and lets each session put, subscribe and
declare tokens only where the access-control list (`--acl`, made by `bus.acl`; default deny)
allows its user or its certificate's name. `--insecure` accepts anyone and anything: a choice
for local experiments, said on stderr. Scouting is off: clients meet only through it.

It listens on one endpoint, prints one readiness line (`router listening on <endpoint>`)
once it accepts connections, and runs until SIGTERM or SIGINT, when it closes its session
and exits 0. A bad or busy endpoint, or a file it cannot use, is one line on stderr and exit
status 2. Zenoh runs in it on one pool of two threads (`bus.zenoh_transport.ROUTER_RUNTIME`),
unless `ZENOH_RUNTIME` in its environment says otherwise.
"""

from __future__ import annotations

import argparse
import asyncio
import signal
import sys
from collections.abc import Callable

from bus.command import add_tls_flags, tls_files
from bus.credentials import NO_CREDENTIALS, ClientSecurity, RouterSecurity, read_acl, read_users
from bus.errors import BusError, TransportError
from bus.zenoh_transport import (
    DEFAULT_ENDPOINT,
    ROUTER_RUNTIME,
    check_endpoint,
    check_tls_endpoint,
    open_session,
    session_config,
)


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--listen",
        default=DEFAULT_ENDPOINT,
        metavar="ENDPOINT",
        help=f"where to accept sessions (default {DEFAULT_ENDPOINT})",
    )
    parser.add_argument(
        "--users", metavar="FILE", help="the users' passwords: one user:password line each"
    )
    parser.add_argument(
        "--acl", metavar="FILE", help="the access-control list (JSON, default deny; bus.acl)"
    )
    add_tls_flags(parser)
    parser.add_argument(
        "--insecure",
        action="store_true",
        help="accept any session and let it say anything (local experiments only)",
    )


def security(args: argparse.Namespace) -> RouterSecurity | ClientSecurity:
    """What the flags ask the router to enforce; BusError naming what does not fit."""
    tls = tls_files(args)
    secured = args.users is not None or args.acl is not None or tls is not None
    if args.insecure:
        if secured:
            raise BusError("--insecure takes no --users, --acl or --tls-* (choose one)")
        return NO_CREDENTIALS
    if args.acl is None:
        raise BusError(
            "no --acl: give --acl FILE with --users FILE or --tls-* (cbrsoccer certs makes "
            "them), or --insecure to let any client say anything"
        )
    users = args.users
    if users is not None:
        read_users(users)  # checked now, so that a bad line is ours to report, not Zenoh's
    return RouterSecurity(acl=read_acl(args.acl), users_file=users, tls=tls)


def run(args: argparse.Namespace) -> int:
    import zenoh

    # RUST_LOG shows Zenoh's own log, e.g. every access-control decision at
    # `zenoh::net::routing::interceptor::access_control=trace`; errors only by default.
    zenoh.init_log_from_env_or("error")
    endpoint: str = args.listen
    try:
        check_endpoint(endpoint)
        enforced = security(args)
        check_tls_endpoint(endpoint, enforced.tls is not None)
        session = open_session(
            session_config("router", listen=(endpoint,), security=enforced),
            f"router: cannot listen on {endpoint}",
            ROUTER_RUNTIME,
        )
    except (TransportError, BusError) as error:
        message = str(error)
        print(message if message.startswith("router:") else f"router: {message}", file=sys.stderr)
        return 2
    close: Callable[[], object] = session.close
    try:
        if isinstance(enforced, ClientSecurity):
            print(
                f"router: --insecure: any client that reaches {endpoint} may connect and say "
                "anything",
                file=sys.stderr,
                flush=True,
            )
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
