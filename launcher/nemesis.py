"""The launcher's part of a fault plan: process faults and link faults, on time (DESIGN.md §9).

Message faults and noise are applied inside each service (`cbrsoccer <service> --chaos`);
what only the launcher can do is done here, because it owns the process table and the
chaos TCP proxies between each service and the router: SIGKILL a process (and start a new
incarnation `restart_after` seconds later), SIGSTOP and SIGCONT it, reset, blackhole, slow
or throttle its link.

Plans say *when* in simulated seconds within a trial, so the nemesis follows the match on
the bus (its own Zenoh session, straight to the router, never through a proxy): the
referee's resets give each trial's number, the simulator's status its time. Roles are
resolved from the robots' timeline as the launcher collects it (`chaos.roles`). Durations
(`restart_after`, `duration`) are wall seconds: a SIGSTOP lasts as long as the machine's
clock says, whatever the simulation does meanwhile. Every fault applied is a timeline
entry, and so is the start and end of every window (partitions and link faults), which the
checkers read to excuse a split brain while the team was really cut in two.
"""

from __future__ import annotations

import asyncio
import signal
from collections import Counter
from collections.abc import Awaitable, Callable, Mapping, Sequence
from typing import Any

from bus.credentials import NO_CREDENTIALS, ClientSecurity
from bus.errors import KeyExprError
from bus.keys import MatchKeys, parse_alive
from bus.messages import Belief, SimStatus, TrialControl
from bus.timeline import EntryKind, TimelineEntry
from bus.transport import Transport
from chaos.faults import LinkFault, PartitionFault, ProcessFault
from chaos.plan import FaultPlan
from chaos.proxy import LinkProxy
from chaos.roles import RoleTracker
from chaos.targets import REFEREE, ROLES
from launcher.procs import Child, ProcessTable

NEMESIS = "launcher"
Window = LinkFault | PartitionFault


def needs_proxies(plan: FaultPlan) -> bool:
    """Link faults and link-layer partitions need a proxy in front of every service."""
    return bool(plan.link_faults or plan.link_partitions)


WindowKey = tuple[int, int] | tuple[int, int, str]
# Wall seconds a healed or reset window waits at most for its robots to be heard again.
RETURN_LIMIT = 5.0
# Wall seconds after which a reset whose robot's token the router never dropped is over.
RESET_SETTLES = 2.0


class Nemesis:
    def __init__(
        self,
        plan: FaultPlan,
        *,
        robots: Sequence[str],
        table: ProcessTable,
        proxies: Mapping[str, LinkProxy],
        restart: Callable[[str], Awaitable[Child]],
        record: Callable[[TimelineEntry], None],
        wall_clock: Callable[[], float],
    ) -> None:
        self.plan = plan
        self.robots = tuple(robots)
        self.table = table
        self.proxies = proxies
        self.roles = RoleTracker(self.robots)
        self._restart = restart
        self._record = record
        self._wall = wall_clock
        self._numbers: dict[int, int] = {}
        self._done: set[tuple[int, int]] = set()  # (fault index, wire trial) applied
        # Windows open, their targets: (fault, trial) (a reset's also names its robot).
        self._open: dict[WindowKey, frozenset[str]] = {}
        self._trial: int | None = None
        self._timers: list[asyncio.TimerHandle] = []
        self._tasks: set[asyncio.Task[Any]] = set()
        self._counts: Counter[str] = Counter()
        self._transport: Transport | None = None
        self._moment: tuple[int | None, int, float, int] | None = None
        self._playing: int | None = None  # the trial being played, by the last status
        self._pauses: dict[int, tuple[Child, ProcessFault]] = {}  # pid → the pause holding it
        self._absent: set[str] = set()  # robots whose token the router has dropped
        # Windows whose links are healed (or were reset) but whose robots are not all back:
        # robot → what it is waiting for ("drop" of its token by the router, the "token"
        # back, then to "speak": its first belief).
        self._returning: dict[WindowKey, tuple[Window, dict[str, str]]] = {}

    async def open(
        self, router: str, match: str, *, security: ClientSecurity = NO_CREDENTIALS
    ) -> None:
        """Follow the match at `router` (as `security`, the launcher's read-only watcher):
        resets (trial numbers) and the simulator's status."""
        from bus.zenoh_transport import ZenohTransport

        keys = MatchKeys(match)
        loop = asyncio.get_running_loop()
        transport = await asyncio.to_thread(
            ZenohTransport.open, router, loop=loop, connect_timeout=10.0, security=security
        )
        self._transport = transport
        transport.subscribe(keys.referee_control, self._on_control, TrialControl)
        transport.subscribe(keys.sim_status, self._on_status, SimStatus)
        if needs_proxies(self.plan):
            # Only a link window waits for its robots to be heard again.
            transport.subscribe_liveliness(keys.alive_all(), self._on_alive, history=False)
            for team in ("attack", "defend"):
                transport.subscribe(keys.belief_all(team), self._on_belief, Belief)

    def observe(self, entry: TimelineEntry) -> None:
        """Every timeline entry the launcher collects (the robots' say who holds which role)."""
        self.roles.observe(entry)

    def applied(self) -> dict[str, int]:
        return dict(sorted(self._counts.items()))

    async def close(self) -> None:
        for timer in self._timers:
            timer.cancel()
        for task in list(self._tasks):
            task.cancel()
        for child in self.table.children:
            if child.paused:
                child.signal(signal.SIGCONT)
                child.paused = False
        for proxy in self.proxies.values():
            proxy.heal()
        if self._transport is not None:
            self._transport.close()

    # --- following the match -------------------------------------------------------------

    def _on_control(self, _key: str, control: TrialControl) -> None:
        if control.command == "reset" and control.number >= 0:
            self._numbers[control.trial] = control.number

    def _on_status(self, _key: str, status: SimStatus) -> None:
        if status.trial != self._trial:
            self._close_windows()
            self._end_pauses()
            self._trial = status.trial
        self._playing = status.trial if status.playing else None
        if not status.playing:
            # The trial is over (or not begun): its windows and pauses close with it, so
            # that a robot cut off or stopped by one is back for the referee's next reset.
            self._close_windows()
            self._end_pauses()
            return
        number = self._numbers.get(status.trial)
        self._moment = (number, status.trial, status.time, status.tick)
        self._process_faults(number, status)
        self._windows(number, status)

    # --- process faults ------------------------------------------------------------------

    def _process_faults(self, number: int | None, status: SimStatus) -> None:
        for fault in self.plan.process_faults:
            key = (fault.index, status.trial)
            if fault.kind == "referee-kill" and number is not None:
                # Once per trial of the run: the next referee plays the trial again under a
                # new id, and killing it each time could replay the trial for ever.
                key = (fault.index, -1 - number)
            if key in self._done or not fault.in_trial(number):
                continue
            if status.time < self.plan.fault_time(fault, number):
                continue
            self._done.add(key)
            if fault.kind == "referee-kill":
                victims = frozenset({REFEREE})
            else:
                victims = self.plan.targets(fault.index, fault.target, number, self.roles.context())
            # After the statuses already delivered (a loaded machine delivers them late, in
            # a batch): the moment the fault is placed at is then as new as can be known,
            # and a fault due in a trial that has ended since is not carried into the next.
            asyncio.get_running_loop().call_soon(
                self._apply_in, fault, sorted(victims), status.trial
            )

    def _apply_in(self, fault: ProcessFault, victims: list[str], trial: int) -> None:
        if self._playing != trial:
            self._counts["late"] += 1
            return
        for name in victims:
            self._apply(fault, name)

    def _apply(self, fault: ProcessFault, name: str) -> None:
        child = self.table.running(name)
        if child is None or child.paused:
            return
        role = fault.target if fault.target in ROLES else None
        if fault.kind == "pause":
            child.paused = True
            child.signal(signal.SIGSTOP)
            self._pauses[child.pid] = (child, fault)
            self._process_entry(child, "pause", fault, role)
            duration = fault.duration if fault.duration is not None else 0.0
            self._later(duration, lambda: self._resume(child, fault))
            return
        child.planned_exit = True
        child.signal(signal.SIGKILL)
        self._process_entry(child, "kill", fault, role)
        if fault.restart_after is not None:
            self._later(fault.restart_after, lambda: self._spawn(self._restart(name)))

    def _end_pauses(self) -> None:
        """A trial's pauses end with it: a robot still stopped when the next trial starts
        would play it stopped (and no teammate of that trial could take over from it)."""
        for child, fault in list(self._pauses.values()):
            self._resume(child, fault)

    def _resume(self, child: Child, fault: ProcessFault) -> None:
        self._pauses.pop(child.pid, None)
        if child.paused and child.returncode is None:
            child.paused = False
            child.signal(signal.SIGCONT)
            self._process_entry(child, "resume", fault, None)

    def _process_entry(
        self, child: Child, event: str, fault: ProcessFault, role: str | None
    ) -> None:
        self._counts[event] += 1
        self._record(
            self._entry(
                "process",
                child.name,
                incarnation=child.incarnation,
                data={
                    "event": event,
                    "pid": child.pid,
                    "status": None,
                    "planned": True,
                    "plan_fault": fault.index,
                    "role": role,
                },
            )
        )

    # --- windows: link faults and partitions ---------------------------------------------

    def _windows(self, number: int | None, status: SimStatus) -> None:
        for fault in self.plan.window_faults:
            key = (fault.index, status.trial)
            if isinstance(fault, LinkFault) and fault.effect == "reset":
                if key not in self._done and fault.window.active(number, status.time):
                    self._done.add(key)
                    for name in self._link_targets(fault, number):
                        self._reset(fault, name, key)
                continue
            active = fault.window.active(number, status.time)
            if active and key not in self._open and key not in self._done:
                self._done.add(key)
                self._begin(fault, key, number)
            elif not active and key in self._open:
                self._end(fault, key)

    def _link_targets(self, fault: LinkFault, number: int | None) -> frozenset[str]:
        return self.plan.targets(fault.index, fault.target, number, self.roles.context())

    def _begin(self, fault: Window, key: tuple[int, int], number: int | None) -> None:
        if isinstance(fault, PartitionFault):
            # A link-layer partition cuts every group but the first from the router.
            cut = frozenset(r for group in fault.groups[1:] for r in group)
            self._open[key] = cut if fault.layer == "link" else frozenset()
            for name in self._open[key]:
                self._proxy(name, lambda p: p.blackhole(True))
            self._window_entry(fault, "begin", sorted(cut) if fault.layer == "link" else [])
            self._counts["partition"] += 1
            return
        targets = self._link_targets(fault, number)
        self._open[key] = targets
        for name in targets:
            if fault.effect == "blackhole":
                self._proxy(name, lambda p: p.blackhole(True))
            elif fault.effect == "latency":
                self._proxy(name, lambda p: p.set_latency(fault.latency, fault.jitter))
            elif fault.effect == "throttle":
                self._proxy(name, lambda p: p.set_rate(fault.rate))
        self._window_entry(fault, "begin", sorted(targets))
        self._counts[fault.effect] += 1

    def _end(self, fault: Window, key: WindowKey, *, now: bool = False) -> None:
        """Heal the window's links. Its robots are cut off until they are heard again: a
        blackholed session the router dropped comes back up to about 2 s after the heal,
        and a robot's first percepts after it may still be lost. So the window ends at the
        first belief of each, once its token is back (`now`: at once, the trial is over)."""
        cut = self._open.pop(key)
        for name in cut:
            self._proxy(name, lambda p: p.heal())
        if cut and not now:
            stages = {name: "token" if name in self._absent else "speak" for name in cut}
            self._await_return(key, fault, stages)
            return
        self._window_entry(fault, "end", [])

    def _close_windows(self) -> None:
        """A trial's windows close with it."""
        faults = {f.index: f for f in self.plan.window_faults}
        for key in list(self._open):
            self._end(faults[key[0]], key, now=True)
        for key in list(self._returning):
            self._returned(key)

    def _reset(self, fault: LinkFault, name: str, key: tuple[int, int]) -> None:
        """Reset `name`'s link. The router drops its session, and until the robot is heard
        again the team cannot hear it: a partition, recorded as a window from the reset to
        its first belief after its token is back (if the router never dropped the token
        within `RESET_SETTLES`, its first belief after that)."""
        self._proxy(name, lambda p: p.reset())
        self._counts["reset"] += 1
        window = (key[0], key[1], name)
        self._window_entry(fault, "begin", [name])
        self._await_return(window, fault, {name: "drop"})

        def settled() -> None:
            held = self._returning.get(window)
            if held is not None and held[1].get(name) == "drop":
                held[1][name] = "speak"

        self._later(RESET_SETTLES, settled)

    def _await_return(self, key: WindowKey, fault: Window, stages: dict[str, str]) -> None:
        self._returning[key] = (fault, stages)
        self._later(RETURN_LIMIT, lambda: self._returned(key))

    def _on_alive(self, key: str, alive: bool) -> None:
        try:
            robot = parse_alive(key).robot
        except KeyExprError:
            return
        if alive:
            self._absent.discard(robot)
        else:
            self._absent.add(robot)
        before, after = ("token", "speak") if alive else ("drop", "token")
        for _, stages in self._returning.values():
            if stages.get(robot) == before:
                stages[robot] = after

    def _on_belief(self, _key: str, belief: Belief) -> None:
        moment = self._moment
        if moment is not None and belief.trial == moment[1] and belief.tick > moment[3]:
            # A robot's belief can be ahead of the last status heard: the window it ends
            # lasts to the tick it was made in.
            self._moment = (moment[0], moment[1], belief.time, belief.tick)
        for key, (_, stages) in list(self._returning.items()):
            if stages.get(belief.robot) == "speak":
                del stages[belief.robot]
                if not stages:
                    self._returned(key)

    def _returned(self, key: WindowKey) -> None:
        """The window's robots are back (or the wait is over): it ends now."""
        held = self._returning.pop(key, None)
        if held is not None:
            self._window_entry(held[0], "end", [])

    def _window_entry(self, fault: Window, phase: str, targets: list[str]) -> None:
        kind = fault.kind if isinstance(fault, PartitionFault) else fault.effect
        data: dict[str, object] = {
            "fault": kind,
            "plan_fault": fault.index,
            "target": ",".join(targets),
            "phase": phase,
        }
        if isinstance(fault, PartitionFault):
            data["layer"] = fault.layer
            data["groups"] = [list(g) for g in fault.groups]
        self._record(self._entry("fault", NEMESIS, data=data))

    def _proxy(self, name: str, act: Callable[[LinkProxy], object]) -> None:
        proxy = self.proxies.get(name)
        if proxy is not None:
            act(proxy)

    # --- helpers -------------------------------------------------------------------------

    def _entry(
        self,
        kind: EntryKind,
        process: str,
        *,
        data: dict[str, object],
        incarnation: str = "",
    ) -> TimelineEntry:
        _, trial, time, tick = self._moment or (None, None, None, None)
        return TimelineEntry(
            kind,
            process,
            incarnation,
            wall=self._wall(),
            time=time,
            tick=tick,
            trial=trial,
            data=data,
        )

    def _later(self, seconds: float, callback: Callable[[], None]) -> None:
        loop = asyncio.get_running_loop()
        self._timers.append(loop.call_later(seconds, callback))

    def _spawn(self, work: Awaitable[Child]) -> None:
        async def run() -> None:
            try:
                await work
            except Exception as error:  # a restart that fails is a finding, not a crash
                self._record(
                    self._entry("error", NEMESIS, data={"where": "restart", "error": str(error)})
                )

        task = asyncio.ensure_future(run())
        self._tasks.add(task)
        task.add_done_callback(self._tasks.discard)
