"""A robot's picture of its team: teammates' latest beliefs and who is present.

Presence is the union of the liveliness tokens the robot sees and the beliefs it heard
recently (DESIGN.md §5): a killed robot's token goes at once, a hung one's with its
lease, and a robot whose token we have not heard of yet still counts while it talks.
"""

from __future__ import annotations

from dataclasses import dataclass

from bus.messages import Belief

# A belief older than this (simulated seconds) no longer proves its robot is present.
BELIEF_FRESHNESS = 1.0


def robot_number(name: str) -> int:
    """The numeric id in a robot name (`attack-2` -> 2); names compare by it."""
    return int(name.rsplit("-", 1)[1])


def lowest(names: set[str] | list[str]) -> str:
    return min(names, key=lambda n: (robot_number(n), n))


@dataclass
class _Heard:
    belief: Belief
    at: float


class TeamView:
    def __init__(self, me: str) -> None:
        self.me = me
        self._heard: dict[str, _Heard] = {}
        self._alive: set[str] = set()

    def reset(self) -> None:
        """A new trial: forget beliefs (liveliness is about processes, it stays)."""
        self._heard.clear()

    def on_belief(self, belief: Belief, now: float) -> None:
        if belief.robot != self.me:
            self._heard[belief.robot] = _Heard(belief, now)

    def on_liveliness(self, robot: str, alive: bool) -> None:
        if robot == self.me:
            return
        if alive:
            self._alive.add(robot)
        else:
            self._alive.discard(robot)
            # A vanished token outweighs the robot's last words.
            self._heard.pop(robot, None)

    def present(self, now: float) -> set[str]:
        fresh = {r for r, h in self._heard.items() if now - h.at <= BELIEF_FRESHNESS}
        return {self.me} | self._alive | fresh

    def belief(self, robot: str, now: float) -> Belief | None:
        heard = self._heard.get(robot)
        if heard is None or now - heard.at > BELIEF_FRESHNESS:
            return None
        return heard.belief

    def teammates(self, now: float) -> list[Belief]:
        """Fresh beliefs of the present teammates, by name."""
        present = self.present(now)
        return [
            h.belief
            for r, h in sorted(self._heard.items())
            if r in present and now - h.at <= BELIEF_FRESHNESS
        ]
