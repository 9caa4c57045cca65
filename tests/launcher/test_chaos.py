"""`cbrsoccer chaos`: fault plans applied for real and in process, timelines, verdicts, reports."""

from __future__ import annotations

import json
import subprocess
from collections import Counter
from pathlib import Path

import pytest

from bus.timeline import TimelineEntry
from chaos.plan import load_plan, plan_names
from launcher.chaos_inprocess import ChaosTrial
from launcher.cli import main as cbrsoccer
from referee.store import Store
from tests.support.processes import PYTHON, REPO


def play(plan: str, number: int = 0, approach: str = "cbr") -> ChaosTrial:
    # Scenario 1: its trials last long enough for every plan's faults (at 4 s and on); a
    # trial of scenario 3 may end, as the paper's do, in a few seconds.
    trial = ChaosTrial(load_plan(plan), approach, scenario="1", number=number)
    trial.result = trial.play()  # type: ignore[attr-defined]
    return trial


def faults_of(entries: list[TimelineEntry]) -> Counter[str]:
    """What the timeline says was applied: message fates, windows opened, process faults."""
    counts: Counter[str] = Counter()
    for entry in entries:
        if entry.kind == "fault" and entry.data.get("phase") != "end":
            counts[str(entry.data["fault"])] += 1
        elif entry.kind == "process" and entry.data["event"] in ("kill", "pause", "restart"):
            counts[str(entry.data["event"])] += 1
    return counts


# --- in process: deterministic simulation ------------------------------------------------------


def test_the_same_seed_gives_the_same_timeline_entry_for_entry() -> None:
    first = play("everything", number=1).result  # type: ignore[attr-defined]
    again = play("everything", number=1).result  # type: ignore[attr-defined]
    assert [e.to_dict() for e in first.timeline] == [e.to_dict() for e in again.timeline]
    assert first.outcome == again.outcome
    other = play("everything", number=2).result  # type: ignore[attr-defined]
    assert [e.to_dict() for e in other.timeline] != [e.to_dict() for e in first.timeline]


@pytest.mark.parametrize(
    ("plan", "kinds"),
    [
        ("drop-30", {"drop"}),
        ("delay-100", {"delay", "reorder"}),
        ("duplicate-20", {"duplicate"}),
        ("partition-5s", {"partition"}),
        ("coordinator-kill", {"kill", "restart"}),
        ("attacker-kill-restart", {"kill", "restart"}),
        ("coordinator-pause-3s", {"pause"}),
        ("link-blackhole-5s", {"blackhole"}),
        ("link-flaps", {"reset"}),
        ("noise-100", {"noise"}),
        ("noise-250", {"noise"}),
    ],
    ids=lambda value: value if isinstance(value, str) else "",
)
def test_each_fault_kind_happens_and_is_in_the_timeline(plan: str, kinds: set[str]) -> None:
    applied = faults_of(play(plan).timeline.entries)
    assert kinds <= set(applied), applied


def test_a_link_reset_is_a_window_from_the_dropped_session_to_its_return() -> None:
    """The router has no session for the robot until it is back (its tokens are gone):
    for the checkers that is a partition, recorded as one with its begin and end."""
    entries = play("link-flaps").timeline.entries
    windows = [
        (e.data["phase"], e.tick)
        for e in entries
        if e.kind == "fault" and e.data["fault"] == "reset" and e.process == "launcher"
    ]
    assert windows and [phase for phase, _ in windows] == ["begin", "end"] * (len(windows) // 2)
    pairs = zip(windows[::2], windows[1::2], strict=True)
    assert {end - begin for (_, begin), (_, end) in pairs} == {1}


def test_the_baseline_applies_nothing_and_every_checker_judges_it() -> None:
    result = play("baseline").result  # type: ignore[attr-defined]
    assert faults_of(result.timeline) == Counter()
    assert [c.name for c in result.checks] == [
        "termination",
        "one-coordinator",
        "agreement",
        "fencing",
        "failover",
        "durability",
        "no-unplanned-deaths",
    ]
    assert result.verdict == "valid", [c.summary for c in result.checks]


def test_a_killed_coordinator_is_replaced_within_the_bound_in_simulated_time() -> None:
    result = play("coordinator-kill").result  # type: ignore[attr-defined]
    failover = next(c for c in result.checks if c.name == "failover")
    assert failover.verdict == "valid", failover.summary
    # Two ticks: the successor elects from its second percept after the token drops (the
    # killed coordinator may have acted in the tick the first begins).
    assert failover.figures["latencies"]["kill"] == [pytest.approx(0.2)]


def test_every_named_plan_runs_in_process() -> None:
    for name in plan_names():
        result = play(name, number=3).result  # type: ignore[attr-defined]
        assert result.verdict in ("valid", "invalid", "unknown")
        assert result.timeline[0].kind == "run" and result.timeline[-1].kind == "run"


# --- the command ---------------------------------------------------------------------------------


def test_inprocess_seeds_write_a_report_and_exit_with_the_worst_verdict(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    status = cbrsoccer(
        ["chaos", "--inprocess", "--seeds", "3", "coordinator-kill", "baseline",
         "--report", str(tmp_path)]
    )  # fmt: skip
    report = json.loads((tmp_path / "report.json").read_text())
    # The baseline plays first, whatever the order named: the others are judged against it.
    assert [(r["plan"], r["mode"], r["trials"]) for r in report] == [
        ("baseline", "inprocess", 3),
        ("coordinator-kill", "inprocess", 3),
    ]
    assert report[0]["against_baseline"] is None
    cost = report[1]["against_baseline"]
    assert cost["baseline_to_goal_pct"] == report[0]["to_goal_pct"]
    assert cost["difference"] == round(report[1]["to_goal_pct"] - report[0]["to_goal_pct"], 1)
    kill_line = next(
        line for line in capsys.readouterr().err.splitlines() if "coordinator-kill cbr:" in line
    )
    assert f"against the baseline's {report[0]['to_goal_pct']} %, p " in kill_line
    verdicts = [r["verdict"] for r in report]
    assert status == {"valid": 0, "invalid": 1, "unknown": 2}[max(verdicts, key=_severity)]
    assert report[1]["faults"]["kill"] == 3
    assert (tmp_path / "report.md").read_text().startswith("# Chaos report\n")
    assert (tmp_path / "timelines" / "baseline-cbr-inprocess.jsonl").exists()


def _severity(verdict: str) -> int:
    return {"valid": 0, "unknown": 1, "invalid": 2}[verdict]


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["no-such-plan"], "cbrsoccer chaos: no-such-plan: no such plan (the named plans are "),
        (
            ["--seeds", "0", "baseline"],
            "cbrsoccer chaos: argument --seeds: expected a whole number from 1 to 1000000, got '0'",
        ),
        (["--scenario", "9", "baseline"], "cbrsoccer chaos: 9: no such scenario file"),
        (["--approach", "both2"], "cbrsoccer chaos: argument --approach: invalid choice: 'both2'"),
    ],
    ids=["unknown-plan", "zero-seeds", "bad-scenario", "bad-approach"],
)
def test_bad_input_is_one_line_and_exit_status_2(
    argv: list[str], message: str, capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    assert cbrsoccer(["chaos", *argv, "--report", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith(message), err
    assert not (tmp_path / "r").exists()


def test_a_report_path_that_is_a_file_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    taken = tmp_path / "taken"
    taken.write_text("mine")
    assert cbrsoccer(["chaos", "--inprocess", "baseline", "--report", str(taken)]) == 2
    assert capsys.readouterr().err == f"cbrsoccer chaos: --report {taken}: not a directory\n"
    assert taken.read_text() == "mine"


# --- over real processes -------------------------------------------------------------------------


def _chaos(tmp_path: Path, *argv: str, timeout: float) -> tuple[int, list[dict[str, object]]]:
    done = subprocess.run(
        [PYTHON, "-m", "launcher", "chaos", *argv, "--trials", "1", "--report", str(tmp_path)],
        cwd=REPO,
        stdin=subprocess.DEVNULL,
        capture_output=True,
        text=True,
        timeout=timeout,
    )
    report_file = tmp_path / "report.json"
    assert report_file.exists(), done.stderr
    return done.returncode, json.loads(report_file.read_text())


@pytest.mark.integration
@pytest.mark.timeout(180)
def test_a_sigkilled_coordinator_is_replaced_within_150_ms_over_real_processes(
    tmp_path: Path,
) -> None:
    _status, [report] = _chaos(tmp_path, "coordinator-kill", "--scenario", "1", timeout=170)
    checks = {c["name"]: c for c in report["checks"]}  # type: ignore[union-attr]
    assert report["trials"] == 1
    assert report["faults"]["kill"] == 1  # type: ignore[index]
    for name in ("failover", "durability", "no-unplanned-deaths", "agreement", "fencing"):
        assert checks[name]["verdict"] == "valid", checks[name]["summary"]
    kill = report["failover"]["kill"]  # type: ignore[index]
    assert kill["count"] == 1 and kill["max_ms"] <= 150.0
    with Store.open(tmp_path / "chaos.db", readonly=True) as store:
        run = store.run_named("coordinator-kill-cbr-1-1")
        events = [e.data["event"] for e in store.timeline(run) if e.kind == "process"]
        assert "kill" in events and [t.number for t in store.trials(run)] == [0]


@pytest.mark.integration
@pytest.mark.timeout(180)
def test_a_sigstopped_coordinator_is_replaced_within_1_5_s_and_fenced_when_it_wakes(
    tmp_path: Path,
) -> None:
    _status, [report] = _chaos(tmp_path, "coordinator-pause-3s", "--scenario", "1", timeout=170)
    checks = {c["name"]: c for c in report["checks"]}  # type: ignore[union-attr]
    assert report["faults"] == {"pause": 1}
    for name in ("failover", "fencing", "one-coordinator", "agreement", "termination"):
        assert checks[name]["verdict"] == "valid", checks[name]["summary"]
    pause = report["failover"]["pause"]  # type: ignore[index]
    assert pause["count"] == 1 and pause["max_ms"] <= 1500.0


@pytest.mark.integration
@pytest.mark.timeout(180)
def test_a_blackholed_link_drops_the_robot_and_the_match_goes_on(tmp_path: Path) -> None:
    _status, [report] = _chaos(tmp_path, "link-blackhole-5s", timeout=170)
    checks = {c["name"]: c for c in report["checks"]}  # type: ignore[union-attr]
    assert report["trials"] == 1
    assert report["faults"]["blackhole"] == 1  # type: ignore[index]
    for name in ("termination", "durability", "no-unplanned-deaths"):
        assert checks[name]["verdict"] == "valid", checks[name]["summary"]


LONG_PAUSE = """name = "long-pause"
description = "attack-1 stopped half a second into the first trial, for longer than any trial"
seed = 5

[[fault]]
kind = "pause"
target = "attack-1"
at = 0.5
duration = 600.0
trials = [0]
"""


@pytest.mark.integration
@pytest.mark.timeout(300)
def test_a_pause_ends_with_its_trial_and_a_rerun_judges_only_its_own_trials(
    tmp_path: Path,
) -> None:
    """The next trial must not start with a robot still stopped by the last one's fault;
    and a rerun into the same report resumes the run, judging what it recorded itself."""
    plan = tmp_path / "long-pause.toml"
    plan.write_text(LONG_PAUSE)
    report_dir = tmp_path / "report"

    def chaos(trials: int) -> dict[str, object]:
        done = subprocess.run(
            [PYTHON, "-m", "launcher", "chaos", str(plan), "--trials", str(trials),
             "--report", str(report_dir)],
            cwd=REPO, stdin=subprocess.DEVNULL, capture_output=True, text=True, timeout=280,
        )  # fmt: skip
        assert done.returncode == 0, done.stderr
        [report] = json.loads((report_dir / "report.json").read_text())
        assert report["verdict"] == "valid", report
        return report  # type: ignore[no-any-return]

    first = chaos(2)
    assert (first["trials"], first["faults"]) == (2, {"pause": 1})
    with Store.open(report_dir / "chaos.db", readonly=True) as store:
        run = store.run_named("long-pause-cbr-3-1")
        stops = [
            (e.data["event"], e.trial) for e in store.timeline(run)
            if e.kind == "process" and e.process == "attack-1"
            and e.data["event"] in ("pause", "resume")
        ]  # fmt: skip
        first_trial = min(t.trial for t in store.timeline(run) if t.trial is not None)
    assert stops == [("pause", first_trial), ("resume", first_trial)]
    again = chaos(3)
    durability = next(c for c in again["checks"] if c["name"] == "durability")  # type: ignore[union-attr]
    assert (again["trials"], durability["verdict"]) == (3, "valid")


@pytest.mark.integration
@pytest.mark.timeout(180)
def test_a_reset_link_is_a_window_until_the_robot_is_back_over_real_processes(
    tmp_path: Path,
) -> None:
    """The router drops the session of a robot whose link is reset; until its token is back
    (Zenoh reconnects in milliseconds) the team cannot hear it, and that is the window."""
    status, [report] = _chaos(tmp_path, "link-flaps", "--scenario", "1", timeout=170)
    assert (status, report["verdict"]) == (0, "valid")
    count = report["faults"]["reset"]  # type: ignore[index]
    assert count >= 1  # at 3, 6 and 9 s, as far as the trial lasts
    with Store.open(tmp_path / "chaos.db", readonly=True) as store:
        run = store.run_named("link-flaps-cbr-1-1")
        resets = [
            (e.data["phase"], e.wall) for e in store.timeline(run)
            if e.kind == "fault" and e.data["fault"] == "reset"
        ]  # fmt: skip
    assert [phase for phase, _ in resets] == ["begin", "end"] * count
    lasted = [end - begin for (_, begin), (_, end) in zip(resets[::2], resets[1::2], strict=True)]
    assert all(0.0 < seconds < 2.0 for seconds in lasted), lasted


def test_a_duplicated_case_broadcast_is_one_case_used() -> None:
    trial = play("duplicate-20").trial
    sent = {
        (m.sender, m.epoch, m.selector, m.case_id)
        for m in trial.coordination
        if type(m).__name__ == "CaseAssigned"
    }
    heard = sum(1 for m in trial.coordination if type(m).__name__ == "CaseAssigned")
    assert heard > len(sent) > 0  # the fault duplicated some broadcasts
    assert len(trial.cases) == len(sent)


@pytest.mark.timeout(400)
def test_two_hundred_seeds_of_everything_are_valid_under_every_checker(tmp_path: Path) -> None:
    """Deterministic simulation testing of the program that runs distributed: every fault kind
    at once, 200 trial worlds; a failing seed would be printed with its replay command."""
    status = cbrsoccer(
        ["chaos", "--inprocess", "--seeds", "200", "--seed", "0", "everything",
         "--report", str(tmp_path)]
    )  # fmt: skip
    [report] = json.loads((tmp_path / "report.json").read_text())
    assert report["trials"] == 200
    assert report["failing_seeds"] == []
    assert {c["name"]: c["verdict"] for c in report["checks"]} == dict.fromkeys(
        [
            "termination",
            "one-coordinator",
            "agreement",
            "fencing",
            "failover",
            "durability",
            "no-unplanned-deaths",
        ],
        "valid",
    )
    assert status == 0
