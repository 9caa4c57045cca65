"""The scoreboard as text: the paper's Tables 1 to 3 and the tests of CBR against reactive,
laid out as the paper lays them out, columns two spaces apart."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Final

from referee.scoreboard import OutcomeRow, RunScore
from referee.settings import describe
from referee.stats import p_text


def render(scores: Sequence[RunScore], where: str) -> list[str]:
    """The paper's tables, run by run, as lines for a terminal."""
    if not scores:
        return [f"no runs in {where}"]
    lines: list[str] = []
    for score in scores:
        if lines:
            lines.append("")
        lines.extend(_run_text(score))
    return lines


def _run_text(score: RunScore) -> list[str]:
    run = score.run
    state = f"finished {run.finished}" if run.finished else "not finished"
    trials = f"{score.trials} trial{'' if score.trials == 1 else 's'}"
    lines = [f"run {run.name!r}: seed {run.seed}, {trials}, started {run.started}, {state}"]
    played = describe(run.settings)
    if played:
        lines.append(f"settings: {played}")
    if not score.outcomes:
        return lines
    lines += ["", "Table 1. Ball outcome classification and defender's ball possession"]
    header: list[_Cell] = [_Cell(""), _Cell(""), _Cell("")]
    header += [_Cell("ball classification (%)", span=7), _Cell("defender's possession", span=2)]
    table = [header, [_Cell(name) for name in _TABLE1_COLUMNS]]
    for row in score.outcomes:
        low, high = row.to_goal_ci95
        values = [
            row.scenario,
            row.approach,
            str(row.trials),
            *(f"{pct:.1f}" for pct in _percentages(row)),
            f"[{low:.1f}, {high:.1f}]",
            f"{row.defender_possession_mean:.2f}",
            f"{row.defender_possession_std:.2f}",
        ]
        table.append([_Cell(value) for value in values])
    lines += _render(table, left=2)
    if score.backups:
        lines += [
            "",
            "Table 2. Back-ups per trial of robots A (attack-1) and B (attack-2), reactive",
        ]
        lines += _pair_table(
            "robot",
            ("A", "B"),
            [
                (r.scenario, r.trials, (r.a_mean, r.b_mean), (r.a_pct, r.b_pct))
                for r in score.backups
            ],
        )
    if score.cases:
        lines += ["", "Table 3. Single- and multiple-robot cases used per trial, cbr"]
        lines += _pair_table(
            "case",
            ("single", "mult"),
            [
                (
                    r.scenario,
                    r.trials,
                    (r.single_mean, r.multiple_mean),
                    (r.single_pct, r.multiple_pct),
                )
                for r in score.cases
            ],
        )
    if score.significance:
        lines += [
            "",
            "CBR against reactive (two-sided z tests: to goal and out pooled "
            "two-proportion, possession difference of means)",
        ]
        table = [
            [
                _Cell(name)
                for name in ("scenario", "measure", "cbr", "reactive", "difference", "z", "p")
            ]
        ]
        for sig in score.significance:
            unit = "" if sig.measure == "possession" else " %"
            digits = 2 if sig.measure == "possession" else 1
            table.append(
                [
                    _Cell(sig.scenario),
                    _Cell(sig.measure.replace("_", " ")),
                    _Cell(f"{sig.cbr:.{digits}f}{unit}"),
                    _Cell(f"{sig.reactive:.{digits}f}{unit}"),
                    _Cell(f"{sig.difference:+.{digits}f}"),
                    _Cell(f"{sig.z:+.2f}"),
                    _Cell(p_text(sig.p_value)),
                ]
            )
        lines += _render(table, left=2)
    return lines


_TABLE1_COLUMNS: Final = (
    "scenario", "approach", "trials", "goal", "close", "block", "out", "unfinished",
    "to goal", "95% CI", "avg", "stdev",
)  # fmt: skip


def _percentages(row: OutcomeRow) -> tuple[float, ...]:
    return (
        row.goal_pct,
        row.close_pct,
        row.block_pct,
        row.out_pct,
        row.unfinished_pct,
        row.to_goal_pct,
    )


_Pair = tuple[str, int, tuple[float, float], tuple[float, float]]


def _pair_table(kind: str, names: tuple[str, str], pairs: Sequence[_Pair]) -> list[str]:
    """Tables 2 and 3 as the paper lays them out: a pair of columns per scenario."""
    table = [
        [_Cell("scenario")] + [_Cell(scenario, span=2) for scenario, _, _, _ in pairs],
        [_Cell(kind)] + [_Cell(name) for _ in pairs for name in names],
        [_Cell("trials")] + [_Cell(str(trials), span=2) for _, trials, _, _ in pairs],
        [_Cell("AVG")] + [_Cell(f"{mean:.1f}") for _, _, means, _ in pairs for mean in means],
        [_Cell("%")] + [_Cell(f"{pct:.0f}") for _, _, _, pcts in pairs for pct in pcts],
    ]
    return _render(table, left=1)


@dataclass(frozen=True)
class _Cell:
    text: str
    span: int = 1


def _render(table: Sequence[Sequence[_Cell]], *, left: int) -> list[str]:
    """Columns two spaces apart; the first `left` columns left-aligned, the rest right-aligned,
    a cell spanning columns centred over them."""
    columns = sum(cell.span for cell in table[0])
    widths = [0] * columns
    for row in table:
        at = 0
        for cell in row:
            if cell.span == 1:
                widths[at] = max(widths[at], len(cell.text))
            at += cell.span
    for row in table:
        at = 0
        for cell in row:
            room = sum(widths[at : at + cell.span]) + 2 * (cell.span - 1)
            # A spanning cell wider than its columns shares the extra out among them.
            extra = max(0, len(cell.text) - room)
            for k in range(cell.span):
                widths[at + k] += extra // cell.span + (k < extra % cell.span)
            at += cell.span
    lines = []
    for row in table:
        at, parts = 0, []
        for cell in row:
            room = sum(widths[at : at + cell.span]) + 2 * (cell.span - 1)
            if cell.span > 1:
                parts.append(cell.text.center(room))
            elif at < left:
                parts.append(cell.text.ljust(room))
            else:
                parts.append(cell.text.rjust(room))
            at += cell.span
        lines.append("  ".join(parts).rstrip())
    return lines
