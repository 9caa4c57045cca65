"""The codec's generated fast path agrees with its reference validators on every map."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import msgpack
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bus import codec, codec_fast
from bus.errors import DecodeError
from bus.messages import BallPercept, Message, MotorCommand, Percept
from tests.bus.test_codec import MESSAGE_CLASSES, record_strategy

GARBAGE = (
    st.none()
    | st.booleans()
    | st.integers(min_value=-(2**63), max_value=2**64 - 1)
    | st.floats()
    | st.sampled_from([math.nan, math.inf, -math.inf, 1e300])
    | st.text(max_size=4)
    | st.binary(max_size=4)
    | st.lists(st.floats(allow_nan=False), max_size=4).map(tuple)
    | st.dictionaries(st.text(max_size=3), st.integers(-(2**63), 2**63 - 1), max_size=2)
)


def reference(cls: type[Message], body: dict[str, Any]) -> Message:
    entry = codec._BY_CLASS[cls]
    message: Message = codec._build(
        cls, entry.checks, entry.required, body, cls.__name__, frozenset({"v", "type"})
    )
    return message


def outcome(call: Any, *args: Any) -> tuple[str, Any]:
    try:
        value = call(*args)
    except Exception as error:  # the fast path's rejections are any exception
        return ("refused", type(error).__name__ if not isinstance(error, DecodeError) else "")
    return ("made", value)


def same(a: Any, b: Any) -> bool:
    """Equal, with the same types all the way down (an int that became a float, say)."""
    if type(a) is not type(b):
        return False
    if isinstance(a, tuple):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b, strict=True))
    if hasattr(a, "__dataclass_fields__"):
        return list(vars(a)) == list(vars(b)) and all(
            same(getattr(a, name), getattr(b, name)) for name in vars(a)
        )
    return bool(a == b) or (isinstance(a, float) and math.isnan(a) and math.isnan(b))


def body_of(message: Message) -> dict[str, Any]:
    body: dict[str, Any] = msgpack.unpackb(codec.encode(message), use_list=False)
    return body


@st.composite
def mutated(draw: st.DrawFn, value: Any) -> Any:
    """`value` (a decoded map or array) with one item somewhere replaced, removed or added."""
    if isinstance(value, dict) and value:
        key = draw(st.sampled_from(sorted(value)))
        how = draw(st.sampled_from(["replace", "deeper", "remove", "add"]))
        changed = dict(value)
        if how == "remove":
            del changed[key]
        elif how == "add":
            changed[draw(st.text(min_size=1, max_size=6))] = draw(GARBAGE)
        elif how == "deeper" and isinstance(value[key], dict | tuple) and value[key]:
            changed[key] = draw(mutated(value[key]))
        else:
            changed[key] = draw(GARBAGE)
        return changed
    if isinstance(value, tuple) and value:
        index = draw(st.integers(min_value=0, max_value=len(value) - 1))
        items = list(value)
        items[index] = draw(mutated(items[index])) if draw(st.booleans()) else draw(GARBAGE)
        return tuple(items)
    return draw(GARBAGE)


@pytest.mark.parametrize("cls", MESSAGE_CLASSES, ids=[cls.TYPE for cls in MESSAGE_CLASSES])
@settings(max_examples=60, deadline=None, derandomize=True)
@given(data=st.data())
def test_the_fast_path_makes_what_the_validators_make(
    cls: type[Message], data: st.DataObject
) -> None:
    body = body_of(data.draw(record_strategy(cls)))
    fast = codec._BY_CLASS[cls].build(body)
    assert same(fast, reference(cls, body))
    assert same(codec.decode(msgpack.packb(body)), fast)


@pytest.mark.parametrize("cls", MESSAGE_CLASSES, ids=[cls.TYPE for cls in MESSAGE_CLASSES])
@settings(max_examples=100, deadline=None, derandomize=True)
@given(data=st.data())
def test_the_fast_path_refuses_exactly_what_the_validators_refuse(
    cls: type[Message], data: st.DataObject
) -> None:
    valid = body_of(data.draw(record_strategy(cls)))
    envelope = {"v": valid.pop("v"), "type": valid.pop("type")}
    body = {**data.draw(mutated(valid)), **envelope}
    fast = outcome(codec._BY_CLASS[cls].build, body)
    slow = outcome(reference, cls, body)
    if slow[0] == "made":
        assert fast[0] == "made" and same(fast[1], slow[1])
    else:
        assert fast[0] == "refused"
        # And decoding says what the validators say, whichever path refused it.
        with pytest.raises(DecodeError) as raised:
            reference(cls, body)
        with pytest.raises(DecodeError) as decoded:
            codec.decode(msgpack.packb(body))
        assert str(decoded.value) == str(raised.value)


def test_a_decoded_percept_is_a_plain_instance_of_its_class() -> None:
    percept = Percept(
        sender="field_sim",
        time=1.0,
        tick=10,
        trial=2,
        robot="attack-1",
        pose=(1, 2.0, 0.5),
        ball=BallPercept(1.0, 2.0, 0.0, 0.0, seen=True),
        holding_ball=False,
    )
    decoded = codec.decode(codec.encode(percept))
    assert decoded == percept
    assert type(decoded) is Percept
    assert decoded.pose == (1.0, 2.0, 0.5)
    assert type(decoded.pose[0]) is float
    assert list(vars(decoded)) == [
        "sender", "time", "tick", "trial", "robot", "pose", "ball", "holding_ball",
        "opponents", "playing",
    ]  # fmt: skip
    assert hash(decoded) == hash(percept)


def test_the_encoder_keeps_the_fields_in_their_order_before_the_envelope() -> None:
    command = MotorCommand(sender="attack-1", time=0.5, tick=5, action="walk", vx=1.0)
    assert list(msgpack.unpackb(codec.encode(command))) == [
        "sender", "time", "tick", "action", "vx", "vy", "omega", "target", "believed", "kick",
        "kick_distance", "v", "type",
    ]  # fmt: skip


@dataclass(frozen=True)
class Checked:
    x: float

    def __post_init__(self) -> None:
        if self.x < 0:
            raise ValueError("negative")


def test_a_class_with_a_post_init_is_made_through_its_init() -> None:
    build = codec_fast.builder(Checked, codec._validator, codec.FAST, envelope=0)
    assert build({"x": 1}) == Checked(1.0)
    with pytest.raises(ValueError, match=r"^negative$"):
        build({"x": -1.0})
