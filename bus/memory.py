"""The in-process bus: many `MemoryTransport`s (one per simulated process) on one `MemoryBus`.

Same semantics as the Zenoh transport — messages go through the codec as bytes, are
delivered later on the loop (never inside `publish`), bad ones are dropped and counted,
liveliness tokens vanish with their transport — but delivery order is deterministic: in
the order of publication and, for one publication, in the order the subscriptions were
declared. A different order or delay (a seeded scheduler, chaos) comes in through
`schedule`. A message on a key no subscription matches goes nowhere, so its bytes are
not made (the in-process runner's commands, which the world takes from the robot core
directly): a codec error on such a key goes unnoticed.
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache, partial

from bus import codec, keys
from bus.errors import TransportError
from bus.messages import Message
from bus.transport import (
    Dispatcher,
    LivelinessHandler,
    M,
    MessageHandler,
    TransportStats,
)

Schedule = Callable[[Callable[[], None]], object]
_HEARD_KEPT = 4096


# Every publication checks its key: a match publishes the same few keys at every tick.
_check_concrete_key = lru_cache(maxsize=4096)(partial(keys.check_key_expr, concrete=True))


def _call_soon(callback: Callable[[], None]) -> object:
    return asyncio.get_running_loop().call_soon(callback)


@dataclass(eq=False)
class _MessageSub:
    owner: MemoryTransport
    key_expr: str
    deliver: Callable[[str, bytes], None]
    closed: bool = False

    def close(self) -> None:
        if not self.closed:
            self.closed = True
            self.owner.bus._subs.remove(self)
            self.owner.bus._heard.clear()


@dataclass(eq=False)
class _LivelinessSub:
    owner: MemoryTransport
    key_expr: str
    on_change: Callable[[str, bool], None]
    closed: bool = False

    def close(self) -> None:
        if not self.closed:
            self.closed = True
            self.owner.bus._liveliness_subs.remove(self)


@dataclass(eq=False)
class _Token:
    owner: MemoryTransport
    key: str
    closed: bool = False

    def close(self) -> None:
        if not self.closed:
            self.closed = True
            self.owner.bus._withdraw(self)


class MemoryBus:
    """The shared medium; `schedule(callback)` runs a delivery later (default: loop.call_soon)."""

    def __init__(self, schedule: Schedule | None = None) -> None:
        self.schedule: Schedule = schedule or _call_soon
        self._subs: list[_MessageSub] = []
        self._liveliness_subs: list[_LivelinessSub] = []
        self._tokens: list[_Token] = []
        # Whether some subscription matches a key, until the subscriptions change.
        self._heard: dict[str, bool] = {}

    def transport(self, name: str = "", *, loopback: bool = True) -> MemoryTransport:
        """Without `loopback` the transport's publications never reach its own
        subscriptions (as `ZenohTransport(loopback=False)`: a robot does not hear itself)."""
        return MemoryTransport(self, name, loopback=loopback)

    def alive_keys(self) -> list[str]:
        """The keys with at least one token, in the order they first appeared."""
        return list(dict.fromkeys(token.key for token in self._tokens))

    def heard(self, key: str) -> bool:
        """True when a subscription matches the concrete `key`."""
        heard = self._heard.get(key)
        if heard is None:
            if len(self._heard) > _HEARD_KEPT:
                self._heard.clear()
            heard = any(keys.matches(sub.key_expr, key) for sub in self._subs)
            self._heard[key] = heard
        return heard

    def _publish(self, key: str, payload: bytes, origin: MemoryTransport) -> None:
        if not self.heard(key):
            return
        deaf = None if origin.loopback else origin
        for sub in self._subs:
            if sub.owner is not deaf and keys.matches(sub.key_expr, key):
                self.schedule(_later(sub, key, payload))

    def _declare(self, token: _Token) -> None:
        first = all(other.key != token.key for other in self._tokens)
        self._tokens.append(token)
        if first:
            self._announce(token.key, True)

    def _withdraw(self, token: _Token) -> None:
        self._tokens.remove(token)
        if all(other.key != token.key for other in self._tokens):
            self._announce(token.key, False)

    def _announce(self, key: str, alive: bool) -> None:
        for sub in self._liveliness_subs:
            if keys.matches(sub.key_expr, key):
                self.schedule(_later_liveliness(sub, key, alive))


def _later(sub: _MessageSub, key: str, payload: bytes) -> Callable[[], None]:
    def run() -> None:
        if not sub.closed:
            sub.deliver(key, payload)

    return run


def _later_liveliness(sub: _LivelinessSub, key: str, alive: bool) -> Callable[[], None]:
    def run() -> None:
        if not sub.closed:
            sub.on_change(key, alive)

    return run


class MemoryTransport:
    """One process's view of a MemoryBus; implements bus.transport.Transport."""

    def __init__(self, bus: MemoryBus, name: str = "", *, loopback: bool = True) -> None:
        self.bus = bus
        self.name = name
        self.loopback = loopback
        self.stats = TransportStats()
        self._dispatch = Dispatcher(self.stats)
        self._owned: list[_MessageSub | _LivelinessSub | _Token] = []
        self._closed = False

    def _check_open(self) -> None:
        if self._closed:
            raise TransportError(f"transport {self.name!r} is closed")

    def publish(self, key: str, message: Message) -> None:
        self.publish_raw(key, codec.encode(message) if self.bus.heard(key) else b"")

    def publish_raw(self, key: str, payload: bytes) -> None:
        _check_concrete_key(key)
        if self._closed:
            self.stats.dropped[(key, "closed")] += 1
            return
        self.stats.published[key] += 1
        self.bus._publish(key, bytes(payload), self)

    def subscribe(self, key_expr: str, handler: MessageHandler[M], expect: type[M]) -> _MessageSub:
        self._check_open()
        keys.check_key_expr(key_expr)

        def deliver(key: str, payload: bytes) -> None:
            self._dispatch.deliver(key_expr, key, payload, handler, expect)

        sub = _MessageSub(self, key_expr, deliver)
        self.bus._subs.append(sub)
        self.bus._heard.clear()
        self._owned.append(sub)
        return sub

    def declare_liveliness(self, key: str) -> _Token:
        self._check_open()
        keys.check_key_expr(key, concrete=True)
        token = _Token(self, key)
        self.bus._declare(token)
        self._owned.append(token)
        return token

    def subscribe_liveliness(
        self, key_expr: str, on_change: LivelinessHandler, *, history: bool = True
    ) -> _LivelinessSub:
        self._check_open()
        keys.check_key_expr(key_expr)

        def notify(key: str, alive: bool) -> None:
            self._dispatch.notify(key_expr, key, alive, on_change)

        sub = _LivelinessSub(self, key_expr, notify)
        if history:
            for key in self.bus.alive_keys():
                if keys.matches(key_expr, key):
                    self.bus.schedule(_later_liveliness(sub, key, True))
        self.bus._liveliness_subs.append(sub)
        self._owned.append(sub)
        return sub

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        for owned in reversed(self._owned):
            owned.close()
        self._owned.clear()
