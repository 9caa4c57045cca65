"""How a trial ends and what it counts (paper §6.1.3), from the simulator's events alone.

A trial ends as the paper's do (§6.1): the ball enters a goal, goes out, or the goalie
touches it. Outcomes: goal (the ball enters the attacked goal); close (out over that goal's
end line at most CLOSE_MARGIN outside a post); block (the goalie touches, grabs or kicks the
ball); out (any other crossing of a field line, an own goal included). A trial still running
at the world profile's safety limit (SAFETY_LIMIT simulated seconds by default) is stopped
and recorded apart as *unfinished*: it is no outcome of the paper's, only the net that keeps
a run from hanging.

Defender ball possession counts the times the defender touched or kicked the ball, by one
of two rules, both always counted: "window" — contacts less than `window` seconds apart
are one possession (a robot pushing a ball touches it many times; one holding it touches it
all along, so the kick that ends a hold is the grab's possession); "turnover" — one
possession each time the defender touches the ball after an attacker last played it (grabbed
or kicked it), or first: bumps between the two while nobody plays the ball are one. A touch
of a ball that an attacker holds is no possession under either rule; taking it is.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Final, Literal

from bus.messages import SimEvent
from field_sim.geometry import CLOSE_MARGIN, GOAL_HALF_WIDTH, Goal

Outcome = Literal["goal", "close", "block", "out", "unfinished"]
OUTCOMES: Final[tuple[Outcome, ...]] = ("goal", "close", "block", "out", "unfinished")
# What an older database calls an unfinished trial (the 60 s limit of schema 1 and 2 runs).
LEGACY_OUTCOMES: Final[dict[str, Outcome]] = {"timeout": "unfinished"}
PossessionRule = Literal["window", "turnover"]
POSSESSION_RULES: Final[tuple[PossessionRule, ...]] = ("window", "turnover")
# The `paper` profile's safety limit (field_sim/profiles/paper.toml, trial.safety_limit).
SAFETY_LIMIT: Final = 300.0
TRIAL_TIMEOUT: Final = SAFETY_LIMIT
DEFENDER: Final = "defend-1"
GOALIE: Final = "defend-2"
# Defender contacts closer together than this are one possession (the "window" rule).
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
    """Watches one trial's events; `outcome` is set once the trial has ended.

    `timeout` is the safety limit; `possession` picks the rule `defender_possession`
    reports (both are counted: `possession_counts`)."""

    attacking: Goal = "cyan"
    timeout: float = SAFETY_LIMIT
    possession: PossessionRule = "window"
    window: float = SAME_CONTACT
    outcome: Outcome | None = None
    ended_at: float | None = None
    touches: dict[str, int] = field(default_factory=dict)
    holder: str | None = None
    # Whether the defender has had the ball since an attacker last played it (turnover rule).
    defender_had_it: bool = False
    by_window: int = 0
    by_turnover: int = 0
    _last_defender_touch: float | None = None

    def __post_init__(self) -> None:
        if self.possession not in POSSESSION_RULES:
            raise ValueError(f"possession rule must be window or turnover, not {self.possession!r}")

    @property
    def defender_possession(self) -> int:
        return self.by_window if self.possession == "window" else self.by_turnover

    @property
    def possession_counts(self) -> dict[str, int]:
        return {"window": self.by_window, "turnover": self.by_turnover}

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
                self._count_defender(event.time, holding=self.holder == DEFENDER)
            elif robot != DEFENDER and robot != GOALIE and event.kind in ("kick", "grab"):
                self.defender_had_it = False
        if event.kind == "grab":
            self.holder = robot
        elif event.kind in ("kick", "release") and robot == self.holder:
            self.holder = None
        outcome = classify_exit(event, self.attacking)
        if outcome is not None:
            self.outcome, self.ended_at = outcome, event.time
        return outcome

    def tick(self, now: float) -> Outcome | None:
        """Call with the simulated time; stops the trial as unfinished at the safety limit."""
        if self.outcome is None and now >= self.timeout:
            self.outcome, self.ended_at = "unfinished", now
            return "unfinished"
        return None

    def _count_defender(self, now: float, *, holding: bool) -> None:
        """A defender contact at `now`; `holding`: it ends (or comes during) the defender's
        hold of the ball, which is one contact from the grab on, however long it lasts."""
        last = self._last_defender_touch
        if not holding and (last is None or now - last > self.window):
            self.by_window += 1
        self._last_defender_touch = now
        if not self.defender_had_it:
            self.by_turnover += 1
            self.defender_had_it = True
