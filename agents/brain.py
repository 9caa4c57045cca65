"""What every robot brain is: a sans-I/O object fed percepts, messages and membership
changes, answering with a motor command and the messages to publish.

The robot process (`agents.process`) and the in-process runner drive brains the same
way; nothing in a brain reads a clock or a global random generator.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

from bus.messages import Belief, Message, MotorCommand, Percept, Team


@dataclass
class Tick:
    """A brain's answer to a percept."""

    command: MotorCommand
    messages: list[Message] = field(default_factory=list)


class Brain(Protocol):
    name: str
    team: Team

    def on_percept(self, percept: Percept) -> Tick:
        """Called once per control tick with the robot's percept."""

    def on_message(self, message: Message) -> list[Message]:
        """A teammate's belief or coordination message; returns messages to publish."""

    def on_liveliness(self, robot: str, alive: bool) -> list[Message]:
        """A teammate's liveliness token appeared or vanished."""

    def belief(self) -> Belief | None:
        """What to publish as this robot's belief for the current tick."""
