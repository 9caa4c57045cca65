"""The invariant checkers over hand-written timelines (tests/chaos/timelines.py)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import pytest

from bus.timeline import TimelineEntry
from chaos.checkers import (
    Bounds,
    CheckResult,
    RecordedTrial,
    Verdict,
    check,
    check_agreement,
    check_durability,
    check_failover,
    check_fencing,
    check_one_coordinator,
    check_termination,
    check_unplanned_deaths,
    exit_status,
    worst,
)
from tests.chaos.timelines import (
    E1,
    E2,
    A,
    B,
    Run,
    clean_play,
    ending,
    retouched,
    truncated,
    without,
)

ROW = RecordedTrial("r1", "pass", "cbr", 0)
INCOMPLETE = "unknown: the timeline is incomplete: no run end; so far "


def first(result: CheckResult) -> tuple[int | None, int | None, str]:
    violation = result.violations[0]
    return (violation.tick, violation.trial, violation.what)


# --- verdicts ---------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("verdicts", "expected"),
    [
        ([], "valid"),
        (["valid", "valid"], "valid"),
        (["valid", "unknown"], "unknown"),
        (["unknown", "invalid", "valid"], "invalid"),
        (["invalid", "unknown"], "invalid"),
    ],
    ids=["nothing", "all-valid", "unknown-beats-valid", "invalid-beats-all", "invalid-first"],
)
def test_the_worst_verdict_wins(verdicts: list[Verdict], expected: Verdict) -> None:
    assert worst(verdicts) == expected


@pytest.mark.parametrize(
    ("verdict", "status"),
    [("valid", 0), ("invalid", 1), ("unknown", 2)],
    ids=["valid", "invalid", "unknown"],
)
def test_exit_status_is_maelstroms(verdict: Verdict, status: int) -> None:
    assert exit_status(verdict) == status


def test_a_clean_run_is_valid_for_every_checker_in_a_fixed_order() -> None:
    rows = [ROW, RecordedTrial("r1", "pass", "cbr", 1)]
    results = check(clean_play(2), rows)
    assert [(r.name, r.verdict) for r in results] == [
        ("termination", "valid"),
        ("one-coordinator", "valid"),
        ("agreement", "valid"),
        ("fencing", "valid"),
        ("failover", "valid"),
        ("durability", "valid"),
        ("no-unplanned-deaths", "valid"),
    ]


def test_a_truncated_clean_run_is_unknown_for_every_checker() -> None:
    results = check(truncated(clean_play()), [ROW])
    assert {r.verdict for r in results} == {"unknown"}
    assert all(r.summary.startswith(INCOMPLETE) for r in results)


def test_an_unreadable_entry_makes_the_checkers_that_read_its_kind_unknown() -> None:
    broken = TimelineEntry("state", A, tick=5, trial=1, time=0.5, data={"state": "ADAPT"})
    entries = clean_play()
    results = {r.name: r for r in check([*entries[:5], broken, *entries[5:]], [ROW])}
    assert results["termination"].summary == (
        "unknown: 1 unreadable entry, the first entry 5 (attack-1 state): no data.epoch; "
        "so far 1 trial ended, no robot stayed in a state beyond its timeout"
    )
    assert results["durability"].verdict == "valid"


@pytest.mark.parametrize(
    ("state", "verdict"), [("INITIAL", "valid"), ("ADAPT", "unknown")], ids=["initial", "adapt"]
)
def test_a_state_entry_in_no_trial_leaves_a_stay_unmeasured(state: str, verdict: str) -> None:
    entries = clean_play()
    before = Run().state(B, state, tick=0).entries[0]
    early = TimelineEntry("state", B, data=before.data)  # before attack-2's first percept
    result = check_termination([*entries[:2], early, *entries[2:]])
    assert result.verdict == verdict
    if verdict == "unknown":
        assert result.summary.startswith(
            "unknown: 1 timed state entry in no trial, the first of attack-2; "
        )


# --- termination ---------------------------------------------------------------------------


def test_every_trial_ended_and_every_stay_within_its_timeout_is_valid() -> None:
    result = check_termination(clean_play(2))
    assert result.summary == "valid: 2 trials ended, no robot stayed in a state beyond its timeout"
    assert result.figures["trials_begun"] == result.figures["trials_ended"] == 2
    assert result.figures["longest_stay"] == {
        "ADAPT": pytest.approx(1.8),
        "EXECUTE": pytest.approx(4.1),
        "INITIAL": pytest.approx(1.8),
        "WAIT_END": pytest.approx(0.3),
    }


def adapt_for(seconds: float) -> list[TimelineEntry]:
    """attack-2 adapts from simulated time 1.0 for `seconds` (ADAPT's timeout: 10 s)."""
    run = Run().run("begin").trial("begin", tick=0)
    run.state(B, "ADAPT", tick=10, time=1.0)
    run.state(B, "INITIAL", tick=200, time=1.0 + seconds)
    return ending(run.trial("end", tick=300, time=30.0))


def test_a_robot_in_adapt_beyond_its_timeout_breaks_termination() -> None:
    result = check_termination(adapt_for(12.5))
    assert result.verdict == "invalid"
    assert first(result) == (10, 1, "attack-2 in ADAPT for 12.5 s (timeout 10 s)")
    assert (
        result.summary == "invalid: attack-2 in ADAPT for 12.5 s (timeout 10 s) at trial 1 tick 10"
    )
    assert result.count == 1


@pytest.mark.parametrize(
    ("seconds", "verdict"),
    [(10.25, "valid"), (10.5, "invalid")],
    ids=["within-the-slack", "beyond-the-slack"],
)
def test_a_stay_may_overrun_its_timeout_by_the_slack_only(seconds: float, verdict: str) -> None:
    assert check_termination(adapt_for(seconds), bounds=Bounds(state_slack=0.25)).verdict == verdict


@pytest.mark.parametrize(
    ("change", "verdict"),
    [({"coordinator": A}, "invalid"), ({"epoch": E2}, "valid"), ({"case": "pass-2"}, "valid")],
    ids=["coordinator-named", "new-epoch", "new-case"],
)
def test_only_a_new_coordinator_in_the_same_state_leaves_the_stay_running(
    change: dict[str, Any], verdict: str
) -> None:
    run = Run().run("begin").trial("begin", tick=0)
    run.state(A, "ADAPT", tick=10)
    # A new epoch or case means the robot went through INITIAL within the tick, unrecorded.
    run.state(A, "ADAPT", tick=50, **change)
    run.state(A, "INITIAL", tick=120)
    result = check_termination(ending(run.trial("end", tick=130)))
    assert result.verdict == verdict
    if verdict == "invalid":
        assert first(result) == (10, 1, "attack-1 in ADAPT for 11.0 s (timeout 10 s)")


def test_a_trial_that_began_and_never_ended_breaks_termination() -> None:
    run = Run().run("begin").trial("begin", tick=0).state(B, "INITIAL", tick=5)
    result = check_termination(ending(run))
    assert first(result) == (0, 1, "trial 1 (number 0) began but never ended")


@pytest.mark.parametrize(
    ("replay_ends", "verdict"), [(True, "valid"), (False, "invalid")], ids=["replayed", "lost"]
)
def test_a_trial_whose_referee_was_killed_is_replayed_not_ended(
    replay_ends: bool, verdict: str
) -> None:
    """The referee is killed in trial 1; the next one plays the same trial (number 0) again
    as trial 2: trial 1 needs no end, trial 2 does."""
    run = Run().run("begin").trial("begin", tick=0).state(B, "INITIAL", tick=5)
    run.process("referee", "kill")
    run.process("referee", "restart")
    run.trial("begin", trial=2, number=0, tick=0)
    if replay_ends:
        run.trial("end", trial=2, number=0, tick=30)
    result = check_termination(ending(run))
    assert result.verdict == verdict, result.summary
    if verdict == "invalid":
        assert first(result) == (0, 2, "trial 2 (number 0) began but never ended")


def test_a_trial_still_running_when_the_timeline_stops_is_unknown() -> None:
    run = Run().run("begin").trial("begin", tick=0).state(B, "INITIAL", tick=5)
    result = check_termination(run.entries)
    assert result.summary == (
        INCOMPLETE + "0 trials ended, no robot stayed in a state beyond its timeout"
    )


def test_a_trial_left_unended_when_the_next_began_breaks_termination_even_if_incomplete() -> None:
    run = Run().run("begin").trial("begin", tick=0).state(B, "INITIAL", tick=5)
    run.trial("begin", trial=2, number=1, tick=0)
    result = check_termination(run.entries)
    assert result.verdict == "invalid"
    assert first(result) == (0, 1, "trial 1 (number 0) began but never ended")


def test_an_open_stay_already_too_long_is_invalid_on_an_incomplete_timeline() -> None:
    run = Run().run("begin").trial("begin", tick=0).state(B, "WAIT_AT_POS", tick=10)
    run.state(A, "INITIAL", tick=80)  # the trial goes on: 7 s in WAIT_AT_POS (timeout 6 s)
    result = check_termination(run.entries)
    assert first(result) == (10, 1, "attack-2 in WAIT_AT_POS for 7.0 s (timeout 6 s)")


@pytest.mark.parametrize(
    ("killed", "verdict"), [(True, "valid"), (False, "invalid")], ids=["killed", "alive"]
)
def test_a_dead_robot_stays_in_no_state(killed: bool, verdict: str) -> None:
    run = Run().run("begin").trial("begin", tick=0)
    run.state(A, "EXECUTE", tick=10, incarnation="a1")
    if killed:
        run.process(A, "kill", incarnation="a1")
    run.state(B, "INITIAL", tick=600)  # the trial goes on for a minute
    result = check_termination(ending(run.trial("end", tick=600)))
    assert result.verdict == verdict


@pytest.mark.parametrize(
    ("paused", "leaves_at", "verdict"),
    [(True, 160, "valid"), (True, 260, "invalid"), (False, 160, "invalid")],
    ids=["stopped-then-leaves-in-time", "stopped-then-overstays", "never-stopped"],
)
def test_time_a_robot_spends_stopped_is_not_part_of_its_stay(
    paused: bool, leaves_at: int, verdict: str
) -> None:
    """attack-2 adapts from 1.0 s; SIGSTOPped from 2.0 s to 15.0 s (13 s its clock did not
    run), it leaves ADAPT (timeout 10 s) at 16.0 s (3 s run) or at 26.0 s (13 s run)."""
    run = Run().run("begin").trial("begin", tick=0)
    run.state(B, "ADAPT", tick=10, time=1.0)
    run.state(A, "INITIAL", tick=20, time=2.0)
    if paused:
        run.process(B, "pause")
    run.state(A, "INITIAL", tick=150, time=15.0, epoch=(2, A))
    if paused:
        run.process(B, "resume")
    run.state(B, "INITIAL", tick=leaves_at, time=leaves_at / 10)
    result = check_termination(ending(run.trial("end", tick=300, time=30.0)))
    assert result.verdict == verdict, result.summary


@pytest.mark.parametrize(
    ("cut", "verdict"), [(True, "valid"), (False, "invalid")], ids=["cut-off", "connected"]
)
def test_time_a_robot_spends_cut_off_the_router_is_not_part_of_its_stay(
    cut: bool, verdict: str
) -> None:
    """attack-2 waits in WAIT_END (timeout 33 s) from 1.0 s; its link is blackholed from
    2.0 s and it is heard again at 40.0 s (in lockstep the world runs on without it): no
    percept reached it, so its clock ran 1 + 5 s, not 44 s."""
    run = Run().run("begin").trial("begin", tick=0)
    run.state(B, "WAIT_END", tick=10)
    if cut:
        run.fault("launcher", "blackhole", tick=20, phase="begin", target=B)
    run.state(A, "INITIAL", tick=30, time=3.0)
    if cut:
        run.fault("launcher", "blackhole", tick=400, phase="end", target="")
    run.state(B, "INITIAL", tick=450, time=45.0)
    result = check_termination(ending(run.trial("end", tick=500, time=50.0)))
    assert result.verdict == verdict, result.summary


# --- one coordinator -------------------------------------------------------------------------


def two_coordinators(
    cut: Callable[[Run], object] = lambda run: None,
    heal: Callable[[Run], object] = lambda run: None,
) -> list[TimelineEntry]:
    """attack-2 coordinates epoch 1 until tick 33; attack-1 coordinates epoch 2 from tick 30.

    `cut` runs before attack-1's takeover (after tick 2), `heal` after attack-2 yields.
    """
    run = Run().run("begin").trial("begin", tick=0)
    run.send(B, "case", tick=2).state(B, "ADAPT", tick=2)
    cut(run)
    run.send(A, "elect", tick=30, epoch=E2, coordinator=A)
    run.send(A, "case", tick=30, epoch=E2).state(A, "ADAPT", tick=30, epoch=E2, coordinator=A)
    run.state(B, "INITIAL", tick=33)
    heal(run)
    run.state(A, "INITIAL", tick=50, epoch=E2)
    return ending(run.trial("end", tick=60))


SPLIT = (
    "attack-1 and attack-2 both act as coordinator (attack-1 (2, attack-1), attack-2 (1, attack-1))"
)


def test_one_coordinator_at_a_time_is_valid() -> None:
    result = check_one_coordinator(clean_play(2))
    assert (
        result.summary
        == "valid: never two coordinators at once (0 split-brain ticks in partitions)"
    )


def test_two_coordinators_at_once_is_a_violation_per_tick() -> None:
    result = check_one_coordinator(two_coordinators())
    assert result.verdict == "invalid"
    assert first(result) == (30, 1, SPLIT)
    assert [v.tick for v in result.violations] == [30, 31, 32]
    assert result.count == 3
    assert result.summary == f"invalid: {SPLIT} at trial 1 tick 30 (and 2 more)"


@pytest.mark.parametrize(
    ("cut", "heal"),
    [
        (
            lambda run: run.fault(A, "partition", tick=25, phase="begin"),
            lambda run: run.fault(A, "partition", tick=40, phase="end"),
        ),
        (
            lambda run: run.fault("launcher", "blackhole", on=True),
            lambda run: run.fault("launcher", "blackhole", on=False),
        ),
        (
            lambda run: run.fault("launcher", "latency", mean=0.5, jitter=0.0),
            lambda run: run.fault("launcher", "heal"),
        ),
        (
            lambda run: run.fault(
                "nemesis", "blackhole", tick=25, phase="begin", target="attack-1,attack-2"
            ),
            lambda run: run.fault("nemesis", "blackhole", tick=40, phase="end", target=""),
        ),
    ],
    ids=["message-partition", "proxy-blackhole", "proxy-latency-healed", "nemesis-window"],
)
def test_split_brain_inside_a_partition_is_counted_not_failed(
    cut: Callable[[Run], object], heal: Callable[[Run], object]
) -> None:
    result = check_one_coordinator(two_coordinators(cut, heal))
    assert result.verdict == "valid"
    assert result.figures["split_brain_ticks"] == result.figures["excused_by_partition"] == 3
    assert (
        result.summary
        == "valid: never two coordinators at once (3 split-brain ticks in partitions)"
    )


def test_split_brain_after_the_partition_heals_is_a_violation() -> None:
    entries = two_coordinators(
        lambda run: run.fault(A, "partition", tick=25, phase="begin"),
        lambda run: None,
    )
    heal = Run().fault(A, "partition", tick=31, phase="end").entries[0]
    at = next(i for i, e in enumerate(entries) if e.kind == "state" and e.tick == 33)
    result = check_one_coordinator([*entries[:at], heal, *entries[at:]])
    assert (result.count, first(result)) == (1, (32, 1, SPLIT))
    assert result.figures["excused_by_partition"] == 2


def test_a_killed_coordinator_stops_acting_at_once() -> None:
    run = Run().run("begin").trial("begin", tick=0)
    run.send(B, "case", tick=2, incarnation="b1").state(B, "ADAPT", tick=2, incarnation="b1")
    run.state(A, "ADAPT", tick=10)
    run.process(B, "kill", incarnation="b1")
    run.send(A, "elect", tick=11, epoch=E2, coordinator=A)
    run.state(A, "ADAPT", tick=11, epoch=E2, coordinator=A)
    result = check_one_coordinator(ending(run.trial("end", tick=60)))
    assert result.verdict == "valid"


def a_takes_over_from_paused_b() -> Run:
    """attack-2 coordinates, is paused at tick 10; attack-1 takes over at tick 12."""
    run = Run().run("begin").trial("begin", tick=0)
    run.send(B, "case", tick=2).state(B, "ADAPT", tick=2)
    run.state(A, "ADAPT", tick=10)
    run.process(B, "pause")
    run.send(A, "elect", tick=12, epoch=E2, coordinator=A)
    run.state(A, "ADAPT", tick=12, epoch=E2, coordinator=A)
    return run


def paused_coordinator(wakes: Callable[[Run], object]) -> list[TimelineEntry]:
    """attack-2 is paused at tick 10; attack-1 takes over at tick 12; attack-2 `wakes`."""
    run = a_takes_over_from_paused_b()
    run.process(B, "resume")
    wakes(run)
    run.state(B, "INITIAL", tick=31, epoch=E2)
    run.state(A, "INITIAL", tick=50, epoch=E2)
    return ending(run.trial("end", tick=60))


def test_a_paused_coordinator_that_wakes_and_acts_beside_the_new_one_is_a_violation() -> None:
    result = check_one_coordinator(paused_coordinator(lambda run: run.send(B, "case", tick=30)))
    assert (result.count, first(result)) == (1, (30, 1, SPLIT))


def test_a_paused_coordinator_that_wakes_and_yields_is_valid() -> None:
    woken = paused_coordinator(lambda run: run.recv(B, "case", A, tick=31, epoch=E2))
    assert check_one_coordinator(woken).verdict == "valid"


def paused_past_its_trial(late_tick: int) -> list[TimelineEntry]:
    """attack-2 coordinates, is paused at tick 10 and resumed only after the trial ends, when
    it writes the record of tick `late_tick` the stop interrupted; attack-1 took over at 12."""
    run = a_takes_over_from_paused_b()
    run.state(A, "INITIAL", tick=50, epoch=E2)
    run.trial("end", tick=60)
    run.process(B, "resume")
    run.state(B, "WAIT_END", tick=late_tick)
    return ending(run)


@pytest.mark.parametrize(
    ("late_tick", "verdict"),
    [(11, "valid"), (12, "invalid")],
    ids=["before-the-successor", "beside-the-successor"],
)
def test_a_coordinator_resumed_after_its_trial_acts_only_at_its_late_records(
    late_tick: int, verdict: str
) -> None:
    # Its claim does not run on to the trial's last tick: it was stopped all that while.
    result = check_one_coordinator(paused_past_its_trial(late_tick))
    assert result.verdict == verdict
    assert result.figures["split_brain_ticks"] == (0 if verdict == "valid" else 1)


def test_one_coordinator_on_a_truncated_timeline_is_unknown() -> None:
    result = check_one_coordinator(truncated(clean_play()))
    assert result.summary == (
        INCOMPLETE + "never two coordinators at once (0 split-brain ticks in partitions)"
    )


def test_split_brain_on_a_truncated_timeline_is_still_invalid() -> None:
    assert check_one_coordinator(truncated(two_coordinators())).verdict == "invalid"


# --- agreement -------------------------------------------------------------------------------


def is_adapt_of(robot: str) -> Callable[[TimelineEntry], bool]:
    return lambda e: e.kind == "state" and e.process == robot and e.data["state"] == "ADAPT"


def test_every_robot_playing_the_broadcast_case_is_valid() -> None:
    result = check_agreement(clean_play())
    assert result.summary == "valid: 4 playing states agree with 1 case sent"


@pytest.mark.parametrize(
    ("change", "what"),
    [
        ({"role": 0}, "attack-1 plays role 0 in ADAPT under epoch (1, attack-1), sent role 1"),
        (
            {"target": [100.001, 200.0]},
            "attack-1 walks to (100.001, 200) in ADAPT under epoch (1, attack-1), sent (100, 200)",
        ),
        (
            {"target": None},
            "attack-1 walks to nowhere in ADAPT under epoch (1, attack-1), sent (100, 200)",
        ),
        (
            {"case": "pass-2"},
            "attack-1 plays case pass-2 in ADAPT under epoch (1, attack-1), whose case is pass-1",
        ),
    ],
    ids=["role", "target", "no-target", "case"],
)
def test_playing_anything_but_the_broadcast_case_breaks_agreement(
    change: dict[str, object], what: str
) -> None:
    result = check_agreement(retouched(clean_play(), is_adapt_of(A), **change))
    assert first(result) == (3, 1, what)


def test_a_target_within_the_tolerance_agrees() -> None:
    entries = retouched(clean_play(), is_adapt_of(A), target=[100.0 + 1e-7, 200.0])
    assert check_agreement(entries).verdict == "valid"


def test_playing_a_case_nobody_sent_breaks_agreement() -> None:
    entries = without(clean_play(), lambda e: e.kind == "send" and e.data["type"] == "case")
    result = check_agreement(entries)
    assert first(result) == (
        2,
        1,
        "attack-2 plays a case its epoch's coordinator did not send "
        "(ADAPT of case pass-1 under epoch (1, attack-1), coordinator attack-2)",
    )
    assert result.count == 4


def test_playing_under_a_coordinator_that_recorded_nothing_is_unknown() -> None:
    entries = without(clean_play(), lambda e: e.process == B and e.kind != "process")
    result = check_agreement(entries)
    assert result.summary == (
        "unknown: 1 epoch whose coordinator recorded nothing, the first (1, attack-1) of "
        "trial 1; so far 2 playing states agree with 0 cases sent"
    )


def test_two_senders_of_a_case_in_one_epoch_break_agreement() -> None:
    entries = clean_play()
    rival = Run().send(A, "case", tick=4, case="pass-2").entries[0]
    at = next(i for i, e in enumerate(entries) if e.tick == 20)
    result = check_agreement([*entries[:at], rival, *entries[at:]])
    assert first(result) == (
        4,
        1,
        "attack-1 sent case pass-2 in epoch (1, attack-1), in which attack-2 had sent case pass-1",
    )


def test_a_coordinator_changing_its_case_within_an_epoch_breaks_agreement() -> None:
    entries = clean_play()
    second = Run().send(B, "case", tick=4, case="pass-2").entries[0]
    at = next(i for i, e in enumerate(entries) if e.tick == 20)
    result = check_agreement([*entries[:at], second, *entries[at:]])
    assert first(result) == (
        4,
        1,
        "attack-2 sent case pass-2 in epoch (1, attack-1) after sending case pass-1 in it",
    )


def test_agreement_on_a_truncated_timeline_is_unknown() -> None:
    result = check_agreement(truncated(clean_play()))
    assert result.summary == INCOMPLETE + "4 playing states agree with 1 case sent"


# --- fencing -------------------------------------------------------------------------------


def test_nothing_under_a_stale_epoch_is_valid() -> None:
    result = check_fencing(clean_play(2))
    assert result.summary == "valid: 20 coordination acts (sends, playing states), none stale"


def after_epoch_two(then: Callable[[Run], object]) -> list[TimelineEntry]:
    """attack-2 plays epoch 1, hears attack-1's election of epoch 2, `then` acts."""
    run = Run().run("begin").trial("begin", tick=0).state(B, "ADAPT", tick=2)
    run.recv(B, "elect", A, tick=30, epoch=E2, coordinator=A)
    then(run)
    return ending(run.trial("end", tick=60))


@pytest.mark.parametrize("kind", ["case", "ready", "abort", "epoch_end"])
def test_a_send_under_an_epoch_older_than_one_seen_breaks_fencing(kind: str) -> None:
    result = check_fencing(after_epoch_two(lambda run: run.send(B, kind, tick=31, robot=B)))
    assert first(result) == (
        31,
        1,
        f"attack-2 sent {kind} under epoch (1, attack-1) after seeing epoch (2, attack-1)",
    )


def test_entering_a_playing_state_under_an_older_epoch_breaks_fencing() -> None:
    result = check_fencing(after_epoch_two(lambda run: run.state(B, "EXECUTE", tick=31)))
    assert first(result) == (
        31,
        1,
        "attack-2 entered EXECUTE under epoch (1, attack-1) after seeing epoch (2, attack-1)",
    )


def test_leaving_for_initial_under_an_older_epoch_is_no_act() -> None:
    assert check_fencing(after_epoch_two(lambda run: run.state(B, "INITIAL", tick=31))).verdict == (
        "valid"
    )


def test_an_incarnation_acting_after_its_successor_started_breaks_fencing() -> None:
    run = Run().run("begin").process(A, "start", incarnation="a1").trial("begin", tick=0)
    run.state(A, "ADAPT", tick=3, incarnation="a1")
    run.process(A, "kill", incarnation="a1")
    run.process(A, "start", incarnation="a2").process(A, "restart", incarnation="a2")
    run.send(A, "abort", tick=40, incarnation="a1", robot=A)
    result = check_fencing(ending(run.trial("end", tick=60)))
    assert first(result) == (
        40,
        1,
        "attack-1 incarnation a1 sent abort after incarnation a2 started",
    )


def test_an_incarnation_started_again_is_a_new_process_that_remembers_no_epoch() -> None:
    run = Run().run("begin").process(A, "start", incarnation="a1").trial("begin", tick=0)
    run.recv(A, "elect", B, tick=3, epoch=(8, A), incarnation="a1")
    run.process(A, "start", incarnation="a2").process(A, "exit", incarnation="a2")
    run.process(A, "start", incarnation="a1")  # a trial of its own, its robots new
    run.send(A, "elect", tick=4, epoch=E1, incarnation="a1")
    assert check_fencing(ending(run.trial("end", tick=60))).verdict == "valid"


def test_an_incarnation_no_start_names_leaves_fencing_unknown() -> None:
    run = Run().run("begin").process(A, "start", incarnation="a1").trial("begin", tick=0)
    run.send(A, "elect", tick=4, incarnation="a0")
    result = check_fencing(ending(run.trial("end", tick=60)))
    assert result.summary == (
        "unknown: 1 incarnation no process start names, the first attack-1 a0; "
        "so far 1 coordination act (sends, playing states), none stale"
    )


def test_fencing_on_a_truncated_timeline_is_unknown() -> None:
    assert check_fencing(truncated(clean_play())).verdict == "unknown"


# --- failover ------------------------------------------------------------------------------


def struck_coordinator(
    fault: str, then: Callable[[Run], object], *, walls: bool = True
) -> list[TimelineEntry]:
    """attack-2 coordinates; the launcher `fault`s it at tick 10, time 1.0 (wall 1001.0)."""
    run = Run(walls=walls).run("begin", wall=999.0 if walls else None).trial("begin", tick=0)
    run.send(B, "case", tick=2).state(B, "ADAPT", tick=2)
    run.state(A, "ADAPT", tick=10)
    run.process(B, fault, wall=1001.0 if walls else None)
    then(run)
    run.state(A, "INITIAL", tick=300, epoch=E2)
    return ending(run.trial("end", tick=300))


def takeover(wall: float | None = None, time: float | None = None) -> Callable[[Run], object]:
    """attack-1 elects itself under epoch 2 at that wall or simulated time."""
    tick = 20 if time is None else int(time * 10)
    return lambda run: run.send(
        A, "elect", tick=tick, time=time, wall=wall, epoch=E2, coordinator=A
    )


def test_a_coordinator_killed_and_replaced_within_the_bound_is_valid_by_wall_time() -> None:
    result = check_failover(struck_coordinator("kill", takeover(wall=1001.125)))
    assert result.summary == "valid: 1 takeover within bounds, 0 not counted"
    assert result.figures["latencies"] == {"kill": [0.125], "pause": []}
    assert result.figures["kill"] == {"count": 1, "median": 0.125, "max": 0.125}


def test_a_coordinator_replaced_too_late_breaks_failover() -> None:
    result = check_failover(struck_coordinator("kill", takeover(wall=1001.25)))
    assert first(result) == (
        10,
        1,
        "no coordinator took over from attack-2 within 0.15 s of its kill "
        "(attack-1 took over 0.250 s after)",
    )
    assert result.figures["latencies"] == {"kill": [0.25], "pause": []}


@pytest.mark.parametrize(
    ("at", "verdict", "latency"),
    [(2.25, "valid", 1.25), (3.0, "invalid", 2.0)],
    ids=["within-the-pause-bound", "beyond-it"],
)
def test_failover_after_a_pause_is_measured_in_simulated_time(
    at: float, verdict: str, latency: float
) -> None:
    entries = struck_coordinator("pause", takeover(time=at), walls=False)
    result = check_failover(entries, clock="sim")
    assert result.verdict == verdict
    assert result.figures["latencies"] == {"kill": [], "pause": [latency]}


def test_a_pause_beyond_the_bound_names_the_latency() -> None:
    result = check_failover(
        struck_coordinator("pause", takeover(time=3.0), walls=False), clock="sim"
    )
    assert first(result) == (
        10,
        1,
        "no coordinator took over from attack-2 within 1.5 s of its pause "
        "(attack-1 took over 2.000 s after)",
    )


@pytest.mark.parametrize(
    ("end_wall", "verdict"), [(1001.125, "valid"), (1001.5, "invalid")], ids=["soon", "late"]
)
def test_a_trial_that_ends_before_any_takeover(end_wall: float, verdict: str) -> None:
    run = Run(walls=True).run("begin", wall=999.0).trial("begin", tick=0)
    run.send(B, "case", tick=2).state(B, "ADAPT", tick=2).state(A, "ADAPT", tick=10)
    run.process(B, "kill", wall=1001.0)
    result = check_failover(ending(run.trial("end", tick=15, wall=end_wall)))
    assert result.verdict == verdict
    if verdict == "valid":
        assert result.figures["not_counted"] == 1
    else:
        assert first(result) == (
            10,
            1,
            "no coordinator took over from attack-2 within 0.15 s of its kill "
            "(the trial ended 0.500 s after with none)",
        )


def test_a_paused_coordinator_back_within_the_bound_needs_no_successor() -> None:
    resumes = lambda run: run.process(B, "resume", wall=1002.0)  # noqa: E731
    result = check_failover(struck_coordinator("pause", resumes))
    assert (result.verdict, result.figures["not_counted"]) == ("valid", 1)


def test_an_election_of_the_victim_again_is_no_takeover() -> None:
    reelects = lambda run: run.send(A, "elect", tick=11, wall=1001.1, epoch=E2, coordinator=B)  # noqa: E731
    result = check_failover(struck_coordinator("kill", reelects))
    assert result.verdict == "invalid"
    assert result.figures["latencies"] == {"kill": [], "pause": []}


@pytest.mark.parametrize(
    ("role", "latencies"), [(None, []), ("coordinator", [0.125])], ids=["teammate", "launcher-says"]
)
def test_only_a_coordinators_kill_calls_for_a_failover(
    role: str | None, latencies: list[float]
) -> None:
    run = Run(walls=True).run("begin", wall=999.0).trial("begin", tick=0)
    run.send(B, "case", tick=2).state(B, "ADAPT", tick=2).state(A, "ADAPT", tick=10)
    run.process(A, "kill", wall=1001.0, role=role)  # as the nemesis says when it aims at one
    run.send(B, "elect", tick=11, wall=1001.125, epoch=E2, coordinator=B)
    result = check_failover(ending(run.trial("end", tick=60)))
    assert result.figures["latencies"] == {"kill": latencies, "pause": []}


def test_a_coordinator_struck_after_its_trial_ended_needs_no_successor() -> None:
    run = Run(walls=True).run("begin", wall=999.0).trial("begin", tick=0)
    run.send(B, "case", tick=2).state(B, "ADAPT", tick=2).trial("end", tick=30)
    run.process(B, "kill", wall=1004.0, role="coordinator")
    result = check_failover(ending(run))
    assert (result.verdict, result.figures["not_counted"]) == ("valid", 1)


@pytest.mark.parametrize(
    ("before", "counted"),
    [("kill", False), ("pause", False), (None, True)],
    ids=["teammate-killed", "teammate-stopped", "teammate-running"],
)
def test_a_coordinator_with_no_teammate_running_needs_no_successor(
    before: str | None, counted: bool
) -> None:
    """attack-1 was killed (or stopped) already: when attack-2, the coordinator, is killed
    nobody is left who could take over, and the trial ending with no successor is no fault."""
    run = Run(walls=True).run("begin", wall=999.0).trial("begin", tick=0)
    run.send(B, "case", tick=2).state(B, "ADAPT", tick=2).state(A, "ADAPT", tick=5)
    if before is not None:
        run.process(A, before, wall=1000.5)
    run.process(B, "kill", wall=1001.0)
    result = check_failover(ending(run.trial("end", tick=15, wall=1001.5)))
    assert (result.verdict, result.figures["not_counted"]) == (
        ("invalid", 0) if counted else ("valid", 1)
    )


def test_failover_on_a_truncated_timeline_is_unknown() -> None:
    result = check_failover(truncated(struck_coordinator("kill", takeover(wall=1001.125))))
    assert result.summary == INCOMPLETE + "1 takeover within bounds, 0 not counted"


# --- durability ----------------------------------------------------------------------------


def test_every_recorded_trial_in_the_database_once_is_valid() -> None:
    result = check_durability(clean_play(), [ROW])
    assert result.summary == "valid: 1 recorded trial in the database once each"


@pytest.mark.parametrize(
    ("rows", "violation"),
    [
        (
            [],
            (
                80,
                1,
                "trial 0 of pass × cbr in run r1 was recorded by the referee but is not in the database",
            ),
        ),
        ([ROW, ROW], (None, None, "trial 0 of pass × cbr in run r1 is in the database 2 times")),
        (
            [ROW, RecordedTrial("r1", "pass", "cbr", 5)],
            (
                None,
                None,
                "trial 5 of pass × cbr in run r1 is in the database but never recorded by a referee we saw",
            ),
        ),
    ],
    ids=["lost", "duplicated", "unseen"],
)
def test_a_trial_lost_duplicated_or_unseen_breaks_durability(
    rows: list[RecordedTrial], violation: tuple[int | None, int | None, str]
) -> None:
    result = check_durability(clean_play(), rows)
    assert (result.verdict, first(result)) == ("invalid", violation)


def test_database_rows_with_no_referee_in_the_timeline_are_unknown() -> None:
    entries = without(clean_play(), lambda e: e.kind == "trial")
    result = check_durability(entries, [ROW])
    assert result.summary == (
        "unknown: 1 database row and no referee entry to vouch for them; "
        "so far 0 recorded trials in the database once each"
    )


def test_durability_on_a_truncated_timeline_is_unknown() -> None:
    result = check_durability(truncated(clean_play()), [ROW])
    assert result.summary == INCOMPLETE + "1 recorded trial in the database once each"


# --- no unplanned deaths -------------------------------------------------------------------


def test_planned_exits_only_is_valid() -> None:
    result = check_unplanned_deaths(clean_play())
    assert result.summary == "valid: 2 exits, 2 planned, the rest after the run; no error"


@pytest.mark.parametrize(
    ("status", "what"),
    [
        (-9, "attack-1 was killed by signal 9, unplanned"),
        (1, "attack-1 exited with status 1, unplanned"),
        (0, "attack-1 exited with status 0, unplanned"),
    ],
    ids=["signal", "status", "clean-but-early"],
)
def test_an_unplanned_exit_during_the_run_breaks_it(status: int, what: str) -> None:
    run = Run().run("begin").trial("begin", tick=0).state(A, "INITIAL", tick=7)
    run.process(A, "exit", planned=False, status=status)
    result = check_unplanned_deaths(ending(run.trial("end", tick=9)))
    assert first(result) == (7, 1, what)


@pytest.mark.parametrize(
    ("status", "verdict"), [(0, "valid"), (-11, "invalid")], ids=["clean", "crashed"]
)
def test_an_unplanned_exit_after_the_run_counts_only_if_it_failed(
    status: int, verdict: str
) -> None:
    entries = [*clean_play(), *Run().process(A, "exit", planned=False, status=status).entries]
    assert check_unplanned_deaths(entries).verdict == verdict


def test_a_caught_error_breaks_no_unplanned_deaths() -> None:
    run = Run().run("begin").trial("begin", tick=0).error("referee", "store", "disk full")
    result = check_unplanned_deaths(ending(run))
    assert first(result) == (0, 1, "referee caught an error in store: disk full")


def test_no_unplanned_deaths_on_a_truncated_timeline_is_unknown() -> None:
    result = check_unplanned_deaths(truncated(clean_play()))
    assert result.summary == INCOMPLETE + "2 exits, 2 planned, the rest after the run; no error"
