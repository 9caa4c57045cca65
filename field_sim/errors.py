"""The field simulator's errors: everything that crosses the package derives from FieldSimError.

Each carries one line that names what is wrong, so the simulator process can print or log it
as it is and keep running.
"""

from __future__ import annotations


class FieldSimError(Exception):
    """Base of every error the field simulator raises on purpose."""


class ScenarioError(FieldSimError):
    """A scenario file or spec that cannot start a trial (names the file and the field)."""


class CommandError(FieldSimError):
    """A motor command the world cannot execute (unknown robot, action, kick or a bad number)."""
