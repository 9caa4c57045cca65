from __future__ import annotations

import pytest

from bus import keys
from bus.errors import KeyExprError
from bus.keys import AliveKey, MatchKeys

K = MatchKeys("m1")


@pytest.mark.parametrize(
    ("built", "expected"),
    [
        (K.percept("attack-1"), "cbrsoccer/m1/sim/percept/attack-1"),
        (K.percept_all, "cbrsoccer/m1/sim/percept/*"),
        (K.cmd("defend-2"), "cbrsoccer/m1/sim/cmd/defend-2"),
        (K.cmd_all, "cbrsoccer/m1/sim/cmd/*"),
        (K.sim_event, "cbrsoccer/m1/sim/event"),
        (K.sim_status, "cbrsoccer/m1/sim/status"),
        (K.belief("attack", 2), "cbrsoccer/m1/team/attack/belief/2"),
        (K.belief_all("attack"), "cbrsoccer/m1/team/attack/belief/*"),
        (K.coord("defend"), "cbrsoccer/m1/team/defend/coord"),
        (K.alive("attack", 1, "a1b2"), "cbrsoccer/m1/team/attack/alive/1/a1b2"),
        (K.alive_all(), "cbrsoccer/m1/team/*/alive/**"),
        (K.alive_all("defend"), "cbrsoccer/m1/team/defend/alive/**"),
        (K.referee_control, "cbrsoccer/m1/referee/control"),
        (K.referee_trial, "cbrsoccer/m1/referee/trial"),
        (K.chaos_event, "cbrsoccer/m1/chaos/event"),
        (K.everything, "cbrsoccer/m1/**"),
    ],
    ids=[
        "percept",
        "percept-all",
        "cmd",
        "cmd-all",
        "event",
        "status",
        "belief",
        "belief-all",
        "coord",
        "alive",
        "alive-all",
        "alive-team",
        "control",
        "trial",
        "chaos",
        "everything",
    ],
)
def test_every_key_of_the_wire(built: str, expected: str) -> None:
    assert built == expected


@pytest.mark.parametrize(
    ("build", "message"),
    [
        (lambda: MatchKeys(""), "match name must not be empty"),
        (lambda: MatchKeys("a/b"), "match name 'a/b' must not contain '/'"),
        (lambda: MatchKeys("a*"), "match name 'a*' must not contain '*'"),
        (lambda: MatchKeys("$x"), "match name '$x' must not contain '$'"),
        (lambda: MatchKeys("q?"), "match name 'q?' must not contain '?'"),
        (lambda: MatchKeys("#1"), "match name '#1' must not contain '#'"),
        (lambda: MatchKeys(" m"), "match name ' m' must be printable without surrounding spaces"),
        (lambda: K.percept("a/b"), "robot name 'a/b' must not contain '/'"),
        (lambda: K.belief("attack", ""), "robot id must not be empty"),
        (lambda: K.alive("attack", 1, "**"), "incarnation '**' must not contain '*'"),
        (lambda: K.coord("de$fend"), "team 'de$fend' must not contain '$'"),
    ],
    ids=[
        "empty-match",
        "slash",
        "star",
        "dollar",
        "question",
        "hash",
        "space",
        "robot-slash",
        "empty-id",
        "incarnation-wildcard",
        "team-dollar",
    ],
)
def test_bad_names_are_refused_with_one_line(build: object, message: str) -> None:
    with pytest.raises(KeyExprError) as raised:
        build()  # type: ignore[operator]
    assert str(raised.value) == message


def test_parse_alive_names_the_robot() -> None:
    parsed = K.parse_alive("cbrsoccer/m1/team/defend/alive/2/inc-7")
    assert parsed == AliveKey(match="m1", team="defend", robot_id="2", incarnation="inc-7")
    assert parsed.robot == "defend-2"


@pytest.mark.parametrize(
    "key",
    [
        "cbrsoccer/m1/team/attack/alive/1",
        "cbrsoccer/m1/team/attack/belief/1/x",
        "other/m1/team/attack/alive/1/x",
        "cbrsoccer/m1/team/attack/alive/1/x/y",
        "cbrsoccer/m1/team/attack/alive//x",
        "cbrsoccer/m1/team/attack/alive/*/x",
    ],
    ids=["short", "not-alive", "other-root", "long", "empty-chunk", "wildcard"],
)
def test_parse_alive_refuses_other_keys(key: str) -> None:
    with pytest.raises(KeyExprError) as raised:
        keys.parse_alive(key)
    assert str(raised.value) == (
        f"{key!r} is not a liveliness key (cbrsoccer/<match>/team/<team>/alive/<id>/<incarnation>)"
    )


def test_parse_alive_of_another_match_is_refused() -> None:
    with pytest.raises(KeyExprError) as raised:
        K.parse_alive("cbrsoccer/m2/team/attack/alive/1/x")
    assert str(raised.value) == (
        "liveliness key 'cbrsoccer/m2/team/attack/alive/1/x' belongs to match 'm2'"
    )


@pytest.mark.parametrize(
    ("expr", "key", "expected"),
    [
        ("a/b/c", "a/b/c", True),
        ("a/b/c", "a/b/d", False),
        ("a/*/c", "a/b/c", True),
        ("a/*/c", "a/b/x/c", False),
        ("a/*", "a", False),
        ("a/**", "a", True),
        ("a/**", "a/b/c", True),
        ("a/**/c", "a/c", True),
        ("a/**/c", "a/b/x/c", True),
        ("a/**/c", "a/b/x/d", False),
        ("**", "a/b", True),
        ("cbrsoccer/m1/team/*/alive/**", "cbrsoccer/m1/team/attack/alive/1/x", True),
        ("cbrsoccer/m1/team/*/alive/**", "cbrsoccer/m2/team/attack/alive/1/x", False),
    ],
    ids=[
        "exact",
        "exact-miss",
        "star",
        "star-one-chunk",
        "star-not-empty",
        "double-star-zero",
        "double-star-many",
        "double-star-middle-zero",
        "double-star-middle-many",
        "double-star-middle-miss",
        "everything",
        "alive-any-team",
        "alive-other-match",
    ],
)
def test_matches(expr: str, key: str, expected: bool) -> None:
    assert keys.matches(expr, key) is expected


@pytest.mark.parametrize(
    ("expr", "concrete", "message"),
    [
        ("a//b", False, "key expression 'a//b' has an empty chunk"),
        ("a/b*", False, "key expression 'a/b*' has '*' inside a chunk"),
        ("a/*", True, "key 'a/*' must not contain wildcards"),
        ("a/$*", False, "key expression 'a/$*' has '$' inside a chunk"),
    ],
    ids=["empty-chunk", "partial-wildcard", "wildcard-in-concrete", "dollar-star"],
)
def test_check_key_expr(expr: str, concrete: bool, message: str) -> None:
    with pytest.raises(KeyExprError) as raised:
        keys.check_key_expr(expr, concrete=concrete)
    assert str(raised.value) == message
