"""The simulated world: a deterministic, seeded core fed with motor commands (sans-I/O).

`reset(scenario, seed)` rebuilds the field from nothing, so the same scenario, seed and
commands give the same world bit for bit. `step(commands)` runs one control period: first
the one-shot actions (grab, release, kick) in robot order, then ten physics substeps in
which every robot walks at its clipped rates, the free ball slows on the carpet and a
held ball rides at its holder's chest (as part of the holder's body, see bodies.py).
Events come back in the order they happened.

A robot with no command in a tick keeps doing what it did (walking at the same rates or
going to the same target). A go-to that says where its robot believed it stood is laid
out from the robot's true pose once, as the world takes it (`motion.target_from_belief`).
Grab, release and kick are performed standing: after one of them the robot stands until
it is told to move.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import pymunk
from pymunk import _chipmunk_cffi

from bus.messages import (
    MotorCommand,
    Percept,
    RobotReport,
    ScenarioSpec,
    SimEvent,
    SimEventKind,
    WorldFrame,
    robot_name,
)
from field_sim import geometry
from field_sim.bodies import (
    COLLISION_BALL,
    COLLISION_ROBOT,
    RELEASE_GAP,
    PhysicalField,
    build_field,
    held_ball_shape,
)
from field_sim.errors import CommandError, FieldSimError
from field_sim.events import ball_crossing
from field_sim.geometry import STANDING, BodyRates, clip_rates, goto_rates
from field_sim.kick_model import KickModel
from field_sim.motion import command_problem, target_from_belief
from field_sim.percepts import SIMULATOR_NAME, NoiseModel, made, true_percept
from field_sim.profile import WorldProfile, default_profile
from field_sim.robots import SimRobot
from field_sim.scenarios import check_spec
from field_sim.snapshot import BodyState, WorldSnapshot, body_state

__all__ = ["BodyState", "FieldSimulator", "WorldSnapshot"]

SUBSTEPS_PER_TICK = round(geometry.CONTROL_PERIOD / geometry.PHYSICS_SUBSTEP)
# A pymunk Body's attributes go through a Python `__setattr__` (a typing mixin) and a
# Python property before Chipmunk: a turning robot's legs are set every substep (some forty
# times a tick), so the substeps call Chipmunk's functions on the body as pymunk's
# properties do (`Body._body`, pymunk 6 and 7). The same calls, bit for bit.
_CP: Any = _chipmunk_cffi.lib
GOALIE = robot_name("defend", 2)


class FieldSimulator:
    """The true world of one match, one trial at a time."""

    def __init__(
        self,
        *,
        profile: WorldProfile | None = None,
        grab_failure_probability: float | None = None,
        steal_probability: float | None = None,
        noise: NoiseModel | None = None,
        kick_model: KickModel | None = None,
    ) -> None:
        """The world of `profile` (default: `paper`); the keyword arguments after it
        override the profile's grab failure, steal probability and kick model."""
        profile = profile if profile is not None else default_profile()
        self.profile = profile
        if grab_failure_probability is None:
            grab_failure_probability = profile.grab.failure
        if steal_probability is None:
            steal_probability = profile.grab.steal
        for name, value in (
            ("grab_failure_probability", grab_failure_probability),
            ("steal_probability", steal_probability),
        ):
            if not 0.0 <= value <= 1.0:
                raise FieldSimError(f"{name} must be in [0, 1], got {value}")
        self._grab_failure_probability = grab_failure_probability
        self._grab_retry = profile.grab.retry
        self._hold_limit = profile.grab.hold_limit
        self._held_since = 0.0
        # When each robot may grab again after a grab that failed (simulated seconds).
        self._grab_ready: dict[str, float] = {}
        self._steal_probability = steal_probability
        self._noise = noise
        self._kick_model = kick_model if kick_model is not None else KickModel.of(profile)
        self._speeds = profile.speeds
        self._scenario: ScenarioSpec | None = None
        self._field: PhysicalField | None = None
        self._robots: dict[str, SimRobot] = {}
        self._robot_order: tuple[SimRobot, ...] = ()
        self._names_by_shape: dict[pymunk.Shape, str] = {}
        self._tick = 0
        self._trial = 0
        self._substeps = 0
        self._holder: SimRobot | None = None
        # While held, the ball is this shape on the holder's body (its own body is set aside).
        self._held_shape: pymunk.Circle | None = None
        self._in_play = False
        self._last_ball = (0.0, 0.0)
        self._events: list[SimEvent] = []
        self._percepts: dict[str, Percept] = {}
        self._tick_state: _TickState | None = None
        self._kick_rng = np.random.default_rng(0)
        self._grab_rng = np.random.default_rng(0)
        self._noise_rngs: dict[str, np.random.Generator] = {}

    # --- queries ---------------------------------------------------------------------

    @property
    def tick(self) -> int:
        return self._tick

    @property
    def time(self) -> float:
        """Simulated seconds since the reset, at the start of the current tick."""
        return self._tick * SUBSTEPS_PER_TICK * geometry.PHYSICS_SUBSTEP

    @property
    def trial(self) -> int:
        return self._trial

    @property
    def robots(self) -> tuple[str, ...]:
        return tuple(robot.name for robot in self._robot_order)

    @property
    def scenario(self) -> ScenarioSpec | None:
        return self._scenario

    @property
    def holder(self) -> str | None:
        """The robot holding the ball, if any."""
        return None if self._holder is None else self._holder.name

    @property
    def in_play(self) -> bool:
        """False from the first out or goal until the next reset (no events meanwhile)."""
        return self._in_play

    def percept(self, robot: str) -> Percept:
        """`robot`'s view at the start of the current tick (the same object if asked again)."""
        cached = self._percepts.get(robot)
        if cached is not None:
            return cached
        state = self._state()
        me = self._robot(robot)
        view = true_percept(
            robot=robot,
            pose=state.poses[robot],
            ball=state.ball,
            holding_ball=self._holder is me,
            opponents=state.opponents[me.team],
            tick=self._tick,
            trial=self._trial,
            time=self.time,
            playing=self._in_play,
        )
        if self._noise is not None:
            view = self._noise.perceive(view, self._noise_rngs[robot])
        self._percepts[robot] = view
        return view

    def frame(self) -> WorldFrame:
        """The true poses and ball at the start of the current tick, compactly (`sim/trace`)."""
        state = self._state()
        poses: list[float] = []
        for robot in self._robot_order:
            poses.extend(state.poses[robot.name])
        bx, by, _, _ = state.ball
        return WorldFrame(
            sender=SIMULATOR_NAME,
            time=self.time,
            tick=self._tick,
            trial=self._trial,
            robots=self.robots,
            poses=tuple(poses),
            ball=(bx, by),
            holder=self.holder,
            playing=self._in_play,
        )

    def _state(self) -> _TickState:
        """The bodies' poses at the start of the current tick, read from pymunk once for all
        the percepts and the frame of the tick."""
        state = self._tick_state
        if state is None:
            field = self._require_field()
            poses = {robot.name: robot.pose() for robot in self._robot_order}
            reports = {
                name: made(RobotReport, {"name": name, "x": x, "y": y, "theta": theta})
                for name, (x, y, theta) in poses.items()
            }
            opponents = {
                team: tuple(reports[r.name] for r in self._robot_order if r.team != team)
                for team in {robot.team for robot in self._robot_order}
            }
            bx, by = field.ball.position
            bvx, bvy = field.ball.velocity
            state = self._tick_state = _TickState(poses, (bx, by, bvx, bvy), opponents)
        return state

    def snapshot(self) -> WorldSnapshot:
        field = self._require_field()
        return WorldSnapshot(
            tick=self._tick,
            trial=self._trial,
            ball=body_state("ball", field.ball),
            robots=tuple(body_state(r.name, r.body) for r in self._robot_order),
            holder=self.holder,
            in_play=self._in_play,
        )

    # --- commands --------------------------------------------------------------------

    def reset(self, scenario: ScenarioSpec, seed: int, trial: int = 0) -> list[SimEvent]:
        """Rebuild the world from (scenario, seed); returns the `reset` event."""
        check_spec(scenario)
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise FieldSimError(f"seed must be a non-negative integer, got {seed!r}")
        field = build_field(scenario)
        field.space.on_collision(COLLISION_BALL, COLLISION_ROBOT, begin=self._on_ball_contact)
        kick_rng, grab_rng, noise_rng = np.random.default_rng(seed).spawn(3)
        self._scenario = scenario
        self._field = field
        self._robot_order = tuple(SimRobot(parts) for parts in field.robots)
        self._robots = {robot.name: robot for robot in self._robot_order}
        self._names_by_shape = {robot.shape: robot.name for robot in self._robot_order}
        self._kick_rng = kick_rng
        self._grab_rng = grab_rng
        # One stream per robot, so the order in which percepts are asked for does not matter.
        streams = noise_rng.spawn(len(self._robot_order))
        self._noise_rngs = {r.name: rng for r, rng in zip(self._robot_order, streams, strict=True)}
        self._tick = 0
        self._trial = trial
        self._substeps = 0
        self._holder = None
        self._held_shape = None
        self._grab_ready = {}
        self._in_play = True
        self._last_ball = scenario.ball
        self._percepts = {}
        self._tick_state = None
        self._events = []
        self._emit("reset", x=scenario.ball[0], y=scenario.ball[1], detail=scenario.name)
        return self._take_events()

    def step(self, commands: Mapping[str, MotorCommand]) -> list[SimEvent]:
        """Advance one control period; returns that tick's events in order."""
        field = self._require_field()
        for name, command in commands.items():
            if name not in self._robots:
                raise CommandError(f"command for unknown robot {name!r}")
            problem = command_problem(command)
            if problem is not None:
                raise CommandError(f"command for {name}: {problem}")
        self._percepts = {}
        self._tick_state = None
        for robot in self._robot_order:
            order = commands.get(robot.name)
            if order is not None:
                self._obey(robot, order)
        self._enforce_holding_limit()
        turning = []
        for robot in self._robot_order:
            rate = self._rates(robot)
            # Nothing else can turn a robot (infinite moment): its turn rate holds all tick,
            # and so does its walk in the field frame unless it turns.
            robot.body.angular_velocity = rate.omega
            _drive(robot, rate)
            if rate.omega != 0.0:
                turning.append((robot, rate))
        space, ball, holder = field.space, field.ball, self._holder
        dt = geometry.PHYSICS_SUBSTEP
        for substep in range(SUBSTEPS_PER_TICK):
            if substep:
                for robot, rate in turning:
                    _drive(robot, rate)
            if holder is None:
                self._roll(ball)
            space.step(dt)
            self._substeps += 1
            if holder is None:
                position = _CP.cpBodyGetPosition(ball._body)
                x, y = position.x, position.y
            else:
                x, y = holder.hold_point()
            self._watch_lines(x, y)
        if holder is not None:
            # Off the space while held: brought along once a tick, for percepts and snapshots.
            ball.position = holder.hold_point()
            ball.velocity = holder.hold_point_velocity()
        self._tick += 1
        return self._take_events()

    # --- internals -------------------------------------------------------------------

    def _obey(self, robot: SimRobot, command: MotorCommand) -> None:
        action = command.action
        if action == "walk":
            robot.walk = BodyRates(command.vx, command.vy, command.omega)
            robot.target = None
        elif action == "goto" and command.target is not None:
            tx, ty, ttheta = command.target
            target = (float(tx), float(ty), float(ttheta))
            if command.believed is not None:
                bx, by, btheta = command.believed
                believed = (float(bx), float(by), float(btheta))
                target = target_from_belief(target, believed, robot.pose())
            robot.walk = STANDING
            robot.target = target
        elif action == "stop":
            robot.stand()
        elif action == "grab":
            robot.stand()
            self._grab(robot)
        elif action == "release":
            robot.stand()
            if self._holder is robot:
                self._let_go(robot)
                ball = self._require_field().ball
                self._emit("release", robot=robot.name, x=ball.position.x, y=ball.position.y)
        elif action == "kick" and command.kick is not None:
            robot.stand()
            self._kick(robot, command.kick, command.kick_distance)

    def _enforce_holding_limit(self) -> None:
        """The league's ball-holding rule: a robot that has held the ball for the profile's
        limit lets it go, and its next grab waits as after a failed one."""
        holder = self._holder
        if holder is None or self.time - self._held_since < self._hold_limit:
            return
        self._let_go(holder)
        self._grab_ready[holder.name] = self.time + self._grab_retry
        ball = self._require_field().ball
        self._emit(
            "release",
            robot=holder.name,
            x=ball.position.x,
            y=ball.position.y,
            detail="held too long",
        )

    def _rates(self, robot: SimRobot) -> BodyRates:
        holding = self._holder is robot
        if robot.target is not None:
            return goto_rates(robot.pose(), robot.target, holding_ball=holding, speeds=self._speeds)
        walk = robot.walk
        return clip_rates(walk.vx, walk.vy, walk.omega, holding_ball=holding, speeds=self._speeds)

    def _in_reach(self, robot: SimRobot) -> bool:
        bx, by = self._require_field().ball.position
        return robot.reaches(bx, by)

    def _grab(self, robot: SimRobot) -> None:
        if self._holder is robot:
            return
        field = self._require_field()
        bx, by = field.ball.position
        if self.time < self._grab_ready.get(robot.name, 0.0):
            return  # still in the motion of its last grab: the command changes nothing
        if not self._in_reach(robot):
            self._emit("grab_failed", robot=robot.name, x=bx, y=by, detail="out of reach")
            return
        if self._grab_rng.random() < self._grab_failure_probability:
            self._grab_ready[robot.name] = self.time + self._grab_retry
            self._emit("grab_failed", robot=robot.name, x=bx, y=by, detail="slipped")
            return
        previous = self._holder
        if previous is not None and self._grab_rng.random() >= self._steal_probability:
            self._grab_ready[robot.name] = self.time + self._grab_retry
            self._emit(
                "grab_failed", robot=robot.name, x=bx, y=by, detail=f"{previous.name} holds it"
            )
            return
        if previous is None:
            field.space.remove(field.ball, field.ball_shape)
        else:
            self._drop_held_shape()
        self._holder = robot
        self._held_since = self.time
        self._held_shape = held_ball_shape(robot.body)
        field.space.add(self._held_shape)
        field.ball.position = robot.hold_point()
        field.ball.velocity = robot.hold_point_velocity()
        detail = "" if previous is None else f"from {previous.name}"
        self._emit("grab", robot=robot.name, x=bx, y=by, detail=detail)
        if robot.name == GOALIE:
            self._emit("goalie_touch", robot=robot.name, x=bx, y=by, detail="grab")

    def _let_go(self, robot: SimRobot) -> None:
        """Put the held ball back into play as a body of its own, just clear of the chest."""
        field = self._require_field()
        self._drop_held_shape()
        self._holder = None
        angle = robot.body.angle
        hx, hy = robot.hold_point()
        field.ball.position = (
            hx + RELEASE_GAP * math.cos(angle),
            hy + RELEASE_GAP * math.sin(angle),
        )
        field.ball.velocity = robot.hold_point_velocity()
        field.space.add(field.ball, field.ball_shape)

    def _drop_held_shape(self) -> None:
        if self._held_shape is not None:
            self._require_field().space.remove(self._held_shape)
            self._held_shape = None

    def _kick(self, robot: SimRobot, kind: str, kick_distance: float | None) -> None:
        if self._holder is robot:
            self._let_go(robot)
        elif self._holder is not None or not self._in_reach(robot):
            return  # nothing to kick: the robot swings its leg at the air
        field = self._require_field()
        launch = self._kick_model.launch(kind, robot.body.angle, kick_distance, self._kick_rng)
        field.ball.velocity = (
            launch.speed * math.cos(launch.direction),
            launch.speed * math.sin(launch.direction),
        )
        bx, by = field.ball.position
        self._emit("kick", robot=robot.name, x=bx, y=by, detail=kind)
        if robot.name == GOALIE:
            self._emit("goalie_touch", robot=robot.name, x=bx, y=by, detail="kick")

    def _roll(self, ball: pymunk.Body) -> None:
        velocity = _CP.cpBodyGetVelocity(ball._body)
        vx, vy = velocity.x, velocity.y
        if vx == 0.0 and vy == 0.0:
            return
        speed = math.hypot(vx, vy)
        scale = self._kick_model.slowed(speed) / speed
        _CP.cpBodySetVelocity(ball._body, (vx * scale, vy * scale))

    def _watch_lines(self, x: float, y: float) -> None:
        # A move that ends inside the lines crossed none of them (the common case, cheaply).
        inside = abs(x) <= geometry.FIELD_HALF_X and abs(y) <= geometry.FIELD_HALF_Y
        if self._in_play and not inside:
            crossing = ball_crossing(self._last_ball, (x, y))
            if crossing is not None:
                self._emit(crossing.kind, x=crossing.x, y=crossing.y, goal=crossing.goal)
                self._in_play = False
        self._last_ball = (x, y)

    def _on_ball_contact(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data: Any) -> None:
        name = next(
            (self._names_by_shape[s] for s in arbiter.shapes if s in self._names_by_shape), None
        )
        if name is None or (self._holder is not None and self._holder.name == name):
            return
        if self._holder is None:
            bx, by = self._require_field().ball.position
        else:
            bx, by = self._holder.hold_point()
        # The contact happens inside the substep being run, so it is stamped with its end.
        time = (self._substeps + 1) * geometry.PHYSICS_SUBSTEP
        self._emit("touch", robot=name, x=bx, y=by, at=time)
        if name == GOALIE:
            self._emit("goalie_touch", robot=name, x=bx, y=by, detail="touch", at=time)

    def _emit(
        self,
        kind: SimEventKind,
        *,
        robot: str | None = None,
        x: float = 0.0,
        y: float = 0.0,
        goal: str | None = None,
        detail: str = "",
        at: float | None = None,
    ) -> None:
        if not self._in_play and kind != "reset":
            return
        self._events.append(
            SimEvent(
                sender=SIMULATOR_NAME,
                time=self._substeps * geometry.PHYSICS_SUBSTEP if at is None else at,
                tick=self._tick,
                trial=self._trial,
                kind=kind,
                robot=robot,
                x=x,
                y=y,
                goal=goal,
                detail=detail,
            )
        )

    def _take_events(self) -> list[SimEvent]:
        events, self._events = self._events, []
        return events

    def _robot(self, name: str) -> SimRobot:
        robot = self._robots.get(name)
        if robot is None:
            raise FieldSimError(f"no robot named {name!r} in this scenario")
        return robot

    def _require_field(self) -> PhysicalField:
        if self._field is None:
            raise FieldSimError("the world has not been reset to a scenario yet")
        return self._field


@dataclass(frozen=True)
class _TickState:
    """What the percepts and the frame of one tick are made of: each robot's pose, the ball
    (x, y, vx, vy), and each team's opponents as reported."""

    poses: dict[str, tuple[float, float, float]]
    ball: tuple[float, float, float, float]
    opponents: dict[str, tuple[RobotReport, ...]]


def _drive(robot: SimRobot, rate: BodyRates) -> None:
    """Set the robot's legs walking at its body-frame `rate` for its current heading."""
    angle = _CP.cpBodyGetAngle(robot.body._body)
    cos_a, sin_a = math.cos(angle), math.sin(angle)
    vx, vy = rate.vx, rate.vy
    _CP.cpBodySetVelocity(robot.legs._body, (cos_a * vx - sin_a * vy, sin_a * vx + cos_a * vy))
