"""Every message that crosses the bus, declared once as a frozen dataclass.

A message is a msgpack map on the wire: `{"v": SCHEMA_VERSION, "type": TYPE, ...fields}`
(see `bus.codec`). Every message carries its `sender` and the simulated `time` in seconds.

Robot names on the bus are `"<team>-<id>"`: the attackers are `attack-1` (A) and
`attack-2` (B), the defender `defend-1` and the goalie `defend-2` (see `robot_name`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar, Literal

SCHEMA_VERSION = 1

Team = Literal["attack", "defend"]
TEAMS: tuple[Team, Team] = ("attack", "defend")


def robot_name(team: Team, robot_id: int) -> str:
    return f"{team}-{robot_id}"


@dataclass(frozen=True)
class Message:
    """Base of every bus message; subclasses set TYPE, a name unique on the wire."""

    TYPE: ClassVar[str] = ""
    sender: str
    time: float


# --- simulator ------------------------------------------------------------------------

MotorAction = Literal["walk", "goto", "grab", "release", "kick", "stop"]


@dataclass(frozen=True)
class MotorCommand(Message):
    """What one robot asks its body to do during control tick `tick`.

    walk: body-frame rates (vx forward, vy left, omega counter-clockwise), clipped to the
    robot's limits. goto: walk towards the global pose `target` (x, y, theta).
    kick: `kick` names a geometry.KICKS entry; a pass gives `kick_distance`.
    """

    TYPE: ClassVar[str] = "cmd"
    tick: int
    action: MotorAction
    vx: float = 0.0
    vy: float = 0.0
    omega: float = 0.0
    target: tuple[float, float, float] | None = None
    kick: str | None = None
    kick_distance: float | None = None


@dataclass(frozen=True)
class BallPercept:
    x: float
    y: float
    vx: float
    vy: float
    seen: bool
    age: float = 0.0


@dataclass(frozen=True)
class RobotReport:
    """Another robot's reported position (paper §6.3: opponents report their positions)."""

    name: str
    x: float
    y: float
    theta: float


@dataclass(frozen=True)
class Percept(Message):
    """One robot's view of the world at the start of control tick `tick`."""

    TYPE: ClassVar[str] = "percept"
    tick: int
    trial: int
    robot: str
    pose: tuple[float, float, float]
    ball: BallPercept
    holding_ball: bool
    opponents: tuple[RobotReport, ...] = ()
    playing: bool = True


SimEventKind = Literal[
    "touch", "kick", "grab", "grab_failed", "release", "out", "goal", "goalie_touch", "reset",
    "start", "stop",
]


@dataclass(frozen=True)
class SimEvent(Message):
    """Something that happened in the world; the referee classifies trials from these.

    `robot` names who touched, kicked or grabbed; `x`, `y` is where (for `out`, where the
    ball crossed the line); `goal` names the goal of a `goal` event or the end line crossed
    by an `out`; `detail` carries the kick type and the like.
    """

    TYPE: ClassVar[str] = "event"
    tick: int
    trial: int
    kind: SimEventKind
    robot: str | None = None
    x: float = 0.0
    y: float = 0.0
    goal: str | None = None
    detail: str = ""


@dataclass(frozen=True)
class StartPose:
    name: str
    x: float
    y: float
    theta: float


@dataclass(frozen=True)
class ScenarioSpec:
    """A trial's starting layout, sent whole so no process needs another's files."""

    name: str
    ball: tuple[float, float]
    robots: tuple[StartPose, ...]


ControlCommand = Literal["reset", "start", "stop"]


@dataclass(frozen=True)
class TrialControl(Message):
    """The referee's orders: reset the world to `scenario` with `seed`, start, stop."""

    TYPE: ClassVar[str] = "control"
    command: ControlCommand
    trial: int
    seed: int = 0
    scenario: ScenarioSpec | None = None
    approach: str = ""


@dataclass(frozen=True)
class SimStatus(Message):
    """The simulator's heartbeat, once per tick: which trial, which tick, who it waits for."""

    TYPE: ClassVar[str] = "sim_status"
    tick: int
    trial: int
    playing: bool
    clock: str
    robots: tuple[str, ...] = field(default_factory=tuple)
