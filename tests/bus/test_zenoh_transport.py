"""ZenohTransport over a real router process on a free loopback port."""

from __future__ import annotations

import asyncio
import threading
from collections.abc import AsyncIterator, Callable
from typing import Any

import pytest

from bus.errors import TransportError
from bus.keys import MatchKeys
from bus.messages import Message, MotorCommand, SimStatus
from bus.staleness import Backlog
from bus.transport import Dispatcher, TransportStats
from bus.zenoh_transport import SampleInbox, ZenohTransport, check_endpoint, zenoh_reason
from tests.support.processes import Service, free_endpoint

pytestmark = pytest.mark.integration

K = MatchKeys("zt")
WAIT = 10.0


def cmd(tick: int) -> MotorCommand:
    return MotorCommand(sender="attack-1", time=tick * 0.1, tick=tick, action="walk", vx=50.0)


class Collector:
    """A handler that hands what it gets to the test through an asyncio queue."""

    def __init__(self) -> None:
        self.queue: asyncio.Queue[tuple[str, Any]] = asyncio.Queue()

    def __call__(self, key: str, value: Any) -> None:
        self.queue.put_nowait((key, value))

    async def next(self) -> tuple[str, Any]:
        return await asyncio.wait_for(self.queue.get(), WAIT)


@pytest.fixture
async def pair(router: tuple[Service, str]) -> AsyncIterator[tuple[ZenohTransport, ZenohTransport]]:
    _, endpoint = router
    first = ZenohTransport.open(endpoint)
    second = ZenohTransport.open(endpoint)
    try:
        yield first, second
    finally:
        first.close()
        second.close()


async def subscribed(
    publisher: ZenohTransport,
    subscriber: ZenohTransport,
    key_expr: str,
    handler: Callable[[str, Any], None],
    expect: type[Message] = Message,
) -> None:
    """Subscribe, then wait until the publisher's side can see it.

    The subscriber declares a liveliness token after its subscriber, on the same session:
    once the publisher hears the token, the router knows the subscriber too.
    """
    subscriber.subscribe(key_expr, handler, expect)
    ready = Collector()
    watch = publisher.subscribe_liveliness(K.alive("test", "sub", "ready"), ready)
    token = subscriber.declare_liveliness(K.alive("test", "sub", "ready"))
    assert await ready.next() == (token.key, True)
    watch.close()


async def test_messages_cross_the_router(pair: tuple[ZenohTransport, ZenohTransport]) -> None:
    robot, sim = pair
    got = Collector()
    await subscribed(robot, sim, K.cmd_all, got, MotorCommand)
    for tick in range(3):
        robot.publish(K.cmd("attack-1"), cmd(tick))
    assert [await got.next() for _ in range(3)] == [(K.cmd("attack-1"), cmd(t)) for t in range(3)]
    assert robot.stats.published[K.cmd("attack-1")] == 3
    assert sim.stats.delivered[K.cmd("attack-1")] == 3


async def test_a_transport_knows_whether_anyone_subscribes_to_a_key(
    pair: tuple[ZenohTransport, ZenohTransport],
) -> None:
    robot, sim = pair
    key = K.belief("defend", 1)
    assert not robot.subscribed(key)
    # Zenoh tells the matching status on its own thread, in no set order with the token.
    await subscribed(robot, sim, K.belief_all("defend"), Collector())
    assert await robot.until_subscribed(key, WAIT)
    assert robot.subscribed(key)
    assert not robot.subscribed(K.belief("attack", 1))
    assert not await robot.until_subscribed(K.belief("attack", 1), 0.05)
    robot.close()
    assert not robot.subscribed(key)


async def test_garbage_is_dropped_and_counted(pair: tuple[ZenohTransport, ZenohTransport]) -> None:
    robot, sim = pair
    got = Collector()
    await subscribed(robot, sim, K.cmd_all, got, MotorCommand)
    key = K.cmd("attack-1")
    robot.publish_raw(key, b"\xc1")
    robot.publish(key, SimStatus("sim", 0.0, 0, 0, False, "lockstep"))
    robot.publish(key, cmd(7))
    # One session, one key: the good message arrives after the two bad ones.
    assert await got.next() == (key, cmd(7))
    assert dict(sim.stats.dropped) == {(key, "not_msgpack"): 1, (key, "unexpected_type"): 1}


async def test_liveliness_history_changes_and_close(
    pair: tuple[ZenohTransport, ZenohTransport],
) -> None:
    robot, sim = pair
    first = robot.declare_liveliness(K.alive("attack", 1, "one"))
    changes = Collector()
    sim.subscribe_liveliness(K.alive_all(), changes)
    assert await changes.next() == (first.key, True)
    second = robot.declare_liveliness(K.alive("attack", 2, "two"))
    assert await changes.next() == (second.key, True)
    first.close()
    assert await changes.next() == (first.key, False)
    robot.close()
    assert await changes.next() == (second.key, False)


async def test_an_inline_subscriber_hears_the_tokens_already_there(
    router: tuple[Service, str],
) -> None:
    # Zenoh may deliver a liveliness subscriber's history before `declare_subscriber`
    # returns, on its own thread: every token already there must reach the handler.
    _, endpoint = router
    robot = ZenohTransport.open(endpoint)
    tokens = {robot.declare_liveliness(K.alive("attack", n, "one")).key for n in (1, 2, 3)}
    try:
        for _ in range(10):
            sim = ZenohTransport.open(endpoint, inline=True)
            heard: set[str] = set()
            all_there = threading.Event()

            def on_change(
                key: str, alive: bool, heard: set[str] = heard, done: threading.Event = all_there
            ) -> None:
                heard.add(key)
                if heard == tokens:
                    done.set()

            sim.subscribe_liveliness(K.alive_all(), on_change)
            assert await asyncio.to_thread(all_there.wait, WAIT), heard
            sim.close()
    finally:
        robot.close()


@pytest.mark.parametrize("backlog", [None, Backlog()], ids=["plain", "backlog"])
async def test_a_zenoh_thread_keeps_its_python_thread_state(
    router: tuple[Service, str], backlog: Backlog | None
) -> None:
    # Inline, the handler runs on the Zenoh thread that brought the sample. Its Python thread
    # state outlives a delivery, so what the thread keeps in a threading.local (stored in that
    # state) is still there at the next one: it is not made and destroyed per sample.
    _, endpoint = router
    robot = ZenohTransport.open(endpoint)
    sim = ZenohTransport.open(endpoint, inline=True, backlog=backlog)
    local = threading.local()
    seen: list[tuple[int, int]] = []  # (thread, deliveries that thread had seen before)
    count = 20
    all_in = threading.Event()

    def on_command(_key: str, _command: MotorCommand) -> None:
        before = getattr(local, "deliveries", 0)
        local.deliveries = before + 1
        seen.append((threading.get_ident(), before))
        if len(seen) == count:
            all_in.set()

    try:
        await subscribed(robot, sim, K.cmd_all, on_command, MotorCommand)
        for tick in range(count):
            robot.publish(K.cmd("attack-1"), cmd(tick))
        assert await asyncio.to_thread(all_in.wait, WAIT)
        for thread in {thread for thread, _ in seen}:
            assert [before for t, before in seen if t == thread] == list(
                range(sum(t == thread for t, _ in seen))
            )
    finally:
        robot.close()
        sim.close()


async def test_a_closed_transport_counts_what_it_is_asked_to_publish(
    router: tuple[Service, str],
) -> None:
    transport = ZenohTransport.open(router[1])
    transport.close()
    transport.close()
    transport.publish(K.sim_event, cmd(0))
    assert transport.stats.dropped[(K.sim_event, "closed")] == 1
    with pytest.raises(TransportError) as raised:
        transport.subscribe(K.sim_event, Collector(), Message)
    assert str(raised.value) == "the Zenoh transport is closed"


async def test_no_router_is_one_line() -> None:
    endpoint = free_endpoint()
    with pytest.raises(TransportError) as raised:
        ZenohTransport.open(endpoint)
    message = str(raised.value)
    assert message.startswith(f"cannot connect to the router at {endpoint}: Unable to connect")
    assert "\n" not in message and ".rs:" not in message


async def test_connect_timeout_waits_for_a_late_router(services: Any) -> None:
    endpoint = free_endpoint()
    opened: list[ZenohTransport] = []
    done = threading.Event()
    loop = asyncio.get_running_loop()

    def connect() -> None:
        opened.append(ZenohTransport.open(endpoint, loop=loop, connect_timeout=15.0))
        done.set()

    worker = threading.Thread(target=connect)
    worker.start()
    services.router(endpoint)
    await asyncio.to_thread(done.wait, WAIT)
    worker.join(WAIT)
    assert len(opened) == 1
    opened[0].close()


@pytest.mark.parametrize(
    ("endpoint", "valid"),
    [
        ("tcp/127.0.0.1:7447", True),
        ("tcp/[::1]:7447", True),
        ("udp/localhost:1", True),
        ("tcp/127.0.0.1", False),
        ("127.0.0.1:7447", False),
        ("tcp/127.0.0.1:99999", False),
        ("http/host:80", False),
    ],
    ids=["tcp", "ipv6", "udp", "no-port", "no-proto", "port-range", "bad-proto"],
)
def test_check_endpoint(endpoint: str, valid: bool) -> None:
    if valid:
        assert check_endpoint(endpoint) == endpoint
    else:
        with pytest.raises(TransportError) as raised:
            check_endpoint(endpoint)
        assert str(raised.value) == f"endpoint {endpoint!r} is not <proto>/<host>:<port>"


def test_zenoh_reasons_lose_their_rust_locations() -> None:
    error = RuntimeError(
        "Unable to connect to any of [Single(tcp/127.0.0.1:1)]!  at "
        "/root/.cargo/git/checkouts/zenoh/cc83980/zenoh/src/net/runtime/orchestrator.rs:447."
    )
    assert zenoh_reason(error) == "Unable to connect to any of [Single(tcp/127.0.0.1:1)]!"


def test_the_inbox_is_bounded_and_counts_what_it_drops() -> None:
    loop = asyncio.new_event_loop()
    try:
        stats = TransportStats()
        inbox = SampleInbox(loop, 2, Dispatcher(stats))
        delivered: list[tuple[str, Any]] = []

        def deliver(key: str, value: Any) -> None:
            delivered.append((key, value))

        def zenoh_thread() -> None:
            for n in range(5):
                inbox.put((deliver, "k", n))

        # The loop is not running: what Zenoh hands over waits in the inbox, up to its size.
        producer = threading.Thread(target=zenoh_thread)
        producer.start()
        producer.join()
        assert delivered == []
        loop.run_until_complete(asyncio.sleep(0))
        assert delivered == [("k", 0), ("k", 1)]
        assert dict(stats.dropped) == {("k", "queue_full"): 3}
        inbox.put((deliver, "k", 9))
        loop.run_until_complete(asyncio.sleep(0))
        assert delivered[-1] == ("k", 9)
    finally:
        loop.close()
    # After the loop closed, a late sample is dropped quietly, never raised on Zenoh's thread.
    inbox.put((deliver, "k", 10))
