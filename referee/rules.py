"""How a trial ends and what it counts (paper §6.1.3), from the simulator's events alone.

Outcomes: goal (the ball enters the attacked goal); close (out over that goal's end line
at most CLOSE_MARGIN outside a post); block (the goalie touches, grabs or kicks the
ball); out (any other crossing of a field line, an own goal included); timeout (none of
these within the trial's limit of simulated time). Defender ball possession counts the
times the defender touched or kicked the ball. Contacts less than SAME_CONTACT apart are
one possession (a robot pushing a ball touches it many times), and touching a ball that
an attacker holds is not possessing it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Final, Literal

from bus.messages import SimEvent
from field_sim.geometry import CLOSE_MARGIN, GOAL_HALF_WIDTH, Goal

Outcome = Literal["goal", "close", "block", "out", "timeout"]
OUTCOMES: Final[tuple[Outcome, ...]] = ("goal", "close", "block", "out", "timeout")
TRIAL_TIMEOUT: Final = 60.0
DEFENDER: Final = "defend-1"
GOALIE: Final = "defend-2"
# Defender contacts closer together than this are one possession.
SAME_CONTACT: Final = 1.0


def classify_exit(event: SimEvent, attacking: Goal) -> Outcome | None:
    """The outcome an event ends the trial with, or None if the trial goes on."""
    if event.kind == "goalie_touch":
        return "block"
    if event.kind == "goal":
        return "goal" if event.goal == attacking else "out"
    if event.kind == "out":
        over_attacked_line = event.goal == attacking
        if over_attacked_line and abs(event.y) <= GOAL_HALF_WIDTH + CLOSE_MARGIN:
            return "close"
        return "out"
    return None


@dataclass
class TrialJudge:
    """Watches one trial's events; `outcome` is set once the trial has ended."""

    attacking: Goal = "cyan"
    timeout: float = TRIAL_TIMEOUT
    outcome: Outcome | None = None
    ended_at: float | None = None
    defender_possession: int = 0
    touches: dict[str, int] = field(default_factory=dict)
    holder: str | None = None
    _last_defender_touch: float | None = None

    def observe(self, event: SimEvent) -> Outcome | None:
        """Feed one event (in order); returns the outcome when this event ends the trial."""
        if self.outcome is not None:
            return None
        robot = event.robot
        if robot is not None and event.kind in ("touch", "kick", "grab"):
            if event.kind == "touch":
                self.touches[robot] = self.touches.get(robot, 0) + 1
            # A touch of a ball an attacker holds is no possession; taking it (grab) is.
            free = self.holder in (None, DEFENDER) or event.kind == "grab"
            if robot == DEFENDER and free:
                self._count_defender(event.time)
        if event.kind == "grab":
            self.holder = robot
        elif event.kind in ("kick", "release") and robot == self.holder:
            self.holder = None
        outcome = classify_exit(event, self.attacking)
        if outcome is not None:
            self.outcome, self.ended_at = outcome, event.time
        return outcome

    def tick(self, now: float) -> Outcome | None:
        """Call with the simulated time; ends the trial as a timeout past the limit."""
        if self.outcome is None and now >= self.timeout:
            self.outcome, self.ended_at = "timeout", now
            return "timeout"
        return None

    def _count_defender(self, now: float) -> None:
        last = self._last_defender_touch
        if last is None or now - last > SAME_CONTACT:
            self.defender_possession += 1
        self._last_defender_touch = now
