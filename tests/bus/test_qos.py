"""The delivery policy of every key of the wire, and the router's bounded waits."""

from __future__ import annotations

import json

import pytest

from bus.keys import MatchKeys
from bus.qos import POLICY, UNLISTED, Delivery, delivery_of
from bus.zenoh_transport import session_config

K = MatchKeys("m")
QUEUE = "transport/link/tx/queue/congestion_control"


@pytest.mark.parametrize(
    ("key", "expected"),
    [
        (K.percept("attack-1"), Delivery("drop", "data_high", False)),
        (K.sim_status, Delivery("drop", "data", False)),
        (K.sim_trace, Delivery("drop", "data_low", False)),
        (K.belief("attack", 2), Delivery("drop", "data", False)),
        (K.belief("defend", 1), Delivery("drop", "data", False)),
        (K.cmd("defend-2"), Delivery("block", "interactive_high", False)),
        (K.coord("attack"), Delivery("block", "interactive_high", False)),
        (K.referee_control, Delivery("block", "real_time", False)),
        (K.sim_event, Delivery("block", "interactive_low", False)),
        (K.referee_trial, Delivery("block", "interactive_low", False)),
        (K.chaos_event, Delivery("block", "interactive_low", False)),
    ],
    ids=[
        "percept", "status", "trace", "belief", "defence-belief", "cmd", "coord",
        "control", "event", "trial", "chaos-event",
    ],
)  # fmt: skip
def test_each_key_of_the_wire_has_its_delivery(key: str, expected: Delivery) -> None:
    assert delivery_of(key) == expected


@pytest.mark.parametrize(
    "key",
    [
        "cbrsoccer/m/bench/ping",
        "cbrsoccer/m/sim/percept",
        "cbrsoccer/m/sim/percept/attack-1/extra",
        "cbrsoccer/m/team/attack/belief",
        "cbrsoccer/m/team/attack",
        "cbrsoccer/m",
        "elsewhere/m/sim/percept/attack-1",
        "sim/status",
    ],
    ids=[
        "bench", "percept-without-robot", "percept-too-deep", "belief-without-id", "team",
        "match-root", "other-root", "no-match",
    ],
)  # fmt: skip
def test_a_key_outside_the_table_is_sent_reliably_at_zenohs_default(key: str) -> None:
    assert delivery_of(key) == UNLISTED == Delivery("block", "data", False)


def test_the_streams_drop_and_the_rest_blocks_above_them() -> None:
    ranks = ("real_time", "interactive_high", "interactive_low", "data_high", "data", "data_low")
    dropped = [ranks.index(d.priority) for _, d in POLICY if d.congestion == "drop"]
    blocked = [ranks.index(d.priority) for _, d in POLICY if d.congestion == "block"]
    assert (len(dropped), len(blocked)) == (4, 6)
    assert max(blocked) < min(dropped)
    assert not any(d.express for _, d in POLICY)


def test_a_router_bounds_its_waits_for_a_stuck_link_and_a_client_keeps_zenohs() -> None:
    router = json.loads(session_config("router", listen=("tcp/127.0.0.1:7447",)).get_json(QUEUE))
    client = json.loads(session_config("client", connect=("tcp/127.0.0.1:7447",)).get_json(QUEUE))
    assert router["block"]["wait_before_close"] == 20_000
    assert router["drop"]["wait_before_drop"] == 1_000
    assert client["block"]["wait_before_close"] == 5_000_000
    assert client["drop"]["wait_before_drop"] == 1_000
