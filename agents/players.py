"""The brains without case-based reasoning: the reactive attacker, defender and goalie."""

from __future__ import annotations

from agents.brain import Tick, belief_of
from agents.opponents import RegionKeeper, defender, goalie
from agents.reactive import Mate, ReactivePlayer
from agents.skills import View
from agents.team import TeamView
from bus.messages import Belief, Message, Percept, Team
from field_sim.geometry import BALL_DECELERATION, Goal
from field_sim.profile import WorldProfile, default_profile


class ReactiveAttacker:
    """A CMDash'06-style attacker (paper §6): possession announced in its belief."""

    def __init__(
        self, name: str, defending: Goal = "yellow", carpet: float = BALL_DECELERATION
    ) -> None:
        """`carpet`: as the CBR attacker's."""
        self.name = name
        self.team: Team = "attack"
        self.carpet = carpet
        self.player = ReactivePlayer(defending, name=name)
        self.mates = TeamView(name)
        self._percept: Percept | None = None
        self._trial: int | None = None

    def on_percept(self, percept: Percept) -> Tick:
        if percept.trial != self._trial:
            self._trial = percept.trial
            self.player.reset()
            self.mates.reset()
        self._percept = percept
        view = View.of(percept, self.carpet)
        if not percept.playing:
            return Tick(view.command("stop"))
        mates = [
            Mate(b.robot, (b.pose[0], b.pose[1]), b.has_ball)
            for b in self.mates.teammates(percept.time)
        ]
        opponents = [(o.x, o.y) for o in percept.opponents]
        return Tick(self.player.act(view, mates, opponents))

    def on_message(self, message: Message) -> list[Message]:
        if isinstance(message, Belief) and self._percept is not None:
            self.mates.on_belief(message, self._percept.time)
        return []

    def on_liveliness(self, robot: str, alive: bool) -> list[Message]:
        self.mates.on_liveliness(robot, alive)
        return []

    def belief(self) -> Belief | None:
        return belief_of(self._percept, "REACTIVE", backups=self.player.backups)


class Keeper:
    """The defender or the goalie: a RegionKeeper in a robot's body, playing the world
    profile's rules for its role (default: `paper`)."""

    def __init__(
        self, name: str, role: str, defending: Goal = "cyan", profile: WorldProfile | None = None
    ) -> None:
        self.name = name
        self.team: Team = "defend"
        rules = profile if profile is not None else default_profile()
        self.keeper: RegionKeeper = (
            goalie(defending, rules.goalie)
            if role == "goalie"
            else defender(defending, rules.defender)
        )
        self.role = role
        self.carpet = rules.ball_deceleration
        self._percept: Percept | None = None

    def on_percept(self, percept: Percept) -> Tick:
        self._percept = percept
        view = View.of(percept, self.carpet)
        if not percept.playing:
            return Tick(view.command("stop"))
        opponents = [(o.x, o.y) for o in percept.opponents]
        return Tick(self.keeper.act(view, opponents))

    def on_message(self, message: Message) -> list[Message]:
        return []

    def on_liveliness(self, robot: str, alive: bool) -> list[Message]:
        return []

    def belief(self) -> Belief | None:
        return belief_of(self._percept, self.role.upper())
