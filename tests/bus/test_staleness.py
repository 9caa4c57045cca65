"""A stopped receiver's backlog is not delivered: `bus.staleness.Backlog` on its own, and over
a real router with a SIGSTOPped listener process (tests/support/bus_listener.py)."""

from __future__ import annotations

import asyncio
import json
import signal
import time

import pytest

from bus.keys import MatchKeys
from bus.messages import Ready
from bus.staleness import AWAY_AFTER, Backlog
from bus.zenoh_transport import ZenohTransport
from tests.support.bus_listener import END_SENDER
from tests.support.processes import PYTHON, REPO, Service, ServiceError, Services

# (sent, arrived) of each sample in turn, and which ones the receiver hears.
CASES = [
    pytest.param([(0.0, 0.001), (0.02, 0.021), (0.04, 0.041)], [True] * 3, id="running"),
    # Nothing for 10 s, then a sample sent just now: an idle receiver, not a stopped one.
    pytest.param([(0.0, 0.001), (10.0, 10.001), (10.02, 10.021)], [True] * 3, id="idle"),
    # Stopped from 0.01 to 3.0: everything sent meanwhile comes at once when it runs again.
    pytest.param(
        [(0.0, 0.001), (0.02, 3.0), (1.5, 3.0001), (2.9, 3.0002), (3.01, 3.011), (3.03, 3.031)],
        [True, False, False, False, True, True],
        id="stopped",
    ),
    # A slow link: each sample arrives 0.6 s after it was sent, one every 20 ms. Only the
    # first one after a quiet spell looks like a stop, and what was in flight then.
    pytest.param(
        [(0.02 * n, 0.02 * n + 0.6) for n in range(60)],
        [n >= 30 for n in range(60)],
        id="late-link",
    ),
    # A receiver handling samples that waited (a busy machine): not away while it is running.
    pytest.param([(0.0, 0.3), (0.1, 0.45), (0.2, 0.9), (0.3, 0.95)], [True] * 4, id="busy"),
]


@pytest.mark.parametrize(("samples", "heard"), CASES)
def test_a_receiver_hears_the_present_and_not_a_stops_backlog(
    samples: list[tuple[float, float]], heard: list[bool]
) -> None:
    backlog = Backlog()
    assert [backlog.admits(sent, now) for sent, now in samples] == heard
    assert backlog.returns == (0 if all(heard) else 1)


def test_the_bound_is_the_teams_write_off() -> None:
    assert AWAY_AFTER == 0.5
    assert Backlog().after == AWAY_AFTER


MATCH = "backlog"
KEY = MatchKeys(MATCH).coord("attack")
LISTENER = str(REPO / "tests" / "support" / "bus_listener.py")
STOPPED = 8  # messages sent while the listener is stopped, one every PACE seconds
PACE = 0.09
# The listener's lease: the router keeps its link through the stop (the project's 1 s would
# drop it, and what it sent meanwhile, on a loaded machine).
LEASE_MS = 5000


def _ready(stamp: float, sender: str = "attack-2") -> Ready:
    return Ready(sender, stamp, 3, "attack-1", robot="attack-2")


def _listen(services: Services, endpoint: str, since: float, backlog: bool) -> Service:
    argv = [PYTHON, LISTENER, "--router", endpoint, "--match", MATCH, "--name", "slow"]
    extra = ["--lease-ms", str(LEASE_MS), *(["--backlog"] if backlog else [])]
    listener = services.start("slow", [*argv, "--since", repr(since), "--each", *extra, KEY])
    listener.wait_for("^listener slow ready$", 20.0)
    return listener


async def _until_heard(publisher: ZenohTransport, listener: Service, stamp: float) -> None:
    """Publish at `stamp` (then a hair later each time) until the listener hears one."""
    for attempt in range(200):
        sent = stamp + attempt / 1000.0
        publisher.publish(KEY, _ready(sent))
        try:
            await asyncio.to_thread(listener.wait_for, rf"^listener slow got {sent!r}$", 0.1)
            return
        except ServiceError:
            continue
    raise AssertionError(f"the listener never heard a message at {stamp}")


@pytest.mark.integration
@pytest.mark.timeout(60)
@pytest.mark.parametrize("backlog", [True, False], ids=["backlog-dropped", "backlog-delivered"])
async def test_a_listener_back_from_sigstop_drops_what_came_while_it_was_stopped(
    services: Services, router: tuple[Service, str], backlog: bool
) -> None:
    _, endpoint = router
    since = time.monotonic()
    listener = _listen(services, endpoint, since, backlog)
    publisher = ZenohTransport.open(endpoint)
    try:
        await _until_heard(publisher, listener, 1.0)
        listener.signal(signal.SIGSTOP)
        try:
            # Longer than the time after which a robot is written off (AWAY_AFTER), within
            # the listener's lease and shorter than the router waits on a stuck link (about
            # 1 s): the router keeps the link, and what it sends waits in its buffers.
            for n in range(STOPPED):
                publisher.publish(KEY, _ready(2.0 + n / 100.0))
                await asyncio.sleep(PACE)
        finally:
            listener.signal(signal.SIGCONT)
        await _until_heard(publisher, listener, 3.0)
        publisher.publish(KEY, _ready(4.0, END_SENDER))
        heard = json.loads(listener.wait_for(r"^listener slow heard (.*)$", 20.0).group(1))[KEY]
    finally:
        publisher.close()
    got = [float(line.split()[-1]) for line in listener.lines if " got " in line]
    during = [t for t in got if 2.0 <= t < 3.0]
    if backlog:
        assert during == []
        assert heard["stale"] >= STOPPED
    else:
        assert during == [2.0 + n / 100.0 for n in range(STOPPED)]
        assert heard["stale"] == 0
    # Heard before the stop (the first of the attempts at 1.0 that came) and after it.
    assert 1.0 <= got[0] < 2.0 and got[-1] >= 3.0
