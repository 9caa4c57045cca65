"""Who a robot process is (its command line, checked) and the brain that plays it."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from agents.brain import Brain
from agents.cbr_attacker import CBRAttacker, Positioning
from agents.players import Keeper, ReactiveAttacker
from bus.messages import Team, robot_name
from cbr.casebase import CaseBase
from cbr.retrieval import Retriever
from field_sim.profile import WorldProfile, default_profile

Role = Literal["attacker", "defender", "goalie"]
Approach = Literal["cbr", "reactive"]
ROLES_OF_TEAM: dict[Team, tuple[Role, ...]] = {
    "attack": ("attacker",),
    "defend": ("defender", "goalie"),
}
DEFAULT_MATCH = "local"


class RobotProcessError(Exception):
    """A robot that cannot be started as asked (flags that do not fit together)."""


@dataclass(frozen=True)
class RobotSpec:
    """Who this process is: the command line, checked."""

    robot_id: int
    team: Team
    role: Role
    approach: Approach = "cbr"
    positioning: Positioning = "dependent"
    match: str = DEFAULT_MATCH

    def __post_init__(self) -> None:
        if self.robot_id < 1:
            raise RobotProcessError(f"robot id must be a positive integer, got {self.robot_id}")
        if self.role not in ROLES_OF_TEAM[self.team]:
            allowed = " or ".join(ROLES_OF_TEAM[self.team])
            raise RobotProcessError(f"a robot of team {self.team} plays {allowed}, not {self.role}")

    @property
    def name(self) -> str:
        return robot_name(self.team, self.robot_id)

    @property
    def plays_cbr(self) -> bool:
        return self.role == "attacker" and self.approach == "cbr"

    def describe(self) -> str:
        if self.role != "attacker":
            return self.role
        if self.approach == "cbr":
            return f"cbr, {self.positioning}"
        return self.approach


def build_brain(
    spec: RobotSpec,
    case_base: CaseBase | None = None,
    profile: WorldProfile | None = None,
    retriever: Retriever | None = None,
) -> Brain:
    """The brain `spec` asks for; a CBR attacker retrieves from `case_base` (default:
    packaged) with `retriever` (default: a fast engine over it); a defender or goalie plays
    `profile`'s rules (default: `paper`), and the attackers are calibrated to its carpet."""
    if spec.role != "attacker":
        return Keeper(spec.name, spec.role, profile=profile)
    carpet = (profile if profile is not None else default_profile()).ball_deceleration
    if spec.approach == "reactive":
        return ReactiveAttacker(spec.name, carpet=carpet)
    base = case_base if case_base is not None else CaseBase.load()
    if retriever is None:
        from cbr.fast import FastRetriever

        retriever = FastRetriever(base)
    return CBRAttacker(spec.name, base, retriever, positioning=spec.positioning, carpet=carpet)


def load_case_base(paths: tuple[Path, ...]) -> CaseBase:
    """The case base from `paths` (the packaged one if empty); CaseFileError if bad."""
    return CaseBase.load(list(paths) if paths else None)
