"""The chaos suite's report: one summary per plan × approach, as JSON, Markdown and timelines.

A report folder holds `report.json` (a list of `PlanSummary.as_json()`), `report.md` (the
same as a table, then each plan's first violations) and `timelines/<plan>-<approach>.jsonl`
(every entry of the plan's runs, one JSON object a line), so a run's story stays beside its
verdict, as in Maelstrom's result folders. When the plans make a robustness curve (the
baseline and `drop-N` or `noise-N` plans), `robustness.png` draws to goal against message
drop and against noise, both approaches, with their 95 % intervals.

The checkers judge safety, not how much a fault costs the team: every plan beside a
`baseline` run of the same approach, scenario and mode also shows its to goal against the
baseline's (difference in points, two-proportion p), so a fault that costs far more than it
should stands out even when every checker says valid.
"""

from __future__ import annotations

import json
import re
import statistics
from collections import Counter
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Final

from bus.timeline import TimelineEntry
from referee.rules import OUTCOMES
from referee.stats import p_text, percent, two_proportion_test, wilson_interval

if TYPE_CHECKING:
    from chaos.checkers import CheckResult, Verdict
    from launcher.pictures import CurvePoint

# The message faults a transport applies, as the timeline's `fault` entries name them.
MESSAGE_FAULTS = ("drop", "delay", "duplicate", "reorder", "partition")


@dataclass
class PlanSummary:
    """What one plan did to one approach's trials, and what the checkers said of it."""

    plan: str
    description: str
    approach: str
    scenario: str
    mode: str
    trials: int
    outcomes: dict[str, int]
    verdict: Verdict
    checks: list[dict[str, object]]
    faults: dict[str, int]
    failover: dict[str, dict[str, float | int]]
    wall_seconds: float
    failing_seeds: list[dict[str, object]] = field(default_factory=list)

    @property
    def to_goal(self) -> int:
        return self.outcomes.get("goal", 0) + self.outcomes.get("close", 0)

    @property
    def to_goal_pct(self) -> float:
        return round(percent(self.to_goal, self.trials), 1)

    def as_json(self) -> dict[str, object]:
        low, high = wilson_interval(self.to_goal, self.trials) if self.trials else (0.0, 0.0)
        return {
            "plan": self.plan,
            "description": self.description,
            "approach": self.approach,
            "scenario": self.scenario,
            "mode": self.mode,
            "trials": self.trials,
            "outcomes": self.outcomes,
            "to_goal_pct": self.to_goal_pct,
            "to_goal_ci95": [round(100 * low, 1), round(100 * high, 1)],
            "verdict": self.verdict,
            "checks": self.checks,
            "faults": self.faults,
            "failover": self.failover,
            "wall_seconds": round(self.wall_seconds, 1),
            "failing_seeds": self.failing_seeds,
        }


def summarise(
    *,
    plan: str,
    description: str,
    approach: str,
    scenario: str,
    mode: str,
    outcomes: Sequence[str],
    timeline: Sequence[TimelineEntry],
    checks: Sequence[CheckResult],
    wall_seconds: float,
) -> PlanSummary:
    from chaos.checkers import worst

    counts = Counter(outcomes)
    return PlanSummary(
        plan=plan,
        description=description,
        approach=approach,
        scenario=scenario,
        mode=mode,
        trials=len(outcomes),
        outcomes={name: counts.get(name, 0) for name in OUTCOMES},
        verdict=worst(c.verdict for c in checks),
        checks=[check_json(c) for c in checks],
        faults=faults_applied(timeline),
        failover=failover_figures(checks),
        wall_seconds=wall_seconds,
    )


BASELINE: Final = "baseline"


@dataclass(frozen=True)
class AgainstBaseline:
    """A plan's to goal against the baseline run's of the same approach, scenario, mode."""

    baseline_to_goal_pct: float
    difference: float  # percentage points, the plan's minus the baseline's
    p_value: float  # pooled two-proportion z test, two-sided

    def as_json(self) -> dict[str, float]:
        return {
            "baseline_to_goal_pct": self.baseline_to_goal_pct,
            "difference": self.difference,
            "p_value": float(f"{self.p_value:.3g}"),
        }

    def text(self) -> str:
        return (
            f"{self.difference:+.1f} against the baseline's {self.baseline_to_goal_pct} %, "
            f"p {p_text(self.p_value)}"
        )


def against_baseline(
    summary: PlanSummary, summaries: Sequence[PlanSummary]
) -> AgainstBaseline | None:
    """`summary`'s to goal against the baseline among `summaries` (None: no such baseline,
    it is the baseline, or either has no trials)."""
    if summary.plan == BASELINE or not summary.trials:
        return None
    baseline = next(
        (
            s
            for s in summaries
            if s.plan == BASELINE
            and s.trials
            and (s.approach, s.scenario, s.mode)
            == (summary.approach, summary.scenario, summary.mode)
        ),
        None,
    )
    if baseline is None:
        return None
    test = two_proportion_test(summary.to_goal, summary.trials, baseline.to_goal, baseline.trials)
    return AgainstBaseline(
        baseline.to_goal_pct,
        round(summary.to_goal_pct - baseline.to_goal_pct, 1),
        test.p_value,
    )


def check_json(check: CheckResult) -> dict[str, object]:
    first = check.violations[0] if check.violations else None
    return {
        "name": check.name,
        "verdict": check.verdict,
        "summary": check.summary,
        "violations": check.count,
        "first_violation": None
        if first is None
        else {"trial": first.trial, "tick": first.tick, "what": first.what},
        "figures": _jsonable(check.figures),
    }


def faults_applied(timeline: Iterable[TimelineEntry]) -> dict[str, int]:
    """Faults by kind: message fates from `fault` entries, process faults from the launcher's."""
    counts: Counter[str] = Counter()
    for entry in timeline:
        if entry.kind == "fault" and entry.data.get("phase") != "end":
            counts[str(entry.data.get("fault", "?"))] += 1
        elif entry.kind == "process" and entry.data.get("event") in ("kill", "pause", "restart"):
            counts[str(entry.data["event"])] += 1
    return dict(sorted(counts.items()))


def failover_figures(checks: Iterable[CheckResult]) -> dict[str, dict[str, float | int]]:
    """Failover latencies (ms) by fault kind from the failover checker's figures."""
    for check in checks:
        if check.name != "failover":
            continue
        out: dict[str, dict[str, float | int]] = {}
        latencies = check.figures.get("latencies", {})
        if not isinstance(latencies, dict):
            return out
        for kind, values in latencies.items():
            numbers = [float(v) for v in values] if isinstance(values, list | tuple) else []
            if numbers:
                out[str(kind)] = {
                    "count": len(numbers),
                    "median_ms": round(1000 * statistics.median(numbers), 1),
                    "max_ms": round(1000 * max(numbers), 1),
                }
        return out
    return {}


def write_report(folder: Path, summaries: Sequence[PlanSummary]) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    rows = []
    for summary in summaries:
        row = summary.as_json()
        cost = against_baseline(summary, summaries)
        row["against_baseline"] = cost.as_json() if cost is not None else None
        rows.append(row)
    (folder / "report.json").write_text(json.dumps(rows, indent=2) + "\n", encoding="utf-8")
    (folder / "report.md").write_text("\n".join(markdown(summaries)) + "\n", encoding="utf-8")
    curves = robustness_points(
        {(s.plan, s.approach): (s.to_goal, s.trials) for s in summaries if s.trials}
    )
    if curves:
        draw_curves(curves, folder / "robustness.png", f"chaos report: {len(summaries)} plan runs")


# A plan on a robustness curve: the baseline (level 0 of every curve), drop-N (N % of team
# messages lost) and noise-N (pose sigma N mm), as the packaged plans are named.
_CURVE_PLAN: Final = re.compile(r"^(drop|noise)-(\d+)$")


def robustness_points(
    to_goal: dict[tuple[str, str], tuple[int, int]],
) -> dict[str, list[CurvePoint]]:
    """Curves of (plan, approach) -> (to goal, trials): each curve with at least two levels."""
    from launcher.pictures import CurvePoint

    levels: dict[str, dict[str, float]] = {"drop": {}, "noise": {}}
    for plan, _ in to_goal:
        found = _CURVE_PLAN.match(plan)
        if found is not None:
            levels[found[1]][plan] = float(found[2])
    curves: dict[str, list[CurvePoint]] = {}
    for curve, plans in levels.items():
        if not plans:
            continue
        plans = {"baseline": 0.0, **plans} if any(p == "baseline" for p, _ in to_goal) else plans
        points = []
        for plan, level in plans.items():
            cells: dict[str, tuple[float, float, float]] = {}
            for (name, approach), (hits, trials) in to_goal.items():
                if name == plan and trials:
                    low, high = wilson_interval(hits, trials)
                    cells[approach] = (percent(hits, trials), 100 * low, 100 * high)
            if cells:
                points.append(CurvePoint(plan, level, cells))
        if len(points) >= 2:
            curves[curve] = points
    return curves


def curves_of_figures(figures: dict[str, Any]) -> dict[str, list[CurvePoint]]:
    """The robustness curves of `benchmarks/bench_chaos.py`'s figures (`curves`)."""
    from launcher.pictures import CurvePoint

    curves: dict[str, list[CurvePoint]] = {}
    for curve, rows in figures.items():
        points = []
        for plan, cells in rows.items():
            found = _CURVE_PLAN.match(plan)
            level = 0.0 if found is None else float(found[2])
            points.append(
                CurvePoint(
                    plan,
                    level,
                    {
                        a: (float(c["to_goal_pct"]), float(c["ci95"][0]), float(c["ci95"][1]))
                        for a, c in cells.items()
                    },
                )
            )
        curves[curve] = points
    return curves


def draw_curves(curves: dict[str, list[CurvePoint]], out: Path, title: str) -> Path:
    from launcher.pictures import robustness_figure, save

    return save(robustness_figure(curves, title), out)


def write_timeline(folder: Path, name: str, entries: Iterable[TimelineEntry]) -> Path:
    path = folder / "timelines" / f"{name}.jsonl"
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", encoding="utf-8") as out:
        for entry in entries:
            out.write(entry.to_json() + "\n")
    return path


def markdown(summaries: Sequence[PlanSummary]) -> list[str]:
    names = _check_names(summaries)
    lines = [
        "# Chaos report",
        "",
        "| plan | approach | mode | trials | to goal % | against the baseline | verdict | "
        + " | ".join(names)
        + " | faults | failover (median / max ms) | wall s |",
        "| --- " * (9 + len(names)) + "|",
    ]
    for s in summaries:
        verdicts = {str(c["name"]): str(c["verdict"]) for c in s.checks}
        faults = ", ".join(f"{k} {v}" for k, v in s.faults.items()) or "-"
        failover = (
            ", ".join(f"{k} {v['median_ms']} / {v['max_ms']}" for k, v in s.failover.items()) or "-"
        )
        cost = against_baseline(s, summaries)
        versus = f"{cost.difference:+.1f} (p {p_text(cost.p_value)})" if cost else "-"
        lines.append(
            f"| {s.plan} | {s.approach} | {s.mode} | {s.trials} | {s.to_goal_pct} | "
            f"{versus} | **{s.verdict}** | "
            + " | ".join(verdicts.get(n, "-") for n in names)
            + f" | {faults} | {failover} | {s.wall_seconds:.0f} |"
        )
    for s in summaries:
        bad = [c for c in s.checks if c["verdict"] != "valid"]
        if not bad and not s.failing_seeds:
            continue
        lines += ["", f"## {s.plan} ({s.approach}, {s.mode}): {s.verdict}", ""]
        lines += [f"- {c['name']}: {c['summary']}" for c in bad]
        for seed in s.failing_seeds[:10]:
            lines.append(f"- seed {seed['seed']} {seed['verdict']}: `{seed['replay']}`")
    return lines


def _check_names(summaries: Sequence[PlanSummary]) -> list[str]:
    names: dict[str, None] = {}
    for s in summaries:
        for c in s.checks:
            names.setdefault(str(c["name"]), None)
    return list(names)


def _jsonable(value: object) -> object:
    """Figures as JSON can carry them (tuples as lists, numbers rounded)."""
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple | set | frozenset):
        return [_jsonable(v) for v in value]
    if isinstance(value, float):
        return round(value, 4)
    if isinstance(value, int | str | bool) or value is None:
        return value
    return str(value)
