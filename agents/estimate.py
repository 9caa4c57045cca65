"""Filtered estimates of the ball and of the robot's own pose (DESIGN.md §5).

The brain works from estimates, not from single percepts: localisation noise of 250 mm
makes two raw samples of a still ball differ by more than the 600 mm a case tolerates
about a third of the time. Each estimate says its uncertainty (σ, mm), and the brain's
thresholds grow with it.

The noise level is not configured: each filter measures it from its own stream, as the
median of the second differences of the last `NOISE_WINDOW` regular samples (a moving
robot or a rolling ball has second differences of a few millimetres a tick; a kick or a
grab is one outlier the median ignores). A level below the floor counts as none, and a
filter without noise passes its measurements through exactly: with perfect percepts the
brain sees the percepts as they are, so nothing gets worse without noise.

- `BallFilter`: the ball's position, filtered by a Kalman filter (isotropic) whose
  prediction moves the ball with the percept's velocity and the carpet's deceleration;
  a sighting is used once (by `seen` and `age`), a missed one only grows σ; a sighting far
  outside the prediction (the ball was kicked or grabbed) restarts the estimate from it.
  The percept's velocity is the ball's motion, so the prediction's doubt grows little
  between sightings (a still ball is averaged down to a quarter of a sample's noise)
  except by what a change of velocity (a push, a kick, a bounce) moved it unpredicted.
- `PoseFilter`: the robot's own position and heading, each a constant-velocity Kalman
  filter for the measured noise. The robot's own command is its odometry: where it fixes a
  rate (a robot told to stand stands; one told to walk turns at the rate it was told), the
  filter predicts with it, averaging samples for as long as the robot stands, and measures
  the noise from what is left of the step (a turning robot's heading is no noise).
- `OpponentFilter`: each reported opponent's position, filtered likewise (a noisy report
  would put an opponent on the path of every other kick).
"""

from __future__ import annotations

import math
from bisect import bisect_left, insort
from collections import deque
from dataclasses import dataclass

from bus.messages import BallPercept, MotorCommand, RobotReport

# With the walk engine the robot commands (the simulator runs it for the body): its odometry.
from field_sim.geometry import (
    BALL_DECELERATION,
    CONTROL_PERIOD,
    MAX_TURN_RATE,
    clip_rates,
    goto_rates,
    wrap_angle,
)

Point = tuple[float, float]

NOISE_WINDOW = 15
# σ below these is no noise at all (mm, rad): what motion alone makes of second differences.
POSITION_NOISE_FLOOR = 10.0
# A ball's or a reported opponent's second differences reach 12 mm where a scrum pushes it
# back and forth tick after tick; no noise that small matters to a grab (its reach is 76 mm)
# or to a body 150 mm across, and perfect percepts must pass through exactly.
PUSHED_NOISE_FLOOR = 20.0
HEADING_NOISE_FLOOR = 0.02
# Unmodelled motion of the ball between two ticks, mm per √s: the percept's velocity moves
# the prediction, so what is left is the carpet's model; a push, a kick or a bounce shows
# as a change of velocity, whose displacement over the interval adds its own doubt.
BALL_PROCESS_NOISE = 20.0
# A sighting this many σ of the innovation from the prediction restarts the estimate.
BALL_GATE = 4.0
# Unmodelled acceleration of the robot: mm/s² and rad/s².
ROBOT_ACCELERATION = 600.0
ROBOT_ANGULAR_ACCELERATION = 10.0
# What still moves a robot that stands (pushes by others): mm per √s, rad per √s.
STILL_DRIFT = 30.0
STILL_TURN_DRIFT = 0.05
# What the walk a robot commanded leaves unsaid of its motion (a teammate in the way, the
# turn within the tick, its heading's error): mm per √s.
WALK_DRIFT = 100.0
# A track's first rate is unknown within about this (mm/s or rad/s: a loose prior).
_INITIAL_RATE_SPREAD = 500.0
# A sample is regular (usable for the noise level) when it follows the last one by about
# one control period.
_REGULAR = (0.5 * CONTROL_PERIOD, 1.5 * CONTROL_PERIOD)
# The median of |second difference| of white noise of σ per axis: 2D Rayleigh of scale √6σ,
# 1D half-normal of scale √6σ.
_MEDIAN_2D = math.sqrt(6.0) * math.sqrt(2.0 * math.log(2.0))
_MEDIAN_1D = math.sqrt(6.0) * 0.6744897501960817


class NoiseLevel:
    """A stream's measurement noise σ, from the median of its recent second differences.

    The window is kept sorted beside its arrival order, so a tick's median is an index, not
    a sort (the median of the same values as `statistics.median`'s, bit for bit)."""

    def __init__(self, floor: float, median_per_sigma: float, angular: bool = False) -> None:
        self.floor = floor
        self._scale = median_per_sigma
        self._angular = angular
        self._last: deque[tuple[float, tuple[float, ...]]] = deque(maxlen=2)
        self._residuals: deque[float] = deque()
        self._sorted: list[float] = []
        self._sigma = 0.0  # of the residuals as they are (read several times a tick)

    def reset(self) -> None:
        self._last.clear()
        self._residuals.clear()
        self._sorted.clear()
        self._sigma = 0.0

    def add_residual(self, residual: float) -> None:
        """A difference known to be noise alone, as `add` makes them (of the scale of a
        second difference: √6σ per axis for white noise of σ)."""
        residuals, ordered = self._residuals, self._sorted
        if len(residuals) == NOISE_WINDOW:
            del ordered[bisect_left(ordered, residuals.popleft())]
        residuals.append(residual)
        insort(ordered, residual)
        self._sigma = self._measure()

    def add(self, time: float, sample: tuple[float, ...]) -> None:
        last = self._last
        if last and not _REGULAR[0] <= time - last[-1][0] <= _REGULAR[1]:
            last.clear()  # a gap: second differences across it mean nothing
        if len(last) == 2:
            (_, a), (_, b) = last
            if self._angular:
                d2 = [
                    wrap_angle(wrap_angle(z - y) - wrap_angle(y - x))
                    for x, y, z in zip(a, b, sample, strict=True)
                ]
            else:
                d2 = [z - 2.0 * y + x for x, y, z in zip(a, b, sample, strict=True)]
            self.add_residual(math.hypot(*d2))
        last.append((time, sample))

    @property
    def sigma(self) -> float:
        return self._sigma

    def _measure(self) -> float:
        ordered = self._sorted
        n = len(ordered)
        if n < 3:
            return 0.0
        half = n // 2
        median = ordered[half] if n % 2 else (ordered[half - 1] + ordered[half]) / 2
        sigma = median / self._scale
        return sigma if sigma >= self.floor else 0.0


@dataclass(frozen=True)
class BallEstimate:
    position: Point
    velocity: Point
    sigma: float  # mm, of the position
    seen: bool  # the last percept saw the ball
    age: float  # seconds since the last sighting


class BallFilter:
    def __init__(self, carpet: float = BALL_DECELERATION) -> None:
        """`carpet`: how the robot believes the carpet slows a free ball (mm/s²)."""
        self.carpet = carpet
        self.noise = NoiseLevel(PUSHED_NOISE_FLOOR, _MEDIAN_2D)
        self._estimate: BallEstimate | None = None
        self._variance = 0.0
        self._time = 0.0
        self._sighted_at = -math.inf

    def reset(self) -> None:
        self.noise.reset()
        self._estimate = None
        self._sighted_at = -math.inf

    @property
    def estimate(self) -> BallEstimate | None:
        return self._estimate

    def update(self, ball: BallPercept, time: float) -> BallEstimate:
        """The estimate after this tick's percept of the ball, taken at simulated `time`."""
        sighted_at = time - ball.age
        fresh = ball.seen and sighted_at > self._sighted_at
        measured = (ball.x, ball.y)
        velocity = (ball.vx, ball.vy)
        if fresh:
            self.noise.add(sighted_at, measured)
        previous = self._estimate
        if previous is None:
            if not fresh:
                self._estimate = BallEstimate(measured, velocity, 0.0, False, ball.age)
                return self._estimate
            self._sighted_at = sighted_at
            self._time, self._variance = time, self.noise.sigma**2
            self._estimate = BallEstimate(measured, velocity, self.noise.sigma, True, 0.0)
            return self._estimate
        dt = max(0.0, time - self._time)
        self._time = time
        position = _roll(previous.position, previous.velocity, dt, self.carpet)
        variance = self._variance + BALL_PROCESS_NOISE**2 * dt
        if fresh:
            # Since the last sighting (none yet: since the last percept).
            interval = sighted_at - self._sighted_at if self._sighted_at > -math.inf else dt
            jolt = math.dist(velocity, _slowed(previous.velocity, interval, self.carpet))
            variance += (jolt * interval) ** 2
            self._sighted_at = sighted_at
            noise = self.noise.sigma**2
            if self._variance == 0.0:
                # The estimate so far is a single sample taken before the noise was measured.
                variance += noise
            innovation = math.dist(measured, position)
            if noise == 0.0 or innovation > BALL_GATE * math.sqrt(2.0 * (variance + noise)):
                position, variance = measured, noise  # no noise, or the model is wrong
            else:
                gain = variance / (variance + noise)
                position = (
                    position[0] + gain * (measured[0] - position[0]),
                    position[1] + gain * (measured[1] - position[1]),
                )
                variance *= 1.0 - gain
            velocity_now = velocity
        else:
            velocity_now = _slowed(previous.velocity, dt, self.carpet)
        self._variance = variance
        age = max(0.0, time - self._sighted_at)
        self._estimate = BallEstimate(position, velocity_now, math.sqrt(variance), fresh, age)
        return self._estimate


@dataclass(frozen=True)
class PoseEstimate:
    pose: tuple[float, float, float]
    sigma: float  # mm, of the position
    heading_sigma: float  # rad


class _Track:
    """A constant-velocity Kalman filter of one quantity (1 or 2 independent axes).

    Moving, the velocity is unknown and the model allows `acceleration`. Told that the robot
    stands (it commanded no walk: a grab, a kick, a stop, a turn on the spot), the velocity
    is known to be nought and only `STILL_DRIFT` of unmodelled motion (a push) is left, so
    the estimate keeps averaging samples for as long as the robot stands: that is where
    precision matters, since a grab is decided standing by the ball."""

    def __init__(
        self,
        noise: NoiseLevel,
        acceleration: float,
        angular: bool = False,
        *,
        odometry_only: bool = False,
    ) -> None:
        """`odometry_only`: the noise is measured only where the command fixes the rate (a
        heading's second differences are mostly the turns of a go-to, not noise)."""
        self.noise = noise
        self.acceleration = acceleration
        self.angular = angular
        self.odometry_only = odometry_only
        self.value: tuple[float, ...] | None = None
        self._sample: tuple[float, ...] = ()  # the last one
        self.rate: tuple[float, ...] = ()
        self.time = 0.0
        self.sigma = 0.0
        # The covariance of (value, rate), the same on every axis: [[pp, pv], [pv, vv]].
        self._pp = self._pv = self._vv = 0.0

    def reset(self) -> None:
        self.noise.reset()
        self.value = None

    def update(
        self,
        sample: tuple[float, ...],
        time: float,
        rate: tuple[float, ...] | None = None,
        drift: float | None = None,
    ) -> tuple[float, ...]:
        """The estimate after `sample`; `rate`: the quantity's rate since the last sample,
        where the robot's own command says it (nought for a robot that stands), within
        `drift` (per √s; None: a robot that stands, whose rate is exact but for a push)."""
        # A walk's rate is not exact enough to tell the noise by: as for an unknown rate.
        if rate is None or self.value is None or drift is not None:
            if not self.odometry_only:
                self.noise.add(time, sample)
        elif _REGULAR[0] <= time - self.time <= _REGULAR[1]:
            # The step the command made is known: what is left of it is noise alone, the
            # difference of two samples' (√2σ), scaled to the level's second differences.
            dt = time - self.time
            step = [
                wrap_angle(z - v - r * dt) if self.angular else z - v - r * dt
                for z, v, r in zip(sample, self._sample, rate, strict=True)
            ]
            self.noise.add_residual(math.hypot(*step) * math.sqrt(3.0))
        self._sample = sample
        noise = self.noise.sigma
        # No estimate yet, or the noise just appeared: start from the sample.
        if self.value is None or time - self.time <= 0.0 or (noise > 0.0 and self.sigma == 0.0):
            self.value, self.rate, self.time = sample, tuple(0.0 for _ in sample), time
            self._pp, self._pv, self._vv = noise * noise, 0.0, _INITIAL_RATE_SPREAD**2
            self.sigma = noise
            return sample
        dt = time - self.time
        self.time = time
        if noise == 0.0:
            # Exactly the measurement: perfect percepts stay as they are.
            self.value, self.sigma = sample, 0.0
            return sample
        predicted = self._predict(dt, rate, drift)
        residual = [
            wrap_angle(z - p) if self.angular else z - p
            for z, p in zip(sample, predicted, strict=True)
        ]
        innovation = self._pp + noise * noise
        gain_value, gain_rate = self._pp / innovation, self._pv / innovation
        value = tuple(p + gain_value * e for p, e in zip(predicted, residual, strict=True))
        self.value = tuple(wrap_angle(v) for v in value) if self.angular else value
        self.rate = tuple(r + gain_rate * e for r, e in zip(self.rate, residual, strict=True))
        self._pp, self._pv, self._vv = (
            (1.0 - gain_value) * self._pp,
            (1.0 - gain_value) * self._pv,
            self._vv - gain_rate * self._pv,
        )
        self.sigma = math.sqrt(self._pp)
        return self.value

    def _predict(
        self, dt: float, rate: tuple[float, ...] | None, drift: float | None
    ) -> tuple[float, ...]:
        """The value `dt` on, the covariance moved on with it."""
        assert self.value is not None
        if rate is not None:
            self.rate = rate
            if drift is None:
                drift = STILL_TURN_DRIFT if self.angular else STILL_DRIFT
            self._pp, self._pv, self._vv = self._pp + drift * drift * dt, 0.0, 0.0
            return tuple(v + r * dt for v, r in zip(self.value, rate, strict=True))
        q = self.acceleration * self.acceleration
        pp, pv, vv = self._pp, self._pv, self._vv
        self._pp = pp + 2.0 * dt * pv + dt * dt * vv + q * dt**4 / 4.0
        self._pv = pv + dt * vv + q * dt**3 / 2.0
        self._vv = vv + q * dt * dt
        return tuple(v + r * dt for v, r in zip(self.value, self.rate, strict=True))


class PoseFilter:
    def __init__(self) -> None:
        self._position = _Track(NoiseLevel(POSITION_NOISE_FLOOR, _MEDIAN_2D), ROBOT_ACCELERATION)
        self._heading = _Track(
            NoiseLevel(HEADING_NOISE_FLOOR, _MEDIAN_1D, angular=True),
            ROBOT_ANGULAR_ACCELERATION,
            angular=True,
            odometry_only=True,
        )

    def reset(self) -> None:
        self._position.reset()
        self._heading.reset()

    def update(
        self,
        pose: tuple[float, float, float],
        time: float,
        commanded: MotorCommand | None = None,
        holding: bool = False,
    ) -> PoseEstimate:
        """The estimate after this tick's sample of the robot's own pose; `commanded`: the
        robot's command since the last sample (its odometry: what it says of the motion),
        given `holding` the ball then (a robot with the ball walks slower)."""
        moved, turned = _odometry(commanded)
        walked = None if moved is not None else self._walk(commanded, holding)
        if walked is not None:
            x, y = self._position.update((pose[0], pose[1]), time, walked, WALK_DRIFT)
        else:
            x, y = self._position.update((pose[0], pose[1]), time, moved)
        (theta,) = self._heading.update((pose[2],), time, turned)
        return PoseEstimate((x, y, theta), self._position.sigma, self._heading.sigma)

    def _walk(self, command: MotorCommand | None, holding: bool) -> Point | None:
        """The velocity (mm/s, on the field) at which `command` walks the robot: the walk
        engine's, from where the robot believed it stood (a go-to) or its heading's estimate
        (rates); None for a command that is not a walk."""
        if command is None:
            return None
        if command.action == "goto" and command.target is not None and command.believed:
            bx, by, btheta = command.believed
            tx, ty, ttheta = command.target
            believed = (float(bx), float(by), float(btheta))
            target = (float(tx), float(ty), float(ttheta))
            rates = goto_rates(believed, target, holding_ball=holding)
            heading = believed[2]
        elif command.action == "walk" and self._heading.value is not None:
            rates = clip_rates(command.vx, command.vy, command.omega, holding_ball=holding)
            heading = self._heading.value[0]
        else:
            return None
        cos_t, sin_t = math.cos(heading), math.sin(heading)
        return (cos_t * rates.vx - sin_t * rates.vy, sin_t * rates.vx + cos_t * rates.vy)


# Commands the world performs standing.
_STANDING = frozenset({"grab", "release", "kick", "stop"})


def _odometry(
    command: MotorCommand | None,
) -> tuple[tuple[float, float] | None, tuple[float] | None]:
    """The position's and the heading's rates that `command` makes, where it fixes them: a
    robot told to stand stands, one told to walk at rates turns at its (clipped) turn rate
    and, walking nowhere, keeps its place; a go-to's rates are the world's."""
    if command is None:
        return None, None
    if command.action in _STANDING:
        return (0.0, 0.0), (0.0,)
    if command.action != "walk":
        return None, None
    turn = (min(max(command.omega, -MAX_TURN_RATE), MAX_TURN_RATE),)
    return ((0.0, 0.0) if command.vx == 0.0 and command.vy == 0.0 else None), turn


class OpponentFilter:
    def __init__(self) -> None:
        self._tracks: dict[str, _Track] = {}
        self._sigma = 0.0

    def reset(self) -> None:
        self._tracks.clear()

    @property
    def sigma(self) -> float:
        """The largest σ (mm, per axis) of the opponents reported last."""
        return self._sigma

    def update(self, reports: tuple[RobotReport, ...], time: float) -> list[Point]:
        """The filtered positions of this tick's reported opponents, in report order."""
        positions: list[Point] = []
        self._sigma = 0.0
        for report in reports:
            track = self._tracks.get(report.name)
            if track is None:
                noise = NoiseLevel(PUSHED_NOISE_FLOOR, _MEDIAN_2D)
                track = self._tracks[report.name] = _Track(noise, ROBOT_ACCELERATION)
            x, y = track.update((report.x, report.y), time)
            positions.append((x, y))
            self._sigma = max(self._sigma, track.sigma)
        return positions


def _slowed(velocity: Point, dt: float, carpet: float) -> Point:
    speed = math.hypot(*velocity)
    if speed <= carpet * dt:
        return (0.0, 0.0)
    factor = (speed - carpet * dt) / speed
    return (velocity[0] * factor, velocity[1] * factor)


def _roll(position: Point, velocity: Point, dt: float, carpet: float) -> Point:
    """Where a ball rolling at `velocity` is `dt` later (it slows at `carpet` mm/s²)."""
    speed = math.hypot(*velocity)
    if speed < 1e-9 or dt <= 0.0:
        return position
    t = min(dt, speed / carpet)
    distance = speed * t - 0.5 * carpet * t * t
    return (
        position[0] + velocity[0] / speed * distance,
        position[1] + velocity[1] / speed * distance,
    )
