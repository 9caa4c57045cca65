"""A tiny team for brain tests: percepts built by hand, messages delivered at once
(or dropped, to model a partition or a lossy radio), everything in simulated time."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import TypeVar

from agents.cbr_attacker import CBRAttacker, Positioning
from bus.messages import BallPercept, CoordinationMessage, Message, Percept, RobotReport
from cbr.casebase import CaseBase
from cbr.fast import FastRetriever
from cbr.loader import cases_from_text

Point = tuple[float, float]
C = TypeVar("C", bound=CoordinationMessage)


def percept(
    robot: str,
    pose: tuple[float, float, float],
    ball: Point,
    *,
    tick: int,
    opponents: Sequence[Point] = (),
    holding: bool = False,
    trial: int = 1,
    ball_velocity: Point = (0.0, 0.0),
) -> Percept:
    return Percept(
        sender="sim",
        time=tick * 0.1,
        tick=tick,
        trial=trial,
        robot=robot,
        pose=pose,
        ball=BallPercept(ball[0], ball[1], ball_velocity[0], ball_velocity[1], True),
        holding_ball=holding,
        opponents=tuple(
            RobotReport(f"defend-{i + 1}", x, y, 0.0) for i, (x, y) in enumerate(opponents)
        ),
    )


PASS_CASE = """
[[case]]
id = "pass"
defending_goal = "yellow"
ball = [0, 0]
ball_scope = [700, 500]
[[case.role]]
offset = [-200, 0]
actions = [["get_ball"], ["pass_ball", 1]]
[[case.role]]
offset = [300, 900]
actions = [["receive_ball", 0], ["kick", "forward"]]
[[case.opponent]]
offset = [500, 0]
scope = [350, 350]

[[case]]
id = "alone"
defending_goal = "yellow"
ball = [0, 0]
ball_scope = [700, 500]
[[case.role]]
offset = [-200, 0]
actions = [["get_ball"], ["kick", "forward"]]
"""


# A shot from within a kick of the goal (the executor aims it where the goalie leaves the
# goal open).
SHOT_CASE = """
[[case]]
id = "shoot"
defending_goal = "yellow"
ball = [1500, 0]
ball_scope = [500, 800]
[[case.role]]
offset = [-200, 0]
actions = [["get_ball"], ["kick", "forward"]]
"""


def case_base(text: str = PASS_CASE) -> CaseBase:
    return CaseBase.from_authored(cases_from_text(text, "test.toml"))


@dataclass
class Team:
    """Two (or more) CBR attackers whose messages reach each other instantly."""

    brains: dict[str, CBRAttacker]
    log: list[Message] = field(default_factory=list)
    cut: set[frozenset[str]] = field(default_factory=set)  # pairs that cannot hear each other
    # (receiver, message) -> True to lose that delivery
    lose: Callable[[str, Message], bool] | None = None
    lost: list[tuple[str, Message]] = field(default_factory=list)
    tick: int = 0

    @staticmethod
    def of(
        names: Iterable[str] = ("attack-1", "attack-2"),
        base: CaseBase | None = None,
        positioning: Positioning = "dependent",
    ) -> Team:
        base = base or case_base()
        engine = FastRetriever(base)
        team = Team({n: CBRAttacker(n, base, engine, positioning=positioning) for n in names})
        for a in team.brains.values():
            for b in team.brains:
                if b != a.name:
                    a.on_liveliness(b, True)
        return team

    def deliver(self, sender: str, messages: Iterable[Message]) -> None:
        queue = [(sender, m) for m in messages]
        while queue:
            source, message = queue.pop(0)
            self.log.append(message)
            for name, brain in self.brains.items():
                if name == source or frozenset((name, source)) in self.cut:
                    continue
                if self.lose is not None and self.lose(name, message):
                    self.lost.append((name, message))
                    continue
                queue.extend((name, reply) for reply in brain.on_message(message))

    def step(
        self,
        poses: dict[str, tuple[float, float, float]],
        ball: Point,
        *,
        opponents: Sequence[Point] = (),
        holding: str | None = None,
        trial: int = 1,
        ball_velocity: Point = (0.0, 0.0),
        balls: dict[str, Point] | None = None,
    ) -> dict[str, object]:
        """One tick for every brain in `poses`: percept, command, messages, belief.
        `balls` gives some robots their own (noisy) sight of the ball."""
        self.tick += 1
        commands: dict[str, object] = {}
        for name, pose in poses.items():
            brain = self.brains[name]
            answer = brain.on_percept(
                percept(
                    name,
                    pose,
                    ball if balls is None else balls.get(name, ball),
                    tick=self.tick,
                    opponents=opponents,
                    holding=holding == name,
                    trial=trial,
                    ball_velocity=ball_velocity,
                )
            )
            commands[name] = answer.command
            self.deliver(name, answer.messages)
            belief = brain.belief()
            if belief is not None:
                self.deliver(name, [belief])
        return commands

    def begin(
        self, poses: dict[str, tuple[float, float, float]], ball: Point, **kw: object
    ) -> None:
        """The first two ticks: beliefs go round, then the selector elects."""
        self.step(poses, ball, **kw)  # type: ignore[arg-type]
        assert not self.log or all(not isinstance(m, CoordinationMessage) for m in self.log)
        self.step(poses, ball, **kw)  # type: ignore[arg-type]

    def sent(self, kind: type[C]) -> list[C]:
        return [m for m in self.log if isinstance(m, kind)]
