"""The codec's fast path: each record class's checks and encoding as one generated function.

`bus.codec` compiles a validator per field from the type hints, a closure each; decoding a
percept then costs some thirty Python calls and a frozen dataclass `__init__` per nested
record (an `object.__setattr__` per field). Here the same checks are written out as the
source of one function per class (`builder`), compiled once, that reads the map, checks
every value inline and makes the instance in one step. It only says yes or no: anything
it does not accept raises, and the codec then runs its reference validators, which name
the field and the reason (or accept what this path was too strict for). So an error
message never comes from here, and a hint this module does not know is checked by the
reference validator of that field (`fallback`), called from the generated code.

`encoder` does the same for encoding: one dict display per class instead of a loop of
`getattr` calls; the maps, and so the bytes, are the same.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from collections.abc import Callable
from typing import Annotated, Any, Final, Literal, get_args, get_origin, get_type_hints

from bus.messages import Bound

Builder = Callable[[Any], Any]
# hint -> the codec's reference validator for it, called as validator(value, FAST).
Fallback = Callable[[Any], Callable[[Any, str], Any]]
# hint -> the codec's encoder for it, or None when msgpack takes the value as it is.
FieldEncoder = Callable[[Any], Callable[[Any], Any] | None]


class Rejected(Exception):
    """The fast path does not accept this map; the reference validators say why."""


_MISSING: Final = object()
_EXACT: Final = (int, str, bool, bytes)


class _Source:
    """The generated functions of one class (and of the records inside it) and their names."""

    def __init__(self, fallback: Fallback, fast: str) -> None:
        self.fallback = fallback
        self.ns: dict[str, Any] = {
            "_R": Rejected,
            "_M": _MISSING,
            "_new": object.__new__,
            "_set": object.__setattr__,
            "_isfinite": math.isfinite,
            "_FAST": fast,
        }
        self.defs: list[str] = []
        self.records: dict[type, str] = {}
        self._count = 0

    def name(self, prefix: str) -> str:
        self._count += 1
        return f"{prefix}{self._count}"

    def const(self, value: Any) -> str:
        name = self.name("_k")
        self.ns[name] = value
        return name

    def compile(self, entry: str) -> Builder:
        exec("\n".join(self.defs), self.ns)
        built: Builder = self.ns[entry]
        return built


def builder(cls: type, fallback: Fallback, fast: str, envelope: int) -> Builder:
    """`cls` from a map of its fields plus `envelope` keys the caller checked (the top
    level's `v` and `type`), or Rejected/DecodeError; `fast` is the codec's FAST path."""
    source = _Source(fallback, fast)
    entry = _record(source, cls, envelope)
    return source.compile(entry)


def _record(source: _Source, cls: type, envelope: int = 0) -> str:
    known = source.records.get(cls) if envelope == 0 else None
    if known is not None:
        return known
    name = source.name(f"_build_{cls.__name__}_")
    if envelope == 0:
        source.records[cls] = name
    hints = get_type_hints(cls, include_extras=True)
    fields = [f for f in dataclasses.fields(cls) if f.init]
    required = sum(
        f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
        for f in fields
    )
    lines = [f"def {name}(d):", "    if type(d) is not dict: raise _R", f"    n = {required}"]
    values = []
    for index, f in enumerate(fields):
        var = f"x{index}"
        values.append((f.name, var))
        lines.append(f"    {var} = d.get({f.name!r}, _M)")
        if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            lines.append(f"    if {var} is _M: raise _R")
            _check(source, hints[f.name], var, lines, "    ")
            continue
        if f.default is not dataclasses.MISSING:
            lines.append(f"    if {var} is _M: {var} = {source.const(f.default)}")
        else:
            lines.append(f"    if {var} is _M: {var} = {source.const(f.default_factory)}()")
        lines += ["    else:", "        n += 1"]
        _check(source, hints[f.name], var, lines, "        ")
    lines.append(f"    if len(d) != n + {envelope}: raise _R")
    klass = source.const(cls)
    if _plain(cls, fields):
        items = ", ".join(f"{field!r}: {var}" for field, var in values)
        lines += [f"    o = _new({klass})", f"    _set(o, '__dict__', {{{items}}})", "    return o"]
    else:
        arguments = ", ".join(f"{field}={var}" for field, var in values)
        lines.append(f"    return {klass}({arguments})")
    source.defs.append("\n".join(lines))
    return name


def _plain(cls: type, fields: list[dataclasses.Field[Any]]) -> bool:
    """Whether an instance may be made without `__init__`: the dataclass's own `__init__`
    (compiled from a string), which only stores every field, and a `__dict__` to store in."""
    init = getattr(cls, "__init__", None)
    code = getattr(init, "__code__", None)
    return (
        code is not None
        and code.co_filename == "<string>"
        and not hasattr(cls, "__post_init__")
        and "__slots__" not in cls.__dict__
        and len(fields) == len(dataclasses.fields(cls))
    )


def _check(source: _Source, hint: Any, var: str, out: list[str], pad: str) -> None:
    """Lines that check `var` against `hint` and rebind it to the decoded value."""
    origin, args = get_origin(hint), get_args(hint)
    if origin is Annotated:
        base = args[0]
        bounds = [b for b in hint.__metadata__ if isinstance(b, Bound)]
        if base not in (int, float):
            _reference(source, hint, var, out, pad)
            return
        _check(source, base, var, out, pad)
        for bound in bounds:
            low, high = source.const(bound.low), source.const(bound.high)
            finite = f"not _isfinite({var}) or " if base is float else ""
            out.append(f"{pad}if {finite}not {low} <= {var} <= {high}: raise _R")
    elif hint is float:
        out += [
            f"{pad}if type({var}) is not float:",
            f"{pad}    if type({var}) is int: {var} = float({var})",
            f"{pad}    else: raise _R",
        ]
    elif hint in _EXACT:
        out.append(f"{pad}if type({var}) is not {hint.__name__}: raise _R")
    elif origin is Literal:
        allowed = source.const(frozenset((type(arg), arg) for arg in args))
        out.append(f"{pad}if (type({var}), {var}) not in {allowed}: raise _R")
    elif origin in (types.UnionType, typing.Union) and len(args) == 2 and type(None) in args:
        (inner,) = [arg for arg in args if arg is not type(None)]
        out.append(f"{pad}if {var} is not None:")
        _check(source, inner, var, out, pad + "    ")
    elif origin is tuple and len(args) == 2 and args[1] is Ellipsis:
        out.append(f"{pad}if type({var}) is not tuple: raise _R")
        item = source.name("e")
        if args[0] in _EXACT:
            out.append(f"{pad}for {item} in {var}:")
            _check(source, args[0], item, out, pad + "    ")
        else:
            function = _element(source, args[0])
            out.append(f"{pad}{var} = tuple([{function}({item}) for {item} in {var}])")
    elif origin is tuple:
        out.append(f"{pad}if type({var}) is not tuple or len({var}) != {len(args)}: raise _R")
        items = [source.name("t") for _ in args]
        out.append(f"{pad}{', '.join(items)}, = {var}")
        for item, arg in zip(items, args, strict=True):
            _check(source, arg, item, out, pad)
        if any(arg not in _EXACT for arg in args):
            out.append(f"{pad}{var} = ({', '.join(items)},)")
    elif dataclasses.is_dataclass(hint) and isinstance(hint, type):
        out.append(f"{pad}{var} = {_record(source, hint)}({var})")
    else:
        _reference(source, hint, var, out, pad)


def _element(source: _Source, hint: Any) -> str:
    """A generated function that checks one item of a variadic tuple and returns it."""
    if dataclasses.is_dataclass(hint) and isinstance(hint, type):
        return _record(source, hint)
    name = source.name("_item")
    lines = [f"def {name}(x):"]
    _check(source, hint, "x", lines, "    ")
    lines.append("    return x")
    source.defs.append("\n".join(lines))
    return name


def _reference(source: _Source, hint: Any, var: str, out: list[str], pad: str) -> None:
    validator = source.const(source.fallback(hint))
    out.append(f"{pad}{var} = {validator}({var}, _FAST)")


def encoder(cls: type, field_encoder: FieldEncoder) -> Callable[[Any], dict[str, Any]]:
    """The map of `cls`'s fields, in their order, each made msgpack-ready by
    `field_encoder(hint)` (the codec's rule), as one dict display."""
    hints = get_type_hints(cls, include_extras=True)
    ns: dict[str, Any] = {}
    items = []
    for f in dataclasses.fields(cls):
        convert = field_encoder(hints[f.name])
        if convert is None:
            items.append(f"{f.name!r}: m.{f.name}")
        else:
            ns[f"_c_{f.name}"] = convert
            items.append(f"{f.name!r}: _c_{f.name}(m.{f.name})")
    exec(f"def encode(m):\n    return {{{', '.join(items)}}}", ns)
    encode: Callable[[Any], dict[str, Any]] = ns["encode"]
    return encode
