"""Coordinator election with epochs and fencing (paper §5.1, DESIGN.md §5).

The lowest present id is the selector: it picks the coordinator, the robot closest to the
ball by the beliefs it holds, and announces it under a new epoch. An epoch is the pair
(number, selector), so two selectors that briefly disagree never announce the same one,
and every robot ignores coordination messages of an epoch lower than the highest it has
seen: a coordinator that wakes up from a pause cannot steer the team.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

from agents.team import lowest, robot_number

Fence = tuple[int, str]
NO_EPOCH: Fence = (0, "")


class Election:
    def __init__(self) -> None:
        self.fence: Fence = NO_EPOCH
        self.coordinator: str | None = None
        self.adopted_at = 0.0
        self.ended = False  # the current epoch ended or was aborted: nothing more in it counts
        self.stale = 0  # messages ignored by fencing

    def reset(self) -> None:
        """A new trial: no coordinator, but the fence stays (old messages stay old)."""
        self.end()

    def end(self) -> None:
        """The epoch is over: wait for a newer one (a late or repeated message of it is old)."""
        self.coordinator = None
        self.ended = True

    def admits(self, fence: Fence) -> bool:
        """False for a message of an older (or ended) epoch: it is ignored (and counted)."""
        if fence < self.fence or (fence == self.fence and self.ended):
            self.stale += 1
            return False
        return True

    def adopt(self, fence: Fence, coordinator: str | None, now: float) -> bool:
        """Move to a newer epoch; True if `fence` was newer than the current one."""
        if fence <= self.fence:
            return False
        self.fence, self.coordinator, self.adopted_at = fence, coordinator, now
        self.ended = False
        return True

    def next_fence(self, selector: str) -> Fence:
        return (self.fence[0] + 1, selector)


def selector_of(present: set[str]) -> str:
    return lowest(present)


def closest_to_ball(positions: Mapping[str, tuple[float, float]], ball: tuple[float, float]) -> str:
    """The robot nearest the ball; ties go to the lower id."""
    return min(positions, key=lambda r: (math.dist(positions[r], ball), robot_number(r), r))
