"""How each key of the wire is delivered: Zenoh's congestion control, priority and express.

    key                          congestion  priority          why
    sim/percept/<robot>          drop        data_high         latest value (lockstep: see below)
    sim/status                   drop        data              latest value, every tick
    sim/trace                    drop        data_low          latest value, the heaviest stream
    team/<team>/belief/<id>      drop        data              latest value, every tick
    sim/cmd/<robot>              block       interactive_high  lockstep waits for every one
    team/<team>/coord            block       interactive_high  the protocol's messages
    referee/control              block       real_time         resets, starts and stops
    sim/event                    block       interactive_low   what the referee judges
    referee/trial                block       interactive_low   a trial's record
    chaos/event                  block       interactive_low   what the nemesis did
    anything else                block       data              Zenoh's default priority

Every router link has one transmission queue per priority. When a subscriber stops reading
(SIGSTOPped, hung) its link fills, and the router — the one process that forwards to it —
applies each message's congestion control on the thread that reads the *publisher's* link:
a `block` message waits there for room, holding up everything that publisher sends to every
other session, up to the router's `wait_before_close` (Zenoh's default: 5 s, then it closes
the stuck link); a `drop` message waits `wait_before_drop` once, then the queue is marked
congested and the next ones on it are dropped at once. So the streams drop: a newer percept,
belief, status or frame comes next tick, and nobody waits for a stopped robot's copy. The
reliable messages block, at a higher priority so that on a backed-up link they overtake the
streams; they are few (a command a robot a tick, a handful of coordination messages an
epoch), so they fill a stopped peer's queue rarely, and `ROUTER_SETTINGS` bounds the router's
wait when they do: it gives up on that link after 20 ms (closes it) instead of stalling every
healthy session for 5 s — the stopped peer's 1 s lease expiring does not free the waiting
thread (measured: the stall lasted the full 5 s). A priority reorders messages of different
keys on a backed-up link; the protocol already takes any order (DESIGN.md §5: each belief
states the sender's epoch and what it did, older fences are ignored).

Lockstep and a dropped percept: a robot that misses tick k's percept sends no command for
k, and the simulator steps after its `step_timeout` (0.2 s by default) with that robot's
last command, naming it in the next status's `missed` (`field_sim.process`;
`tests/field_sim/test_process.py::test_a_silent_robot_is_reported_missing_and_does_not_stall`).
So a drop costs at most one step timeout, never a stall; and a percept is dropped only on a
link whose queue is full, which a reading robot's never is.

Express (no batching) is off everywhere: on loopback it buys no latency (0.44 ms median
one-way without, 0.46 ms with, measured at 100 messages/s) and costs the publisher more per
put; a priority is what lets a message jump a queue.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final, Literal

from bus.keys import ROOT, matches

Congestion = Literal["drop", "block"]
# Zenoh's priorities, highest first (its configuration's names).
Priority = Literal[
    "real_time",
    "interactive_high",
    "interactive_low",
    "data_high",
    "data",
    "data_low",
    "background",
]


@dataclass(frozen=True)
class Delivery:
    """How a publisher of one key sends: what to do on a full queue, how urgent, unbatched."""

    congestion: Congestion
    priority: Priority
    express: bool = False


# Keys outside the wire (benchmarks' ping/pong, tests): Zenoh's default priority, reliable.
UNLISTED: Final = Delivery("block", "data")

# Each key of a match below `cbrsoccer/<match>/`, as a key expression (bus.keys.matches).
POLICY: Final[tuple[tuple[str, Delivery], ...]] = (
    ("sim/percept/*", Delivery("drop", "data_high")),
    ("sim/status", Delivery("drop", "data")),
    ("sim/trace", Delivery("drop", "data_low")),
    ("team/*/belief/*", Delivery("drop", "data")),
    ("sim/cmd/*", Delivery("block", "interactive_high")),
    ("team/*/coord", Delivery("block", "interactive_high")),
    ("referee/control", Delivery("block", "real_time")),
    ("sim/event", Delivery("block", "interactive_low")),
    ("referee/trial", Delivery("block", "interactive_low")),
    ("chaos/event", Delivery("block", "interactive_low")),
)

# A router waits this long (µs) for room on a link before it gives up on a `block` message
# and closes that link; everything else it reads from the same publisher waits meanwhile, so
# this bounds what a stopped peer costs the healthy ones (Zenoh's default: 5 s). A healthy
# link never gets there: its queue is full only after megabytes sit unread in its socket.
# Measured (benchmarks/bench_slow_peer.py): 40 000 held the healthy listener up to 56 ms,
# 20 000 to 24 ms.
WAIT_BEFORE_CLOSE_US: Final = 20_000
# ... and this long (µs) before it drops a `drop` message, once per congested queue (Zenoh's
# default, pinned beside the other: 0 would drop from a healthy link's momentarily busy one).
WAIT_BEFORE_DROP_US: Final = 1_000
ROUTER_SETTINGS: Final[dict[str, int]] = {
    "transport/link/tx/queue/congestion_control/block/wait_before_close": WAIT_BEFORE_CLOSE_US,
    "transport/link/tx/queue/congestion_control/drop/wait_before_drop": WAIT_BEFORE_DROP_US,
}


def delivery_of(key: str) -> Delivery:
    """How a publisher on the concrete `key` sends (the table above; UNLISTED if none)."""
    root, _, rest = key.partition("/")
    _match, _, within = rest.partition("/")
    if root == ROOT:
        for pattern, delivery in POLICY:
            if matches(pattern, within):
                return delivery
    return UNLISTED
