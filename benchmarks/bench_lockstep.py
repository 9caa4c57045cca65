"""Lockstep ticks per second over real Zenoh: scripted robots and the real robot processes.

The simulator in lockstep (`cbrsoccer sim`, as `cbrsoccer run` starts it) and four robot
processes on a router, two kinds side by side in the same run:

- **scripted**: four `tests/support/scripted_robot.py` processes answering every percept
  with a walk command at once, so the figure is the bus's and the simulator's ceiling;
- **real**: the four robots `cbrsoccer run` starts (`launcher.match.robot_spec`: the two
  CBR attackers, the defender and the goalie, their brains, beliefs, coordination and
  timelines), the figure the target names.

This process is the referee: each run resets the world to scenario 3 (seed = the run's
number), starts it and times TICKS_PER_RUN ticks by the simulator's status, then stops it.
The kinds take turns, ROUNDS blocks of RUNS runs each, so that a change in the machine's
load touches both; the figures are medians over every run of a kind, and the ratio
scripted / real is taken in the same run. Beside them, the bare Zenoh round trip (raw
bytes, no codec) from this process's asyncio loop to an echo process and back: a lockstep
tick costs at least one such round trip, and twice the hops through the router.

Beside each rate, the CPU a tick costs over every process (this one, the router, the
simulator, the robots: their user and system time from /proc over the run, divided by the
ticks it played), the load-independent figure, and its share per process: the two cores
are shared, so a rate moves with the machine's load, the CPU per tick hardly.

The cost of security, side by side in the same run: everything on an open router, on one
enforcing credentials and the match's ACL (what `cbrsoccer run` does by default, and the
headline), and on one with mutual TLS and the ACL (`benchmarks.secured`); the bare round
trip (on keys outside the match's ACL) on the open one only. `--only`-style selection:
`BENCH_LOCKSTEP_VARIANTS=acl` measures one router.
"""

from __future__ import annotations

import asyncio
import os
import statistics
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final, Literal

import zenoh

from benchmarks.secured import VARIANTS, Router, Variant, start_router
from bus.acl import REFEREE, REFEREE_SENDER
from bus.keys import MatchKeys
from bus.messages import SimStatus, TrialControl
from bus.zenoh_transport import ZenohTransport
from field_sim.scenarios import load_scenario
from launcher.match import ROBOTS, MatchSettings, robot_spec, sim_spec
from tests.support.processes import PYTHON, REPO, Service, Services

Kind = Literal["scripted", "real"]
KINDS: Final[tuple[Kind, ...]] = ("scripted", "real")
MATCH = "bench"
HEADLINE: Final[Variant] = "acl"
TICKS_PER_RUN = 300
RUNS = 3
ROUNDS = 2
ROUND_TRIPS = 2000
TARGET_TICKS_PER_SECOND = 600.0
# The real robots within this factor of the scripted ones, in the same run.
TARGET_RATIO = 2.0
WAIT = 30.0
SCENARIO = "3"


def main(out_dir: Path) -> dict[str, Any]:
    chosen = os.environ.get("BENCH_LOCKSTEP_VARIANTS", "")
    variants_run = [v for v in VARIANTS if not chosen or v in chosen.split(",")]
    variants: dict[str, dict[str, Any]] = {}
    load = [os.getloadavg()[0]]
    with tempfile.TemporaryDirectory(prefix="bench-lockstep-") as logs:
        for variant in variants_run:
            services = Services(Path(logs))
            try:
                router = start_router(services, variant, MATCH, Path(logs))
                variants[variant] = asyncio.run(_measure(services, router, Path(logs)))
            finally:
                services.close()
            load.append(os.getloadavg()[0])
            print(f"--- {variant} router ---")
            _print(variants[variant])
    headline = HEADLINE if HEADLINE in variants else variants_run[0]
    figures: dict[str, Any] = {**variants[headline], "router": headline, "variants": variants}
    if "open" in variants:
        base = variants["open"]
        cost = {
            f"{v} {kind}": 100.0
            * (
                1.0
                - variants[v][kind]["median_ticks_per_second"]
                / base[kind]["median_ticks_per_second"]
            )
            for v in variants
            if v != "open"
            for kind in KINDS
        }
        figures["security_cost_pct"] = cost
        said = ", ".join(f"{name} {pct:+.1f} %" for name, pct in cost.items())
        print(f"cost of security (lockstep ticks/s slower than open): {said}")
        figures["median_round_trip_us"] = base["median_round_trip_us"]
    figures["load_average"] = load
    print(
        f"load average (1 min) before and after each router: {', '.join(f'{x:.2f}' for x in load)}"
    )
    return figures


async def _measure(services: Services, router: Router, logs: Path) -> dict[str, Any]:
    keys = MatchKeys(MATCH)
    client = ZenohTransport.open(router.endpoint, security=router.client(REFEREE), inline=True)
    try:
        rtt = (
            await _round_trips(services, client, keys, router.endpoint)
            if router.variant == "open"
            else []
        )
        runs = await _lockstep(services, client, keys, router, logs)
    finally:
        client.close()
    figures: dict[str, Any] = {
        "robots": len(ROBOTS),
        "scenario": SCENARIO,
        "ticks_per_run": TICKS_PER_RUN,
        "runs_per_kind": RUNS * ROUNDS,
        "round_trips": ROUND_TRIPS,
        "median_round_trip_us": statistics.median(rtt) * 1e6 if rtt else None,
        "p90_round_trip_us": statistics.quantiles(rtt, n=10)[-1] * 1e6 if rtt else None,
        "target_ticks_per_second": TARGET_TICKS_PER_SECOND,
        "target_ratio": TARGET_RATIO,
    }
    for kind in KINDS:
        rates = [run.ticks_per_second for run in runs[kind]]
        median = statistics.median(rates)
        names = sorted({name for run in runs[kind] for name in run.cpu_ms_per_tick})
        figures[kind] = {
            "ticks_per_second": rates,
            "median_ticks_per_second": median,
            "median_tick_ms": 1000.0 / median,
            "cpu_ms_per_tick": [sum(run.cpu_ms_per_tick.values()) for run in runs[kind]],
            "median_cpu_ms_per_tick": statistics.median(
                sum(run.cpu_ms_per_tick.values()) for run in runs[kind]
            ),
            "median_cpu_ms_per_tick_by_process": {
                name: statistics.median(run.cpu_ms_per_tick.get(name, 0.0) for run in runs[kind])
                for name in names
            },
        }
    figures["ratio"] = (
        figures["scripted"]["median_ticks_per_second"] / figures["real"]["median_ticks_per_second"]
    )
    return figures


async def _round_trips(
    services: Services, client: ZenohTransport, keys: MatchKeys, endpoint: str
) -> list[float]:
    script = str(REPO / "tests" / "support" / "scripted_robot.py")
    echo = services.start(
        "echo", [PYTHON, script, "--router", endpoint, "--match", MATCH, "--echo"]
    )
    echo.wait_for("^echo ready$")
    loop = asyncio.get_running_loop()
    pongs: asyncio.Queue[bytes] = asyncio.Queue()
    session = client.session
    ping = session.declare_publisher(
        f"{keys.root}/bench/ping", congestion_control=zenoh.CongestionControl.BLOCK
    )
    pong = session.declare_subscriber(
        f"{keys.root}/bench/pong",
        lambda sample: loop.call_soon_threadsafe(pongs.put_nowait, sample.payload.to_bytes()),
    )
    # The echo is there once its token is: it declared its subscriber first.
    ready: asyncio.Queue[bool] = asyncio.Queue()
    client.subscribe_liveliness(
        keys.alive_all("bench"),
        lambda key, alive: loop.call_soon_threadsafe(ready.put_nowait, alive),
    )
    assert await asyncio.wait_for(ready.get(), WAIT)
    samples = []
    payload = bytes(64)
    for _ in range(ROUND_TRIPS):
        start = time.perf_counter()
        ping.put(payload)
        await asyncio.wait_for(pongs.get(), WAIT)
        samples.append(time.perf_counter() - start)
    undeclare: Any = pong.undeclare
    undeclare()
    echo.stop()
    return samples


class _Trials:
    """The bench as the referee: reset to the scenario, start, and time ticks by status.

    The statuses are read on Zenoh's thread (an inline transport) and the loop is woken only
    when one it waits for comes: the bench's own cost stays off the simulator's cores."""

    def __init__(self, client: ZenohTransport, keys: MatchKeys) -> None:
        assert client.inline
        self.client = client
        self.keys = keys
        self.trial = 0
        self.missed = 0
        self.scenario = load_scenario(SCENARIO)
        self._loop = asyncio.get_running_loop()
        self._want: tuple[Callable[[SimStatus], bool], asyncio.Future[_Stamped]] | None = None
        self.tick = 0
        client.subscribe(keys.sim_status, self._on_status, SimStatus)

    def _on_status(self, _key: str, status: SimStatus) -> None:
        at = time.monotonic()
        if status.trial == self.trial and status.playing:
            self.missed += len(status.missed)
            self.tick = status.tick
        want = self._want
        if want is not None and want[0](status):
            self._want = None
            self._loop.call_soon_threadsafe(_settle, want[1], (at, status))

    async def until(self, done: Callable[[SimStatus], bool], what: str) -> _Stamped:
        """The first status from now on for which `done` (and when it came, monotonic)."""
        future: asyncio.Future[_Stamped] = self._loop.create_future()
        self._want = (done, future)
        try:
            return await asyncio.wait_for(future, WAIT)
        except TimeoutError:
            raise RuntimeError(f"no simulator status {what} in {WAIT:.0f} s") from None

    def control(self, command: Literal["reset", "start", "stop"], seed: int = 0) -> None:
        reset = command == "reset"
        self.client.publish(
            self.keys.referee_control,
            TrialControl(
                sender=REFEREE_SENDER,
                time=0.0,
                command=command,
                trial=self.trial,
                seed=seed if reset else 0,
                scenario=self.scenario if reset else None,
                number=self.trial,
            ),
        )

    async def run(self, seed: int, robots: int, labels: dict[int, str]) -> _Run:
        """One trial from its start: TICKS_PER_RUN ticks' rate (ticks per wall second) and
        the CPU milliseconds a tick took in each process (`labels`: pid to name; this one is
        "bench", any other child of it "router")."""
        self.trial += 1
        trial = self.trial
        self.control("reset", seed)
        await self.until(
            lambda s: s.trial == trial and len(s.robots) == robots,
            f"of trial {trial} with {robots} robots present",
        )
        self.control("start")
        started, first = await self.until(
            lambda s: s.trial == trial and s.playing, f"of trial {trial} playing"
        )
        cpu_before, tick_before = _cpu_seconds(labels), self.tick
        end = first.tick + TICKS_PER_RUN
        at, status = await self.until(
            lambda s: s.trial == trial and s.tick >= end, f"of trial {trial} at tick {end}"
        )
        cpu_after, tick_after = _cpu_seconds(labels), self.tick
        self.control("stop")
        ticks = max(1, tick_after - tick_before)
        cpu = {
            name: 1000.0 * (cpu_after[name] - cpu_before.get(name, 0.0)) / ticks
            for name in cpu_after
        }
        return _Run((status.tick - first.tick) / (at - started), cpu)


@dataclass(frozen=True)
class _Run:
    ticks_per_second: float
    cpu_ms_per_tick: dict[str, float]


_CLOCK_TICK = os.sysconf("SC_CLK_TCK")


def _cpu_seconds(labels: dict[int, str]) -> dict[str, float]:
    """User and system CPU seconds so far of this process and of each child, by label."""
    seconds = {"bench": time.process_time()}
    me = os.getpid()
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            # Fields after the command's closing parenthesis: state, ppid, ..., utime, stime.
            fields = (entry / "stat").read_text().rpartition(")")[2].split()
        except OSError:
            continue
        if int(fields[1]) != me:
            continue
        name = labels.get(int(entry.name), "router")
        seconds[name] = seconds.get(name, 0.0) + (int(fields[11]) + int(fields[12])) / _CLOCK_TICK
    return seconds


_Stamped = tuple[float, SimStatus]


def _settle(future: asyncio.Future[_Stamped], value: _Stamped) -> None:
    if not future.done():
        future.set_result(value)


async def _lockstep(
    services: Services, client: ZenohTransport, keys: MatchKeys, router: Router, logs: Path
) -> dict[Kind, list[_Run]]:
    settings = _settings(logs)
    trials = _Trials(client, keys)
    sim = services.start("sim", [*sim_spec(settings, router.endpoint).argv, *router.flags("sim")])
    sim.wait_for("^sim ready")
    runs: dict[Kind, list[_Run]] = {kind: [] for kind in KINDS}
    for _ in range(ROUNDS):
        for kind in KINDS:
            robots = _start_robots(services, kind, settings, router)
            labels = {sim.pid: "sim", **{robot.pid: "robots" for robot in robots}}
            for _ in range(RUNS):
                runs[kind].append(await trials.run(trials.trial, len(robots), labels))
            for robot in robots:
                robot.stop()
    if trials.missed:
        print(f"warning: {trials.missed} commands missed the step timeout during the runs")
    return runs


def _start_robots(
    services: Services, kind: Kind, settings: MatchSettings, router: Router
) -> Sequence[Service]:
    script = str(REPO / "tests" / "support" / "scripted_robot.py")
    started = []
    for team, number, role in ROBOTS:
        name = f"{team}-{number}"
        if kind == "scripted":
            argv = [PYTHON, script, "--router", router.endpoint, "--match", MATCH, "--robot", name]
        else:
            argv = list(robot_spec(settings, router.endpoint, team, number, role).argv)
        started.append(services.start(f"{name}-{kind}", [*argv, *router.flags(name)]))
    for service in started:
        service.wait_for(r"^robot \S+ ready")
    return started


def _settings(logs: Path) -> MatchSettings:
    """What `cbrsoccer run --scenario 3 --approach cbr --clock lockstep` would launch."""
    return MatchSettings(
        scenario=SCENARIO,
        approach="cbr",
        trials=RUNS * ROUNDS * len(KINDS),
        seed=0,
        db=str(logs / "unused.db"),
        run="bench",
        clock="lockstep",
        match=MATCH,
        timeout=None,
        ready_timeout=WAIT,
        grace=5.0,
        router_port=None,
        recorded=0,
    )


def _print(figures: dict[str, Any]) -> None:
    print(f"{'measure':<48}{'median':>10}")
    for kind in KINDS:
        rate = figures[kind]["median_ticks_per_second"]
        print(f"{f'lockstep ticks/s, {kind} robots':<48}{rate:>10.0f}")
        print(f"{f'lockstep tick (ms), {kind} robots':<48}{1000.0 / rate:>10.2f}")
    print(f"{'ratio scripted / real':<48}{figures['ratio']:>10.2f}")
    for kind in KINDS:
        cpu = figures[kind]["median_cpu_ms_per_tick"]
        print(f"{f'CPU per tick (ms, all processes), {kind} robots':<48}{cpu:>10.2f}")
    if figures["median_round_trip_us"] is not None:
        print(f"{'bare Zenoh round trip (us)':<48}{figures['median_round_trip_us']:>10.0f}")
        print(f"{'bare Zenoh round trip p90 (us)':<48}{figures['p90_round_trip_us']:>10.0f}")
    for kind in KINDS:
        runs = ", ".join(f"{rate:.0f}" for rate in figures[kind]["ticks_per_second"])
        print(f"runs, {kind}: {runs} ticks/s")
        shares = figures[kind]["median_cpu_ms_per_tick_by_process"]
        said = ", ".join(f"{name} {ms:.2f}" for name, ms in shares.items())
        print(f"CPU per tick (ms), {kind}: {said}")
    print(f"target: real >= {TARGET_TICKS_PER_SECOND:.0f} ticks/s, ratio <= {TARGET_RATIO:.1f}")
