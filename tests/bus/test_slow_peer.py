"""A SIGSTOPped subscriber stalls nobody: over a real router, while it is stopped and a
publisher bursts a match's traffic at it, a healthy subscriber hears every reliable message
of its keys, and every key's messages soon, without a lost stretch
(tests/support/slow_peer.py has the traffics and the listeners)."""

from __future__ import annotations

import time

import pytest

from bus.qos import delivery_of
from bus.zenoh_transport import ZenohTransport
from tests.support.processes import Service, Services
from tests.support.slow_peer import KEYS, TRAFFICS, SlowPeer, Traffic

pytestmark = pytest.mark.integration

# Zenoh's own wait for a stuck link is 5 s; the router's is 20 ms (bus.qos). On a loaded
# 2-core machine scheduling adds tens of milliseconds, so the bound here leaves room for
# that and none for a stall.
BOUND_MS = 400.0


@pytest.mark.timeout(90)
@pytest.mark.parametrize("traffic", TRAFFICS, ids=[t.name for t in TRAFFICS])
async def test_a_stopped_subscriber_delays_no_healthy_one(
    services: Services, router: tuple[Service, str], traffic: Traffic
) -> None:
    _, endpoint = router
    since = time.monotonic()
    publisher = ZenohTransport.open(endpoint)
    try:
        outcome = await SlowPeer(services, endpoint, since).run(traffic, publisher)
    finally:
        publisher.close()
    # Every coordination message comes. A latest-value message may be dropped (by the
    # publisher's own session while the router waits on the stopped link): the gaps below
    # bound what such drops may lose.
    coord = KEYS.coord("attack")
    assert delivery_of(coord).congestion == "block"
    assert outcome.heard[coord]["count"] == outcome.sent[coord]
    for key, figures in outcome.heard.items():
        assert figures["max_delay_ms"] < BOUND_MS, (key, figures)
        assert figures["max_gap_ms"] < BOUND_MS, (key, figures)
    assert outcome.longest_put_ms < BOUND_MS
