"""A robot's picture of its team: teammates' latest beliefs and who is present.

For coordination a teammate is present only while its beliefs keep coming (DESIGN.md §5):
one whose latest belief is more than `SILENCE` old is gone, whatever its liveliness token
says (a message-layer partition leaves tokens visible), and a vanished token removes it at
once. A token whose robot has not spoken in this trial makes it *expected*: the selector
waits a little for its first belief before electing without it.

Beliefs are aged by the simulated time they carry, not by when they arrived (a time far
ahead of ours is garbage and counts as its arrival). A belief of an older trial is
ignored. So is everything an older incarnation of a teammate says once a
newer one was heard (`admits`): a paused process and its restarted successor must not both
speak for the robot.
"""

from __future__ import annotations

from dataclasses import dataclass

from bus.membership import is_ordered, newer
from bus.messages import Belief

# Simulated seconds without a belief after which a teammate is gone for coordination.
SILENCE = 0.5
BELIEF_FRESHNESS = SILENCE
# Simulated times are sums of physics steps: 0.5 s apart may compute as 0.5000000001.
_EPSILON = 1e-6


def robot_number(name: str) -> int:
    """The numeric id in a robot name (`attack-2` -> 2); names compare by it."""
    return int(name.rsplit("-", 1)[1])


def lowest(names: set[str] | list[str]) -> str:
    return min(names, key=lambda n: (robot_number(n), n))


@dataclass
class _Heard:
    belief: Belief
    at: float  # the belief's simulated time (its arrival, if that time is absurd)


class TeamView:
    def __init__(self, me: str) -> None:
        self.me = me
        self._heard: dict[str, _Heard] = {}
        self._alive: set[str] = set()
        self._incarnation: dict[str, str] = {}
        self._trial: int | None = None
        self.ignored = 0  # beliefs and messages of an older incarnation or trial
        self.heard_anyone = False  # a teammate's token or belief, ever

    def reset(self, trial: int | None = None) -> None:
        """A new trial: forget other trials' beliefs (liveliness and incarnations are about
        processes: they stay)."""
        self._trial = trial
        self._heard = {r: h for r, h in self._heard.items() if h.belief.trial == trial}

    def admits(self, robot: str, incarnation: str) -> bool:
        """False for a message of an incarnation of `robot` older than one already heard."""
        if not incarnation:
            return True  # not said: nothing to compare
        seen = self._incarnation.get(robot)
        if seen is not None and newer(seen, incarnation):
            self.ignored += 1
            return False
        if seen is None or newer(incarnation, seen) or not is_ordered(seen):
            if seen is not None and seen != incarnation:
                self._heard.pop(robot, None)  # a new process: the old one's words are void
            self._incarnation[robot] = incarnation
        return True

    def on_belief(self, belief: Belief, now: float) -> bool:
        """Keep `belief` (heard at simulated `now`); False if it is ignored."""
        robot = belief.robot
        if robot == self.me:
            return False
        if self._trial is not None and belief.trial < self._trial:
            self.ignored += 1
            return False
        if not self.admits(robot, belief.incarnation):
            return False
        heard = self._heard.get(robot)
        if (
            heard is not None
            and heard.belief.trial == belief.trial
            and belief.time < heard.belief.time
        ):
            return False  # overtaken by a newer one (a late or repeated delivery)
        # A teammate's tick may come a little before ours; a time far ahead is garbage.
        at = belief.time if belief.time <= now + SILENCE else now
        self._heard[robot] = _Heard(belief, at)
        self.heard_anyone = True
        return True

    def on_liveliness(self, robot: str, alive: bool) -> None:
        if robot == self.me:
            return
        if alive:
            self._alive.add(robot)
            self.heard_anyone = True
        else:
            self._alive.discard(robot)
            # A vanished token outweighs the robot's last words.
            self._heard.pop(robot, None)

    def _fresh(self, heard: _Heard, now: float) -> bool:
        return now - heard.at <= SILENCE + _EPSILON

    def present(self, now: float) -> set[str]:
        """This robot and every teammate whose beliefs keep coming."""
        return {self.me} | {r for r, h in self._heard.items() if self._fresh(h, now)}

    def lately(self, now: float, within: float) -> set[str]:
        """Teammates whose token is up and whose last belief is at most `within` old."""
        return {
            r
            for r, h in self._heard.items()
            if r in self._alive and now - h.at <= within + _EPSILON
        }

    def heard_since(self, since: float) -> set[str]:
        """Teammates with a belief made at or after simulated `since`."""
        return {r for r, h in self._heard.items() if h.at >= since - _EPSILON}

    def expected(self) -> set[str]:
        """Teammates whose token is up but who have not spoken in this trial."""
        return self._alive - set(self._heard)

    def belief(self, robot: str, now: float) -> Belief | None:
        heard = self._heard.get(robot)
        if heard is None or not self._fresh(heard, now):
            return None
        return heard.belief

    def teammates(self, now: float) -> list[Belief]:
        """Fresh beliefs of the present teammates, by name."""
        return [h.belief for _, h in sorted(self._heard.items()) if self._fresh(h, now)]
