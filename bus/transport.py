"""The `Transport` interface every process talks through, and what both implementations share.

A transport publishes messages on concrete keys and delivers the messages matching a
subscriber's key expression to its handler *on the asyncio loop*, already decoded and
checked against the type the subscriber expects. Bytes that do not decode, or decode to
another type, are dropped and counted in `stats` by key and reason (and logged once per
subscription and reason): a garbage message never reaches a handler as an exception.
The counts are bounded tables: the concrete keys are the publishers' choice, so past
`KEYS_COUNTED` distinct keys the rest are counted together under `OTHER_KEYS`.

Liveliness tokens say "this process is here": a token disappears when it is closed, when
its transport closes, or when its process dies (Zenoh's lease), and liveliness subscribers
hear `(key, alive)` for each change, with the tokens already present first (`history`).

Implementations: `bus.memory.MemoryTransport` (in process, deterministic) and
`bus.zenoh_transport.ZenohTransport` (the real one).
"""

from __future__ import annotations

import logging
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Final, Generic, Protocol, TypeVar

from bus import codec, strict
from bus.errors import DecodeError
from bus.messages import Message

M = TypeVar("M", bound=Message)
T = TypeVar("T")
MessageHandler = Callable[[str, M], object]
LivelinessHandler = Callable[[str, bool], object]

log = logging.getLogger("bus")


class Subscription(Protocol):
    """A declared subscriber (of messages or of liveliness); close() stops delivery at once."""

    @property
    def key_expr(self) -> str: ...

    def close(self) -> None: ...


class LivelinessToken(Protocol):
    """A declared liveliness token; close() withdraws it."""

    @property
    def key(self) -> str: ...

    def close(self) -> None: ...


# A match has a few dozen keys; anything past this many is someone making keys up.
KEYS_COUNTED: Final = 256
OTHER_KEYS: Final = "<other keys>"


class BoundedCounter(Counter[T], Generic[T]):
    """A Counter of at most `limit` distinct entries plus the overflow entries `fold` makes.

    Once `limit` entries exist, a count for a new entry goes to `fold(entry)` instead (for
    drops, the same reason under OTHER_KEYS): a sender that invents keys cannot grow it.
    """

    def __init__(self, fold: Callable[[T], T], limit: int = KEYS_COUNTED) -> None:
        super().__init__()
        self._fold = fold
        self._limit = limit
        self._folded: set[T] = set()

    def __setitem__(self, entry: T, count: int) -> None:
        # Every message in or out is counted: a known entry (nearly always) is stored at once.
        if entry in self:
            dict.__setitem__(self, entry, count)
            return
        if len(self) - len(self._folded) >= self._limit:
            entry = self._fold(entry)
            self._folded.add(entry)
            if entry in self:
                # `counter[new] += n` asks for counter[new] (0) first: add to the overflow.
                count += super().__getitem__(entry)
        super().__setitem__(entry, count)


def _other_key(_key: str) -> str:
    return OTHER_KEYS


def _other_key_same_reason(entry: tuple[str, str]) -> tuple[str, str]:
    return (OTHER_KEYS, entry[1])


def _key_counter() -> BoundedCounter[str]:
    return BoundedCounter(_other_key)


def _drop_counter() -> BoundedCounter[tuple[str, str]]:
    return BoundedCounter(_other_key_same_reason)


@dataclass
class TransportStats:
    """What a transport did: counts by concrete key, drops by (key, reason); each table holds
    at most KEYS_COUNTED keys (the rest count under OTHER_KEYS)."""

    published: Counter[str] = field(default_factory=_key_counter)
    delivered: Counter[str] = field(default_factory=_key_counter)
    dropped: Counter[tuple[str, str]] = field(default_factory=_drop_counter)

    def dropped_total(self, reason: str | None = None) -> int:
        return sum(n for (_, why), n in self.dropped.items() if reason is None or why == reason)


class Transport(Protocol):
    """The bus as one process sees it."""

    stats: TransportStats

    def publish(self, key: str, message: Message) -> None:
        """Send `message` on the concrete `key`; never blocks on the network."""

    def publish_raw(self, key: str, payload: bytes) -> None:
        """Send bytes as they are (tests and fault injection send garbage with this)."""

    def subscribe(self, key_expr: str, handler: MessageHandler[M], expect: type[M]) -> Subscription:
        """Deliver each message on a key matching `key_expr` that is an `expect` to
        `handler(key, message)` on the loop; anything else is dropped and counted."""

    def declare_liveliness(self, key: str) -> LivelinessToken:
        """Announce this process's presence on `key` until the token or transport closes."""

    def subscribe_liveliness(
        self, key_expr: str, on_change: LivelinessHandler, *, history: bool = True
    ) -> Subscription:
        """Call `on_change(key, alive)` on the loop for every token matching `key_expr` that
        appears or disappears; with `history`, first for each token already present."""

    def close(self) -> None:
        """Withdraw every token and subscriber and release the connection; idempotent."""


class Dispatcher:
    """Decoding, type checking and drop accounting shared by the transports.

    Runs on the loop: `deliver` is what an implementation calls with the raw bytes of a
    sample that matched a subscription.
    """

    def __init__(self, stats: TransportStats) -> None:
        self.stats = stats
        self._logged: set[tuple[str, str]] = set()

    def drop(self, key_expr: str, key: str, reason: str, detail: str, count: int = 1) -> None:
        self.stats.dropped[(key, reason)] += count
        if (key_expr, reason) not in self._logged:
            self._logged.add((key_expr, reason))
            log.warning("dropped a message on %s (%s): %s", key, reason, detail)

    def deliver(
        self,
        key_expr: str,
        key: str,
        payload: bytes,
        handler: MessageHandler[M],
        expect: type[M],
    ) -> None:
        try:
            message = codec.decode(payload)
        except DecodeError as error:
            self.drop(key_expr, key, error.reason, str(error))
            return
        if not isinstance(message, expect):
            self.drop(
                key_expr,
                key,
                "unexpected_type",
                f"{type(message).__name__} where {expect.__name__} was expected",
            )
            return
        self.stats.delivered[key] += 1
        try:
            handler(key, message)
        except Exception as error:
            # A bug in a handler must not stop the delivery of the messages queued after it
            # (but fails in strict mode, bus.strict: the test suite's).
            self.stats.dropped[(key, "handler_error")] += 1
            log.exception("the handler of %s failed on a %s", key_expr, type(message).__name__)
            strict.survived(f"the handler of {key_expr}", error)

    def notify(self, key_expr: str, key: str, alive: bool, on_change: LivelinessHandler) -> None:
        try:
            on_change(key, alive)
        except Exception as error:
            self.stats.dropped[(key, "handler_error")] += 1
            log.exception("the liveliness handler of %s failed", key_expr)
            strict.survived(f"the liveliness handler of {key_expr}", error)
