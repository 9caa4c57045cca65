"""The selector's part of the election (paper §5; DESIGN.md §6): when the lowest present
robot starts a new epoch, and whom it names coordinator (the robot closest to the ball).

The selector elects only when the last epoch is over for everyone it can hear, and never in
a tick the last coordinator may still have acted in. Each wait is bounded by an election
round (`agents.election.ELECTION_ROUND`) or by the silence rules of `agents.team`:

- a teammate whose token is up but who fell silent only just now (`TAKEOVER_SILENCE`) is
  most likely losing beliefs, not gone: no epoch is started without it;
- a handover never shares a tick: after an EpochEnded, the next epoch starts in a tick after
  the one it was sent in; after a teammate's token drops, from the second percept on (the
  robot may have left, and acted, in the tick the first begins);
- a robot just started (and deaf so far) waits an election round: an epoch elected then
  would start again from 1 and clash with what its last incarnation announced;
- after an epoch ends, every fresh teammate's belief must be from after the end, and none
  may still claim to coordinate that epoch (`unsettled`), for at most an election round.
"""

from __future__ import annotations

import math

from agents.election import (
    COORDINATOR_SILENCE,
    ELECTION_ROUND,
    TAKEOVER_SILENCE,
    closest_to_ball,
    selector_of,
)
from agents.reuse import Coordination
from agents.skills import View
from agents.team import TeamView
from bus.messages import Belief, CoordinatorElected, EpochEnded
from field_sim.geometry import CONTROL_PERIOD


class Selector:
    """What `name` does as its team's selector, beside `protocol` (its coordination FSM)."""

    def __init__(self, name: str, mates: TeamView, protocol: Coordination) -> None:
        self.name = name
        self.mates = mates
        self.protocol = protocol
        # No election before this simulated time: the last coordinator's last tick.
        self.handover_after = -math.inf
        self.awake_since = 0.0  # simulated time this robot began to hear its team

    def reset(self, now: float) -> None:
        """A new trial at `now` (before the team view forgets the last one)."""
        if not self.mates.heard_anyone:
            self.awake_since = now
        self.handover_after = -math.inf

    def on_departure(self, last_percept: float) -> None:
        """A teammate's token dropped since the percept at `last_percept`."""
        self.handover_after = max(self.handover_after, last_percept + CONTROL_PERIOD)

    def on_epoch_end(self, message: EpochEnded) -> None:
        """An EpochEnded heard (a message, or a belief that implies it): the first word of
        our epoch's end dates the coordinator's last act."""
        election = self.protocol.election
        if message.fence == election.fence and not election.ended:
            self.handover_after = max(self.handover_after, message.time)

    def elect_if_due(self, view: View, present: set[str], beliefs: list[Belief]) -> None:
        """Start an epoch and name its coordinator, if this robot selects and one is due."""
        if selector_of(present) != self.name:
            return
        if self.mates.lately(view.time, TAKEOVER_SILENCE) - present:
            return  # a teammate, its token up, fell silent only just now
        protocol, election = self.protocol, self.protocol.election
        if view.time <= self.handover_after + 1e-6:
            return  # the last coordinator may have acted in this tick
        if self.mates.expected() and view.time - protocol.state_since < ELECTION_ROUND:
            return  # a teammate's token is up but its first belief has not come
        if not self.mates.heard_anyone and view.time - self.awake_since < ELECTION_ROUND:
            return  # just started, and deaf so far
        coordinator = election.coordinator
        stale = (
            coordinator is None
            or coordinator not in present
            or (
                view.time - election.adopted_at >= COORDINATOR_SILENCE
                and not self._holds_case(coordinator, beliefs)
            )
        )
        if not stale:
            return
        if view.time - protocol.state_since < ELECTION_ROUND and self.unsettled(
            beliefs, protocol.state_since
        ):
            return
        positions = {self.name: view.position}
        for belief in beliefs:
            positions[belief.robot] = (belief.pose[0], belief.pose[1])
        coordinator = closest_to_ball(positions, view.ball)
        election.adopt(election.next_fence(self.name), coordinator, view.time)
        protocol.send(CoordinatorElected, coordinator=coordinator)

    def unsettled(self, beliefs: list[Belief], since: float) -> bool:
        """Whether what a teammate does since the epoch ended (at `since`) is unknown or
        still in it: its last belief is older than that (one made since may say it has
        started an epoch of its own), or says it still coordinates our epoch or an older one
        (it has not heard the end). A new coordinator now could act beside it; after an
        election round the teammate is taken to be cut off."""
        fence = self.protocol.election.fence
        return any(
            b.time < since - 1e-6
            or (
                b.coordinator == b.robot
                and b.state != "INITIAL"
                and not b.ended
                and b.fence <= fence
            )
            for b in beliefs
        )

    def _holds_case(self, robot: str, beliefs: list[Belief]) -> bool:
        """Whether `robot`'s belief shows a case of our epoch (its re-send is on its way)."""
        fence = self.protocol.election.fence
        return any(
            b.robot == robot and b.fence == fence and b.case_id and not b.ended for b in beliefs
        )
