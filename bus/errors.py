"""The bus package's errors: every failure that leaves `bus` is a `BusError`."""

from __future__ import annotations

from typing import Literal

DecodeReason = Literal[
    "not_msgpack",
    "not_a_map",
    "schema_version",
    "unknown_type",
    "missing_field",
    "unknown_field",
    "wrong_type",
    "bad_value",
]


class BusError(Exception):
    """Base of the bus package's errors."""


class KeyExprError(BusError):
    """A match name, robot id or key expression that cannot be used on the bus."""


class EncodeError(BusError):
    """A message whose values msgpack cannot carry (a programming error of the sender)."""


class DecodeError(BusError):
    """Bytes that are not a valid message; `reason` is the kind, str(error) the one-line detail."""

    def __init__(self, reason: DecodeReason, detail: str) -> None:
        super().__init__(detail)
        self.reason: DecodeReason = reason


class TransportError(BusError):
    """The transport cannot be opened or used (no router, a bad endpoint, a closed session)."""
