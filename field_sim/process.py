"""The simulator process: the core FieldSimulator on the bus (DESIGN.md §1, §7).

Inputs: the referee's TrialControl on `referee/control` (reset: rebuild the world from the
scenario and seed, and pause; start: play; stop: pause), every robot's MotorCommand on
`sim/cmd/<robot>`, and the robots' liveliness tokens under `team/*/alive/**`. Outputs, each
tick: every robot's Percept on `sim/percept/<robot>`, the true world's WorldFrame on
`sim/trace` (when anyone subscribes to it), a SimStatus on `sim/status`, and the tick's
SimEvents on `sim/event`.

Playing, a tick is: publish tick k's percepts and status, wait (lockstep: for every
present robot's command for tick k, at most `step_timeout` of wall time; realtime: for
the next control period of the wall clock), step the core with the newest command of each
robot that sent one (a robot that did not keeps doing its last command), publish the
events. In lockstep with no robot present there is nobody to wait for, and the ticks
follow the wall clock as in realtime rather than racing through the trial. Paused, or
before the first reset, the process still publishes its status (and, once there is a
world, the percepts marked not playing) every control period, so that others can see it.

Who steps a lockstep tick: over a transport that runs handlers on Zenoh's threads
(`bus.inline`, what `cbrsoccer sim` uses) the handler of the tick's last command does, once
its batch of deliveries is in, and publishes the next tick there and then; the asyncio loop
wakes only for a step timeout, a control, or to pace ticks nobody waits for. Over the loop
(the in-memory bus, a fault plan's wrapper) the loop steps each tick, as it always did.

Defence in depth behind the router's access control (bus.acl): a command must be signed by
the robot whose key it is on, a control by the referee (`bus.acl.REFEREE_SENDER`), and a
reset may not take the world back to an older trial; anything else is dropped and counted
(`wrong_sender`, `stale_control`), however authenticated its publisher.

A robot that disappears (its token goes: killed, hung past its lease, closed) is no longer
waited for, from that moment. Garbage on the bus is dropped by the transport; commands
the world cannot execute and controls that make no sense are dropped here, counted and
logged once per kind: nothing a message says can stop the simulator.

Its part of the run's timeline (`bus.timeline`, process `sim`): a `control` entry for each
control it obeys (a reset it refuses, or a start or stop of another trial, is only
counted), then a `sim_event` entry for each event it publishes, touches included, each
with the trial, simulated time and tick of the world.
"""

from __future__ import annotations

import asyncio
import dataclasses
import logging
import threading
from collections import Counter
from collections.abc import Callable, Iterable, Mapping
from contextlib import AbstractContextManager, nullcontext
from typing import Final, Literal

from bus.acl import REFEREE_SENDER
from bus.errors import KeyExprError
from bus.keys import MatchKeys
from bus.messages import (
    Message,
    MotorCommand,
    ScenarioSpec,
    SimEvent,
    SimEventKind,
    SimStatus,
    TrialControl,
)
from bus.timeline import NullTimeline, Timeline, TimelineEntry
from bus.transport import Transport
from field_sim import geometry
from field_sim.clock import ClockMode, Presence, TickBarrier, WallPacer
from field_sim.errors import FieldSimError
from field_sim.motion import command_problem
from field_sim.percepts import SIMULATOR_NAME
from field_sim.world import FieldSimulator

log = logging.getLogger("field_sim.process")
_NO_TIMELINE: Final = NullTimeline()
# The simulator's name in the run's timeline: the launcher's name for the service.
TIMELINE_PROCESS: Final = "sim"


@dataclasses.dataclass(frozen=True)
class SimSettings:
    clock: ClockMode = "lockstep"
    step_timeout: float = 0.2
    period: float = geometry.CONTROL_PERIOD
    # Without a referee: reset to this scenario at start-up and play at once.
    autostart: ScenarioSpec | None = None
    seed: int = 0

    def __post_init__(self) -> None:
        if not self.step_timeout > 0.0:
            raise ValueError(f"step_timeout must be positive, got {self.step_timeout}")


class SimulatorProcess:
    """The core behind its bus interface. `await run(stop)` until `stop` is set."""

    def __init__(
        self,
        transport: Transport,
        keys: MatchKeys,
        core: FieldSimulator,
        settings: SimSettings,
        *,
        wall_clock: Callable[[], float] | None = None,
        timeline: Timeline = _NO_TIMELINE,
        hold: Callable[[], AbstractContextManager[None]] = nullcontext,
        call_soon: Callable[[Callable[[], None]], object] | None = None,
        heard: Callable[[str], bool] | None = None,
    ) -> None:
        """`hold()` is a block during which no handler runs. With `call_soon(callback)`
        (run `callback` once the deliveries under way are done) the handler of a tick's
        last command steps it, and the loop only minds the timeouts: a transport that runs
        handlers on its own threads gives its `hold` and `call_soon`. Without, the loop
        steps each tick. `heard(key)` says whether anyone subscribes to `key` now (default:
        someone always does): a frame of the trace nobody would receive is not made."""
        self.transport = transport
        self.keys = keys
        self.core = core
        self.settings = settings
        self.timeline = timeline
        self.playing = False
        self.rejected: Counter[str] = Counter()
        self._loop = asyncio.get_running_loop()
        self._loop_thread = threading.get_ident()
        self._hold = hold
        self._call_soon = call_soon
        self._heard = heard
        # The lockstep tick whose percepts are out and whose commands are awaited, if any.
        self._tick: _OpenTick | None = None
        self._closing = False  # a handler asked to step the complete tick after its batch
        self._now = wall_clock or self._loop.time
        self._presence = Presence()
        self._barrier = TickBarrier()
        self._pacer = WallPacer(settings.period)
        self._has_world = False
        self._started = False  # the trial's world has played (a reset now would replay it)
        self._reset_events: tuple[SimEvent, ...] = ()
        self._opened = False
        # Bumped by every reset, start and stop, so a wait knows its tick was overtaken.
        self._generation = 0
        self._wake = asyncio.Event()
        self._stop = asyncio.Event()
        self._missed: tuple[str, ...] = ()
        self._logged: set[str] = set()
        self._percept_keys: dict[str, str] = {}

    # --- the loop ----------------------------------------------------------------------

    def open(self) -> None:
        """Declare the subscriptions (and, with `autostart`, reset and play); idempotent."""
        if self._opened:
            return
        self._opened = True
        with self._hold():
            self.transport.subscribe(self.keys.referee_control, self._on_control, TrialControl)
            self.transport.subscribe(self.keys.cmd_all, self._on_command, MotorCommand)
            self.transport.subscribe_liveliness(self.keys.alive_all(), self._on_liveliness)
            if self.settings.autostart is not None:
                self._reset(self.settings.autostart, self.settings.seed, trial=0)
                self._start()

    async def run(self, stop: asyncio.Event) -> None:
        self.open()
        self._stop = stop
        watcher = asyncio.ensure_future(self._wake_on_stop())
        try:
            while not stop.is_set():
                if not self.playing:
                    await self._idle()
                elif self.settings.clock == "lockstep":
                    await self._watch_lockstep()
                else:
                    await self._play_one_tick()
        finally:
            watcher.cancel()

    async def _wake_on_stop(self) -> None:
        await self._stop.wait()
        self._wake.set()

    def _signal(self) -> None:
        """Wake the loop's wait, from the loop or from a handler on another thread."""
        if threading.get_ident() == self._loop_thread:
            self._wake.set()
        else:
            self._loop.call_soon_threadsafe(self._wake.set)

    async def _idle(self) -> None:
        with self._hold():
            generation = self._generation
            self._publish_view(self._present_robots())
        await self._wait_until(lambda: False, self._now() + self.settings.period, generation)

    async def _watch_lockstep(self) -> None:
        """Keep the lockstep ticks going. With `call_soon`, the handler of the last command
        steps a complete tick and opens the next (`_tick_done`), so the loop wakes only when
        a tick's step timeout passes, a control changes things, or nobody is there to wait
        for; without, the loop is woken to step each complete tick."""
        with self._hold():
            tick = self._tick
            if tick is None and self._open_tick():
                tick = self._tick
        if tick is None:
            await self._play_one_tick()  # nobody present: this tick follows the wall clock
            return
        await self._wait_until(
            lambda: self._tick is not tick or self._barrier.complete,
            tick.deadline,
            tick.generation,
        )
        with self._hold():
            self._end_tick(tick)

    def _open_tick(self) -> bool:
        """Publish the current tick and wait for every present robot; False if none is."""
        expected = self._present_robots()
        if not expected:
            return False
        self._barrier.open(self.core.tick, expected)
        self._tick = _OpenTick(self._generation, self._now() + self.settings.step_timeout)
        self._publish_view(expected)
        return True

    def _tick_done(self) -> None:
        """Every robot answered the open tick: step it once the batch being handled is in
        (a reset, start or stop that came with it voids it first, as on the loop)."""
        if self._call_soon is None:
            self._signal()
        elif self._tick is not None and not self._closing:
            self._closing = True
            self._call_soon(self._step_complete_tick)

    def _step_complete_tick(self) -> None:
        self._closing = False
        tick = self._tick
        if tick is not None and self._barrier.complete:
            self._end_tick(tick)

    def _end_tick(self, tick: _OpenTick) -> None:
        """The open tick `tick` ends (every answer in, its timeout, or a control): it is
        stepped unless a reset, start or stop overtook it; then the next one opens."""
        if self._tick is not tick:
            return  # ended already
        self._tick = None
        self._missed = tuple(sorted(self._barrier.waiting_for))
        if tick.generation != self._generation or self._stop.is_set() or not self.playing:
            return  # a reset, start or stop came in while waiting: this tick is void
        self._publish_events(self.core.step(self._barrier.take()))
        if not self._open_tick():
            self._signal()  # nobody left to wait for: the loop paces the next tick

    async def _play_one_tick(self) -> None:
        """One tick on the wall clock: realtime, or lockstep with nobody to wait for."""
        realtime = self.settings.clock == "realtime"
        with self._hold():
            generation = self._generation
            self._barrier.open(self.core.tick, frozenset())
            self._publish_view(self._present_robots() if realtime else frozenset())
        await self._wait_until(lambda: False, self._pacer.deadline(self._now()), generation)
        with self._hold():
            self._missed = ()
            if generation != self._generation or self._stop.is_set() or not self.playing:
                return  # a reset, start or stop came in while waiting: this tick is void
            self._publish_events(self.core.step(self._barrier.take()))

    async def _wait_until(
        self, condition: Callable[[], bool], deadline: float, generation: int
    ) -> None:
        """Until `condition()`, a control change since `generation`, stop, or the (wall)
        `deadline`."""
        while not self._done_waiting(condition, generation):
            remaining = deadline - self._now()
            if remaining <= 0.0:
                return
            self._wake.clear()
            try:
                await asyncio.wait_for(self._wake.wait(), remaining)
            except TimeoutError:
                return

    def _done_waiting(self, condition: Callable[[], bool], generation: int) -> bool:
        with self._hold():
            return condition() or generation != self._generation or self._stop.is_set()

    def _publish_view(self, waiting_for: frozenset[str]) -> None:
        # Everything is made before anything goes out, so that the tick's messages leave
        # back to back: a put wakes Zenoh's sending thread, which would send each percept
        # alone if the next were still being made (measured on this 2-core machine: a put
        # right after another costs 7 us on average, one after 30 us of work 30 us).
        core = self.core
        view: list[tuple[str, Message]] = []
        if self._has_world:
            for robot in core.robots:
                percept = core.percept(robot)
                if not self.playing and percept.playing:
                    percept = dataclasses.replace(percept, playing=False)
                view.append((self._percept_key(robot), percept))
            # The truth for the referee's trace and the live view: one array per tick. With
            # neither there (a benchmark playing the referee, the simulator alone) Zenoh would
            # not send it: it is not made and encoded.
            if self._heard is None or self._heard(self.keys.sim_trace):
                frame = core.frame()
                if not self.playing and frame.playing:
                    frame = dataclasses.replace(frame, playing=False)
                view.append((self.keys.sim_trace, frame))
        status = SimStatus(
            sender=SIMULATOR_NAME,
            time=core.time,
            tick=core.tick,
            trial=core.trial,
            playing=self.playing,
            clock=self.settings.clock,
            robots=tuple(sorted(waiting_for)),
            missed=self._missed,
        )
        view.append((self.keys.sim_status, status))
        publish = self.transport.publish
        for key, message in view:
            publish(key, message)

    def _percept_key(self, robot: str) -> str:
        key = self._percept_keys.get(robot)
        if key is None:
            key = self._percept_keys[robot] = self.keys.percept(robot)
        return key

    def _present_robots(self) -> frozenset[str]:
        robots = self.core.robots if self._has_world else ()
        return frozenset(robot for robot in robots if robot in self._presence)

    # --- inputs ------------------------------------------------------------------------

    def _on_command(self, key: str, command: MotorCommand) -> None:
        robot = key.rsplit("/", 1)[-1]
        if not self._has_world or robot not in self.core.robots:
            self._reject("unknown_robot", f"a command for {robot!r}, not a robot of this world")
            return
        if command.sender != robot:
            self._reject("wrong_sender", f"a command on {robot}'s key from {command.sender!r}")
            return
        problem = command_problem(command)
        if problem is not None:
            self._reject("bad_command", f"a command for {robot} the world cannot run: {problem}")
            return
        if not self._barrier.offer(robot, command, self.core.tick):
            self._reject("stale_command", f"{robot}'s command for tick {command.tick} is stale")
            return
        if self._barrier.complete:
            self._tick_done()

    def _on_liveliness(self, key: str, alive: bool) -> None:
        try:
            token = self.keys.parse_alive(key)
        except KeyExprError as error:
            self._reject("bad_token", str(error))
            return
        if self._presence.change(token.robot, token.incarnation, alive) and not alive:
            self._barrier.leave(token.robot)
            log.info("%s left", token.robot)
            if self._barrier.complete:
                self._tick_done()

    def _on_control(self, key: str, control: TrialControl) -> None:
        if control.sender != REFEREE_SENDER:
            self._reject("wrong_sender", f"a {control.command} from {control.sender!r}")
            return
        if self._has_world and control.trial < self.core.trial:
            # The referee numbers every trial above all it has seen: an older one is a replay.
            where = f"trial {self.core.trial}"
            self._reject("stale_control", f"{control.command} of trial {control.trial} ({where})")
            return
        if control.command == "reset" and self._has_world and control.trial == self.core.trial:
            self._reset_again(control)
        elif control.command == "reset":
            scenario = control.scenario or self.settings.autostart
            if scenario is None:
                self._reject("bad_control", f"reset of trial {control.trial} without a scenario")
                return
            self._reset(scenario, control.seed, control.trial, control)
        elif not self._has_world or control.trial != self.core.trial:
            where = f"trial {self.core.trial}" if self._has_world else "no trial yet"
            self._reject("bad_control", f"{control.command} of trial {control.trial} ({where})")
        elif control.command == "start":
            self._obeyed(control)
            self._start()
        else:
            self._obeyed(control)
            self._pause()

    def _reset(
        self, scenario: ScenarioSpec, seed: int, trial: int, control: TrialControl | None = None
    ) -> None:
        try:
            events = self.core.reset(scenario, seed, trial)
        except FieldSimError as error:
            self._reject("bad_control", f"reset of trial {trial} refused: {error}")
            return
        self._has_world = True
        self._started = False
        self._reset_events = tuple(events)
        self._barrier.clear()
        self._missed = ()
        self.playing = False
        self._changed()
        if control is not None:
            self._obeyed(control)
        self._publish_events(self._reset_events)

    def _reset_again(self, control: TrialControl) -> None:
        """The referee resends a reset whose confirmation it missed (or the bus doubled it):
        confirm it again; rebuilding a world that has started would replay its trial."""
        if self._started:
            self._reject("stale_control", f"reset of trial {control.trial}, which has started")
            return
        self._obeyed(control)
        self._publish_events(self._reset_events)

    def _start(self) -> None:
        self._started = True
        if not self.playing:
            self.playing = True
            self._pacer.restart()
            self._changed()
            self._publish_event("start")

    def _pause(self) -> None:
        if self.playing:
            self.playing = False
            self._changed()
            self._publish_event("stop")

    def _changed(self) -> None:
        self._generation += 1
        self._signal()

    def _publish_event(self, kind: SimEventKind) -> None:
        core = self.core
        event = SimEvent(
            sender=SIMULATOR_NAME, time=core.time, tick=core.tick, trial=core.trial, kind=kind
        )
        self._publish_events((event,))

    def _publish_events(self, events: Iterable[SimEvent]) -> None:
        for event in events:
            data = {"kind": event.kind, "robot": event.robot}
            self._note("sim_event", event.trial, event.time, event.tick, data)
            self.transport.publish(self.keys.sim_event, event)

    def _obeyed(self, control: TrialControl) -> None:
        core = self.core
        data = {"command": control.command, "number": control.number}
        self._note("control", core.trial, core.time, core.tick, data)

    def _note(
        self,
        kind: Literal["control", "sim_event"],
        trial: int,
        time: float,
        tick: int,
        data: Mapping[str, object],
    ) -> None:
        entry = TimelineEntry(kind, TIMELINE_PROCESS, time=time, tick=tick, trial=trial, data=data)
        self.timeline.record(entry)

    def _reject(self, reason: str, detail: str) -> None:
        self.rejected[reason] += 1
        if reason not in self._logged:
            self._logged.add(reason)
            log.warning("dropped %s (further ones are only counted)", detail)


@dataclasses.dataclass(frozen=True, eq=False)
class _OpenTick:
    """A lockstep tick waiting for its commands: the controls' generation it was opened
    in, and the wall time its step timeout runs out."""

    generation: int
    deadline: float
