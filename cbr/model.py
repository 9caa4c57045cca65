"""What a case is: problem, solution and scope (paper §3), with geometry relative to the ball.

A `Case` is immutable and fully derived: its ball path is computed from its gameplay when
the case is loaded (see `cbr.gameplay`), so the trajectories always describe the kicks
the solution makes, with the kick table of `field_sim.geometry`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from field_sim.geometry import Goal, Segment

Vec = tuple[float, float]

ActionName = Literal[
    "get_ball", "kick", "pass_ball", "receive_ball", "go_to", "turn", "wait", "dribble"
]
ACTION_NAMES: tuple[ActionName, ...] = (
    "get_ball", "kick", "pass_ball", "receive_ball", "go_to", "turn", "wait", "dribble",
)  # fmt: skip

ArgValue = str | int | float


@dataclass(frozen=True)
class Action:
    """One step of a robot's sequence, e.g. `kick("forward")` or `pass_ball(1)`.

    Arguments by action: kick (type: forward, left or right); pass_ball (receiver role);
    receive_ball (passer role); go_to and dribble (dx, dy relative to the case's ball);
    turn (a global heading in degrees, or dx, dy of a point to face); get_ball, wait: none.
    """

    name: ActionName
    args: tuple[ArgValue, ...] = ()

    def as_list(self) -> list[ArgValue]:
        return [self.name, *self.args]

    def __str__(self) -> str:
        return f"{self.name}({', '.join(str(a) for a in self.args)})"


@dataclass(frozen=True)
class OpponentRegion:
    """An elliptic region where the case expects an opponent (paper §3.3), ball-relative."""

    offset: Vec
    scope: Vec


@dataclass(frozen=True)
class Case:
    """case = (P, A, K). Role 0 is the reference robot; `robots[i]` is role i's offset."""

    id: str
    source: str
    defending_goal: Goal
    ball: Vec
    ball_scope: Vec
    robots: tuple[Vec, ...]
    actions: tuple[tuple[Action, ...], ...]
    opponents: tuple[OpponentRegion, ...]
    ball_path: tuple[Segment, ...]
    description: str = ""
    # For each ball_path segment, the (role, action index) of the kick or pass that makes it.
    kickers: tuple[tuple[int, int], ...] = ()

    @property
    def teammates(self) -> int:
        """Number of robots in the solution (the paper's ranking criterion)."""
        return len(self.robots)

    def segment_of(self, role: int, action_index: int) -> Segment | None:
        """The trajectory that role's action (a kick or a pass) sends the ball along."""
        for segment, kicker in zip(self.ball_path, self.kickers, strict=False):
            if kicker == (role, action_index):
                return segment
        return None

    @property
    def getter_role(self) -> int:
        """The role whose first action is get_ball; dependent positioning waits for it."""
        return next(i for i, seq in enumerate(self.actions) if seq and seq[0].name == "get_ball")


@dataclass(frozen=True)
class Problem:
    """The state of the game to solve, in global coordinates.

    `team` holds the team's robots that may play a case (the goalie excluded), by id.
    """

    defending_goal: Goal
    ball: Vec
    team: tuple[tuple[str, Vec], ...]
    opponents: tuple[Vec, ...] = ()

    @staticmethod
    def of(
        defending_goal: Goal,
        ball: Vec,
        team: dict[str, Vec],
        opponents: list[Vec] | tuple[Vec, ...] = (),
    ) -> Problem:
        return Problem(defending_goal, ball, tuple(sorted(team.items())), tuple(opponents))
