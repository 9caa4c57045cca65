"""Repair: the team converges on shared state instead of hoping each message arrives.

Every coordination message is sent once, and a radio loses some. Rather than acknowledge
and retransmit each, every belief (published every tick, `bus.messages.Belief`) states
where its robot stands in the protocol, and two rules mend what a lost message broke by the
next belief that gets through:

- Implied messages (`implied_by`). What a teammate's belief says it did in its epoch
  stands for the messages it sent then: its coordinator for the CoordinatorElected, `ready`
  for Ready, `passed` for PassMade, `done` for SequenceDone, `ended` for the EpochEnded or
  Abort. The brain handles them as it handles the real ones, whose handlers are idempotent,
  so hearing one twice, or both the message and its belief, changes nothing.
- Re-sending (`Resender`). The case itself is too big for every belief: the coordinator
  re-sends it, unchanged (same epoch), when a teammate's belief shows its epoch without the
  case or an older epoch (the case carries the epoch, so it repairs the election too), and
  the selector re-sends its election to a teammate still in an older epoch. Only on proof: a
  belief made after the message went out that lacks it, and newer than the belief that
  caused the last re-send to that robot; so at most once a tick, never without a loss. A
  belief that confirms is itself lost as often as the message, so silence counts too: once
  `CONFIRM_WITHIN` has passed since the message went out, each tick in which the latest
  belief still lacks it sends it again (a lost confirmation costs one needless copy).
- Copies. The case, which no belief can stand for, is published in `CASE_COPIES` copies
  each time it goes out (`agents.robot_core`): a robot that lacks it plays out of step
  with its case until a copy lands, and two copies a send make that wait rare enough that
  30 % loss no longer leaves a robot out of step for more than 300 ms.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Final

from agents.election import Election
from bus.messages import (
    Belief,
    CaseAssigned,
    CoordinationMessage,
    CoordinatorElected,
    EpochEnded,
    PassMade,
    Ready,
    SequenceDone,
)

# Simulated seconds after which a message that no belief has confirmed counts as lost: the
# receiver's next belief (one control period) and one for its way back.
CONFIRM_WITHIN: Final = 0.2 - 1e-6
# The case goes out in this many copies each time it is published (`RobotCore`): it is the
# one message no belief can stand for, sent about three times a trial, and a robot without
# it stands out of step with its case until a copy lands (at 30 % loss one case in 37 is
# lost three sends running; two copies a send make that one in 1 400).
CASE_COPIES: Final = 2


def implied_by(belief: Belief) -> list[CoordinationMessage]:
    """The coordination messages `belief` stands for, in the order they were sent."""
    robot, time, epoch, selector = belief.robot, belief.time, belief.epoch, belief.selector
    incarnation = belief.incarnation
    implied: list[CoordinationMessage] = []
    if belief.coordinator:
        implied.append(
            CoordinatorElected(
                robot,
                time,
                epoch,
                selector,
                incarnation=incarnation,
                coordinator=belief.coordinator,
            )
        )
    if belief.ready:
        implied.append(Ready(robot, time, epoch, selector, incarnation=incarnation, robot=robot))
    if belief.passed is not None:
        receiver, target = belief.passed.receiver, belief.passed.target
        implied.append(
            PassMade(
                robot,
                time,
                epoch,
                selector,
                incarnation=incarnation,
                passer=robot,
                receiver=receiver,
                target=target,
            )
        )
    if belief.done:
        implied.append(
            SequenceDone(robot, time, epoch, selector, incarnation=incarnation, robot=robot)
        )
    if belief.ended:
        implied.append(EpochEnded(robot, time, epoch, selector, incarnation=incarnation))
    return implied


@dataclass
class Resender:
    """The messages this robot sent in its epoch, and what it re-sent for whom."""

    elected: CoordinatorElected | None = None
    case: CaseAssigned | None = None
    resent: int = 0
    _answered: dict[str, float] = field(default_factory=dict)

    def reset(self) -> None:
        self.elected = self.case = None
        self._answered.clear()

    def sent(self, message: CoordinationMessage) -> None:
        if isinstance(message, CoordinatorElected):
            self.elected = message
            self.case = None
        elif isinstance(message, CaseAssigned):
            self.case = message

    def due(
        self, election: Election, beliefs: list[Belief], now: float
    ) -> list[CoordinationMessage]:
        """What to send again this tick (at simulated `now`) for the teammates' latest
        beliefs."""
        fence = election.fence
        elected = self.elected if self.elected and self.elected.fence == fence else None
        case = self.case if self.case and self.case.fence == fence else None
        if election.ended or (elected is None and case is None):
            return []
        out: list[CoordinationMessage] = []
        for belief in beliefs:
            answered = belief.time <= self._answered.get(belief.robot, -1.0)
            behind = belief.fence < fence
            lacks = (
                case is not None
                and belief.fence == fence
                and not belief.ended
                and belief.case_id != case.case_id
            )
            message: CoordinationMessage | None = None
            if case is not None and (behind or lacks):
                message = case
            elif elected is not None and behind:
                message = elected
            if message is None:
                continue
            unconfirmed = now - message.time >= CONFIRM_WITHIN
            if (answered or belief.time <= message.time) and not unconfirmed:
                # Made in the tick the message went out, most likely before it came (or
                # already answered), and a confirmation may still be on its way: no proof
                # of a loss. (Sending again on such a belief would halve the time a robot
                # is out of step after a loss, at the price of sending every case twice
                # when nothing is lost; measured, README "Robots and coordination".)
                continue
            self._answered[belief.robot] = max(belief.time, self._answered.get(belief.robot, -1))
            if message not in out:
                out.append(message)
        self.resent += len(out)
        return out
