"""The coordination protocol of paper §5 (Fig. 10) on two CBR attackers, tick by tick."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import pytest

from agents.cbr_attacker import STATE_TIMEOUT, CBRAttacker
from bus.messages import (
    Abort,
    CaseAssigned,
    CoordinatorElected,
    EpochEnded,
    PassMade,
    Ready,
    RoleAssignment,
    SequenceDone,
)
from tests.agents.harness import SHOT_CASE, Team, case_base

DEFENDER = (500.0, 0.0)
GETTER_SPOT = (-200.0, 0.0, 0.0)
RECEIVER_SPOT = (300.0, 900.0, 0.0)


def states(team: Team) -> dict[str, str]:
    return {n: b.state for n, b in team.brains.items()}


def test_lowest_id_selects_and_the_closest_robot_coordinates() -> None:
    team = Team.of()
    team.begin({"attack-1": (-900.0, 0.0, 0.0), "attack-2": (-150.0, 60.0, 0.0)}, (0.0, 0.0),
              opponents=[DEFENDER])  # fmt: skip
    (elected,) = team.sent(CoordinatorElected)
    assert (elected.sender, elected.fence, elected.coordinator) == (
        "attack-1",
        (1, "attack-1"),
        "attack-2",
    )
    (case,) = team.sent(CaseAssigned)
    assert (case.sender, case.case_id, case.fence) == ("attack-2", "pass", (1, "attack-1"))
    assert {b.election.fence for b in team.brains.values()} == {(1, "attack-1")}
    assert {b.election.coordinator for b in team.brains.values()} == {"attack-2"}


def test_the_case_reaches_both_with_roles_and_adapted_positions() -> None:
    team = Team.of()
    team.begin({"attack-1": (-900.0, 0.0, 0.0), "attack-2": RECEIVER_SPOT}, (0.0, 0.0),
              opponents=[DEFENDER])  # fmt: skip
    (case,) = team.sent(CaseAssigned)
    assert case.roles == (
        RoleAssignment("attack-1", 0, -200.0, 0.0),
        RoleAssignment("attack-2", 1, 300.0, 900.0),
    )
    # Dependent positioning: the ball getter is not there yet, so both adapt.
    assert states(team) == {"attack-1": "ADAPT", "attack-2": "ADAPT"}


def test_dependent_positioning_executes_when_the_ball_getter_arrives() -> None:
    team = Team.of()
    team.begin({"attack-1": (-900.0, 0.0, 0.0), "attack-2": (600.0, 1500.0, 0.0)}, (0.0, 0.0),
              opponents=[DEFENDER])  # fmt: skip
    assert states(team) == {"attack-1": "ADAPT", "attack-2": "ADAPT"}
    team.step(
        {"attack-1": GETTER_SPOT, "attack-2": (600.0, 1500.0, 0.0)},
        (0.0, 0.0),
        opponents=[DEFENDER],
    )
    assert [m.robot for m in team.sent(Ready)] == ["attack-1"]
    # attack-2 is still 670 mm from its position, but starts at once.
    assert states(team) == {"attack-1": "EXECUTE", "attack-2": "EXECUTE"}


def test_independent_positioning_waits_for_everyone() -> None:
    team = Team.of(positioning="independent")
    team.begin(
        {"attack-1": (-900.0, 0.0, 0.0), "attack-2": RECEIVER_SPOT},
        (0.0, 0.0),
        opponents=[DEFENDER],
    )
    assert states(team) == {"attack-1": "ADAPT", "attack-2": "WAIT_AT_POS"}
    team.step(
        {"attack-1": GETTER_SPOT, "attack-2": RECEIVER_SPOT}, (0.0, 0.0), opponents=[DEFENDER]
    )
    assert sorted(m.robot for m in team.sent(Ready)) == ["attack-1", "attack-2"]
    assert states(team) == {"attack-1": "EXECUTE", "attack-2": "EXECUTE"}


def _play_the_pass(team: Team) -> None:
    """Ticks of an ideal pass: A holds the ball, passes, B catches it and kicks."""
    ball = (0.0, 0.0)
    team.begin({"attack-1": GETTER_SPOT, "attack-2": RECEIVER_SPOT}, ball, opponents=[DEFENDER])
    assert states(team) == {"attack-1": "EXECUTE", "attack-2": "EXECUTE"}
    aim = math.atan2(900.0, 300.0)
    poses = {"attack-1": (-200.0, 0.0, aim), "attack-2": RECEIVER_SPOT}
    team.step(poses, ball, opponents=[DEFENDER], holding="attack-1")  # got the ball, kicks the pass
    (made,) = team.sent(PassMade)
    assert (made.passer, made.receiver) == ("attack-1", "attack-2")
    team.step(poses, (100.0, 300.0), opponents=[DEFENDER], ball_velocity=(300.0, 900.0))
    assert states(team) == {"attack-1": "WAIT_END", "attack-2": "EXECUTE"}
    team.step(
        poses, (300.0, 1090.0), opponents=[DEFENDER], holding="attack-2"
    )  # caught, facing goal
    team.step(poses, (800.0, 1090.0), opponents=[DEFENDER])  # kicked


def test_fig10_the_pass_case_ends_the_epoch_and_the_team_elects_again() -> None:
    team = Team.of()
    _play_the_pass(team)
    assert [m.robot for m in team.sent(SequenceDone)] == ["attack-1", "attack-2"]
    (ended,) = team.sent(EpochEnded)
    assert (ended.sender, ended.fence) == ("attack-1", (1, "attack-1"))
    assert states(team) == {"attack-1": "INITIAL", "attack-2": "INITIAL"}
    team.step({"attack-1": (600.0, 1090.0, 0.0), "attack-2": (400.0, 1090.0, 0.0)}, (800.0, 1090.0))
    assert team.sent(CoordinatorElected)[-1].fence == (2, "attack-1")


def test_a_robot_not_in_the_case_waits_in_wait_end() -> None:
    team = Team.of()
    # No defender: the single-robot case is free, but the two-robot one ranks first ... so
    # put attack-2 out of reach of role 1 to leave only the single case.
    team.begin({"attack-1": GETTER_SPOT, "attack-2": (-2000.0, -1500.0, 0.0)}, (0.0, 0.0))
    (case,) = team.sent(CaseAssigned)
    assert case.case_id == "alone"
    assert states(team) == {"attack-1": "EXECUTE", "attack-2": "WAIT_END"}


def test_when_the_selector_disappears_the_next_lowest_takes_over() -> None:
    team = Team.of()
    team.begin(
        {"attack-1": (-900.0, 0.0, 0.0), "attack-2": RECEIVER_SPOT},
        (0.0, 0.0),
        opponents=[DEFENDER],
    )
    survivor = team.brains["attack-2"]
    survivor.on_liveliness("attack-1", False)
    team.step({"attack-2": (-150.0, 0.0, 0.0)}, (0.0, 0.0))
    abort = team.sent(Abort)[0]
    assert (abort.robot, abort.reason) == ("attack-2", "attack-1 left the team")
    team.step({"attack-2": (-150.0, 0.0, 0.0)}, (0.0, 0.0))
    elected = team.sent(CoordinatorElected)[-1]
    assert (elected.fence, elected.coordinator) == ((2, "attack-2"), "attack-2")
    assert team.sent(CaseAssigned)[-1].case_id == "alone"
    assert survivor.state == "EXECUTE"


def test_a_stale_epochs_case_and_abort_are_ignored() -> None:
    team = Team.of()
    team.begin(
        {"attack-1": (-900.0, 0.0, 0.0), "attack-2": RECEIVER_SPOT},
        (0.0, 0.0),
        opponents=[DEFENDER],
    )
    brain = team.brains["attack-2"]
    before = (brain.state, brain.election.fence, brain.reuse)
    stale: dict[str, Any] = dict(sender="attack-1", time=0.1, epoch=0, selector="attack-1")
    brain.on_message(CaseAssigned(**stale, case_id="alone", ball=(0.0, 0.0),
                                  roles=(RoleAssignment("attack-2", 0, 0.0, 0.0),)))  # fmt: skip
    brain.on_message(Abort(**stale, robot="attack-1", reason="woke up"))
    assert (brain.state, brain.election.fence, brain.reuse) == before
    assert brain.election.stale == 2


def test_a_lower_selector_in_the_same_epoch_number_is_older() -> None:
    team = Team.of()
    team.begin(
        {"attack-1": (-900.0, 0.0, 0.0), "attack-2": RECEIVER_SPOT},
        (0.0, 0.0),
        opponents=[DEFENDER],
    )
    brain = team.brains["attack-1"]
    assert not brain.election.admits((1, "attack-0"))
    assert brain.election.admits((1, "attack-1")) and brain.election.admits((1, "attack-3"))


def test_two_robots_that_briefly_disagree_converge() -> None:
    team = Team.of()
    a, b = team.brains["attack-1"], team.brains["attack-2"]
    team.cut.add(frozenset(("attack-1", "attack-2")))
    a.on_liveliness("attack-2", False)
    b.on_liveliness("attack-1", False)
    poses = {"attack-1": (-900.0, 0.0, 0.0), "attack-2": (-1200.0, 800.0, 0.0)}
    team.step(poses, (0.0, 0.0))
    assert a.election.fence == (1, "attack-1") and b.election.fence == (1, "attack-2")
    team.cut.clear()
    a.on_liveliness("attack-2", True)
    b.on_liveliness("attack-1", True)
    for _ in range(30):
        team.step(poses, (0.0, 0.0))
        if a.election.fence == b.election.fence and a.reuse and b.reuse:
            break
    assert a.election.fence == b.election.fence
    assert a.election.coordinator == b.election.coordinator
    assert a.reuse is not None and b.reuse is not None and a.reuse.roles == b.reuse.roles


@pytest.mark.parametrize(
    ("setup", "reason"),
    [
        ("ball_moves", "ball 700 mm from the case's"),
        ("robot_gone", "attack-2 left the team"),
        ("ready_from_stranger", "ready from attack-9, who is not in the case"),
        ("case_from_non_coordinator", "case from attack-2, not coordinator attack-1"),
        ("adapt_timeout", "timeout in ADAPT"),
        ("opponent_on_kick_path", "opponent on the path of kick(forward)"),
        ("opponent_on_pass", "opponent on the pass to attack-2"),
        ("action_timeout", "timeout in get_ball()"),
    ],
    ids=lambda v: v if " " not in v else "",
)
def test_every_abort_cause_sends_abort_and_the_team_goes_back(setup: str, reason: str) -> None:
    team = Team.of()
    far = {"attack-1": (-900.0, 0.0, 0.0), "attack-2": RECEIVER_SPOT}
    ball = (0.0, 0.0)
    team.begin(far, ball, opponents=[DEFENDER])
    a: CBRAttacker = team.brains["attack-1"]
    fence = a.election.fence
    if setup == "ball_moves":
        team.step(far, (700.0, 0.0), opponents=[DEFENDER])
    elif setup == "robot_gone":
        a.on_liveliness("attack-2", False)
        team.step({"attack-1": far["attack-1"]}, ball, opponents=[DEFENDER])
    elif setup == "ready_from_stranger":
        team.deliver(
            "x",
            [Ready(sender="attack-9", time=0.1, epoch=1, selector="attack-1", robot="attack-9")],
        )
    elif setup == "case_from_non_coordinator":
        team.deliver("x", [CaseAssigned(sender="attack-2", time=0.1, epoch=1, selector="attack-1",
                                        case_id="alone", ball=ball, roles=())])  # fmt: skip
    elif setup == "adapt_timeout":
        for _ in range(101):
            team.step(far, ball, opponents=[DEFENDER])
    elif setup in ("opponent_on_kick_path", "opponent_on_pass", "action_timeout"):
        if setup == "opponent_on_kick_path":
            team = Team.of()
            a = team.brains["attack-1"]
            alone = {"attack-1": GETTER_SPOT, "attack-2": (-2000.0, -1500.0, 0.0)}
            team.begin(alone, ball)
            fence = a.election.fence
            team.step(alone, ball, opponents=[(900.0, 0.0)], holding="attack-1")
        elif setup == "opponent_on_pass":
            near = {"attack-1": GETTER_SPOT, "attack-2": RECEIVER_SPOT}
            team.step(near, ball, opponents=[DEFENDER])
            team.step(near, ball, opponents=[DEFENDER, (150.0, 450.0)], holding="attack-1")
        else:
            near = {"attack-1": (-200.0, 0.0, math.pi), "attack-2": RECEIVER_SPOT}
            for _ in range(102):
                team.step(near, ball, opponents=[DEFENDER])
                if team.sent(Abort):
                    break
    aborts = team.sent(Abort)
    assert aborts, f"no abort; states {states(team)}"
    assert (aborts[0].reason, aborts[0].fence) == (reason, fence)
    # Everyone has left the aborted epoch (a new one may already have started).
    assert all(b.reuse is None or b.reuse.fence != fence for b in team.brains.values())


def test_wait_end_gives_up_when_the_coordinator_goes_quiet() -> None:
    team = Team.of()
    team.begin({"attack-1": GETTER_SPOT, "attack-2": (-2000.0, -1500.0, 0.0)}, (0.0, 0.0))
    b = team.brains["attack-2"]
    assert b.state == "WAIT_END"
    # attack-1 goes quiet but its token stays; attack-2 must not wait for it.
    team.cut.add(frozenset(("attack-1", "attack-2")))
    for _ in range(6):
        team.step({"attack-2": (-2000.0, -1500.0, 0.0)}, (0.0, 0.0))
    assert b.aborts == ["attack-1 left the team"]


def _passed_then_cut(team: Team) -> CBRAttacker:
    """The pass of `_play_the_pass` made by attack-1, the coordinator, which is then done;
    from there attack-1 and attack-2 hear nothing of each other (their tokens stay up)."""
    ball = (0.0, 0.0)
    team.begin({"attack-1": GETTER_SPOT, "attack-2": RECEIVER_SPOT}, ball, opponents=[DEFENDER])
    poses = {"attack-1": (-200.0, 0.0, math.atan2(900.0, 300.0)), "attack-2": RECEIVER_SPOT}
    team.step(poses, ball, opponents=[DEFENDER], holding="attack-1")
    team.step(poses, (100.0, 300.0), opponents=[DEFENDER], ball_velocity=(300.0, 900.0))
    b = team.brains["attack-2"]
    assert (team.brains["attack-1"].state, b.state) == ("WAIT_END", "EXECUTE")
    assert b.election.coordinator == "attack-1"
    team.cut.add(frozenset(("attack-1", "attack-2")))
    return b


def test_a_receiver_plays_its_part_out_through_a_done_coordinators_silence() -> None:
    """The coordinator is needed only to end the epoch once it has played its part: a
    receiver does not throw its catch and shot away because the coordinator's beliefs stop
    (its token up: most likely it is losing them), and gives the case up once done."""
    team = Team.of()
    b = _passed_then_cut(team)
    rolling = (300.0, 900.0)
    for tick in range(8):  # 0.8 s of silence, beyond SILENCE (0.5 s)
        ball = (100.0 + 0.03 * tick * rolling[0], 300.0 + 0.03 * tick * rolling[1])
        team.step({"attack-2": RECEIVER_SPOT}, ball, opponents=[DEFENDER], ball_velocity=rolling)
    assert (b.state, b.aborts) == ("EXECUTE", [])
    team.step({"attack-2": RECEIVER_SPOT}, (300.0, 1090.0), opponents=[DEFENDER],
              holding="attack-2")  # fmt: skip
    team.step({"attack-2": RECEIVER_SPOT}, (800.0, 1090.0), opponents=[DEFENDER])  # kicked
    assert [m.robot for m in team.sent(SequenceDone)] == ["attack-1", "attack-2"]
    team.step({"attack-2": RECEIVER_SPOT}, (900.0, 1090.0), opponents=[DEFENDER])
    assert b.aborts == ["coordinator attack-1 left the team"]


@pytest.mark.parametrize(
    ("how", "ticks"),
    [("token_dropped", 1), ("silent_beyond_takeover", 21)],
    ids=["token-dropped", "silent-beyond-takeover"],
)
def test_a_receiver_gives_the_case_up_when_the_coordinator_is_gone(how: str, ticks: int) -> None:
    """A coordinator whose token dropped is replaced at once (the failover bound), and one
    silent for TAKEOVER_SILENCE (2 s) may be elected without: its case goes then too."""
    team = Team.of()
    b = _passed_then_cut(team)
    if how == "token_dropped":
        b.on_liveliness("attack-1", False)
    for _ in range(ticks):
        team.step({"attack-2": RECEIVER_SPOT}, (100.0, 300.0), opponents=[DEFENDER])
    assert b.aborts == ["coordinator attack-1 left the team"]


def test_wait_end_times_out_when_the_end_never_comes() -> None:
    """A coordinator that keeps talking but never ends its case (a bug, a stuck body)."""
    team = Team.of()
    team.begin({"attack-1": GETTER_SPOT, "attack-2": (-2000.0, -1500.0, 0.0)}, (0.0, 0.0))
    a, b = team.brains["attack-1"], team.brains["attack-2"]
    assert b.state == "WAIT_END"
    stuck = a.belief()
    assert stuck is not None
    limit = round(STATE_TIMEOUT["WAIT_END"] / 0.1)
    for _ in range(limit + 1):
        team.step({"attack-2": (-2000.0, -1500.0, 0.0)}, (0.0, 0.0))
        b.on_message(dataclasses.replace(stuck, time=team.tick * 0.1, tick=team.tick))
    assert b.aborts == ["timeout in WAIT_END"]


def test_wait_at_pos_times_out() -> None:
    team = Team.of(positioning="independent")
    far = {"attack-1": (-900.0, 0.0, 0.0), "attack-2": RECEIVER_SPOT}
    team.begin(far, (0.0, 0.0), opponents=[DEFENDER])
    assert team.brains["attack-2"].state == "WAIT_AT_POS"
    for _ in range(61):
        team.step(far, (0.0, 0.0), opponents=[DEFENDER])
        if team.sent(Abort):
            break
    assert team.sent(Abort)[0].reason == "timeout in WAIT_AT_POS"


def test_a_repeated_case_of_an_ended_epoch_does_not_restart_it() -> None:
    team = Team.of()
    _play_the_pass(team)
    (case,) = team.sent(CaseAssigned)
    brain = team.brains["attack-2"]
    assert brain.state == "INITIAL"
    brain.on_message(case)  # a duplicate arriving late
    assert brain.state == "INITIAL" and brain.reuse is None


def test_an_epoch_first_seen_in_a_belief_takes_its_coordinator_from_the_belief() -> None:
    team = Team.of()
    a = team.brains["attack-1"]
    team.begin({"attack-1": (-900.0, 0.0, 0.0), "attack-2": RECEIVER_SPOT}, (0.0, 0.0),
               opponents=[DEFENDER])  # fmt: skip
    elected = team.sent(CoordinatorElected)[0]
    fresh = CBRAttacker("attack-2", a.case_base, a.retriever)
    belief = a.belief()
    assert belief is not None and belief.coordinator == "attack-1"
    fresh.on_message(belief)  # the belief overtook the announcement
    assert (fresh.election.fence, fresh.election.coordinator) == (elected.fence, "attack-1")
    fresh.on_message(elected)  # the late announcement changes nothing
    assert (fresh.election.fence, fresh.election.coordinator) == (elected.fence, "attack-1")
    fresh.on_message(team.sent(CaseAssigned)[0])
    assert fresh.reuse is not None and fresh.state == "ADAPT"


SHOT_OR_ASIDE = (
    SHOT_CASE
    + """
[[case]]
id = "aside"
defending_goal = "yellow"
ball = [1500, 0]
ball_scope = [500, 800]
[[case.role]]
offset = [-300, 0]
actions = [["get_ball"], ["kick", "left"]]
"""
)


@pytest.mark.parametrize(
    ("opponents", "case_id"),
    [([(2530.0, 0.0)], "shoot"), ([(2530.0, 0.0), (1812.0, 441.0)], "aside")],
    ids=["shot-open", "a-body-across-the-shot"],
)
def test_the_coordinator_passes_over_a_shot_that_a_body_shuts(
    opponents: list[tuple[float, float]], case_id: str
) -> None:
    # The shot case ranks first (its robot needs no walk) and its own trajectory, straight
    # up the field, is free either way; the shot aimed at the open goal is not.
    team = Team.of(base=case_base(SHOT_OR_ASIDE))
    team.begin({"attack-1": (1300.0, 600.0, 0.0), "attack-2": (0.0, -1500.0, 0.0)},
               (1500.0, 600.0), opponents=opponents)  # fmt: skip
    assert [m.case_id for m in team.sent(CaseAssigned)] == [case_id]


def _give_up_the_pass_in_adapt(team: Team) -> tuple[dict[str, tuple[float, float, float]], int]:
    """The pass case, its robots kept from their spots until ADAPT times out; the poses and
    the tick of the abort."""
    far = {"attack-1": (-900.0, 0.0, 0.0), "attack-2": RECEIVER_SPOT}
    team.begin(far, (0.0, 0.0), opponents=[DEFENDER])
    assert [m.case_id for m in team.sent(CaseAssigned)] == ["pass"]
    while not team.sent(Abort):
        team.step(far, (0.0, 0.0), opponents=[DEFENDER])
    assert team.sent(Abort)[0].reason == "timeout in ADAPT"
    return far, team.tick


def test_a_case_given_up_is_not_retrieved_again_from_the_same_place_at_once() -> None:
    # The robots never reach their spots: each case times out in ADAPT. Without the bar the
    # team would adapt to the same pass for ever; with it, the mirrored pass comes between,
    # and the first may come again once RETRY_AFTER has passed.
    team = Team.of()
    far, _ = _give_up_the_pass_in_adapt(team)
    while len(team.sent(Abort)) < 2:
        team.step(far, (0.0, 0.0), opponents=[DEFENDER])
    team.step(far, (0.0, 0.0), opponents=[DEFENDER])
    assert [m.case_id for m in team.sent(CaseAssigned)] == ["pass", "pass~y", "pass"]


def test_a_case_given_up_may_come_again_once_the_ball_has_moved() -> None:
    team = Team.of()
    _give_up_the_pass_in_adapt(team)
    # Everything 40 cm up the side: the same game, another place.
    moved = {"attack-1": (-900.0, 400.0, 0.0), "attack-2": (300.0, 1300.0, 0.0)}
    team.step(moved, (0.0, 400.0), opponents=[(500.0, 400.0)])
    assert [m.case_id for m in team.sent(CaseAssigned)] == ["pass", "pass"]


@pytest.mark.parametrize(
    ("reason", "barred"),
    [("attack-2 left the team", False), ("timeout in ADAPT", True)],
    ids=["a-robot-left", "the-case-did-not-fit"],
)
def test_a_teammates_abort_bars_the_case_unless_a_robot_left_the_team(
    reason: str, barred: bool
) -> None:
    team = Team.of()
    far = {"attack-1": (-900.0, 0.0, 0.0), "attack-2": RECEIVER_SPOT}
    team.begin(far, (0.0, 0.0), opponents=[DEFENDER])
    a = team.brains["attack-1"]
    (case,) = team.sent(CaseAssigned)
    a.on_message(Abort(sender="attack-2", time=case.time, epoch=case.epoch,
                       selector=case.selector, robot="attack-2", reason=reason))  # fmt: skip
    assert a.reuse is None
    assert a.protocol.retry_barred("pass", (0.0, 0.0)) is barred
