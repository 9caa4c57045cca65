"""The Zenoh implementation of `bus.transport.Transport`.

Every session is configured the same way: explicit endpoints, multicast scouting off (the
processes of a match find each other through the router, not the LAN), and a 1 s lease so
that a hung process's liveliness tokens vanish in about a second. A client whose link to the
router closes (a reset, or the lease expiring on a silent link) reconnects by itself and
redeclares its subscribers and tokens; the open timeout and the retry pace below bound how
long that takes once the router is reachable again (`tests/chaos/test_proxy.py` shows it).

A session proves who it is as its `bus.credentials` say: a user and password (Zenoh's
`transport/auth/usrpwd`) and/or a certificate (mutual TLS on a `tls/` endpoint); a router
session enforces `RouterSecurity` (the users' passwords, the access-control list of
`bus.acl`, its TLS files). Without either, a session is open to anyone (`--insecure`).

Each publisher sends as `bus.qos.delivery_of` says for its key (the streams drop on a full
queue, the reliable messages block at a higher priority), and a router bounds how long it
waits for a stuck link (`bus.qos.ROUTER_SETTINGS`): a stopped subscriber delays nobody else
for more than that.

Zenoh calls back on its own threads. A callback only copies the sample's key and bytes
into a bounded inbox and, if the loop has not been woken yet, wakes it with
`loop.call_soon_threadsafe`; decoding and handlers run on the asyncio loop. When the inbox
is full the sample is dropped and counted (`queue_full`): a slow loop must never block
Zenoh's threads, which would stall every session sharing the router link. `inline=True`
skips the loop: the handlers run on Zenoh's threads, one at a time in arrival order
(`bus.inline.InlineInbox`), for processes whose handlers are short and that say where
their own code must not run beside a handler (`hold`); such a process's Zenoh has one
thread, which also reads and writes the link (`INLINE_RUNTIME`).
"""

from __future__ import annotations

import asyncio
import contextlib
import ctypes
import json
import logging
import os
import re
import threading
import time
from collections import Counter, deque
from collections.abc import Callable, Iterator
from contextlib import AbstractContextManager, nullcontext
from typing import Any, Final, Literal, get_args

import zenoh

from bus import codec, keys
from bus.credentials import NO_CREDENTIALS, ClientSecurity, RouterSecurity, TlsFiles
from bus.errors import TransportError
from bus.inline import InlineInbox, admit
from bus.messages import Message
from bus.qos import ROUTER_SETTINGS, Delivery, Priority, delivery_of
from bus.staleness import Backlog
from bus.transport import Dispatcher, LivelinessHandler, M, MessageHandler, TransportStats

Mode = Literal["client", "peer", "router"]
DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"
LEASE_MS = 1000
# A handshake whose bytes a silent link swallowed is abandoned after this, and the next attempt
# starts; Zenoh's default (10 s) keeps a client away from a healed link for up to 10 s more.
OPEN_TIMEOUT_MS = 2000
# The pace of connection attempts: at start-up (with a connect timeout) and on reconnection.
CONNECT_RETRY = "{period_init_ms: 50, period_max_ms: 500, period_increase_factor: 2}"
DEFAULT_MAX_PENDING = 4096
# The threads of Zenoh in a process whose handlers run inline (the simulator, the robots):
# one worker that reads the link, runs the callbacks and so the handlers, and writes what
# they publish once they return. Zenoh's default spreads a session over two reading
# threads, a writing one and two for the API, so each message in or out woke a thread on
# the other core (a futex, and on this 2-core VM an interrupt between the cores): in
# lockstep a quarter of the CPU of a tick (benchmarks/bench_lockstep.py: 3.5 ms a tick over
# all processes, 2.6 with this). A process whose handlers run on its loop (the referee, the
# watchers) keeps the default: its callbacks wait for the GIL behind the loop. The router
# has its own (`ROUTER_RUNTIME`). Zenoh reads `ZENOH_RUNTIME` once, when the process opens
# its first session (so the first one decides); one set in the environment wins.
INLINE_RUNTIME: Final = (
    "(rx: (handover: app), tx: (handover: app), acc: (handover: app), app: (worker_threads: 1))"
)
# The threads of Zenoh in `cbrsoccer router`: one pool that accepts, reads, routes and writes,
# of two workers. Zenoh's default gives each of these its own pool (two readers, a writer, an
# acceptor), so a message through the router went from thread to thread (a futex wake-up
# each): in lockstep the router's CPU a tick went from 0.65-0.75 to 0.49-0.70 ms over five
# alternating runs (benchmarks/bench_lockstep.py). Two workers, not one: the router holds a
# `block` message on the thread that reads its publisher while the subscriber's link is full
# (bus.qos), and the other worker keeps every other link going meanwhile. With one worker a
# stopped peer held a healthy one up for 79-97 ms (benchmarks/bench_slow_peer.py, target 50);
# with two, 15-31 ms over two runs, as with the default (24-28).
ROUTER_RUNTIME: Final = (
    "(rx: (handover: app), tx: (handover: app), acc: (handover: app), app: (worker_threads: 2))"
)

log = logging.getLogger("bus")

_ENDPOINT = re.compile(r"^(tcp|udp|tls|quic|ws)/(\[[0-9a-fA-F:.]+\]|[^/:\[\]\s]+):(\d{1,5})$")
_RUST_LOCATION = re.compile(r"\s+at\s+\S+\.rs:\d+\.?")


def check_endpoint(endpoint: str) -> str:
    """`endpoint` if it reads `<proto>/<host>:<port>`, else TransportError saying so."""
    found = _ENDPOINT.match(endpoint)
    if found is None or int(found.group(3)) > 65535:
        raise TransportError(f"endpoint {endpoint!r} is not <proto>/<host>:<port>")
    return endpoint


def check_tls_endpoint(endpoint: str, tls: bool) -> str:
    """`endpoint` if it is `tls/` exactly when TLS files are given, else TransportError."""
    if tls and not endpoint.startswith("tls/"):
        raise TransportError(f"TLS files need a tls/ endpoint, got {endpoint!r}")
    if not tls and endpoint.startswith("tls/"):
        raise TransportError(f"endpoint {endpoint!r} needs --tls-ca, --tls-cert and --tls-key")
    return endpoint


def zenoh_reason(error: BaseException) -> str:
    """A Zenoh error as one readable line, without the Rust source locations."""
    text = _RUST_LOCATION.sub("", str(error)).strip()
    return text.splitlines()[0] if text else type(error).__name__


def session_config(
    mode: Mode,
    *,
    connect: tuple[str, ...] = (),
    listen: tuple[str, ...] = (),
    connect_timeout: float = 0.0,
    security: ClientSecurity | RouterSecurity = NO_CREDENTIALS,
    lease_ms: int = LEASE_MS,
) -> zenoh.Config:
    """The configuration every session of the project uses (`lease_ms`: how long the other
    end waits on a silent link before it drops this session; tests that stop a process for
    longer keep it)."""
    config = zenoh.Config()
    config.insert_json5("mode", json.dumps(mode))
    # No scouting: a session meets others only through the router, whose rules it cannot
    # bypass (peers that found each other would talk directly); gossip would tell a peer
    # where the others listen.
    config.insert_json5("scouting/multicast/enabled", "false")
    config.insert_json5("scouting/gossip/enabled", "false")
    config.insert_json5("transport/link/tx/lease", str(lease_ms))
    config.insert_json5("connect/endpoints", json.dumps([check_endpoint(e) for e in connect]))
    config.insert_json5("listen/endpoints", json.dumps([check_endpoint(e) for e in listen]))
    config.insert_json5("transport/unicast/open_timeout", str(OPEN_TIMEOUT_MS))
    config.insert_json5("connect/retry", CONNECT_RETRY)
    if connect_timeout > 0.0:
        # Keep retrying until the router is up (compose starts services in any order).
        config.insert_json5("connect/timeout_ms", str(int(connect_timeout * 1000)))
    if mode == "router":
        # The router is the process that sees a stopped subscriber's link fill up.
        for path, number in ROUTER_SETTINGS.items():
            config.insert_json5(path, str(number))
    for path, value in security_settings(security).items():
        config.insert_json5(path, json.dumps(value))
    return config


def security_settings(security: ClientSecurity | RouterSecurity) -> dict[str, Any]:
    """The configuration paths (and values) that make a session authenticate or enforce."""
    settings: dict[str, Any] = {}
    if isinstance(security, RouterSecurity):
        settings["access_control"] = dict(security.acl)
        if security.users_file is not None:
            settings["transport/auth/usrpwd"] = {"dictionary_file": security.users_file}
        if security.tls is not None:
            settings["transport/link/tls"] = _tls(security.tls, "listen")
        return settings
    if security.credentials is not None:
        settings["transport/auth/usrpwd"] = {
            "user": security.credentials.user,
            "password": security.credentials.password,
        }
    if security.tls is not None:
        settings["transport/link/tls"] = _tls(security.tls, "connect")
    return settings


def _tls(files: TlsFiles, side: Literal["listen", "connect"]) -> dict[str, Any]:
    # mTLS both ways: the router asks for a certificate, and a client only sends one when
    # its own side has mTLS on too (measured on 1.10.2: else "peer sent no certificates").
    return {
        "root_ca_certificate": files.ca,
        f"{side}_certificate": files.cert,
        f"{side}_private_key": files.key,
        "enable_mtls": True,
    }


@contextlib.contextmanager
def _runtime(layout: str | None) -> Iterator[None]:
    """`ZENOH_RUNTIME` set to `layout` (unless the environment sets it) for the opening of a
    session only: the processes this one starts (routers too) keep their own default."""
    if layout is None or "ZENOH_RUNTIME" in os.environ:
        yield
        return
    os.environ["ZENOH_RUNTIME"] = layout
    try:
        yield
    finally:
        os.environ.pop("ZENOH_RUNTIME", None)


def open_session(config: zenoh.Config, what: str, runtime: str | None = None) -> zenoh.Session:
    """A session of `config` (with `runtime`, Zenoh's threads as `ZENOH_RUNTIME` says, if this
    is the process's first session); TransportError saying `what` failed."""
    try:
        with _runtime(runtime):
            return zenoh.open(config)
    except zenoh.ZError as error:
        raise TransportError(f"{what}: {zenoh_reason(error)}") from None


def declare_publisher(
    session: zenoh.Session, key: str, delivery: Delivery, *, loopback: bool = True
) -> zenoh.Publisher:
    """A publisher on `key` that sends as `delivery` says (without `loopback`, to other
    sessions only)."""
    return session.declare_publisher(
        key,
        congestion_control=_CONGESTION[delivery.congestion],
        priority=_PRIORITY[delivery.priority],
        express=delivery.express,
        allowed_destination=zenoh.Locality.ANY if loopback else zenoh.Locality.REMOTE,
    )


_CONGESTION: Final = {"drop": zenoh.CongestionControl.DROP, "block": zenoh.CongestionControl.BLOCK}
_PRIORITY: Final[dict[str, zenoh.Priority]] = {
    name: getattr(zenoh.Priority, name.upper()) for name in get_args(Priority)
}

SampleItem = tuple[Callable[[str, Any], None], str, Any]

# A Zenoh thread is not a Python thread: each call into Python from it (every sample, every
# liveliness change) takes the GIL with PyGILState_Ensure, which on a thread without a
# Python thread state makes one, and the matching release destroys it again: a thread state
# allocated and initialised, a 16 KiB frame stack mapped and unmapped (mmap, munmap and so a
# TLB shootdown on every core), a gettid, per sample (strace: one of each per delivery, in
# every process). `_keep_thread_state` takes one more, never released, count on the first
# call: the state then lives as long as the thread, and each later call only takes the GIL
# (pybind11's `gil_scoped_acquire::inc_ref` does the same). At interpreter exit such a state
# is freed with every other thread's, and a thread that still calls in then exits, as a
# daemon thread does (CPython's take_gil). In lockstep (the real robots of
# benchmarks/bench_lockstep.py, runs of 2 x 1500 ticks alternating with the code before, other
# work on the machine) the CPU of a tick over all processes went from 3.68 to 3.10 ms (medians
# of four runs each), every process's share less.
_thread_states = threading.local()  # per Python thread state: `kept` once it is kept
_gil_state_ensure = ctypes.pythonapi.PyGILState_Ensure


def _keep_thread_state() -> None:
    """On a Zenoh thread, from a callback: keep this thread's Python thread state alive."""
    if not getattr(_thread_states, "kept", False):
        _gil_state_ensure()  # the GIL is held already: this only counts one more user
        _thread_states.kept = True


class SampleInbox:
    """Samples handed from Zenoh's threads to the loop: bounded, never blocks the producer."""

    def __init__(
        self, loop: asyncio.AbstractEventLoop, capacity: int, dispatch: Dispatcher
    ) -> None:
        self._loop = loop
        self._capacity = capacity
        self._dispatch = dispatch
        self._lock = threading.Lock()
        self._items: deque[SampleItem] = deque()
        self._overflow: Counter[str] = Counter()
        self._scheduled = False
        self.closed = False

    def put(self, item: SampleItem) -> None:
        """Called on a Zenoh thread."""
        with self._lock:
            if self.closed or not admit(self._items, self._capacity, self._overflow, item):
                return
            if self._scheduled:
                return
            self._scheduled = True
        # A closed loop means there is nobody left to deliver to.
        with contextlib.suppress(RuntimeError):
            self._loop.call_soon_threadsafe(self._drain)

    def _drain(self) -> None:
        with self._lock:
            items, self._items = self._items, deque()
            overflow, self._overflow = self._overflow, Counter()
            self._scheduled = False
        for key, count in overflow.items():
            detail = f"the inbox held {self._capacity} samples already"
            self._dispatch.drop("inbox", key, "queue_full", detail, count)
        for deliver, key, value in items:
            deliver(key, value)


def _admitted(backlog: Backlog, sample: zenoh.Sample, now: float) -> bool:
    stamp = sample.timestamp  # the router's (or an unstamped sample: as fresh as can be told)
    if stamp is None:
        return True
    return backlog.admits(stamp.get_time_as_ntp64().as_secs_f64(), now)


class _Matching:
    """Whether a publisher's key has subscribers, as Zenoh's matching listener last said.

    Asking Zenoh for the status is a call into its runtime that, from a handler on the
    inline runtime's one thread, took 0.2 ms; the listener is told of each change instead
    (on Zenoh's thread), and reading the answer costs nothing. The status read once at the
    start counts only if no change was told meanwhile."""

    def __init__(self, publisher: zenoh.Publisher) -> None:
        self._lock = threading.Condition()
        self._told = False
        self.now = True
        self._listener = publisher.declare_matching_listener(
            zenoh.handlers.Callback(self._on_change, indirect=False)
        )
        status = _matching(publisher.matching_status)
        with self._lock:
            if not self._told:
                self.now = status

    def _on_change(self, status: zenoh.MatchingStatus) -> None:
        _keep_thread_state()
        with self._lock:
            self._told = True
            self.now = _matching(status)
            self._lock.notify_all()

    def wait(self, now: bool, timeout: float) -> bool:
        """Block until the status is `now` (or `timeout` seconds pass); whether it is."""
        with self._lock:
            return self._lock.wait_for(lambda: self.now == now, timeout)

    def close(self) -> None:
        undeclare: Callable[[], object] = self._listener.undeclare
        with contextlib.suppress(zenoh.ZError):
            undeclare()


def _matching(status: object) -> bool:
    """A MatchingStatus's answer (zenoh-python's stubs call the status a bool; it is not)."""
    return bool(getattr(status, "matching", status))


class _Declared:
    """A declared subscriber or liveliness token; close() undeclares it, once.

    A subscriber's is made before the declaration (`declared` binds it after), because Zenoh
    may call back on its thread before `declare_subscriber` returns: a liveliness
    subscriber's history, the tokens already there, comes at once."""

    def __init__(self, key: str, undeclare: Callable[[], object] | None = None) -> None:
        self.key = key
        self.closed = False
        self._undeclare = undeclare

    def declared(self, undeclare: Callable[[], object]) -> _Declared:
        self._undeclare = undeclare
        return self

    @property
    def key_expr(self) -> str:
        return self.key

    def close(self) -> None:
        if not self.closed:
            self.closed = True
            # A ZError here means the session is already gone, and the declaration with it.
            with contextlib.suppress(zenoh.ZError):
                if self._undeclare is not None:
                    self._undeclare()


class ZenohTransport:
    """One process's Zenoh session as a Transport. Open it with `ZenohTransport.open`."""

    def __init__(
        self,
        session: zenoh.Session,
        loop: asyncio.AbstractEventLoop,
        *,
        max_pending: int = DEFAULT_MAX_PENDING,
        delivery: Callable[[str], Delivery] = delivery_of,
        inline: bool = False,
        loopback: bool = True,
        backlog: Backlog | None = None,
    ) -> None:
        self.session = session
        self.stats = TransportStats()
        self._dispatch = Dispatcher(self.stats)
        self._loop = loop
        self._inline = InlineInbox(max_pending, self._dispatch) if inline else None
        self._inbox: SampleInbox | InlineInbox = self._inline or SampleInbox(
            loop, max_pending, self._dispatch
        )
        self._delivery = delivery
        self._loopback = loopback
        self._backlog = backlog
        self._publishers: dict[str, zenoh.Publisher] = {}
        self._matching: dict[str, _Matching] = {}
        self._owned: list[_Declared] = []
        self._closed = False

    @classmethod
    def open(
        cls,
        endpoint: str = DEFAULT_ENDPOINT,
        mode: Literal["client", "peer"] = "client",
        *,
        loop: asyncio.AbstractEventLoop | None = None,
        connect_timeout: float = 0.0,
        max_pending: int = DEFAULT_MAX_PENDING,
        delivery: Callable[[str], Delivery] = delivery_of,
        security: ClientSecurity = NO_CREDENTIALS,
        inline: bool = False,
        loopback: bool = True,
        backlog: Backlog | None = None,
        lease_ms: int = LEASE_MS,
    ) -> ZenohTransport:
        """Connect to the router at `endpoint` (retrying up to `connect_timeout` seconds) as
        `security` says (a secured router refuses a session without valid credentials).

        Deliveries go to `loop` (default: the running loop), or with `inline` to the
        handlers on Zenoh's threads. Each key is published as `delivery(key)` says (default
        `bus.qos.delivery_of`; a benchmark's baseline passes another policy). Without
        `loopback` the session's publications never reach its own subscribers (a robot has
        no use for its own belief and coordination messages, which would cost it a delivery
        each). With a `backlog`, a sample that waited while this process was not running is
        dropped (`stale`), not delivered (`bus.staleness`: a robot must not act on it).
        """
        if loop is None:
            loop = asyncio.get_running_loop()
        check_tls_endpoint(check_endpoint(endpoint), security.tls is not None)
        config = session_config(
            mode,
            connect=(endpoint,),
            connect_timeout=connect_timeout,
            security=security,
            lease_ms=lease_ms,
        )
        session = open_session(
            config,
            f"cannot connect to the router at {endpoint}",
            INLINE_RUNTIME if inline else None,
        )
        return cls(
            session,
            loop,
            max_pending=max_pending,
            delivery=delivery,
            inline=inline,
            loopback=loopback,
            backlog=backlog,
        )

    @property
    def closed(self) -> bool:
        return self._closed

    @property
    def inline(self) -> bool:
        """Whether handlers run on Zenoh's threads rather than on the loop."""
        return self._inline is not None

    def call_soon(self, callback: Callable[[], None]) -> object:
        """From a handler: run `callback` once the deliveries of the current batch are done
        (on the loop: the loop's `call_soon`)."""
        if self._inline is not None:
            self._inline.call_soon(callback)
            return None
        return self._loop.call_soon(callback)

    def hold(self) -> AbstractContextManager[None]:
        """A block of the process's own code during which no handler runs (inline: it waits
        for the one running; on the loop, where nothing runs beside the caller, nothing)."""
        return self._inline.hold() if self._inline is not None else nullcontext()

    def publish(self, key: str, message: Message) -> None:
        self.publish_raw(key, codec.encode(message))

    def publish_raw(self, key: str, payload: bytes) -> None:
        if self._closed:
            self.stats.dropped[(key, "closed")] += 1
            return
        publisher = self._publisher(key)
        try:
            publisher.put(payload)
        except zenoh.ZError as error:
            self._dispatch.drop(key, key, "publish_failed", zenoh_reason(error))
            return
        self.stats.published[key] += 1

    def subscribed(self, key: str) -> bool:
        """Whether a subscriber to `key` is known to this session now (Zenoh's matching
        status: what decides whether a put on `key` leaves the process at all; it follows a
        new or gone subscriber within about a millisecond). False once closed."""
        if self._closed:
            return False
        matching = self._matching.get(key)
        if matching is None:
            try:
                matching = _Matching(self._publisher(key))
            except (zenoh.ZError, AttributeError):  # a Zenoh without matching status
                return True  # not known: as if someone were there
            self._matching[key] = matching
        return matching.now

    async def until_subscribed(self, key: str, timeout: float) -> bool:
        """Wait until a subscriber to `key` is known to this session; False after `timeout`
        seconds without one. Zenoh tells the matching status on its own thread, some time
        after the subscriber's declaration reached the session: for a caller that must not
        publish before someone listens."""
        if self.subscribed(key):
            return True
        matching = self._matching.get(key)
        if matching is None:
            return False
        return await asyncio.to_thread(matching.wait, True, timeout)

    def _publisher(self, key: str) -> zenoh.Publisher:
        publisher = self._publishers.get(key)
        if publisher is None:
            keys.check_key_expr(key, concrete=True)
            publisher = declare_publisher(
                self.session, key, self._delivery(key), loopback=self._loopback
            )
            self._publishers[key] = publisher
        return publisher

    def subscribe(self, key_expr: str, handler: MessageHandler[M], expect: type[M]) -> _Declared:
        self._check_open()
        keys.check_key_expr(key_expr)
        dispatch = self._dispatch
        subscription = _Declared(key_expr)

        def deliver(key: str, payload: bytes) -> None:
            if not subscription.closed:
                dispatch.deliver(key_expr, key, payload, handler, expect)

        on_sample = self._receiver(key_expr, deliver)
        # indirect=False: run on Zenoh's receiving thread rather than one thread per
        # subscriber, so messages from one sender keep their order across keys (the callback
        # only appends to the bounded inbox, so it never blocks that thread).
        declared = self.session.declare_subscriber(
            key_expr, zenoh.handlers.Callback(on_sample, indirect=False)
        )
        self._owned.append(subscription.declared(declared.undeclare))
        return subscription

    def _receiver(
        self, key_expr: str, deliver: Callable[[str, bytes], None]
    ) -> Callable[[zenoh.Sample], None]:
        """The callback that hands a sample to the inbox, and with a backlog first asks it:
        neither the link's buffers nor the inbox may hand over what waited there while this
        process was stopped."""
        inbox, backlog, dispatch = self._inbox, self._backlog, self._dispatch

        def on_sample(sample: zenoh.Sample) -> None:
            _keep_thread_state()
            inbox.put((deliver, str(sample.key_expr), sample.payload.to_bytes()))

        if backlog is None:
            return on_sample

        def stale(key: str, _payload: object) -> None:
            detail = "it waited while this process was not running"
            dispatch.drop(key_expr, key, "stale", detail)

        def deliver_present(key: str, item: tuple[bytes, float]) -> None:
            payload, came = item
            if time.time() - came > backlog.after:
                stale(key, payload)  # stopped with it in the inbox
            else:
                deliver(key, payload)

        def on_sample_present(sample: zenoh.Sample) -> None:
            _keep_thread_state()
            key, now = str(sample.key_expr), time.time()
            if _admitted(backlog, sample, now):
                inbox.put((deliver_present, key, (sample.payload.to_bytes(), now)))
            else:
                inbox.put((stale, key, None))

        return on_sample_present

    def declare_liveliness(self, key: str) -> _Declared:
        self._check_open()
        keys.check_key_expr(key, concrete=True)
        token = _Declared(key, self.session.liveliness().declare_token(key).undeclare)
        self._owned.append(token)
        return token

    def subscribe_liveliness(
        self, key_expr: str, on_change: LivelinessHandler, *, history: bool = True
    ) -> _Declared:
        self._check_open()
        keys.check_key_expr(key_expr)
        dispatch = self._dispatch
        subscription = _Declared(key_expr)

        def deliver(key: str, alive: bool) -> None:
            if not subscription.closed:
                dispatch.notify(key_expr, key, alive, on_change)

        inbox = self._inbox

        def on_sample(sample: zenoh.Sample) -> None:
            _keep_thread_state()
            alive = sample.kind == zenoh.SampleKind.PUT
            inbox.put((deliver, str(sample.key_expr), alive))

        declared = self.session.liveliness().declare_subscriber(
            key_expr, zenoh.handlers.Callback(on_sample, indirect=False), history=history
        )
        self._owned.append(subscription.declared(declared.undeclare))
        return subscription

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        self._inbox.closed = True
        for owned in reversed(self._owned):
            owned.close()
        self._owned.clear()
        for matching in self._matching.values():
            matching.close()
        self._matching.clear()
        for publisher in self._publishers.values():
            undeclare: Callable[[], object] = publisher.undeclare
            with contextlib.suppress(zenoh.ZError):
                undeclare()
        self._publishers.clear()
        close_session: Callable[[], object] = self.session.close
        try:
            close_session()
        except zenoh.ZError as error:
            log.warning("closing the Zenoh session: %s", zenoh_reason(error))

    def _check_open(self) -> None:
        if self._closed:
            raise TransportError("the Zenoh transport is closed")
