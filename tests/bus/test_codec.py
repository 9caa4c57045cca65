from __future__ import annotations

import contextlib
import dataclasses
import math
import types
import typing
from typing import Annotated, Any, Literal, get_args, get_origin, get_type_hints

import msgpack
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bus import codec, messages
from bus.errors import DecodeError, EncodeError
from bus.messages import (
    SCHEMA_VERSION,
    BallPercept,
    Belief,
    Bound,
    Message,
    MotorCommand,
    Percept,
    RobotReport,
    ScenarioSpec,
    StartPose,
    TrialControl,
)

INT64 = st.integers(min_value=-(2**63), max_value=2**63 - 1)
FLOATS = st.floats(allow_nan=False)


def strategy_for(hint: Any) -> st.SearchStrategy[Any]:
    """Values of a type hint, built the way the codec reads hints (within its bounds)."""
    origin, args = get_origin(hint), get_args(hint)
    if origin is Annotated:
        (bound,) = [b for b in hint.__metadata__ if isinstance(b, Bound)]
        if args[0] is int:
            return st.integers(min_value=int(bound.low), max_value=int(bound.high))
        ints = st.integers(min_value=int(bound.low), max_value=int(bound.high)).map(float)
        return st.floats(min_value=bound.low, max_value=bound.high) | ints
    if hint is float:
        return FLOATS | INT64.map(float)
    if hint is int:
        return INT64
    if hint is str:
        return st.text(max_size=20)
    if hint is bool:
        return st.booleans()
    if origin is Literal:
        return st.sampled_from(args)
    if origin in (types.UnionType, typing.Union):
        return st.one_of([strategy_for(arg) for arg in args if arg is not type(None)]) | st.none()
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            return st.lists(strategy_for(args[0]), max_size=4).map(tuple)
        return st.tuples(*(strategy_for(arg) for arg in args))
    if dataclasses.is_dataclass(hint):
        return record_strategy(hint)  # type: ignore[arg-type]
    raise TypeError(f"no strategy for {hint!r}")


def record_strategy(cls: type) -> st.SearchStrategy[Any]:
    hints = get_type_hints(cls, include_extras=True)
    fields = {f.name: strategy_for(hints[f.name]) for f in dataclasses.fields(cls) if f.init}
    return st.builds(cls, **fields)


MESSAGE_CLASSES = sorted(codec.message_types().values(), key=lambda cls: cls.TYPE)


def test_the_registry_holds_every_message_class_with_a_type() -> None:
    def walk(cls: type[Message]) -> set[type[Message]]:
        found = set()
        for sub in cls.__subclasses__():
            found |= {sub} | walk(sub)
        return found

    expected = {cls for cls in walk(Message) if cls.TYPE}
    assert set(codec.message_types().values()) == expected
    assert {"cmd", "percept", "event", "control", "sim_status"} <= set(codec.message_types())


@pytest.mark.parametrize("cls", MESSAGE_CLASSES, ids=[cls.TYPE for cls in MESSAGE_CLASSES])
@settings(max_examples=60, deadline=None, derandomize=True)
@given(data=st.data())
def test_round_trip(cls: type[Message], data: st.DataObject) -> None:
    message = data.draw(record_strategy(cls))
    decoded = codec.decode(codec.encode(message))
    assert decoded == message
    assert type(decoded) is cls


def test_the_wire_format_is_a_versioned_map() -> None:
    command = MotorCommand(sender="attack-1", time=1.5, tick=15, action="goto", target=(1, 2, 3))
    assert msgpack.unpackb(codec.encode(command)) == {
        "v": SCHEMA_VERSION,
        "type": "cmd",
        "sender": "attack-1",
        "time": 1.5,
        "tick": 15,
        "action": "goto",
        "vx": 0.0,
        "vy": 0.0,
        "omega": 0.0,
        "target": [1, 2, 3],
        "believed": None,
        "kick": None,
        "kick_distance": None,
    }


def test_a_goto_carries_the_pose_it_was_chosen_from() -> None:
    command = MotorCommand(
        "attack-1", 1.5, 15, "goto", target=(900.0, -20.5, 1.25), believed=(-100.0, 2.5, -3.0)
    )
    assert msgpack.unpackb(codec.encode(command))["believed"] == [-100.0, 2.5, -3.0]
    assert codec.decode(codec.encode(command)) == command


def test_a_goto_from_an_older_sender_has_no_believed_pose() -> None:
    body = {"v": 1, "type": "cmd", "sender": "a", "time": 0.0, "tick": 1, "action": "goto",
            "target": [1.0, 2.0, 3.0]}  # fmt: skip
    assert codec.decode(msgpack.packb(body)) == MotorCommand(
        "a", 0.0, 1, "goto", target=(1.0, 2.0, 3.0), believed=None
    )


def test_nested_dataclasses_travel_as_maps() -> None:
    control = TrialControl(
        sender="referee",
        time=0.0,
        command="reset",
        trial=3,
        seed=9,
        scenario=ScenarioSpec("s1", (100.0, 0.0), (StartPose("attack-1", -1.0, 2.0, 0.5),)),
    )
    body = msgpack.unpackb(codec.encode(control))
    assert body["scenario"] == {
        "name": "s1",
        "ball": [100.0, 0.0],
        "robots": [{"name": "attack-1", "x": -1.0, "y": 2.0, "theta": 0.5}],
    }
    assert codec.decode(codec.encode(control)) == control


def test_ints_are_accepted_for_floats_and_become_floats() -> None:
    body = {"v": 1, "type": "cmd", "sender": "a", "time": 2, "tick": 1, "action": "walk", "vx": 5}
    decoded = codec.decode(msgpack.packb(body))
    assert isinstance(decoded, MotorCommand)
    assert (decoded.time, decoded.vx) == (2.0, 5.0)
    assert type(decoded.time) is float and type(decoded.vx) is float


def test_fields_with_defaults_may_be_left_out() -> None:
    body = {"v": 1, "type": "cmd", "sender": "a", "time": 0.0, "tick": 1, "action": "stop"}
    assert codec.decode(msgpack.packb(body)) == MotorCommand("a", 0.0, 1, "stop")


def _percept_body(**changes: Any) -> dict[str, Any]:
    percept = Percept(
        sender="sim",
        time=0.1,
        tick=1,
        trial=0,
        robot="attack-1",
        pose=(0.0, 1.0, 2.0),
        ball=BallPercept(1.0, 2.0, 0.0, 0.0, True),
        holding_ball=False,
        opponents=(RobotReport("defend-1", 1.0, 2.0, 3.0),),
    )
    body: dict[str, Any] = msgpack.unpackb(codec.encode(percept))
    body.update(changes)
    return body


def _with_bytes_key() -> dict[str | bytes, Any]:
    body: dict[str | bytes, Any] = {}
    body.update(_percept_body().items())
    body[b"raw"] = 1
    return body


def _cmd(**changes: Any) -> bytes:
    body = {"v": 1, "type": "cmd", "sender": "a", "time": 0.0, "tick": 1, "action": "walk"}
    body.update(changes)
    return msgpack.packb(body)  # type: ignore[no-any-return]


GARBAGE: list[tuple[str, bytes, str, str]] = [
    ("empty", b"", "not_msgpack", "not msgpack: truncated data"),
    ("truncated", codec.encode(MotorCommand("a", 0.0, 1, "stop"))[:-3], "not_msgpack",
     "not msgpack: truncated data"),
    ("format-byte", b"\xc1", "not_msgpack", "not msgpack: invalid format byte"),
    ("extra", _cmd() + b"\x00", "not_msgpack", "not msgpack: extra bytes after the message"),
    ("utf8", b"\xd9\x02\xff\xfe", "not_msgpack", "not msgpack: a string is not valid UTF-8"),
    ("int-key", b"\x81\x01\x02", "not_a_map", "a map key is not a string"),
    ("array", msgpack.packb([1, 2]), "not_a_map", "not a map but tuple"),
    ("number", msgpack.packb(7), "not_a_map", "not a map but int"),
    ("no-version", msgpack.packb({"type": "cmd"}), "schema_version", "missing schema version 'v'"),
    ("future-version", msgpack.packb({"v": 2, "type": "cmd"}), "schema_version",
     "schema version 2, expected 1"),
    ("bool-version", msgpack.packb({"v": True, "type": "cmd"}), "schema_version",
     "schema version True, expected 1"),
    ("no-type", msgpack.packb({"v": 1}), "unknown_type", "missing message type 'type'"),
    ("unknown-type", msgpack.packb({"v": 1, "type": "teleport"}), "unknown_type",
     "unknown message type 'teleport'"),
    ("int-type", msgpack.packb({"v": 1, "type": 3}), "unknown_type", "unknown message type 3"),
    ("missing-field", msgpack.packb({"v": 1, "type": "cmd", "sender": "a", "time": 0.0,
                                      "tick": 1}), "missing_field",
     "MotorCommand: missing field 'action'"),
    ("unknown-field", _cmd(speed=3), "unknown_field", "MotorCommand: unknown field 'speed'"),
    ("str-for-int", _cmd(tick="1"), "wrong_type", "MotorCommand.tick: expected int, got str"),
    ("bool-for-int", _cmd(tick=True), "wrong_type", "MotorCommand.tick: expected int, got bool"),
    ("float-for-int", _cmd(tick=1.0), "wrong_type",
     "MotorCommand.tick: expected int, got float"),
    ("bool-for-float", _cmd(vx=False), "wrong_type",
     "MotorCommand.vx: expected float, got bool"),
    ("none-for-float", _cmd(vx=None), "wrong_type", "MotorCommand.vx: expected float, got None"),
    ("literal", _cmd(action="fly"), "bad_value",
     "MotorCommand.action: 'fly' is not one of 'walk', 'goto', 'grab', 'release', 'kick', 'stop'"),
    ("literal-type", _cmd(action=1), "wrong_type",
     "MotorCommand.action: expected one of 'walk', 'goto', 'grab', 'release', 'kick', 'stop', "
     "got int"),
    ("literal-map", _cmd(action={"x": 1}), "wrong_type",
     "MotorCommand.action: expected one of 'walk', 'goto', 'grab', 'release', 'kick', 'stop', "
     "got dict"),
    ("optional-tuple", _cmd(target="x"), "wrong_type",
     "MotorCommand.target: expected tuple[float, float, float] | None, got str"),
    ("tuple-length", _cmd(target=[1.0, 2.0]), "bad_value",
     "MotorCommand.target: expected 3 items, got 2"),
    ("tuple-item", _cmd(target=[1.0, "y", 2.0]), "wrong_type",
     "MotorCommand.target[1]: expected float, got str"),
    ("believed-not-a-pose", _cmd(action="goto", target=[0.0, 0.0, 0.0], believed="here"),
     "wrong_type",
     "MotorCommand.believed: expected tuple[float, float, float] | None, got str"),
    ("believed-short", _cmd(believed=[1.0, 2.0]), "bad_value",
     "MotorCommand.believed: expected 3 items, got 2"),
    ("believed-item", _cmd(believed=[1.0, 2.0, "north"]), "wrong_type",
     "MotorCommand.believed[2]: expected float, got str"),
    ("believed-far-off", _cmd(believed=[1e6, 0.0, 0.0]), "bad_value",
     "MotorCommand.believed[0]: 1000000.0 is outside [-100000.0, 100000.0]"),
    ("believed-nan", _cmd(believed=[0.0, math.nan, 0.0]), "bad_value",
     "MotorCommand.believed[1]: nan is not a finite number"),
    ("believed-heading", _cmd(believed=[0.0, 0.0, 1e4]), "bad_value",
     "MotorCommand.believed[2]: 10000.0 is outside [-1000.0, 1000.0]"),
    ("nested-field", msgpack.packb(_percept_body(ball={"x": "1"})), "wrong_type",
     "Percept.ball.x: expected float, got str"),
    ("nested-missing", msgpack.packb(_percept_body(ball={"x": 1.0})), "missing_field",
     "Percept.ball: missing field 'y'"),
    ("nested-not-map", msgpack.packb(_percept_body(ball=[1.0])), "wrong_type",
     "Percept.ball: expected BallPercept, got tuple"),
    ("variadic-item", msgpack.packb(_percept_body(opponents=[{"name": "d", "x": 1.0}])),
     "missing_field", "Percept.opponents[0]: missing field 'y'"),
    ("variadic-not-array", msgpack.packb(_percept_body(opponents={})), "wrong_type",
     "Percept.opponents: expected tuple[RobotReport, ...], got dict"),
    ("bytes-key", msgpack.packb(_with_bytes_key(), use_bin_type=True),
     "unknown_field", "Percept: unknown field b'raw'"),
]  # fmt: skip


@pytest.mark.parametrize(
    ("data", "reason", "message"),
    [case[1:] for case in GARBAGE],
    ids=[case[0] for case in GARBAGE],
)
def test_garbage_is_refused_with_one_line(data: bytes, reason: str, message: str) -> None:
    with pytest.raises(DecodeError) as raised:
        codec.decode(data)
    assert (raised.value.reason, str(raised.value)) == (reason, message)
    assert "\n" not in str(raised.value)


@settings(max_examples=300, deadline=None, derandomize=True)
@given(data=st.binary(max_size=200))
def test_random_bytes_never_escape_as_another_exception(data: bytes) -> None:
    with contextlib.suppress(DecodeError):
        codec.decode(data)


@settings(max_examples=200, deadline=None, derandomize=True)
@given(
    body=st.dictionaries(
        st.sampled_from(["sender", "time", "tick", "action", "vx", "target", "kick", "x"]),
        st.none()
        | st.booleans()
        | INT64
        | FLOATS
        | st.text(max_size=5)
        | st.lists(FLOATS, max_size=4)
        | st.dictionaries(st.text(max_size=3), st.booleans(), max_size=2),
    )
)
def test_random_maps_never_escape_as_another_exception(body: dict[str, Any]) -> None:
    with contextlib.suppress(DecodeError):
        codec.decode(msgpack.packb({"v": 1, "type": "cmd", **body}))


def test_a_value_msgpack_cannot_carry_is_an_encode_error() -> None:
    command = MotorCommand("a", 0.0, np.int64(3), "stop")  # type: ignore[arg-type]
    with pytest.raises(EncodeError) as raised:
        codec.encode(command)
    assert str(raised.value) == "cannot encode MotorCommand: can not serialize 'numpy.int64' object"


def test_a_class_without_a_wire_type_cannot_be_encoded() -> None:
    with pytest.raises(EncodeError) as raised:
        codec.encode(Message("a", 0.0))
    assert str(raised.value) == "Message is not a registered message class"


def test_the_messages_module_declares_the_schema_version() -> None:
    assert messages.SCHEMA_VERSION == 1


# --- bounds: every bounded field, just inside and just outside ------------------------------

Path = tuple[str | int, ...]


def sample(hint: Any) -> Any:
    """A valid wire value of `hint` that reaches every bounded field inside it."""
    origin, args = get_origin(hint), get_args(hint)
    if origin is Annotated:
        (bound,) = [b for b in hint.__metadata__ if isinstance(b, Bound)]
        low = max(bound.low, min(bound.high, 0))
        return int(low) if args[0] is int else float(low)
    if hint in (int, float):
        return hint(0)
    if hint is str:
        return "a"
    if hint is bool:
        return False
    if origin is Literal:
        return args[0]
    if origin in (types.UnionType, typing.Union):
        return sample(next(arg for arg in args if arg is not type(None)))
    if origin is tuple:
        items = args[:1] if len(args) == 2 and args[1] is Ellipsis else args
        return [sample(arg) for arg in items]
    hints = get_type_hints(hint, include_extras=True)
    return {f.name: sample(hints[f.name]) for f in dataclasses.fields(hint) if f.init}


def bounded(hint: Any, path: Path = ()) -> list[tuple[Path, Bound, type]]:
    """Every bounded number inside `hint`: its path, its bound, int or float."""
    origin, args = get_origin(hint), get_args(hint)
    if origin is Annotated:
        (bound,) = [b for b in hint.__metadata__ if isinstance(b, Bound)]
        return [(path, bound, args[0])]
    if origin in (types.UnionType, typing.Union):
        return [p for arg in args if arg is not type(None) for p in bounded(arg, path)]
    if origin is tuple:
        items = args[:1] if len(args) == 2 and args[1] is Ellipsis else args
        return [p for i, arg in enumerate(items) for p in bounded(arg, (*path, i))]
    if dataclasses.is_dataclass(hint):
        hints = get_type_hints(hint, include_extras=True)
        return [
            p for f in dataclasses.fields(hint) for p in bounded(hints[f.name], (*path, f.name))
        ]
    return []


def show(cls: type, path: Path) -> str:
    return cls.__name__ + "".join(f"[{p}]" if isinstance(p, int) else f".{p}" for p in path)


def wire_with(cls: type[Message], path: Path, value: Any) -> bytes:
    body: Any = sample(cls)
    body.update({"v": SCHEMA_VERSION, "type": cls.TYPE})
    place = body
    for step in path[:-1]:
        place = place[step]
    place[path[-1]] = value
    return msgpack.packb(body)  # type: ignore[no-any-return]


BOUNDED = [
    (cls, path, bound, kind) for cls in MESSAGE_CLASSES for path, bound, kind in bounded(cls)
]


def test_the_team_messages_bound_their_counters_times_and_positions() -> None:
    paths = {show(cls, path) for cls, path, _, _ in BOUNDED}
    assert {
        "Belief.time", "Belief.tick", "Belief.trial", "Belief.epoch", "Belief.backups",
        "Belief.step", "Belief.role", "Belief.pose[0]", "Belief.pose[1]", "Belief.ball.x",
        "Belief.ball.age", "Belief.passed.target[1]", "CaseAssigned.epoch",
        "CaseAssigned.ball[0]", "CaseAssigned.roles[0].x", "CaseAssigned.roles[0].role",
        "PassMade.target[0]", "Percept.tick", "Percept.trial", "SimStatus.tick",
        "TrialControl.trial", "TrialControl.number",
    } <= paths  # fmt: skip


@pytest.mark.parametrize(
    ("cls", "path", "bound", "kind"), BOUNDED, ids=[show(c, p) for c, p, _, _ in BOUNDED]
)
def test_a_number_outside_its_bound_is_a_bad_value_naming_the_field(
    cls: type[Message], path: Path, bound: Bound, kind: type
) -> None:
    where = show(cls, path)
    for edge in (bound.low, bound.high):
        value = int(edge) if kind is int else float(edge)
        decoded = codec.decode(wire_with(cls, path, value))
        assert type(decoded) is cls
    outside = [int(bound.low) - 1, int(bound.high) + 1] if kind is int else [
        bound.low - 1.0, bound.high + 1.0, math.inf, math.nan
    ]  # fmt: skip
    for value in outside:
        if kind is int and not -(2**63) <= value < 2**64:
            continue  # msgpack itself cannot carry it (Seed's upper bound is msgpack's)
        with pytest.raises(DecodeError) as raised:
            codec.decode(wire_with(cls, path, value))
        detail = (
            f"{where}: {value!r} is not a finite number"
            if kind is float and not math.isfinite(value)
            else f"{where}: {value!r} is outside [{bound.low}, {bound.high}]"
        )
        assert (raised.value.reason, str(raised.value)) == ("bad_value", detail)


@pytest.mark.parametrize(
    ("field", "value", "detail"),
    [
        ("epoch", 2**64 - 1, "Belief.epoch: 18446744073709551615 is outside [0, 2147483647]"),
        ("epoch", 2**31, "Belief.epoch: 2147483648 is outside [0, 2147483647]"),
        ("tick", -1, "Belief.tick: -1 is outside [0, 2147483647]"),
        ("time", 1e7 + 1, "Belief.time: 10000001.0 is outside [0.0, 10000000.0]"),
        ("backups", 10**6, "Belief.backups: 1000000 is outside [0, 999999]"),
    ],
    ids=["epoch-2^64-1", "epoch-2^31", "tick-negative", "time-too-late", "count-10^6"],
)
def test_a_belief_with_an_absurd_number_is_refused(field: str, value: Any, detail: str) -> None:
    with pytest.raises(DecodeError) as raised:
        codec.decode(wire_with(Belief, (field,), value))
    assert (raised.value.reason, str(raised.value)) == ("bad_value", detail)
