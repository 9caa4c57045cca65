"""The inline inbox: handlers on the threads that bring the samples, one at a time, in order."""

from __future__ import annotations

import threading
from typing import Any

import pytest

from bus.inline import InlineInbox
from bus.transport import Dispatcher, TransportStats

WAIT = 10.0


class Rig:
    """An inbox and a log of what its handlers saw, with the thread each ran on."""

    def __init__(self, capacity: int = 16) -> None:
        self.stats = TransportStats()
        self.inbox = InlineInbox(capacity, Dispatcher(self.stats))
        self.seen: list[tuple[str, Any]] = []
        self.threads: list[str] = []

    def deliver(self, key: str, value: Any) -> None:
        self.seen.append((key, value))
        self.threads.append(threading.current_thread().name)

    def put(self, value: Any, key: str = "k") -> None:
        self.inbox.put((self.deliver, key, value))


def test_a_sample_is_delivered_at_once_on_the_thread_that_brings_it() -> None:
    rig = Rig()

    def zenoh_thread() -> None:
        rig.put(1)
        rig.put(2)

    thread = threading.Thread(target=zenoh_thread, name="zenoh-rx")
    thread.start()
    thread.join()
    assert rig.seen == [("k", 1), ("k", 2)]
    assert rig.threads == ["zenoh-rx", "zenoh-rx"]


def test_a_sample_heard_inside_a_handler_is_delivered_after_it() -> None:
    rig = Rig()

    def publishes_and_hears_itself(key: str, value: Any) -> None:
        rig.deliver(key, value)
        rig.put("echo")  # Zenoh delivers a session's own sample on the publishing thread
        rig.seen.append(("handler", "done"))

    rig.inbox.put((publishes_and_hears_itself, "k", "first"))
    assert rig.seen == [("k", "first"), ("handler", "done"), ("k", "echo")]


def test_call_soon_runs_after_the_batch_that_asked() -> None:
    rig = Rig()
    answered: list[list[Any]] = []

    def percept(key: str, value: Any) -> None:
        rig.deliver(key, value)
        if value == "p1":
            rig.put("p2")  # arrives while p1 is delivered: the same batch as far as p1 knows
            rig.inbox.call_soon(lambda: answered.append([v for _, v in rig.seen]))

    rig.inbox.put((percept, "k", "p1"))
    # p1 asked during its batch; p2 came during that batch, so it is the next batch.
    assert answered == [["p1"]]
    assert [v for _, v in rig.seen] == ["p1", "p2"]
    rig.inbox.call_soon(lambda: answered.append(["idle"]))
    assert answered[-1] == ["idle"]


def test_another_thread_never_waits_for_a_handler_it_only_queues_behind_it() -> None:
    rig = Rig()
    inside = threading.Event()
    release = threading.Event()
    queued = threading.Event()

    def slow(key: str, value: Any) -> None:
        inside.set()
        assert release.wait(WAIT)
        rig.deliver(key, value)

    first = threading.Thread(target=rig.inbox.put, args=((slow, "k", "slow"),), name="rx-0")
    first.start()
    assert inside.wait(WAIT)

    def second() -> None:
        rig.put("quick")
        queued.set()

    other = threading.Thread(target=second, name="rx-1")
    other.start()
    # The second thread returns while the first is still inside its handler.
    assert queued.wait(WAIT)
    assert rig.seen == []
    release.set()
    first.join()
    other.join()
    assert rig.seen == [("k", "slow"), ("k", "quick")]
    assert rig.threads == ["rx-0", "rx-0"]


def test_hold_keeps_handlers_out_and_delivers_the_backlog_when_left() -> None:
    rig = Rig()
    with rig.inbox.hold():
        thread = threading.Thread(target=rig.put, args=(1,), name="rx-0")
        thread.start()
        thread.join()
        assert rig.seen == []
        with rig.inbox.hold():  # nested: already ours
            rig.put(2)
        assert rig.seen == []
    assert rig.seen == [("k", 1), ("k", 2)]
    assert rig.threads == ["MainThread", "MainThread"]


def test_hold_waits_for_the_handler_that_is_running() -> None:
    rig = Rig()
    inside = threading.Event()
    release = threading.Event()
    order: list[str] = []

    def slow(key: str, value: Any) -> None:
        inside.set()
        assert release.wait(WAIT)
        order.append("handler")

    thread = threading.Thread(target=rig.inbox.put, args=((slow, "k", 0),))
    thread.start()
    assert inside.wait(WAIT)
    threading.Timer(0.05, release.set).start()
    with rig.inbox.hold():
        order.append("held")
    thread.join()
    assert order == ["handler", "held"]


def test_the_inbox_is_bounded_and_counts_what_it_drops() -> None:
    rig = Rig(capacity=2)
    with rig.inbox.hold():
        for n in range(5):
            rig.put(n)
    assert rig.seen == [("k", 0), ("k", 1)]
    assert dict(rig.stats.dropped) == {("k", "queue_full"): 3}


def test_a_closed_inbox_delivers_nothing_more() -> None:
    rig = Rig()
    with rig.inbox.hold():
        rig.put(1)
        rig.inbox.closed = True
    rig.put(2)
    assert rig.seen == []


def test_a_handler_that_raises_does_not_stop_the_ones_behind_it() -> None:
    rig = Rig()

    def fails(key: str, value: Any) -> None:
        raise RuntimeError("boom")

    with pytest.raises(RuntimeError) as raised, rig.inbox.hold():
        rig.inbox.put((fails, "k", 0))
        rig.put(1)
    assert str(raised.value) == "boom"
    assert rig.seen == [("k", 1)]
    rig.put(2)  # and the inbox is free again
    assert rig.seen[-1] == ("k", 2)
