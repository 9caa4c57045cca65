"""Every message that crosses the bus, declared once as a frozen dataclass.

A message is a msgpack map on the wire: `{"v": SCHEMA_VERSION, "type": TYPE, ...fields}`
(see `bus.codec`). Every message carries its `sender` and the simulated `time` in seconds.

Robot names on the bus are `"<team>-<id>"`: the attackers are `attack-1` (A) and
`attack-2` (B), the defender `defend-1` and the goalie `defend-2` (see `robot_name`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Annotated, ClassVar, Final, Literal

SCHEMA_VERSION = 1


@dataclass(frozen=True)
class Bound:
    """The values a number on the wire may take, both ends included: the codec refuses any
    other (and a float that is not finite) with a `bad_value` error naming the field.

    Declared once, on the field's type (`epoch: Epoch`): a counter that no legitimate run can
    reach is a garbage or hostile message, and refusing it at the edge keeps one message from
    wedging every receiver (an epoch of 2**64 - 1 would overflow msgpack at the next election).
    """

    low: float
    high: float


# Epochs advance by one per election, ticks by one per 0.1 s: 2**31 of either is decades.
EPOCH_MAX: Final = 2**31 - 1
Epoch = Annotated[int, Bound(0, EPOCH_MAX)]
Tick = Annotated[int, Bound(0, 2**31 - 1)]
TrialId = Annotated[int, Bound(0, 2**31 - 1)]
Seed = Annotated[int, Bound(0, 2**64 - 1)]
Count = Annotated[int, Bound(0, 10**6 - 1)]
# Simulated seconds: a trial lasts a minute, a match of thousands of trials far below 10**7.
Seconds = Annotated[float, Bound(0.0, 1e7)]
# The carpet is 6 m by 4 m: a position or speed beyond 100 m (per second) is garbage.
Millimetres = Annotated[float, Bound(-1e5, 1e5)]
MmPerSecond = Annotated[float, Bound(-1e5, 1e5)]
Radians = Annotated[float, Bound(-1e3, 1e3)]

Team = Literal["attack", "defend"]
TEAMS: tuple[Team, Team] = ("attack", "defend")


def robot_name(team: Team, robot_id: int) -> str:
    return f"{team}-{robot_id}"


@dataclass(frozen=True)
class Message:
    """Base of every bus message; subclasses set TYPE, a name unique on the wire."""

    TYPE: ClassVar[str] = ""
    sender: str
    time: Seconds


# --- simulator ------------------------------------------------------------------------

MotorAction = Literal["walk", "goto", "grab", "release", "kick", "stop"]


@dataclass(frozen=True)
class MotorCommand(Message):
    """What one robot asks its body to do during control tick `tick`.

    walk: body-frame rates (vx forward, vy left, omega counter-clockwise), clipped to the
    robot's limits. goto: walk towards the global pose `target` (x, y, theta); `believed` is
    the pose (x, y, theta) the robot believed it had when it chose `target`. A body only
    knows where the target lies from where it thinks it stands, so the world walks the
    robot to the target's offset from `believed`, taken from its true pose: a localisation
    error becomes a motion error, as on a real robot. Without `believed` (a scripted robot,
    an older sender) the robot walks to `target` itself.
    kick: `kick` names a geometry.KICKS entry; a pass gives `kick_distance`.
    """

    TYPE: ClassVar[str] = "cmd"
    tick: Tick
    action: MotorAction
    vx: float = 0.0
    vy: float = 0.0
    omega: float = 0.0
    target: tuple[float, float, float] | None = None
    believed: tuple[Millimetres, Millimetres, Radians] | None = None
    kick: str | None = None
    kick_distance: float | None = None


@dataclass(frozen=True)
class BallPercept:
    x: Millimetres
    y: Millimetres
    vx: MmPerSecond
    vy: MmPerSecond
    seen: bool
    age: Seconds = 0.0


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
    tick: Tick
    trial: TrialId
    robot: str
    pose: tuple[float, float, float]
    ball: BallPercept
    holding_ball: bool
    opponents: tuple[RobotReport, ...] = ()
    playing: bool = True


SimEventKind = Literal[
    "touch",
    "kick",
    "grab",
    "grab_failed",
    "release",
    "out",
    "goal",
    "goalie_touch",
    "reset",
    "start",
    "stop",
]


@dataclass(frozen=True)
class SimEvent(Message):
    """Something that happened in the world; the referee classifies trials from these.

    `robot` names who touched, kicked or grabbed; `x`, `y` is where (for `out`, where the
    ball crossed the line); `goal` names the goal of a `goal` event or the end line crossed
    by an `out`; `detail` carries the kick type and the like.
    """

    TYPE: ClassVar[str] = "event"
    tick: Tick
    trial: TrialId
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
    """The referee's orders: reset the world to `scenario` with `seed`, start, stop.

    `trial` is the trial's id on the bus; `number` its place in the run (0, 1, ...), which
    fault plans name trials by (-1: not said)."""

    TYPE: ClassVar[str] = "control"
    command: ControlCommand
    trial: TrialId
    seed: Seed = 0
    scenario: ScenarioSpec | None = None
    approach: str = ""
    number: Annotated[int, Bound(-1, 2**31 - 1)] = -1


@dataclass(frozen=True)
class SimStatus(Message):
    """The simulator's heartbeat, once per tick: which trial, which tick, who it waits for."""

    TYPE: ClassVar[str] = "sim_status"
    tick: Tick
    trial: TrialId
    playing: bool
    clock: str
    robots: tuple[str, ...] = field(default_factory=tuple)
    # Lockstep: the robots whose command for the previous tick had not come by the timeout.
    missed: tuple[str, ...] = field(default_factory=tuple)


@dataclass(frozen=True)
class WorldFrame(Message):
    """The true world at the start of tick `tick`, on `sim/trace`: what the referee's trial
    trace and the live view draw (never a robot's input: robots see only their percepts).

    `poses` is flat, three numbers per robot in `robots` order (x, y, theta), so a frame
    costs one array on the wire rather than a map per robot; `holder` is the robot holding
    the ball, if any."""

    TYPE: ClassVar[str] = "frame"
    tick: Tick
    trial: TrialId
    robots: tuple[str, ...]
    poses: tuple[float, ...]
    ball: tuple[Millimetres, Millimetres]
    holder: str | None = None
    playing: bool = True


# --- team: beliefs and coordination (DESIGN.md §5) ----------------------------------------


@dataclass(frozen=True)
class PassNote:
    """A pass as its passer states it in its beliefs: to `receiver`, aimed at `target`."""

    receiver: str
    target: tuple[Millimetres, Millimetres]


@dataclass(frozen=True)
class Belief(Message):
    """What a robot believes and intends, published at every control tick.

    `robot` is the robot's name (`attack-1`); `pose` and `ball` are its estimates (`ball.age`
    says how old the ball's is); `backups` counts the reactive back-ups of this trial (paper
    Table 2).

    The rest states where the robot is in the coordination protocol, so that a teammate that
    missed a message is repaired from the next belief (DESIGN.md §5): its epoch and that
    epoch's `coordinator` ("" not known), the `case_id` it holds for the epoch (whether it
    plays in it or not), its `role` in it (None: not in the case), its FSM `state` and the
    executor's `step`, and what it did in the epoch: `ready` (reached its adapted position
    and said so), `passed` (the pass it made), `done` (finished its sequence). `ended` is the
    tombstone: the epoch ended or was aborted, as the robot knows it. `incarnation` is
    stamped by the robot process.
    """

    TYPE: ClassVar[str] = "belief"
    tick: Tick
    trial: TrialId
    robot: str
    pose: tuple[Millimetres, Millimetres, Radians]
    ball: BallPercept
    has_ball: bool
    state: str
    epoch: Epoch
    selector: str
    case_id: str | None = None
    backups: Count = 0
    incarnation: str = ""
    coordinator: str = ""
    role: Count | None = None
    step: Count = 0
    ready: bool = False
    passed: PassNote | None = None
    done: bool = False
    ended: bool = False

    @property
    def fence(self) -> tuple[int, str]:
        return (self.epoch, self.selector)


@dataclass(frozen=True)
class CoordinationMessage(Message):
    """Every coordination message carries its epoch: the pair (epoch, selector), ordered by
    number then selector name, so two selectors that briefly disagree never share one.
    `incarnation` is the sender's, stamped by the robot process ("" not said): a teammate
    ignores an incarnation older than one it has seen of that robot."""

    epoch: Epoch
    selector: str
    incarnation: str = field(default="", kw_only=True)

    @property
    def fence(self) -> tuple[int, str]:
        return (self.epoch, self.selector)


@dataclass(frozen=True)
class CoordinatorElected(CoordinationMessage):
    """The selector (the lowest present id) names the coordinator of a new epoch."""

    TYPE: ClassVar[str] = "elect"
    coordinator: str


@dataclass(frozen=True)
class RoleAssignment:
    robot: str
    role: Count
    x: Millimetres
    y: Millimetres


@dataclass(frozen=True)
class CaseAssigned(CoordinationMessage):
    """The coordinator's retrieved case: who plays which role, where, anchored at `ball`,
    the coordinator's ball estimate, whose standard deviation is `ball_sigma` (mm)."""

    TYPE: ClassVar[str] = "case"
    case_id: str
    ball: tuple[Millimetres, Millimetres]
    roles: tuple[RoleAssignment, ...]
    ball_sigma: Annotated[float, Bound(0.0, 1e5)] = 0.0


@dataclass(frozen=True)
class Ready(CoordinationMessage):
    """A robot of the case reached its adapted position (from the ball getter: execute)."""

    TYPE: ClassVar[str] = "ready"
    robot: str


@dataclass(frozen=True)
class PassMade(CoordinationMessage):
    """The passer kicked the ball towards `receiver`, aimed at `target`."""

    TYPE: ClassVar[str] = "pass"
    passer: str
    receiver: str
    target: tuple[Millimetres, Millimetres]


@dataclass(frozen=True)
class SequenceDone(CoordinationMessage):
    """A robot finished its action sequence and waits for the others (WAIT_END)."""

    TYPE: ClassVar[str] = "done"
    robot: str


@dataclass(frozen=True)
class EpochEnded(CoordinationMessage):
    """The coordinator heard every robot of the case finish: back to election."""

    TYPE: ClassVar[str] = "epoch_end"


@dataclass(frozen=True)
class Abort(CoordinationMessage):
    """A robot found the case no longer applicable: everyone back to election."""

    TYPE: ClassVar[str] = "abort"
    robot: str
    reason: str


# --- referee ------------------------------------------------------------------------------


@dataclass(frozen=True)
class TrialRecorded(Message):
    """The referee ended a trial and wrote it (on `referee/trial`): the trial's id on the
    bus (`trial`) and its row in the database (run, scenario, approach, number).
    `recorded` is False when the row was there already, so nothing was written."""

    TYPE: ClassVar[str] = "trial_recorded"
    trial: TrialId
    run: str
    scenario: str
    approach: str
    number: Annotated[int, Bound(0, 2**31 - 1)]
    outcome: str
    recorded: bool = True
