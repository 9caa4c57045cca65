"""The msgpack codec of every `bus.messages` class.

Wire format: a msgpack map `{"v": SCHEMA_VERSION, "type": <Message.TYPE>, <field>: <value>}`;
nested dataclasses are maps of their fields, tuples are arrays. Decoding validates every
value against the dataclass's type hints (nested dataclasses, tuples, Literals, Optionals,
int accepted where a float is expected, and the `bus.messages.Bound` a field's type is
`Annotated` with: a number outside it, or a float that is not finite, is `bad_value`) and
raises `DecodeError` with a one-line reason that names the class and the field path, e.g.
`Percept.ball.x: expected float, got str`, `Belief.epoch: 18446744073709551615 is outside
[0, 2147483647]`.

The validators are compiled once per class from its type hints. A message is first checked
by one function generated per class from the same hints (`bus.codec_fast`: the checks written
out inline, the instance made in one step); only one that it does not accept is checked
again by the validators, with the field paths, for its error message (`FAST` is the path of
a check that names none: building a path string per field cost as much as the checks).
The registry of types is built from the subclasses of `Message`, so a message class added
to `bus.messages` is on the wire without more code.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from collections.abc import Callable, Mapping
from typing import Annotated, Any, Final, Literal, get_args, get_origin, get_type_hints

import msgpack

from bus import codec_fast
from bus.errors import DecodeError, EncodeError
from bus.messages import SCHEMA_VERSION, Bound, Message

# (wire value, field path) -> python value; raises DecodeError.
_Validator = Callable[[Any, str], Any]
# The path of a first check, which builds none: a message that fails it is checked again
# with its real paths (compared by identity: no real path is this object).
FAST: Final = "<unnamed>"
# python value -> msgpack-ready value.
_Encoder = Callable[[Any], Any]


def _identity(value: Any) -> Any:
    return value


def _type_name(value: object) -> str:
    return "None" if value is None else type(value).__name__


def _describe(hint: Any) -> str:
    """A hint as a reader writes it: `float`, `tuple[float, float] | None`, `RobotReport`."""
    origin = get_origin(hint)
    if origin is Annotated:
        return _describe(get_args(hint)[0])
    if hint is type(None):
        return "None"
    if isinstance(hint, type) and origin is None:
        return hint.__name__
    if origin is Literal:
        return "one of " + ", ".join(repr(arg) for arg in get_args(hint))
    if origin in (types.UnionType, typing.Union):
        return " | ".join(_describe(arg) for arg in get_args(hint))
    args = get_args(hint)
    inner = ", ".join("..." if arg is Ellipsis else _describe(arg) for arg in args)
    return f"{getattr(origin, '__name__', str(origin))}[{inner}]"


# --- decoding ---------------------------------------------------------------------------


def _wrong(path: str, hint: Any, value: object) -> DecodeError:
    return DecodeError("wrong_type", f"{path}: expected {_describe(hint)}, got {_type_name(value)}")


def _exact(kind: type) -> _Validator:
    # `type(x) is kind` so that a bool is not an int and an int is not a bool.
    def validate(value: Any, path: str) -> Any:
        if type(value) is kind:
            return value
        raise _wrong(path, kind, value)

    return validate


def _float(value: Any, path: str) -> Any:
    kind = type(value)
    if kind is float:
        return value
    if kind is int:
        return float(value)
    raise _wrong(path, float, value)


def _literal(hint: Any) -> _Validator:
    allowed = get_args(hint)
    allowed_set = frozenset((type(arg), arg) for arg in allowed)

    def validate(value: Any, path: str) -> Any:
        try:
            if (type(value), value) in allowed_set:
                return value
        except TypeError:  # unhashable: a map, which no Literal allows
            raise _wrong(path, hint, value) from None
        if type(value) not in {type(arg) for arg in allowed}:
            raise _wrong(path, hint, value)
        raise DecodeError("bad_value", f"{path}: {value!r} is not {_describe(hint)}")

    return validate


def _bounded(inner: _Validator, bound: Bound) -> _Validator:
    low, high = bound.low, bound.high

    def validate(value: Any, path: str) -> Any:
        value = inner(value, path)
        if type(value) is float and not math.isfinite(value):
            raise DecodeError("bad_value", f"{path}: {value!r} is not a finite number")
        if not low <= value <= high:
            raise DecodeError("bad_value", f"{path}: {value!r} is outside [{low}, {high}]")
        return value

    return validate


def _optional(hint: Any, inner: _Validator) -> _Validator:
    def validate(value: Any, path: str) -> Any:
        if value is None:
            return None
        try:
            return inner(value, path)
        except DecodeError as error:
            # Name the whole type when the value itself has the wrong type, not a part of it.
            if error.reason == "wrong_type" and str(error).startswith(f"{path}: "):
                raise _wrong(path, hint, value) from None
            raise

    return validate


def _variadic_tuple(hint: Any, item: _Validator) -> _Validator:
    def validate(value: Any, path: str) -> Any:
        if type(value) is not tuple:
            raise _wrong(path, hint, value)
        if path is FAST:
            return tuple([item(element, FAST) for element in value])
        return tuple([item(element, f"{path}[{index}]") for index, element in enumerate(value)])

    return validate


def _fixed_tuple(hint: Any, items: tuple[_Validator, ...]) -> _Validator:
    size = len(items)

    def validate(value: Any, path: str) -> Any:
        if type(value) is not tuple:
            raise _wrong(path, hint, value)
        if len(value) != size:
            raise DecodeError("bad_value", f"{path}: expected {size} items, got {len(value)}")
        if path is FAST:
            return tuple([check(item, FAST) for check, item in zip(items, value, strict=True)])
        return tuple([items[i](element, f"{path}[{i}]") for i, element in enumerate(value)])

    return validate


def _str_dict(hint: Any, item: _Validator) -> _Validator:
    def validate(value: Any, path: str) -> Any:
        if type(value) is not dict:
            raise _wrong(path, hint, value)
        out = {}
        for key, element in value.items():
            if type(key) is not str:
                raise DecodeError("wrong_type", f"{path}: key {key!r} is not a string")
            out[key] = item(element, FAST if path is FAST else f"{path}[{key!r}]")
        return out

    return validate


def _plan(cls: type) -> tuple[dict[str, _Validator], tuple[str, ...]]:
    """The validator of each init field of `cls`, and the fields without a default."""
    hints = get_type_hints(cls, include_extras=True)
    fields = [f for f in dataclasses.fields(cls) if f.init]
    checks = {f.name: _validator(hints[f.name]) for f in fields}
    required = tuple(
        f.name
        for f in fields
        if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
    )
    return checks, required


def _record(cls: type) -> _Validator:
    """Validate a map of `cls`'s fields and build the frozen dataclass."""
    checks, required = _plan(cls)

    def validate(value: Any, path: str) -> Any:
        if type(value) is not dict:
            raise _wrong(path, cls, value)
        return _build(cls, checks, required, value, path, skip=frozenset())

    return validate


def _build(
    cls: type,
    checks: Mapping[str, _Validator],
    required: tuple[str, ...],
    value: dict[Any, Any],
    path: str,
    skip: frozenset[str],
) -> Any:
    kwargs: dict[str, Any] = {}
    for name, raw in value.items():
        if name in skip:
            continue
        check = checks.get(name)
        if check is None:
            raise DecodeError("unknown_field", f"{path}: unknown field {name!r}")
        kwargs[name] = check(raw, FAST if path is FAST else f"{path}.{name}")
    for name in required:
        if name not in kwargs:
            raise DecodeError("missing_field", f"{path}: missing field {name!r}")
    return cls(**kwargs)


def _validator(hint: Any) -> _Validator:
    origin = get_origin(hint)
    args = get_args(hint)
    if origin is Annotated:
        check = _validator(args[0])
        for bound in hint.__metadata__:
            if isinstance(bound, Bound):
                check = _bounded(check, bound)
        return check
    if hint is float:
        return _float
    if hint in (int, str, bool, bytes):
        return _exact(hint)
    if origin is Literal:
        return _literal(hint)
    if origin in (types.UnionType, typing.Union):
        others = [arg for arg in args if arg is not type(None)]
        if len(others) == 1 and len(args) == 2:
            return _optional(hint, _validator(others[0]))
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            return _variadic_tuple(hint, _validator(args[0]))
        return _fixed_tuple(hint, tuple(_validator(arg) for arg in args))
    if origin is dict and args and args[0] is str:
        return _str_dict(hint, _validator(args[1]))
    if dataclasses.is_dataclass(hint) and isinstance(hint, type):
        return _record(hint)
    raise TypeError(f"the codec cannot carry fields of type {_describe(hint)}")


# --- encoding ---------------------------------------------------------------------------


def _encoder(hint: Any) -> _Encoder | None:
    """How to make a value msgpack-ready, or None when msgpack takes it as it is."""
    origin = get_origin(hint)
    args = get_args(hint)
    if origin is Annotated:
        return _encoder(args[0])
    if dataclasses.is_dataclass(hint) and isinstance(hint, type):
        return _record_encoder(hint)
    if origin in (types.UnionType, typing.Union):
        inner = [_encoder(arg) for arg in args if arg is not type(None)]
        if len(inner) == 1 and inner[0] is not None:
            return _optional_encoder(inner[0])
        return None
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            item = _encoder(args[0])
            return None if item is None else _array_encoder(item)
        items = [_encoder(arg) or _identity for arg in args]
        if all(item is _identity for item in items):
            return None
        return _fixed_array_encoder(tuple(items))
    if origin is dict and len(args) == 2:
        item = _encoder(args[1])
        return None if item is None else _map_encoder(item)
    return None


def _optional_encoder(inner: _Encoder) -> _Encoder:
    return lambda value: None if value is None else inner(value)


def _array_encoder(item: _Encoder) -> _Encoder:
    return lambda value: [item(element) for element in value]


def _fixed_array_encoder(items: tuple[_Encoder, ...]) -> _Encoder:
    return lambda value: [item(element) for item, element in zip(items, value, strict=True)]


def _map_encoder(item: _Encoder) -> _Encoder:
    return lambda value: {key: item(element) for key, element in value.items()}


def _record_encoder(cls: type) -> _Encoder:
    # The map of the fields in their order, each as `_encoder` says (one generated function).
    return codec_fast.encoder(cls, _encoder)


# --- the registry and the public API ----------------------------------------------------


@dataclasses.dataclass(frozen=True)
class _Codec:
    cls: type[Message]
    encode: _Encoder
    checks: Mapping[str, _Validator]
    required: tuple[str, ...]
    # The message from its map (envelope included), or any exception: see `bus.codec_fast`.
    build: codec_fast.Builder


_BY_TYPE: dict[str, _Codec] = {}
_BY_CLASS: dict[type[Message], _Codec] = {}
_ENVELOPE = frozenset({"v", "type"})


def _reference_only(_body: Any) -> Any:
    raise codec_fast.Rejected


def _subclasses(cls: type[Message]) -> list[type[Message]]:
    found: list[type[Message]] = []
    for sub in cls.__subclasses__():
        found.append(sub)
        found.extend(_subclasses(sub))
    return found


def _refresh() -> None:
    """(Re)build the registry from the subclasses of Message; cheap when nothing changed."""
    for cls in _subclasses(Message):
        if cls in _BY_CLASS or not cls.TYPE:
            continue
        if cls.TYPE in _BY_TYPE:
            other = _BY_TYPE[cls.TYPE].cls.__name__
            raise TypeError(f"{cls.__name__} and {other} both use wire type {cls.TYPE!r}")
        checks, required = _plan(cls)
        # A field named like the envelope (none is) would be skipped: the reference only.
        build = (
            codec_fast.builder(cls, _validator, FAST, envelope=len(_ENVELOPE))
            if not _ENVELOPE & checks.keys()
            else _reference_only
        )
        codec = _Codec(cls, _record_encoder(cls), checks, required, build)
        _BY_CLASS[cls] = codec
        _BY_TYPE[cls.TYPE] = codec


def message_types() -> Mapping[str, type[Message]]:
    """Every message class on the wire, by its TYPE."""
    _refresh()
    return {name: codec.cls for name, codec in _BY_TYPE.items()}


def encode(message: Message) -> bytes:
    """The wire bytes of `message`; EncodeError if a value is not one msgpack can carry."""
    codec = _BY_CLASS.get(type(message))
    if codec is None:
        _refresh()
        codec = _BY_CLASS.get(type(message))
        if codec is None:
            raise EncodeError(f"{type(message).__name__} is not a registered message class")
    body = codec.encode(message)
    body["v"] = SCHEMA_VERSION
    body["type"] = codec.cls.TYPE
    try:
        return msgpack.packb(body, use_bin_type=True)  # type: ignore[no-any-return]
    except (TypeError, ValueError, OverflowError) as error:
        raise EncodeError(f"cannot encode {type(message).__name__}: {error}") from None


def _unpack(data: bytes | bytearray | memoryview) -> Any:
    try:
        return msgpack.unpackb(data, raw=False, use_list=False, strict_map_key=True)
    except msgpack.ExtraData:
        raise DecodeError("not_msgpack", "not msgpack: extra bytes after the message") from None
    except msgpack.FormatError:
        raise DecodeError("not_msgpack", "not msgpack: invalid format byte") from None
    except UnicodeDecodeError:
        raise DecodeError("not_msgpack", "not msgpack: a string is not valid UTF-8") from None
    except ValueError as error:
        if "incomplete input" in str(error):
            raise DecodeError("not_msgpack", "not msgpack: truncated data") from None
        if "map key" in str(error):
            raise DecodeError("not_a_map", "a map key is not a string") from None
        raise DecodeError("not_msgpack", f"not msgpack: {error}") from None
    except Exception as error:  # a third-party parser fed garbage: never let it escape
        raise DecodeError("not_msgpack", f"not msgpack: {error}") from None


# Messages are immutable, so one publication delivered to several subscribers in a process
# (every teammate hears every belief) is decoded once. Bounded: cleared when full.
_DECODED: dict[bytes, Message] = {}
_DECODED_LIMIT = 1024


def decode(data: bytes | bytearray | memoryview) -> Message:
    """The message in `data`; DecodeError (with a one-line reason) for anything else."""
    if type(data) is bytes:
        cached = _DECODED.get(data)
        if cached is not None:
            return cached
        message = _decode(data)
        if len(_DECODED) >= _DECODED_LIMIT:
            _DECODED.clear()
        _DECODED[data] = message
        return message
    return _decode(data)


def _decode(data: bytes | bytearray | memoryview) -> Message:
    body = _unpack(data)
    if type(body) is not dict:
        raise DecodeError("not_a_map", f"not a map but {_type_name(body)}")
    version = body.get("v")
    if version != SCHEMA_VERSION or type(version) is not int:
        if "v" not in body:
            raise DecodeError("schema_version", "missing schema version 'v'")
        raise DecodeError(
            "schema_version", f"schema version {version!r}, expected {SCHEMA_VERSION}"
        )
    kind = body.get("type")
    if kind is None:
        raise DecodeError("unknown_type", "missing message type 'type'")
    codec = _BY_TYPE.get(kind) if type(kind) is str else None
    if codec is None:
        _refresh()
        codec = _BY_TYPE.get(kind) if type(kind) is str else None
        if codec is None:
            raise DecodeError("unknown_type", f"unknown message type {kind!r}")
    try:
        message: Message = codec.build(body)
    except Exception:  # whatever it is, the reference validators below say what is wrong
        return _checked(codec, body)
    return message


def _checked(codec: _Codec, body: dict[Any, Any]) -> Message:
    """`body` through the reference validators, with the field paths: the message, or the
    DecodeError naming the field (the fast path's rejections end here)."""
    message: Message = _build(
        codec.cls, codec.checks, codec.required, body, codec.cls.__name__, _ENVELOPE
    )
    return message


_refresh()
