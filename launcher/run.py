"""`cbrsoccer run`: a match on this machine, every service its own OS process.

    cbrsoccer run --scenario 3 --approach cbr --trials 10 --seed 1 [--db cbrsoccer.db]
        [--run NAME] [--clock lockstep|realtime] [--router-port P] [--match NAME]

Starts a Zenoh router on a loopback port, then the simulator and the four robots (the two
attackers of the approach, the defender `defend-1` and the goalie `defend-2`), then the
referee, each once the one before it printed its readiness line. While the referee plays,
a progress bar on stderr counts the outcomes; at the end the run's scoreboard is printed
on stdout. The same command again resumes the run (its default name comes from the
scenario, approach and seed) at the first trial not recorded.

Exit status: 0 when every trial is recorded; 2 for a bad flag, scenario or database (one
line, nothing started); 1 when a service exits or is not ready in time (the others are
stopped, the line names it); 130 or 143 on SIGINT or SIGTERM (everything stopped). Every
service is stopped with SIGTERM, then SIGKILL after a grace period: no process is left.
"""

from __future__ import annotations

import argparse
import asyncio
import re
import signal
import socket
import sys
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Final, TextIO

from bus.command import seconds, seed
from launcher.procs import (
    Child,
    Interrupted,
    LineHandler,
    ProcessTable,
    ServiceFailed,
    ServiceSpec,
)
from referee.referee_cli import add_trial_timeout

CLOCKS: Final = ("lockstep", "realtime")
APPROACHES: Final = ("cbr", "reactive")
OUTCOME_NAMES: Final = ("goal", "close", "block", "out", "timeout")
ROBOTS: Final = (
    ("attack", 1, "attacker"),
    ("attack", 2, "attacker"),
    ("defend", 1, "defender"),
    ("defend", 2, "goalie"),
)
# A router whose port was taken between our probe and its bind is tried again elsewhere.
ROUTER_TRIES: Final = 3
_TRIAL_LINE: Final = re.compile(r"^trial (\d+)/(\d+) (\w+) ")


def _positive_int(text: str) -> int:
    if not text.isdigit() or int(text) < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number of at least 1, got {text!r}")
    return int(text)


def _port(text: str) -> int:
    if not text.isdigit() or not 1 <= int(text) <= 65535:
        raise argparse.ArgumentTypeError(f"expected a TCP port from 1 to 65535, got {text!r}")
    return int(text)


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scenario", required=True, metavar="N|FILE", help="1-4 or a TOML file")
    parser.add_argument("--approach", required=True, choices=APPROACHES)
    parser.add_argument("--trials", type=_positive_int, default=10, help="default 10")
    parser.add_argument("--seed", type=seed, default=1, help="the run's seed (default 1)")
    parser.add_argument("--db", default="cbrsoccer.db", metavar="FILE", help="default cbrsoccer.db")
    parser.add_argument(
        "--run", metavar="NAME", help="run name (default run-<scenario>-<approach>-<seed>)"
    )
    parser.add_argument("--clock", choices=CLOCKS, default="lockstep", help="default lockstep")
    parser.add_argument("--chaos", metavar="PLAN", help="a fault plan (not supported yet)")
    parser.add_argument(
        "--router-port", type=_port, metavar="P", help="the router's port (default: a free one)"
    )
    parser.add_argument("--match", default="local", metavar="NAME", help="default local")
    add_trial_timeout(parser)
    parser.add_argument(
        "--ready-timeout",
        type=seconds,
        default=60.0,
        metavar="SECONDS",
        help="how long each service may take to get ready (default 60)",
    )
    parser.add_argument(
        "--grace",
        type=seconds,
        default=5.0,
        metavar="SECONDS",
        help="how long a service may take to stop before SIGKILL (default 5)",
    )


@dataclass(frozen=True)
class Plan:
    """The match to launch, checked."""

    scenario: str
    approach: str
    trials: int
    seed: int
    db: str
    run: str
    clock: str
    match: str
    timeout: float
    ready_timeout: float
    grace: float
    router_port: int | None
    recorded: int

    @property
    def to_play(self) -> int:
        return self.trials - self.recorded


def default_run_name(scenario: str, approach: str, seed: int) -> str:
    label = scenario if scenario.isdecimal() else Path(scenario).stem
    return f"run-{label}-{approach}-{seed}"


def run(args: argparse.Namespace) -> int:
    from bus.errors import BusError
    from bus.keys import MatchKeys
    from field_sim.errors import FieldSimError
    from field_sim.scenarios import load_scenario
    from referee.errors import RefereeError
    from referee.store import Store, StoreError

    if args.chaos is not None:
        return _fail(f"--chaos {args.chaos}: chaos plans are not supported yet", 2)
    name = args.run or default_run_name(args.scenario, args.approach, args.seed)
    try:
        MatchKeys(args.match)
        scenario = load_scenario(args.scenario)
        folder = Path(args.db).parent
        if not folder.is_dir():
            raise StoreError(f"cannot create {args.db}: there is no directory {folder}")
        with Store.open(args.db) as store:
            runs = {r.name: r for r in store.runs()}
            known = runs.get(name)
            if known is not None and known.seed != args.seed:
                raise StoreError(
                    f"run {name!r} exists with seed {known.seed}, not {args.seed} "
                    "(choose another --run name)"
                )
            done = store.recorded(known, args.scenario, args.approach) if known else set()
    except (BusError, FieldSimError, RefereeError) as error:
        return _fail(str(error), 2)
    recorded = sum(1 for number in done if number < args.trials)
    plan = Plan(
        scenario=args.scenario,
        approach=args.approach,
        trials=args.trials,
        seed=args.seed,
        db=args.db,
        run=name,
        clock=args.clock,
        match=args.match,
        timeout=args.timeout,
        ready_timeout=args.ready_timeout,
        grace=args.grace,
        router_port=args.router_port,
        recorded=recorded,
    )
    _say(
        f"run {name}: {scenario.name}, {args.approach}, {args.trials} trials "
        f"({recorded} recorded, {plan.to_play} to play), clock {args.clock}, db {args.db}"
    )
    if plan.to_play:
        status = asyncio.run(_launch(plan))
        if status != 0:
            return status
    return _print_scoreboard(args.db, name)


async def _launch(plan: Plan) -> int:
    loop = asyncio.get_running_loop()
    table = ProcessTable()
    for signum in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(signum, table.interrupt, signum)
    progress = Progress(plan.trials, plan.recorded, sys.stderr)
    try:
        try:
            await _start_services(plan, table, progress)
            await _supervise(table)
        finally:
            progress.close()
    except Interrupted as interrupt:
        _say(f"{interrupt}: stopping every service; the trials recorded so far are kept")
        status = 128 + interrupt.signum
    except ServiceFailed as failure:
        _say(f"{failure}; stopping the others")
        status = 1
    else:
        status = 0
    finally:
        await table.stop_all(plan.grace)
        for signum in (signal.SIGINT, signal.SIGTERM):
            loop.remove_signal_handler(signum)
    return status


async def _start_services(plan: Plan, table: ProcessTable, progress: Progress) -> None:
    timeout = plan.ready_timeout
    endpoint = ""
    for attempt in range(1, ROUTER_TRIES + 1):
        port = plan.router_port or _free_port()
        endpoint = f"tcp/127.0.0.1:{port}"
        router = await _start(table, router_spec(endpoint))
        try:
            await table.until_ready([router], timeout)
            break
        except ServiceFailed:
            # Someone took the port between our probe and the router's bind: try another.
            if plan.router_port or attempt == ROUTER_TRIES or router.returncode != 2:
                raise
            table.children.remove(router)
    services = [await _start(table, sim_spec(plan, endpoint))]
    for team, number, role in ROBOTS:
        services.append(await _start(table, robot_spec(plan, endpoint, team, number, role)))
    await table.until_ready(services, timeout)
    referee = await _start(table, referee_spec(plan, endpoint), progress.on_line)
    try:
        await table.until_ready([referee], timeout)
    except ServiceFailed:
        if referee.returncode != 0:
            raise  # else it found nothing left to play: the supervisor sees it done


async def _supervise(table: ProcessTable) -> None:
    """Until the referee is done; ServiceFailed as soon as any service exits otherwise."""
    while True:
        if table.interrupted is not None:
            raise Interrupted(table.interrupted)
        dead = table.dead()
        if dead is not None:
            if dead.name == "referee" and dead.returncode == 0:
                return
            raise ServiceFailed(
                f"{dead.name} (pid {dead.pid}) {dead.describe_exit()}{dead.last_words()}"
            )
        await table.wait_change()


async def _start(
    table: ProcessTable, spec: ServiceSpec, on_line: LineHandler | None = None
) -> Child:
    child = await table.start(spec, on_line)
    _say(f"started {spec.name} (pid {child.pid})")
    return child


# --- the services' command lines ----------------------------------------------------------


def _module(name: str) -> tuple[str, ...]:
    return (sys.executable, "-m", name)


def router_spec(endpoint: str) -> ServiceSpec:
    return ServiceSpec("router", (*_module("bus"), "--listen", endpoint), r"^router listening ")


def sim_spec(plan: Plan, endpoint: str) -> ServiceSpec:
    argv = (
        *_module("field_sim"),
        *("--router", endpoint, "--match", plan.match, "--clock", plan.clock),
        *("--connect-timeout", "10"),
    )
    return ServiceSpec("sim", argv, r"^sim ready: ", wave=1)


def robot_spec(plan: Plan, endpoint: str, team: str, number: int, role: str) -> ServiceSpec:
    name = f"{team}-{number}"
    argv = (
        *_module("agents"),
        *("--id", str(number), "--team", team, "--role", role, "--approach", plan.approach),
        *("--router", endpoint, "--match", plan.match, "--connect-timeout", "10"),
    )
    return ServiceSpec(name, argv, rf"^robot {re.escape(name)} ready ", wave=1)


def referee_spec(plan: Plan, endpoint: str) -> ServiceSpec:
    argv = (
        *_module("referee"),
        *("--router", endpoint, "--match", plan.match, "--db", plan.db, "--run", plan.run),
        *("--scenario", plan.scenario, "--approach", plan.approach),
        *("--trials", str(plan.trials), "--seed", str(plan.seed)),
        *("--timeout", repr(plan.timeout), "--ready-timeout", repr(plan.ready_timeout)),
    )
    return ServiceSpec("referee", argv, r"^referee ready: ", wave=2)


# --- progress and the end -----------------------------------------------------------------


class Progress:
    """A progress bar of the referee's trial lines: one line per trial unless on a TTY."""

    WIDTH: Final = 24

    def __init__(self, trials: int, recorded: int, out: TextIO) -> None:
        self.trials = trials
        self.done = recorded
        self.outcomes: Counter[str] = Counter()
        self._out = out
        self._redraw = out.isatty()
        self._drawn = False

    def on_line(self, _source: object, line: str) -> None:
        found = _TRIAL_LINE.match(line)
        if found is None:
            return
        self.done += 1
        self.outcomes[found[3]] += 1
        self._draw()

    def render(self) -> str:
        filled = self.WIDTH * min(self.done, self.trials) // self.trials
        bar = "#" * filled + "-" * (self.WIDTH - filled)
        counts = " ".join(f"{name} {self.outcomes[name]}" for name in OUTCOME_NAMES)
        return f"[{bar}] {self.done}/{self.trials}  {counts}"

    def close(self) -> None:
        if self._redraw and self._drawn:
            self._out.write("\n")
            self._out.flush()

    def _draw(self) -> None:
        if self._redraw:
            self._out.write("\r" + self.render())
        else:
            self._out.write(self.render() + "\n")
        self._drawn = True
        self._out.flush()


def _print_scoreboard(db: str, run_name: str) -> int:
    from referee.errors import RefereeError
    from referee.scoreboard import read_scores, to_text
    from referee.store import Store

    try:
        with Store.open(db, readonly=True) as store:
            scores = read_scores(store, run_name)
    except RefereeError as error:
        return _fail(str(error), 1)
    print("\n".join(to_text(scores, db)), flush=True)
    return 0


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        probe.bind(("127.0.0.1", 0))
        port: int = probe.getsockname()[1]
        return port


def _say(line: str) -> None:
    print(f"cbrsoccer run: {line}", file=sys.stderr, flush=True)


def _fail(message: str, status: int) -> int:
    _say(message)
    return status
