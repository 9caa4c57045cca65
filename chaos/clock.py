"""Where a process is in the run: the trial, its number in the run, its simulated time.

Fault windows are in simulated seconds of a trial and name trials by their number in the
run, so whoever applies a fault asks a `TrialClock`. Over the bus, `BusTrialClock` follows
the simulator's status (trial, time, tick) and the referee's resets (trial → number); the
in-process runner and tests use `FixedClock`. Message delays are simulated seconds too:
`MatchLater` holds a message until the process's clock has moved on that far.
"""

from __future__ import annotations

import asyncio
import heapq
import itertools
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

from bus.keys import MatchKeys
from bus.messages import Percept, SimStatus, TrialControl
from bus.transport import Subscription, Transport


@dataclass(frozen=True)
class TrialMoment:
    """`trial` is the trial's id on the bus, `number` its place in the run (None: not known,
    e.g. a robot restarted after the trial's reset)."""

    number: int | None
    trial: int
    time: float
    tick: int


class TrialClock(Protocol):
    def now(self) -> TrialMoment | None:
        """The latest moment known; None before any trial."""
        ...


class FixedClock:
    """A clock set by hand (tests, the in-process runner)."""

    def __init__(self, moment: TrialMoment | None = None) -> None:
        self.moment = moment

    def now(self) -> TrialMoment | None:
        return self.moment

    def set(self, *, number: int | None = 0, trial: int = 1, time: float, tick: int = 0) -> None:
        self.moment = TrialMoment(number, trial, time, tick)


class BusTrialClock:
    """The trial moment as the bus tells it: `sim/status` for the moment (or, given `robot`,
    that robot's own percepts, which it hears anyway), `referee/control` resets for the
    numbers. Subscribe on the *inner* transport, so that faults never blind it."""

    def __init__(self, inner: Transport, keys: MatchKeys, *, robot: str | None = None) -> None:
        self._numbers: dict[int, int] = {}
        self._latest: SimStatus | Percept | None = None
        self.listeners: list[Callable[[TrialMoment], None]] = []
        self._subs: list[Subscription] = [
            inner.subscribe(keys.referee_control, self._on_control, TrialControl),
            inner.subscribe(keys.sim_status, self._on_moment, SimStatus)
            if robot is None
            else inner.subscribe(keys.percept(robot), self._on_moment, Percept),
        ]

    def now(self) -> TrialMoment | None:
        latest = self._latest
        if latest is None:
            return None
        return TrialMoment(self._numbers.get(latest.trial), latest.trial, latest.time, latest.tick)

    def number_of(self, trial: int) -> int | None:
        return self._numbers.get(trial)

    def close(self) -> None:
        for sub in self._subs:
            sub.close()
        self._subs.clear()

    def _on_control(self, _key: str, control: TrialControl) -> None:
        if control.command == "reset" and control.number >= 0:
            self._numbers[control.trial] = control.number

    def _on_moment(self, _key: str, moment: SimStatus | Percept) -> None:
        self._latest = moment
        now = self.now()
        if now is not None:
            for listener in list(self.listeners):
                listener(now)


@dataclass(order=True)
class _Pending:
    trial: int
    due: float
    order: int
    callback: Callable[[], None] = field(compare=False)
    handle: asyncio.TimerHandle | None = field(default=None, compare=False)
    done: bool = field(default=False, compare=False)


class MatchLater:
    """Later on the match's simulated clock: a plan's delays are seconds of the match, and
    in lockstep the world runs many times faster than the wall (0.1 s of wall time would be
    seconds of play). The moments come from `clock` (the process's percepts or the
    simulator's status); a new trial releases everything held. A world that stands still
    (paused, between trials) must not hold a message for ever, so once the same seconds of
    wall time have passed it goes anyway."""

    def __init__(self, loop: asyncio.AbstractEventLoop, clock: BusTrialClock) -> None:
        self._loop = loop
        self._clock = clock
        self._held: list[_Pending] = []
        self._order = itertools.count()
        clock.listeners.append(self._advance)

    def call_later(self, seconds: float, callback: Callable[[], None]) -> object:
        moment = self._clock.now()
        if moment is None:
            return self._loop.call_later(seconds, callback)
        pending = _Pending(moment.trial, moment.time + seconds, next(self._order), callback)
        pending.handle = self._loop.call_later(seconds, lambda: self._fire(pending))
        heapq.heappush(self._held, pending)
        return pending

    def _advance(self, moment: TrialMoment) -> None:
        # Simulated times are sums of steps: allow for their rounding.
        while self._held and (
            self._held[0].trial != moment.trial or self._held[0].due <= moment.time + 1e-6
        ):
            self._fire(heapq.heappop(self._held))

    def _fire(self, pending: _Pending) -> None:
        if pending.done:
            return
        pending.done = True
        if pending.handle is not None:
            pending.handle.cancel()
        pending.callback()
