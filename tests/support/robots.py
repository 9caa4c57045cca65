"""Robot processes for integration tests, and one timeline of what they print and send.

`start_robot` runs `python -m agents` and waits for its readiness line. A `Timeline` merges
the milestone lines of several robot processes (one forwarding thread each) with the bus
messages a test taps, so that a test can wait, bounded, for a condition over all of them:
it returns the moment the condition holds, never sleeps.
"""

from __future__ import annotations

import queue
import re
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from tests.support.processes import PYTHON, Service, ServiceError, Services

_STATE = re.compile(
    r"^state (?P<robot>\S+) (?P<state>[A-Z_]+) epoch=\((?P<epoch>\d+),(?P<selector>[^)]+)\) "
    r"case=(?P<case>\S+) coordinator=(?P<coordinator>\S+) trial=(?P<trial>-?\d+) "
    r"tick=(?P<tick>-?\d+)$"
)


@dataclass(frozen=True)
class StateLine:
    """A robot's `state ...` milestone: its FSM state, epoch, case and coordinator."""

    robot: str
    state: str
    epoch: int
    selector: str
    case: str | None
    coordinator: str | None
    trial: int
    tick: int

    @property
    def fence(self) -> tuple[int, str]:
        return (self.epoch, self.selector)


def parse_state(line: str) -> StateLine | None:
    found = _STATE.match(line)
    if found is None:
        return None
    return StateLine(
        robot=found["robot"],
        state=found["state"],
        epoch=int(found["epoch"]),
        selector=found["selector"],
        case=None if found["case"] == "-" else found["case"],
        coordinator=None if found["coordinator"] == "-" else found["coordinator"],
        trial=int(found["trial"]),
        tick=int(found["tick"]),
    )


def robot_argv(
    endpoint: str,
    match: str,
    robot_id: int,
    team: str,
    role: str,
    *,
    approach: str = "cbr",
    extra: Sequence[str] = (),
) -> list[str]:
    return [
        PYTHON,
        "-m",
        "agents",
        "--id",
        str(robot_id),
        "--team",
        team,
        "--role",
        role,
        "--approach",
        approach,
        "--router",
        endpoint,
        "--match",
        match,
        *extra,
    ]


def start_robot(
    services: Services,
    endpoint: str,
    match: str,
    robot_id: int,
    team: str,
    role: str,
    *,
    approach: str = "cbr",
    extra: Sequence[str] = (),
    timeout: float = 20.0,
) -> Service:
    """A robot process, once it printed `robot <name> ready ...`."""
    name = f"{team}-{robot_id}"
    argv = robot_argv(endpoint, match, robot_id, team, role, approach=approach, extra=extra)
    robot = services.start(name, argv)
    robot.wait_for(rf"^robot {name} ready ", timeout)
    return robot


@dataclass(frozen=True)
class Entry:
    """One thing a test saw: a line a process printed, or a message it tapped on the bus."""

    source: str
    item: Any
    at: float  # time.monotonic() when it was seen, for latency bounds


class TimelineTimeout(AssertionError):
    pass


class Timeline:
    """What several processes print and what the test hears, in the order it arrived.

    `wait` looks at every entry from `since` on (default: all of them), so conditions on
    different sources can be awaited one after the other whatever order they came in;
    `mark()` is the position to pass as `since` to look only at what comes later.
    """

    def __init__(self) -> None:
        self.entries: list[Entry] = []
        self._inbox: queue.Queue[Entry] = queue.Queue()

    def follow(self, service: Service) -> None:
        """Forward every later line `service` prints (milestones parsed to StateLine)."""

        def forward() -> None:
            while True:
                try:
                    found = service.wait_for(r"", timeout=3600.0)
                except ServiceError:
                    return
                line = found.string
                state = parse_state(line)
                self.add(service.name, state if state is not None else line)

        threading.Thread(target=forward, name=f"follow-{service.name}", daemon=True).start()

    def add(self, source: str, item: object) -> None:
        """Thread-safe; tests call it from bus handlers."""
        self._inbox.put(Entry(source, item, time.monotonic()))

    def tap(self, source: str) -> Callable[[str, Any], None]:
        """A bus handler that adds each message it gets to the timeline."""

        def handler(_key: str, message: Any) -> None:
            self.add(source, message)

        return handler

    def mark(self) -> int:
        """The position after everything that has arrived so far."""
        self._pull(block=False, timeout=0.0)
        return len(self.entries)

    def wait(
        self, condition: Callable[[Entry], bool], timeout: float, what: str, *, since: int = 0
    ) -> Entry:
        """The first entry at or after `since` for which `condition` holds."""
        deadline = time.monotonic() + timeout
        seen = since
        while True:
            while seen < len(self.entries):
                entry = self.entries[seen]
                seen += 1
                if condition(entry):
                    return entry
            left = deadline - time.monotonic()
            if left <= 0.0 or not self._pull(block=True, timeout=left):
                break
        tail = [f"{e.source}: {e.item}" for e in self.entries[-15:]]
        raise TimelineTimeout(f"no {what} within {timeout} s; last entries: {tail}")

    def _pull(self, *, block: bool, timeout: float) -> bool:
        """Move what arrived into `entries`; False if nothing came."""
        try:
            self.entries.append(self._inbox.get(block=block, timeout=timeout if block else None))
        except queue.Empty:
            return False
        while True:
            try:
                self.entries.append(self._inbox.get_nowait())
            except queue.Empty:
                return True

    def states(self, robot: str | None = None) -> list[StateLine]:
        """Every state line that has arrived (of `robot`), in order."""
        self._pull(block=False, timeout=0.0)
        return [
            e.item
            for e in self.entries
            if isinstance(e.item, StateLine) and (robot is None or e.item.robot == robot)
        ]
