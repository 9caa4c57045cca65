"""A stopped subscriber beside a healthy one: the traffic, the listeners, what each heard.

Two listener processes (`tests/support/bus_listener.py`) join a router: the slow one hears
everything of the match, the healthy one a few keys. Once both are there the slow one is
SIGSTOPped and this process bursts a match's traffic at them, paced, stamped with
`time.monotonic() - since`; then an `end` message on each of the healthy one's keys, and
the healthy one says what it heard. `tests/bus/test_slow_peer.py` asserts on it,
`benchmarks/bench_slow_peer.py` reports it.

The traffics: `streams` is a match's every-tick traffic (four percepts, a frame, a status,
two beliefs a round, a coordination message every tenth round), `reliable` a flood of
coordination messages to the other team (eight cases a round, beside the attackers'
beliefs and coordination): the one fills the stopped subscriber's link with messages that
may be dropped, the other with ones that may not.
"""

from __future__ import annotations

import asyncio
import dataclasses
import json
import signal
import time
from collections import Counter
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any, Final

from bus.keys import MatchKeys
from bus.messages import (
    BallPercept,
    Belief,
    CaseAssigned,
    Message,
    Percept,
    Ready,
    RobotReport,
    RoleAssignment,
    SimStatus,
    WorldFrame,
)
from bus.zenoh_transport import ZenohTransport
from tests.support.bus_listener import END_SENDER, LISTENER_TEAM
from tests.support.processes import PYTHON, REPO, Service, Services

MATCH: Final = "slowpeer"
KEYS: Final = MatchKeys(MATCH)
ROBOTS: Final = ("attack-1", "attack-2", "defend-1", "defend-2")
LISTENER: Final = str(REPO / "tests" / "support" / "bus_listener.py")
WAIT: Final = 20.0

Round = Callable[[int, float], Iterator[tuple[str, Message]]]
_BALL: Final = BallPercept(x=1200.0, y=-300.0, vx=150.0, vy=20.0, seen=True)
_OPPONENTS: Final = (
    RobotReport("defend-1", 1450.0, 10.0, 3.1),
    RobotReport("defend-2", 2450.0, -5.0, 3.1),
)


def _percept(robot: str, tick: int, stamp: float) -> Percept:
    return Percept(
        sender="field_sim",
        time=stamp,
        tick=tick,
        trial=1,
        robot=robot,
        pose=(500.0 + tick % 100, -200.0, 0.25),
        ball=_BALL,
        holding_ball=False,
        opponents=_OPPONENTS,
    )


def _belief(robot: str, tick: int, stamp: float) -> Belief:
    return Belief(
        sender=robot,
        time=stamp,
        tick=tick,
        trial=1,
        robot=robot,
        pose=(500.0, -200.0, 0.25),
        ball=_BALL,
        has_ball=False,
        state="EXECUTE",
        epoch=3,
        selector="attack-1",
        case_id="case-07",
        coordinator="attack-1",
        role=1,
        step=2,
    )


def _case(tick: int, stamp: float) -> CaseAssigned:
    roles = (
        RoleAssignment("attack-1", 0, 900.0, -100.0),
        RoleAssignment("attack-2", 1, 1500.0, 800.0),
    )
    return CaseAssigned(
        sender="attack-1",
        time=stamp,
        epoch=3 + tick,
        selector="attack-1",
        case_id="case-07",
        ball=(1200.0, -300.0),
        roles=roles,
        ball_sigma=35.0,
    )


def streams(tick: int, stamp: float) -> Iterator[tuple[str, Message]]:
    """One control tick of a match: what the simulator and the two attackers publish."""
    for robot in ROBOTS:
        yield KEYS.percept(robot), _percept(robot, tick, stamp)
    poses = tuple(v for _ in ROBOTS for v in (500.0, -200.0, 0.25))
    frame = WorldFrame("field_sim", stamp, tick, 1, ROBOTS, poses, (1200.0, -300.0))
    yield KEYS.sim_trace, frame
    yield KEYS.sim_status, SimStatus("field_sim", stamp, tick, 1, True, "lockstep", ROBOTS)
    for robot in ROBOTS[:2]:
        yield KEYS.belief("attack", robot[-1]), _belief(robot, tick, stamp)
    if tick % 10 == 0:
        yield KEYS.coord("attack"), Ready("attack-2", stamp, 3, "attack-1", robot="attack-2")


def reliable(tick: int, stamp: float) -> Iterator[tuple[str, Message]]:
    """A flood of the other team's coordination (eight cases a round), and the attackers'
    belief and coordination trickle."""
    for _ in range(8):
        yield KEYS.coord("defend"), _case(tick, stamp)
    yield KEYS.belief("attack", 1), _belief("attack-1", tick, stamp)
    if tick % 10 == 0:
        yield KEYS.coord("attack"), Ready("attack-2", stamp, 3, "attack-1", robot="attack-2")


@dataclass(frozen=True)
class Traffic:
    """What to burst: `round(n, stamp)` `rounds_per_second` times a second for `seconds`;
    the healthy listener hears `healthy_keys`."""

    name: str
    round: Round
    healthy_keys: tuple[str, ...]
    rounds_per_second: float = 3000.0
    seconds: float = 1.5


TRAFFICS: Final = (
    Traffic(
        "streams",
        streams,
        (KEYS.coord("attack"), KEYS.belief("attack", 1), KEYS.percept("attack-2")),
    ),
    Traffic("reliable", reliable, (KEYS.coord("attack"), KEYS.belief("attack", 1))),
)


@dataclass(frozen=True)
class Outcome:
    """What was sent on each of the healthy listener's keys, what it heard (its summary
    per key: count, max_delay_ms, median_delay_ms, max_gap_ms), and the longest put."""

    sent: dict[str, int]
    heard: dict[str, dict[str, float]]
    longest_put_ms: float


class SlowPeer:
    """A router's two listeners, the slow one stopped while `run` bursts `traffic`."""

    def __init__(self, services: Services, endpoint: str, since: float) -> None:
        self.services = services
        self.endpoint = endpoint
        self.since = since

    def _listener(self, name: str, key_exprs: tuple[str, ...]) -> Service:
        argv = [PYTHON, LISTENER, "--router", self.endpoint, "--match", MATCH, "--name", name]
        listener = self.services.start(name, [*argv, "--since", repr(self.since), *key_exprs])
        listener.wait_for(f"^listener {name} ready$", WAIT)
        return listener

    async def run(self, traffic: Traffic, publisher: ZenohTransport, stop: bool = True) -> Outcome:
        """Burst `traffic` from `publisher` with the slow listener stopped (or, `stop` False,
        reading: the same load with nobody stuck, for comparison)."""
        present: set[str] = set()
        both = asyncio.Event()

        def on_token(key: str, alive: bool) -> None:
            if alive:
                present.add(KEYS.parse_alive(key).robot_id)
            if {"slow", "healthy"} <= present:
                both.set()

        watch = publisher.subscribe_liveliness(KEYS.alive_all(LISTENER_TEAM), on_token)
        slow = self._listener("slow", (KEYS.everything,))
        healthy = self._listener("healthy", traffic.healthy_keys)
        try:
            await asyncio.wait_for(both.wait(), WAIT)
            watch.close()
            if stop:
                slow.signal(signal.SIGSTOP)
            sent, longest = await burst(publisher, traffic, self.since)
            found = healthy.wait_for("^listener healthy heard (.*)$", WAIT)
        finally:
            slow.signal(signal.SIGCONT)
            slow.kill()
        return Outcome(sent, json.loads(found.group(1)), round(1000.0 * longest, 2))


async def burst(
    publisher: ZenohTransport, traffic: Traffic, since: float
) -> tuple[dict[str, int], float]:
    """Publish `traffic`, paced, then an `end` message on each healthy key: what was sent
    on those keys, and the longest a publish held the loop (s)."""
    loop = asyncio.get_running_loop()
    sent: Counter[str] = Counter()
    last: dict[str, Message] = {}
    longest = 0.0
    start = loop.time()
    for tick in range(int(traffic.rounds_per_second * traffic.seconds)):
        ahead = start + tick / traffic.rounds_per_second - loop.time()
        if ahead > 0.0:
            await asyncio.sleep(ahead)
        for key, message in traffic.round(tick, time.monotonic() - since):
            began = time.perf_counter()
            publisher.publish(key, message)
            longest = max(longest, time.perf_counter() - began)
            sent[key] += 1
            last[key] = message
    for key in traffic.healthy_keys:
        publisher.publish(key, dataclasses.replace(last[key], sender=END_SENDER))
    return {key: sent[key] for key in traffic.healthy_keys}, longest


def summary(outcome: Outcome) -> dict[str, Any]:
    """The figures of one run: per healthy key, sent and heard; overall, the worst delay."""
    keys = {
        key.removeprefix(KEYS.root + "/"): {"sent": outcome.sent[key], **outcome.heard[key]}
        for key in outcome.sent
    }
    return {
        "keys": keys,
        "max_delay_ms": max(h["max_delay_ms"] for h in outcome.heard.values()),
        "lost": sum(outcome.sent[k] - int(outcome.heard[k]["count"]) for k in outcome.sent),
        "longest_put_ms": outcome.longest_put_ms,
    }
