"""The chaos report's comparison of every plan with the baseline run beside it."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from launcher.chaos_report import PlanSummary, against_baseline, write_report


def summary(
    plan: str, to_goal: int, *, approach: str = "cbr", scenario: str = "3", trials: int = 100
) -> PlanSummary:
    outcomes = {"goal": to_goal, "close": 0, "block": trials - to_goal, "out": 0}
    return PlanSummary(
        plan, "", approach, scenario, "inprocess", trials, outcomes, "valid", [], {}, {}, 1.0
    )


@pytest.mark.parametrize(
    ("to_goal", "difference", "p_value", "text"),
    [
        (11, -26.0, 1.67e-05, "-26.0 against the baseline's 37.0 %, p < 0.0001"),
        (36, -1.0, 0.883, "-1.0 against the baseline's 37.0 %, p 0.883"),
        (41, 4.0, 0.562, "+4.0 against the baseline's 37.0 %, p 0.562"),
    ],
    ids=["far-below", "within-noise", "above"],
)
def test_a_plan_is_judged_against_its_baseline(
    to_goal: int, difference: float, p_value: float, text: str
) -> None:
    summaries = [summary("baseline", 37), summary("partition-5s", to_goal)]
    cost = against_baseline(summaries[1], summaries)
    assert cost is not None
    assert cost.as_json() == {
        "baseline_to_goal_pct": 37.0,
        "difference": difference,
        "p_value": p_value,
    }
    assert cost.text() == text


@pytest.mark.parametrize(
    "others",
    [
        [summary("baseline", 37, approach="reactive")],
        [summary("baseline", 37, scenario="1")],
        [summary("baseline", 0, trials=0)],
        [],
    ],
    ids=["other-approach", "other-scenario", "no-trials", "no-baseline"],
)
def test_only_a_baseline_of_the_same_approach_scenario_and_mode_counts(
    others: list[PlanSummary],
) -> None:
    plan = summary("drop-50", 30)
    assert against_baseline(plan, [*others, plan]) is None


def test_the_report_carries_the_comparison_in_json_and_markdown(tmp_path: Path) -> None:
    summaries = [summary("baseline", 37), summary("partition-5s", 11)]
    write_report(tmp_path, summaries)
    rows = json.loads((tmp_path / "report.json").read_text())
    assert [row["against_baseline"] for row in rows] == [
        None,
        {"baseline_to_goal_pct": 37.0, "difference": -26.0, "p_value": 1.67e-05},
    ]
    table = (tmp_path / "report.md").read_text().splitlines()
    assert table[2].startswith(
        "| plan | approach | mode | trials | to goal % | against the baseline |"
    )
    assert table[4].startswith("| baseline | cbr | inprocess | 100 | 37.0 | - | **valid** |")
    assert table[5].startswith(
        "| partition-5s | cbr | inprocess | 100 | 11.0 | -26.0 (p < 0.0001) |"
    )
