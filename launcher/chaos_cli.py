"""`cbrsoccer chaos`: the chaos suite — fault plans on real runs, checked, in one report.

    cbrsoccer chaos [PLAN|NAME ...] [--approach cbr|reactive|both] [--scenario 3]
        [--trials 10] [--seed 1] [--report DIR]
    cbrsoccer chaos --inprocess --seeds 200 [--seed 0] everything

Distributed (the default): each plan is a real match (`launcher.match`: separate OS
processes, a Zenoh router, the chaos proxies, the nemesis) into `DIR/chaos.db`; its
timeline is read back and judged by every checker of `chaos.checkers`. In process
(`--inprocess`): each seed is one trial played by the in-process runner in simulated time
with the plan applied (process faults become simulated crashes, pauses and restarts), fully
deterministic; a seed whose verdict is not valid is printed with the command that replays
it. Either way `DIR` gets `report.json`, `report.md` and the timelines, and the exit
status is the worst verdict: 0 valid, 1 invalid, 2 unknown (or bad input).
"""

from __future__ import annotations

import argparse
import asyncio
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Final

from bus.command import seed
from launcher.security import add_insecure_flag
from referee.referee_cli import add_profile_flag

if TYPE_CHECKING:
    from chaos.plan import FaultPlan
    from launcher.chaos_report import PlanSummary

APPROACH_CHOICES: Final = ("cbr", "reactive", "both")
TRIAL_LIMIT: Final = 100_000
SEED_LIMIT: Final = 1_000_000


def _count(limit: int) -> Callable[[str], int]:
    def parse(text: str) -> int:
        if not text.isdigit() or not 1 <= int(text) <= limit:
            raise argparse.ArgumentTypeError(
                f"expected a whole number from 1 to {limit}, got {text!r}"
            )
        return int(text)

    return parse


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "plans",
        nargs="*",
        metavar="PLAN",
        help="plan names (chaos/plans) or TOML files (default: the whole suite)",
    )
    parser.add_argument("--approach", choices=APPROACH_CHOICES, default="cbr", help="default cbr")
    parser.add_argument("--scenario", default="3", metavar="N|FILE", help="default 3")
    parser.add_argument(
        "--trials", type=_count(TRIAL_LIMIT), default=10, help="trials per plan (default 10)"
    )
    parser.add_argument("--seed", type=seed, default=1, help="run seed, or first seed (default 1)")
    parser.add_argument(
        "--report", default="chaos-report", metavar="DIR", help="default ./chaos-report"
    )
    add_insecure_flag(parser)
    add_profile_flag(parser)
    parser.add_argument(
        "--inprocess",
        action="store_true",
        help="play in process in simulated time, one trial per seed (deterministic)",
    )
    parser.add_argument(
        "--seeds",
        type=_count(SEED_LIMIT),
        default=100,
        help="--inprocess: how many seeds, from --seed on (default 100)",
    )


def run(args: argparse.Namespace) -> int:
    from chaos.checkers import exit_status, worst
    from chaos.errors import ChaosError
    from chaos.plan import load_plan, plan_names
    from field_sim.errors import FieldSimError
    from field_sim.profile import load_profile
    from field_sim.scenarios import load_scenario
    from launcher.chaos_report import BASELINE, against_baseline, write_report

    names = args.plans or plan_names()
    try:
        plans = [(load_plan(name), name) for name in dict.fromkeys(names)]
        # The baseline first: every later plan's line can then say what its faults cost.
        plans.sort(key=lambda loaded: loaded[0].name != BASELINE)
        load_scenario(args.scenario)
        args.world = load_profile(args.profile)
    except (ChaosError, FieldSimError) as error:
        return _fail(str(error))
    folder = Path(args.report)
    if folder.exists() and not folder.is_dir():
        return _fail(f"--report {folder}: not a directory")
    approaches = ["cbr", "reactive"] if args.approach == "both" else [args.approach]
    summaries: list[PlanSummary] = []

    for plan, reference in plans:
        for approach in approaches:
            if args.inprocess:
                summary = _inprocess(plan, approach, args, folder)
            else:
                summary = _distributed(plan, reference, approach, args, folder)
            if summary is None:
                write_report(folder, summaries)
                return 130
            summaries.append(summary)
            cost = against_baseline(summary, summaries)
            _say(
                f"{plan.name} {approach}: {summary.verdict} — {summary.trials} trials, "
                f"to goal {summary.to_goal_pct} %"
                + (f" ({cost.text()})" if cost is not None else "")
                + ", "
                + ", ".join(f"{c['name']} {c['verdict']}" for c in summary.checks)
            )
            write_report(folder, summaries)
    verdict = worst(s.verdict for s in summaries)
    _say(f"verdict {verdict}: {len(summaries)} plan runs, report in {folder}")
    return exit_status(verdict)


def _distributed(
    plan: FaultPlan, reference: str, approach: str, args: argparse.Namespace, folder: Path
) -> PlanSummary | None:
    from chaos.checkers import RecordedTrial, check
    from field_sim.profile import profile_reference
    from field_sim.scenarios import open_scenario
    from launcher.chaos_report import summarise, write_timeline
    from launcher.match import MatchSettings, play_match
    from launcher.run import Progress, plan_reference
    from referee.store import Store

    folder.mkdir(parents=True, exist_ok=True)
    db = str(folder / "chaos.db")
    name = f"{plan.name}-{approach}-{Path(args.scenario).stem}-{args.seed}"
    with Store.open(db) as store:
        known = {r.name: r for r in store.runs()}.get(name)
        label = open_scenario(args.scenario).label  # the trials' rows know it by its label
        recorded = len(store.recorded(known, label, approach)) if known else 0
        # A rerun resumes the run: the checkers judge what this match records, against this
        # match's timeline (the earlier trials were judged with theirs).
        earlier = (
            {t.number for t in store.trials(known) if t.approach == approach} if known else set()
        )
    settings = MatchSettings(
        scenario=args.scenario,
        approach=approach,
        trials=args.trials,
        seed=args.seed,
        db=db,
        run=name,
        clock="lockstep",
        match=f"chaos-{plan.name}",
        timeout=None,
        ready_timeout=60.0,
        grace=5.0,
        router_port=None,
        recorded=min(recorded, args.trials),
        chaos=plan,
        chaos_file=plan_reference(reference),
        secure=not args.insecure,
        profile=profile_reference(args.profile),
    )
    _say(f"{plan.name} {approach}: {args.trials} trials over real processes")
    started = time.monotonic()
    progress = Progress(settings.trials, settings.recorded, sys.stderr)
    try:
        report = asyncio.run(play_match(settings, on_trial_line=progress.on_line, say=_quiet))
    finally:
        progress.close()
    if report.status in (130, 143):
        return None
    if report.message:
        _say(f"{plan.name} {approach}: {report.message}")
    with Store.open(db, readonly=True) as store:
        run = store.find_run(name)
        trials = [t for t in store.trials(run) if t.approach == approach] if run else []
    timeline = report.timeline
    rows = [
        RecordedTrial(name, t.scenario, t.approach, t.number)
        for t in trials
        if t.number not in earlier
    ]
    checks = check(timeline, rows, clock="wall")
    write_timeline(folder, f"{plan.name}-{approach}", timeline)
    return summarise(
        plan=plan.name,
        description=plan.description,
        approach=approach,
        scenario=args.scenario,
        mode="distributed",
        outcomes=[t.outcome for t in trials],
        timeline=timeline,
        checks=checks,
        wall_seconds=time.monotonic() - started,
    )


def _inprocess(
    plan: FaultPlan, approach: str, args: argparse.Namespace, folder: Path
) -> PlanSummary | None:
    from launcher.chaos_inprocess import play_seeds

    started = time.monotonic()
    return play_seeds(
        plan,
        approach,
        scenario=args.scenario,
        first_seed=args.seed,
        seeds=args.seeds,
        folder=folder,
        say=_say,
        started=started,
        profile=args.world,
    )


def _say(line: str) -> None:
    print(f"cbrsoccer chaos: {line}", file=sys.stderr, flush=True)


def _quiet(_line: str) -> None:
    pass


def _fail(message: str) -> int:
    _say(message)
    return 2
