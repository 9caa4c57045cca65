"""Samples that waited while their receiver was not running: they are not delivered.

A process that is stopped (SIGSTOP, a swapped-out VM, a debugger) keeps its socket: what
the router sends it meanwhile waits in the kernel's buffers, and when the process runs
again its session reads that backlog first, in order, as if it were new. A robot that acts
on it acts in a world long gone: it elects itself on a percept of seconds ago, at a tick
whose coordinator its team has long replaced (`tests/launcher/test_chaos.py`'s SIGSTOP
test found it as two coordinators). Nothing in the backlog says it is old (its ticks run
on from the last one the robot saw) except when it was sent, which the router stamps on
every sample it forwards (Zenoh's timestamping, on in router mode).

So a receiver fences its backlog off: when a sample has waited longer than `after` and the
receiver had handled nothing for as long (it was not running: an idle receiver hears a
fresh sample at once), the receiver is back from being away, and every sample sent before
that moment is dropped. What comes after is the present; what it missed is repaired as any
lost message is (the beliefs of DESIGN.md §5 and the next percept).

The wall clock is an input (`now`), and the router's clock and the receiver's must agree
to well within `after`: they share one machine here (and a host's clock in Docker); robots
on their own computers need NTP.
"""

from __future__ import annotations

import threading
from typing import Final

# A teammate whose beliefs stop for longer than this is gone for coordination (DESIGN.md §5,
# simulated seconds): a robot away for as long has been written off, and what reached it
# meanwhile describes a team that has moved on.
AWAY_AFTER: Final = 0.5


class Backlog:
    """Decides, sample by sample, whether a sample is the present or a stopped receiver's
    backlog. Safe to call from several threads (Zenoh's)."""

    def __init__(self, after: float = AWAY_AFTER) -> None:
        self.after = after
        self.returns = 0  # times the receiver was found back from being away
        self._last = -float("inf")  # when the previous sample came in
        self._back = -float("inf")  # when the receiver last came back
        self._lock = threading.Lock()

    def admits(self, sent: float, now: float) -> bool:
        """Whether a sample the router stamped `sent` and that comes in `now` is delivered."""
        with self._lock:
            idle, self._last = now - self._last, now
            if sent < self._back:
                return False
            if now - sent > self.after and idle > self.after:
                self._back = now
                self.returns += 1
                return False
            return True
