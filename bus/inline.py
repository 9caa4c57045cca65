"""Deliveries on the thread that brings them: the inbox of a transport with no loop hop.

The loop's inbox (`bus.zenoh_transport.SampleInbox`) hands every sample from Zenoh's thread
to the asyncio loop: a write to the loop's self-pipe, a context switch and a GIL hand-over
per wake-up, which on this project's 2-core machine costs about as much CPU as the robot's
brain and lies twice on every lockstep tick's critical path (percept in, command out;
`benchmarks/bench_lockstep.py`). A process whose handlers are short can have Zenoh's own
threads run them instead, through this inbox, with the same guarantees:

- one handler at a time, run to completion, in order of arrival: the thread that brings a
  sample while no delivery is under way becomes the deliverer, and delivers it and then
  whatever other threads bring meanwhile (those only append and return, so a Zenoh thread
  never waits for a handler; the inbox is bounded as the loop's is, and counts what it
  drops);
- a handler that publishes, and so hears itself (Zenoh delivers a session's own samples on
  the publishing thread), finds that sample queued behind it, as on the loop;
- `call_soon(callback)` runs `callback` once the batch being delivered is done (the loop's
  `call_soon` from a handler): the robot answers the newest percept of a batch;
- `hold()` makes the calling thread the deliverer for a block of code, waiting for the
  current delivery to end: code outside the handlers (start-up, the simulator's step) runs
  with no handler beside it, and what arrived meanwhile is delivered on leaving the block.

An exception a handler lets out (only strict mode does, `bus.strict`) does not stop the
deliveries queued behind it; it is raised again once they are done.
"""

from __future__ import annotations

import threading
from collections import Counter, deque
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

from bus.transport import Dispatcher

SampleItem = tuple[Callable[[str, Any], None], str, Any]


def admit(items: deque[Any], capacity: int, overflow: Counter[str], item: Any) -> bool:
    """Queue `item` (a (deliver, key, value) sample) unless `capacity` are queued already,
    then count it against its key instead. The caller holds the queue's lock."""
    if len(items) >= capacity:
        overflow[item[1]] += 1
        return False
    items.append(item)
    return True


class InlineInbox:
    """Samples delivered on the threads that bring them, one at a time, in arrival order."""

    def __init__(self, capacity: int, dispatch: Dispatcher) -> None:
        self._capacity = capacity
        self._dispatch = dispatch
        self._lock = threading.Lock()
        self._free = threading.Condition(self._lock)
        self._items: deque[SampleItem] = deque()
        self._soon: deque[Callable[[], None]] = deque()
        self._overflow: Counter[str] = Counter()
        self._deliverer: int | None = None  # the thread delivering (or holding), if any
        self._waiting = 0  # threads waiting in `hold` for the deliverer to finish
        self.closed = False

    def put(self, item: SampleItem) -> None:
        """Called on any thread (a Zenoh thread, or one that publishes to itself)."""
        with self._lock:
            if self.closed or not admit(self._items, self._capacity, self._overflow, item):
                return
            if self._deliverer is not None:
                return
            self._deliverer = threading.get_ident()
        self._deliver()

    def call_soon(self, callback: Callable[[], None]) -> None:
        """Run `callback` after the batch being delivered (at once if none is)."""
        with self._lock:
            self._soon.append(callback)
            if self._deliverer is not None:
                return
            self._deliverer = threading.get_ident()
        self._deliver()

    @contextmanager
    def hold(self) -> Iterator[None]:
        """No handler runs while inside (waits for the one running); then the backlog."""
        me = threading.get_ident()
        with self._lock:
            if self._deliverer == me:
                nested = True  # a handler, or a block already held: it is ours already
            else:
                nested = False
                self._waiting += 1
                while self._deliverer is not None:
                    self._free.wait()
                self._waiting -= 1
                self._deliverer = me
        if nested:
            yield
            return
        try:
            yield
        finally:
            self._deliver()

    def _deliver(self) -> None:
        """Deliver until nothing is left, then let another thread deliver. Callbacks from
        `call_soon` run between batches: after the batch that asked for them."""
        failure: BaseException | None = None
        while True:
            with self._lock:
                overflow = self._overflow
                if overflow:
                    self._overflow = Counter()
                items: deque[SampleItem] | tuple[()] = ()
                soon: deque[Callable[[], None]] | tuple[()] = ()
                if self.closed:
                    self._items.clear()
                    self._soon.clear()
                elif self._soon:
                    soon, self._soon = self._soon, deque()
                elif self._items:
                    items, self._items = self._items, deque()
                if not (overflow or items or soon):
                    self._deliverer = None
                    if self._waiting:
                        self._free.notify_all()
                    break
            if overflow:
                detail = f"the inbox held {self._capacity} samples already"
                for key, count in overflow.items():
                    self._dispatch.drop("inbox", key, "queue_full", detail, count)
            for deliver, key, value in items:
                try:
                    deliver(key, value)
                except BaseException as error:  # raised again below, once all are delivered
                    failure = failure or error
            for callback in soon:
                try:
                    callback()
                except BaseException as error:
                    failure = failure or error
        if failure is not None:
            raise failure
