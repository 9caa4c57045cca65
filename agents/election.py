"""Coordinator election with epochs, fencing and tombstones (paper §5.1, DESIGN.md §5).

The lowest present id is the selector: it picks the coordinator, the robot closest to the
ball by the beliefs it holds, and announces it under a new epoch. An epoch is the pair
(number, selector), so two selectors that briefly disagree never announce the same one,
and every robot ignores coordination messages of an epoch lower than the highest it has
seen: a coordinator that wakes up from a pause cannot steer the team. An epoch that ended
or was aborted stays ended (a tombstone): its case, arriving late or again, is ignored.

Epoch numbers come from the team, so one garbage or hostile number must not take the team
hostage: legitimate epochs advance by one per election, so an epoch more than `EPOCH_LEAP`
past every epoch the robot knows of is not adopted (`plausible`), and a robot that finds
itself that far above every teammate for longer than an election round falls back to
theirs (`AloneAbove`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

from agents.team import lowest, robot_number
from bus.messages import EPOCH_MAX

Fence = tuple[int, str]
NO_EPOCH: Fence = (0, "")
# More elections than a partition of many seconds makes (at most a few a second).
EPOCH_LEAP = 64
# The round within which two epochs converge, and the bound on every wait of an election.
ELECTION_ROUND = 1.0
# A coordinator that has found no case this long after its election gives the epoch up
# (EpochEnded, implied by its belief too), and the selector elects on that word. Waiting on
# the word, not on a clock, is what keeps a case still on its way (late messages) from
# arriving in the next coordinator's epoch.
RETRIEVAL_WINDOW = ELECTION_ROUND - 0.2
# The selector names a coordinator again without that word, when neither a case nor the end
# came within this long: the coordinator never heard it was elected, or is cut off.
COORDINATOR_SILENCE = 2 * ELECTION_ROUND
# No robot elects while a teammate whose token is up has been silent for less than this
# (though a case that needs it aborts after 0.5 s): a lossy radio silences a teammate for
# 0.5 s far more often than for 2 s (5 lost beliefs in a row against 20: 3 % against 1e-6
# of the ticks at 50 % loss; with 1 s, 10 in a row, 2 of 1000 drop-50 trials had two
# coordinators), and an epoch started without it makes two coordinators. A teammate that
# dies or hangs loses its token within the 1 s lease, so this costs only a message-layer
# partition a second more of default play.
TAKEOVER_SILENCE = 2.0


class Election:
    def __init__(self) -> None:
        self.fence: Fence = NO_EPOCH
        self.coordinator: str | None = None
        self.adopted_at = 0.0
        self.ended = False  # the current epoch ended or was aborted: nothing more in it counts
        self.stale = 0  # messages ignored by fencing
        self.implausible = 0  # epochs refused as too far ahead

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

    def plausible(self, fence: Fence, known: int) -> bool:
        """Whether an epoch may be adopted, given the highest epoch number `known` from
        anyone but its sender. A robot with no epoch yet (just started) takes any."""
        if self.fence == NO_EPOCH or fence[0] <= max(self.fence[0], known) + EPOCH_LEAP:
            return True
        self.implausible += 1
        return False

    def adopt(self, fence: Fence, coordinator: str | None, now: float) -> bool:
        """Move to a newer epoch; True if `fence` was newer than the current one."""
        if fence <= self.fence:
            return False
        self.fence, self.coordinator, self.adopted_at = fence, coordinator, now
        self.ended = False
        return True

    def fall_back(self, fence: Fence, coordinator: str | None, now: float) -> None:
        """Leave an implausibly high epoch for the team's (lower) one."""
        self.fence, self.coordinator, self.adopted_at = fence, coordinator, now
        self.ended = False

    def next_fence(self, selector: str) -> Fence:
        return (min(self.fence[0] + 1, EPOCH_MAX), selector)


class AloneAbove:
    """Notices this robot alone far above every teammate's epoch for an election round."""

    def __init__(self) -> None:
        self._since: float | None = None

    def reset(self) -> None:
        self._since = None

    def due(self, mine: int, theirs: list[int], now: float) -> bool:
        """True when the fall-back is due (and restarts the watch)."""
        if not theirs or mine <= max(theirs) + EPOCH_LEAP:
            self._since = None
            return False
        if self._since is None:
            self._since = now
        if now - self._since <= ELECTION_ROUND:
            return False
        self._since = None
        return True


def selector_of(present: set[str]) -> str:
    return lowest(present)


def closest_to_ball(positions: Mapping[str, tuple[float, float]], ball: tuple[float, float]) -> str:
    """The robot nearest the ball; ties go to the lower id."""
    return min(positions, key=lambda r: (math.dist(positions[r], ball), robot_number(r), r))
