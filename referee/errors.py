"""The referee package's errors; commands print them as one line and exit 2."""

from __future__ import annotations


class RefereeError(Exception):
    """Base of the referee's errors on bad input (flags, databases, scenarios)."""
