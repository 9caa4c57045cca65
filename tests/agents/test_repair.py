"""Repair from beliefs (issue 9): one lost, late or hostile message costs at most a tick.

Each test loses (or forges) one message and checks that the team is back on one shared
state by the next belief: the coordinator re-sends a lost case, a belief implies a lost
Ready, PassMade, SequenceDone or EpochEnded, an Abort before its case is a tombstone, an
absurd epoch is not adopted, an old incarnation is not heard, a silent teammate is gone.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Any

import pytest

from agents.cbr_attacker import CBRAttacker
from agents.election import ELECTION_ROUND, RETRIEVAL_WINDOW, TAKEOVER_SILENCE
from agents.repair import CONFIRM_WITHIN
from bus.membership import make_incarnation
from bus.messages import (
    Abort,
    Belief,
    CaseAssigned,
    CoordinationMessage,
    CoordinatorElected,
    EpochEnded,
    Message,
    PassMade,
    Ready,
    SequenceDone,
)
from tests.agents.harness import Team

DEFENDER = (500.0, 0.0)
FAR = (-900.0, 0.0, 0.0)
GETTER_SPOT = (-200.0, 0.0, 0.0)
RECEIVER_SPOT = (300.0, 900.0, 0.0)
AIM = (-200.0, 0.0, math.atan2(900.0, 300.0))
ROUND_TICKS = round(ELECTION_ROUND / 0.1)


def lose_first(receiver: str, kind: type[Message]) -> Callable[[str, Message], bool]:
    """Lose the first `kind` delivered to `receiver`."""
    lost: list[Message] = []

    def lose(name: str, message: Message) -> bool:
        if name == receiver and isinstance(message, kind) and not lost:
            lost.append(message)
            return True
        return False

    return lose


def states(team: Team) -> dict[str, str]:
    return {n: b.state for n, b in team.brains.items()}


def test_a_lost_case_broadcast_is_sent_again_at_the_first_belief_that_lacks_it() -> None:
    team = Team.of()
    team.lose = lose_first("attack-2", CaseAssigned)
    poses = {"attack-1": FAR, "attack-2": RECEIVER_SPOT}
    team.begin(poses, (0.0, 0.0), opponents=[DEFENDER])
    b = team.brains["attack-2"]
    assert (b.state, b.reuse, b.election.fence) == ("INITIAL", None, (1, "attack-1"))
    # attack-2's belief of the case's own tick proves nothing (it may be older than the
    # case); its next one, made after the case went out, shows the case missing.
    team.step(poses, (0.0, 0.0), opponents=[DEFENDER])
    assert len(team.sent(CaseAssigned)) == 1 and b.reuse is None
    team.step(poses, (0.0, 0.0), opponents=[DEFENDER])
    first, again = team.sent(CaseAssigned)
    assert again == first  # the same message: same epoch, same case, same roles
    assert b.state == "ADAPT" and b.reuse is not None and b.reuse.fence == (1, "attack-1")
    team.step(poses, (0.0, 0.0), opponents=[DEFENDER])
    assert len(team.sent(CaseAssigned)) == 2  # repaired: nothing more to send


def test_a_lost_case_whose_confirmation_is_lost_too_is_sent_again_after_two_ticks() -> None:
    """The case and attack-2's beliefs after it are lost: no proof of the loss ever comes,
    but silence past CONFIRM_WITHIN counts as one; a copy goes out each tick until the
    case is held."""
    team = Team.of()
    lost: list[Message] = []

    def lose(name: str, message: Message) -> bool:
        case_to_b = name == "attack-2" and isinstance(message, CaseAssigned) and not lost
        b_to_a = name == "attack-1" and isinstance(message, Belief) and bool(lost)
        if case_to_b:
            lost.append(message)
        return case_to_b or (b_to_a and len(team.sent(CaseAssigned)) < 2)

    team.lose = lose
    poses = {"attack-1": FAR, "attack-2": RECEIVER_SPOT}
    team.begin(poses, (0.0, 0.0), opponents=[DEFENDER])
    b = team.brains["attack-2"]
    sent_at = team.tick
    while len(team.sent(CaseAssigned)) < 2:
        team.step(poses, (0.0, 0.0), opponents=[DEFENDER])
    assert team.tick - sent_at == round(CONFIRM_WITHIN / 0.1)
    assert b.state == "ADAPT" and b.reuse is not None and b.reuse.fence == (1, "attack-1")
    for _ in range(3):
        team.step(poses, (0.0, 0.0), opponents=[DEFENDER])
    assert len(team.sent(CaseAssigned)) == 2  # held and confirmed: nothing more


def test_nothing_is_sent_again_when_nothing_is_lost() -> None:
    team = Team.of()
    poses = {"attack-1": FAR, "attack-2": RECEIVER_SPOT}
    team.begin(poses, (0.0, 0.0), opponents=[DEFENDER])
    for _ in range(20):
        team.step(poses, (0.0, 0.0), opponents=[DEFENDER])
    assert (len(team.sent(CoordinatorElected)), len(team.sent(CaseAssigned))) == (1, 1)
    assert {b.protocol.resender.resent for b in team.brains.values()} == {0}


def test_a_lost_ready_is_implied_by_the_getters_belief() -> None:
    team = Team.of()
    team.lose = lose_first("attack-2", Ready)
    team.begin({"attack-1": FAR, "attack-2": RECEIVER_SPOT}, (0.0, 0.0), opponents=[DEFENDER])
    assert states(team) == {"attack-1": "ADAPT", "attack-2": "ADAPT"}
    team.step({"attack-1": GETTER_SPOT, "attack-2": RECEIVER_SPOT}, (0.0, 0.0),
              opponents=[DEFENDER])  # fmt: skip
    assert [(name, type(m)) for name, m in team.lost] == [("attack-2", Ready)]
    assert states(team) == {"attack-1": "EXECUTE", "attack-2": "EXECUTE"}


def _executing(team: Team) -> dict[str, tuple[float, float, float]]:
    team.begin({"attack-1": GETTER_SPOT, "attack-2": RECEIVER_SPOT}, (0.0, 0.0),
               opponents=[DEFENDER])  # fmt: skip
    assert states(team) == {"attack-1": "EXECUTE", "attack-2": "EXECUTE"}
    return {"attack-1": AIM, "attack-2": RECEIVER_SPOT}


def test_a_lost_pass_is_implied_by_the_passers_belief() -> None:
    team = Team.of()
    team.lose = lose_first("attack-2", PassMade)
    poses = _executing(team)
    team.step(poses, (0.0, 0.0), opponents=[DEFENDER], holding="attack-1")  # the pass
    assert [(name, type(m)) for name, m in team.lost] == [("attack-2", PassMade)]
    receiver = team.brains["attack-2"].reuse
    assert receiver is not None and receiver.executor is not None
    assert receiver.executor.pass_seen and receiver.ball_played


def _pass_and_catch(team: Team, poses: dict[str, tuple[float, float, float]]) -> None:
    team.step(poses, (0.0, 0.0), opponents=[DEFENDER], holding="attack-1")  # the pass
    team.step(poses, (100.0, 300.0), opponents=[DEFENDER], ball_velocity=(300.0, 900.0))
    team.step(poses, (300.0, 1090.0), opponents=[DEFENDER], holding="attack-2")  # caught
    team.step(poses, (800.0, 1090.0), opponents=[DEFENDER])  # kicked: B is done


def test_a_lost_sequence_done_is_implied_and_the_coordinator_ends_the_epoch() -> None:
    team = Team.of()
    team.lose = lose_first("attack-1", SequenceDone)
    _pass_and_catch(team, _executing(team))
    assert [(name, type(m)) for name, m in team.lost] == [("attack-1", SequenceDone)]
    (ended,) = team.sent(EpochEnded)
    assert (ended.sender, ended.fence) == ("attack-1", (1, "attack-1"))
    assert states(team) == {"attack-1": "INITIAL", "attack-2": "INITIAL"}


def test_a_lost_epoch_end_is_implied_and_the_selector_elects_at_once() -> None:
    """The selector plays no part in attack-2's case; it waits in WAIT_END and misses the
    end: the coordinator's next belief ends the epoch for it and it elects right away."""
    team = Team.of()
    team.lose = lose_first("attack-1", EpochEnded)
    poses = {"attack-1": (-2000.0, -1500.0, 0.0), "attack-2": GETTER_SPOT}
    team.begin(poses, (0.0, 0.0))
    (case,) = team.sent(CaseAssigned)
    assert (case.sender, case.case_id) == ("attack-2", "alone")
    assert states(team) == {"attack-1": "WAIT_END", "attack-2": "EXECUTE"}
    team.step(poses, (0.0, 0.0), holding="attack-2")  # the kick
    team.step(poses, (900.0, 0.0))  # the ball has gone: attack-2 is done and ends the epoch
    assert [(name, type(m)) for name, m in team.lost] == [("attack-1", EpochEnded)]
    a = team.brains["attack-1"]
    assert (a.state, a.election.fence, a.election.ended) == ("INITIAL", (1, "attack-1"), True)
    team.step(poses, (900.0, 0.0))
    assert team.sent(CoordinatorElected)[-1].fence == (2, "attack-1")


def _fresh(team: Team, name: str = "attack-2") -> CBRAttacker:
    a = team.brains["attack-1"]
    return CBRAttacker(name, a.case_base, a.retriever)


@pytest.mark.parametrize("kind", [Abort, EpochEnded], ids=["abort", "epoch-end"])
def test_an_end_before_its_case_is_a_tombstone(kind: type[CoordinationMessage]) -> None:
    team = Team.of()
    team.begin({"attack-1": FAR, "attack-2": RECEIVER_SPOT}, (0.0, 0.0), opponents=[DEFENDER])
    (case,) = team.sent(CaseAssigned)
    late = _fresh(team)
    fields = {"robot": "attack-1", "reason": "ball 700 mm from the case's"} if kind is Abort else {}
    late.on_message(kind(sender="attack-1", time=0.3, epoch=1, selector="attack-1", **fields))
    late.on_message(case)  # the case, overtaken by its own end
    assert (late.state, late.reuse, late.election.fence) == ("INITIAL", None, (1, "attack-1"))
    assert late.election.ended


def test_a_belief_that_says_the_epoch_ended_is_a_tombstone_too() -> None:
    team = Team.of()
    team.begin({"attack-1": FAR, "attack-2": RECEIVER_SPOT}, (0.0, 0.0), opponents=[DEFENDER])
    (case,) = team.sent(CaseAssigned)
    a = team.brains["attack-1"]
    a.protocol.abort("ball 700 mm from the case's")
    late = _fresh(team)
    belief = a.belief()
    assert belief is not None and belief.ended
    late.on_message(belief)
    late.on_message(case)
    assert (late.state, late.reuse, late.election.ended) == ("INITIAL", None, True)


@pytest.mark.parametrize("epoch", [2**64 - 1, 2**31 - 1], ids=["2^64-1", "2^31-1"])
def test_an_absurd_epoch_in_a_belief_is_not_adopted(epoch: int) -> None:
    team = Team.of()
    poses = {"attack-1": FAR, "attack-2": RECEIVER_SPOT}
    team.begin(poses, (0.0, 0.0), opponents=[DEFENDER])
    b = team.brains["attack-2"]
    genuine = team.brains["attack-1"].belief()
    assert genuine is not None
    b.on_message(dataclasses.replace(genuine, epoch=epoch))
    assert b.election.fence == (1, "attack-1") and b.state == "ADAPT"
    assert b.election.implausible == 1
    team.step({"attack-1": GETTER_SPOT, "attack-2": RECEIVER_SPOT}, (0.0, 0.0),
              opponents=[DEFENDER])  # fmt: skip
    assert states(team) == {"attack-1": "EXECUTE", "attack-2": "EXECUTE"}


@pytest.mark.parametrize("epoch", [2**64 - 1, 2**31 - 1], ids=["2^64-1", "2^31-1"])
def test_a_robot_alone_far_above_the_team_falls_back_within_an_election_round(
    epoch: int,
) -> None:
    """A robot that just started takes the first epoch it hears, however absurd; the team
    does not follow it, and within an election round it comes back to theirs."""
    team = Team.of()
    poses = {"attack-1": FAR, "attack-2": RECEIVER_SPOT}
    team.begin(poses, (0.0, 0.0), opponents=[DEFENDER])
    genuine = team.brains["attack-1"].belief()
    assert genuine is not None
    b = team.brains["attack-2"] = _fresh(team)
    b.on_liveliness("attack-1", True)
    b.on_message(dataclasses.replace(genuine, epoch=epoch))
    assert b.election.fence[0] == epoch
    ticks = 0
    while b.reuse is None and ticks < 2 * ROUND_TICKS:
        team.step(poses, (0.0, 0.0), opponents=[DEFENDER])
        ticks += 1
    # More than a round alone above, a tick for its belief to show it, one for the case.
    assert ticks == ROUND_TICKS + 3
    assert team.brains["attack-1"].election.fence == (1, "attack-1")
    assert b.election.fence == (1, "attack-1") and b.state == "ADAPT"


def test_a_restarted_robot_learns_the_teams_epoch_and_never_reuses_its_old_ones() -> None:
    """The coordinator and selector restarts with a fresh brain and hears no token at once:
    it waits for the team instead of announcing epoch 1 again, and the case of the epoch
    its old incarnation coordinated, which it cannot know, is aborted, not replaced."""
    team = Team.of()
    poses = {"attack-1": FAR, "attack-2": RECEIVER_SPOT}
    team.begin(poses, (0.0, 0.0), opponents=[DEFENDER])
    old = team.sent(CoordinatorElected) + team.sent(CaseAssigned)
    team.brains["attack-1"] = _fresh(team, "attack-1")
    for _ in range(3):
        team.step(poses, (0.0, 0.0), opponents=[DEFENDER])
    new = [m for m in team.sent(CoordinatorElected) + team.sent(CaseAssigned) if m not in old]
    assert [m.fence for m in new] == [(2, "attack-1"), (2, "attack-1")]
    (abort,) = team.sent(Abort)
    assert (abort.sender, abort.fence, abort.reason) == (
        "attack-1",
        (1, "attack-1"),
        "case pass of this epoch is not known to its coordinator",
    )
    a, b = team.brains["attack-1"], team.brains["attack-2"]
    assert a.reuse is not None and b.reuse is not None and a.reuse.fence == b.reuse.fence


OLD, NEW = make_incarnation(1_000, 7), make_incarnation(2_000, 8)


def test_an_old_incarnations_messages_and_beliefs_are_ignored() -> None:
    team = Team.of()
    team.begin({"attack-1": FAR, "attack-2": RECEIVER_SPOT}, (0.0, 0.0), opponents=[DEFENDER])
    b = team.brains["attack-2"]
    genuine = team.brains["attack-1"].belief()
    assert genuine is not None
    b.on_message(dataclasses.replace(genuine, incarnation=NEW))
    stale: dict[str, Any] = dict(
        sender="attack-1", time=0.3, epoch=1, selector="attack-1", incarnation=OLD
    )
    b.on_message(Abort(**stale, robot="attack-1", reason="woke up"))
    b.on_message(dataclasses.replace(genuine, incarnation=OLD, ended=True, time=0.3))
    assert b.state == "ADAPT" and b.reuse is not None and not b.election.ended
    assert b.mates.ignored == 2
    b.on_message(Abort(**{**stale, "incarnation": NEW}, robot="attack-1", reason="real"))
    assert (b.state, b.election.ended) == ("INITIAL", True)


def test_a_message_layer_partition_aborts_the_case_and_the_heal_converges() -> None:
    """Beliefs stop but tokens stay: each robot's teammate is gone after 500 ms of silence,
    the case aborts; after the heal one epoch wins within one election round."""
    team = Team.of()
    poses = {"attack-1": FAR, "attack-2": RECEIVER_SPOT}
    team.begin(poses, (0.0, 0.0), opponents=[DEFENDER])
    a, b = team.brains["attack-1"], team.brains["attack-2"]
    assert states(team) == {"attack-1": "ADAPT", "attack-2": "ADAPT"}
    team.cut.add(frozenset(("attack-1", "attack-2")))
    cut_at = team.tick
    while not team.sent(Abort):
        team.step(poses, (0.0, 0.0), opponents=[DEFENDER])
    # The last belief came at the cut; silence of more than 0.5 s is 6 ticks on.
    assert team.tick - cut_at == 6
    reasons = sorted((m.robot, m.reason) for m in team.sent(Abort))
    assert reasons == [
        ("attack-1", "attack-2 left the team"),
        ("attack-2", "attack-1 left the team"),
    ]
    # attack-2 takes over the selector's part after TAKEOVER_SILENCE: each side elects alone.
    for _ in range(round(TAKEOVER_SILENCE / 0.1) - 5):
        team.step(poses, (0.0, 0.0), opponents=[DEFENDER])
    assert a.election.fence != b.election.fence
    team.cut.clear()
    ticks = 0
    while not (a.election.fence == b.election.fence and a.reuse and b.reuse) and ticks < 50:
        team.step(poses, (0.0, 0.0), opponents=[DEFENDER])
        ticks += 1
    assert ticks <= ROUND_TICKS
    assert a.election.fence == b.election.fence
    assert a.election.coordinator == b.election.coordinator
    assert a.reuse is not None and b.reuse is not None
    assert (a.reuse.fence, a.reuse.case.id) == (b.reuse.fence, b.reuse.case.id)


def test_a_briefly_silent_selector_is_not_replaced_before_two_seconds_of_silence() -> None:
    """Lost beliefs silence the selector for 0.5 s far more often than for 2 s: attack-2
    aborts the case that needs it at once, but takes over the selector's part (a second
    selector, a second coordinator) only after two seconds, while attack-1's token stays."""
    team = Team.of()
    poses = {"attack-1": FAR, "attack-2": RECEIVER_SPOT}
    team.begin(poses, (0.0, 0.0), opponents=[DEFENDER])
    team.cut.add(frozenset(("attack-1", "attack-2")))
    cut_at = team.tick
    b = team.brains["attack-2"]
    elected_by_b: list[int] = []
    while not elected_by_b:
        team.step({"attack-2": RECEIVER_SPOT}, (0.0, 0.0), opponents=[DEFENDER])
        elected_by_b = [team.tick for m in team.sent(CoordinatorElected) if m.sender == "attack-2"]
    assert b.aborts == ["attack-1 left the team"]
    # Silent from the cut's belief on: gone after 0.5 s, replaced after 2 s.
    assert elected_by_b[0] - cut_at == 21


def test_the_selector_does_not_elect_again_while_the_case_is_being_repaired() -> None:
    """The coordinator's belief shows it holds the case: the selector that lacks it waits
    for the re-send instead of starting a new epoch after an election round."""
    team = Team.of()
    lost: list[Message] = []

    def lose(name: str, message: Message) -> bool:
        if name == "attack-1" and isinstance(message, CaseAssigned) and len(lost) < 12:
            lost.append(message)
            return True
        return False

    team.lose = lose
    poses = {"attack-1": FAR, "attack-2": (-150.0, 60.0, 0.0)}
    team.begin(poses, (0.0, 0.0), opponents=[DEFENDER])
    for _ in range(ROUND_TICKS + 3):
        team.step(poses, (0.0, 0.0), opponents=[DEFENDER])
    assert len(lost) == 12
    assert [m.fence for m in team.sent(CoordinatorElected)] == [(1, "attack-1")]
    a = team.brains["attack-1"]
    assert a.reuse is not None and a.reuse.fence == (1, "attack-1")


def test_beliefs_imply_nothing_for_an_epoch_behind_ours() -> None:
    team = Team.of()
    team.begin({"attack-1": FAR, "attack-2": RECEIVER_SPOT}, (0.0, 0.0), opponents=[DEFENDER])
    b = team.brains["attack-2"]
    genuine = team.brains["attack-1"].belief()
    assert isinstance(genuine, Belief)
    b.on_message(dataclasses.replace(genuine, epoch=0, ended=True))
    assert b.state == "ADAPT" and b.election.stale == 0


def test_a_coordinator_without_a_case_in_time_gives_the_epoch_up_and_the_selector_elects() -> None:
    """No case fits within the coordinator's retrieval window: it ends the epoch itself (its
    EpochEnded, its belief too) instead of racing the selector's clock with a case that may
    still be on its way; the selector elects on that word."""
    team = Team.of()
    poses = {"attack-1": (-2000.0, -1500.0, 0.0), "attack-2": (1800.0, 0.0, 0.0)}
    team.begin(poses, (2000.0, 1000.0))  # no case fits this ball
    (elected,) = team.sent(CoordinatorElected)
    assert elected.coordinator == "attack-2" and not team.sent(CaseAssigned)
    while not team.sent(EpochEnded):
        team.step(poses, (2000.0, 1000.0))
    (ended,) = team.sent(EpochEnded)
    assert (ended.sender, ended.fence) == ("attack-2", (1, "attack-1"))
    # The window runs on the coordinator's clock from when it heard of its election (it
    # ticks before the selector's message of that tick reaches it): within a tick of it.
    assert abs(ended.time - elected.time - RETRIEVAL_WINDOW) <= 0.1 + 1e-6
    assert len(team.sent(CoordinatorElected)) == 1 and not team.sent(CaseAssigned)
    poses["attack-2"] = GETTER_SPOT
    team.step(poses, (0.0, 0.0))  # the selector elects on the word; a case fits now
    assert [m.fence for m in team.sent(CoordinatorElected)] == [(1, "attack-1"), (2, "attack-1")]
    (case,) = team.sent(CaseAssigned)
    assert (case.sender, case.fence) == ("attack-2", (2, "attack-1"))


def _coordinating(brain: CBRAttacker) -> bool:
    return brain.election.coordinator == brain.name and brain.state != "INITIAL"


def _aborted_unheard(team: Team) -> Callable[[bool], None]:
    """attack-2 coordinates a case of its own (attack-1 waits in WAIT_END); attack-1 aborts
    and nothing of attack-1's reaches attack-2 until the returned switch turns it back on."""
    losing = [True]

    def lose(name: str, message: Message) -> bool:
        return losing[0] and name == "attack-2" and message.sender == "attack-1"

    poses = {"attack-1": (-2000.0, -1500.0, 0.0), "attack-2": GETTER_SPOT}
    team.begin(poses, (0.0, 0.0))
    assert states(team) == {"attack-1": "WAIT_END", "attack-2": "EXECUTE"}
    team.lose = lose
    team.brains["attack-1"].protocol.abort("the test's reason")

    def switch(on: bool) -> None:
        losing[0] = on

    return switch


def test_the_selector_elects_only_once_the_old_coordinator_has_heard_of_the_end() -> None:
    """attack-1 ends the epoch that attack-2 coordinates, and the Abort is lost: a new
    coordinator elected at once would act beside attack-2, which still plays its case.
    attack-1 waits for attack-2's belief to say the epoch is over (implied by attack-1's
    own belief, once one gets through), then elects at the next tick."""
    team = Team.of()
    switch = _aborted_unheard(team)
    poses = {"attack-1": (-2000.0, -1500.0, 0.0), "attack-2": GETTER_SPOT}
    a, b = team.brains["attack-1"], team.brains["attack-2"]
    for _ in range(3):
        team.step(poses, (0.0, 0.0))
        assert not (_coordinating(a) and _coordinating(b))
    assert [m.fence for m in team.sent(CoordinatorElected)] == [(1, "attack-1")]
    assert (a.state, b.state) == ("INITIAL", "EXECUTE")
    switch(False)
    team.step(poses, (0.0, 0.0))  # attack-1's belief gets through: attack-2 ends the epoch
    assert (b.state, b.election.ended) == ("INITIAL", True)
    team.step(poses, (0.0, 0.0))
    assert [m.fence for m in team.sent(CoordinatorElected)] == [(1, "attack-1"), (2, "attack-1")]


def test_the_selector_waits_for_an_unhearing_coordinator_one_election_round_only() -> None:
    team = Team.of()
    _aborted_unheard(team)
    poses = {"attack-1": (-2000.0, -1500.0, 0.0), "attack-2": GETTER_SPOT}
    ticks = 0
    while len(team.sent(CoordinatorElected)) == 1:
        team.step(poses, (0.0, 0.0))
        ticks += 1
    # The abort came at the last tick's time: the election, a round later.
    assert (ticks, team.sent(CoordinatorElected)[-1].fence) == (ROUND_TICKS, (2, "attack-1"))


def test_a_robot_running_again_after_a_stop_waits_to_hear_its_team() -> None:
    """attack-1 is stopped for 3 s (nothing reaches it, it sends nothing); attack-2 takes
    over. Running again, attack-1 holds only 3 s old beliefs: they prove no one left, so it
    neither aborts for them nor elects alone, and joins attack-2's epoch once it hears it."""
    team = Team.of()
    poses = {"attack-1": FAR, "attack-2": RECEIVER_SPOT}
    team.begin(poses, (0.0, 0.0), opponents=[DEFENDER])
    a, b = team.brains["attack-1"], team.brains["attack-2"]
    team.lose = lambda name, message: name == "attack-1"
    for _ in range(30):
        team.step({"attack-2": RECEIVER_SPOT}, (0.0, 0.0), opponents=[DEFENDER])
    assert b.election.fence[1] == "attack-2" and a.election.fence == (1, "attack-1")
    team.lose = None
    before = len(team.log)
    team.step(poses, (0.0, 0.0), opponents=[DEFENDER])
    by_a = [m for m in team.log[before:] if m.sender == "attack-1" and not isinstance(m, Belief)]
    assert by_a == []
    team.step(poses, (0.0, 0.0), opponents=[DEFENDER])
    assert a.election.fence == b.election.fence  # one team again


def test_the_selector_waits_for_the_belief_that_follows_a_teammates_abort() -> None:
    """attack-2 sees attack-1's token vanish (a reset link), aborts and starts an epoch of
    its own. Only the Abort reaches attack-1: electing on it would make two coordinators.
    The belief attack-2 made with its Abort says what it did next; attack-1 waits for it
    (or a later one) and joins attack-2's epoch."""
    team = Team.of()
    poses = {"attack-1": FAR, "attack-2": RECEIVER_SPOT}
    team.begin(poses, (0.0, 0.0), opponents=[DEFENDER])
    a, b = team.brains["attack-1"], team.brains["attack-2"]
    b.on_liveliness("attack-1", False)

    def reset(name: str, message: Message) -> bool:
        if name == "attack-2":
            return message.sender == "attack-1"  # the link is down both ways
        return not isinstance(message, Abort)

    team.lose = reset
    team.step(poses, (0.0, 0.0), opponents=[DEFENDER])
    (abort,) = team.sent(Abort)
    assert (abort.sender, abort.reason) == ("attack-2", "attack-1 left the team")
    # The coordinator that left may have acted in the tick it left in: the next epoch
    # starts in the tick after.
    assert b.election.fence == (1, "attack-1")
    team.step(poses, (0.0, 0.0), opponents=[DEFENDER])
    assert b.election.fence == (2, "attack-2") and a.state == "INITIAL"
    b.on_liveliness("attack-1", True)
    team.lose = lambda name, message: name == "attack-1" and isinstance(message, Belief)
    team.step(poses, (0.0, 0.0), opponents=[DEFENDER])
    elections = [(1, "attack-1"), (2, "attack-2")]  # attack-2's, maybe sent again
    assert sorted({m.fence for m in team.sent(CoordinatorElected)}) == elections
    team.lose = None
    team.step(poses, (0.0, 0.0), opponents=[DEFENDER])
    team.step(poses, (0.0, 0.0), opponents=[DEFENDER])
    assert a.election.fence == b.election.fence == (2, "attack-2")
    assert sorted({m.fence for m in team.sent(CoordinatorElected)}) == elections


def test_what_a_stopped_robot_hears_while_stopped_starts_its_clocks_when_it_wakes() -> None:
    """No case fits: attack-2, alone while attack-1 is stopped, takes over and names itself
    coordinator. attack-1 handles what queued up while it was stopped on the clock of its
    last percept; the epoch it adopts then must not look older than the coordinator's
    patience the moment it wakes (it would elect at once, beside attack-2)."""
    team = Team.of()
    poses = {"attack-1": (-2000.0, -1500.0, 0.0), "attack-2": (1800.0, 0.0, 0.0)}
    ball = (2000.0, 1000.0)  # no case fits this ball
    team.begin(poses, ball)
    a, b = team.brains["attack-1"], team.brains["attack-2"]
    queued: list[Message] = []

    def stopped(name: str, message: Message) -> bool:
        if name == "attack-1":
            queued.append(message)
        return name == "attack-1"

    team.lose = stopped
    own = [(2, "attack-2")]
    while [m.fence for m in team.sent(CoordinatorElected) if m.sender == "attack-2"] != own:
        team.step({"attack-2": poses["attack-2"]}, ball)
    for _ in range(2):
        team.step({"attack-2": poses["attack-2"]}, ball)
    team.lose = None
    for message in queued:
        a.on_message(message)  # the backlog, before the first percept after the stop
    assert a.election.fence == b.election.fence == (2, "attack-2")
    elected = len(team.sent(CoordinatorElected))
    team.step(poses, ball)
    team.step(poses, ball)
    assert [m.sender for m in team.sent(CoordinatorElected)[elected:]] == []


def test_the_selector_elects_on_an_epoch_end_in_the_tick_after_the_one_it_was_sent_in() -> None:
    """attack-2 coordinates and finds no case: it gives the epoch up in a tick it plays
    before the selector does. Electing in that same tick would make two robots act as
    coordinator in it (the checker's tick); the next epoch starts in the tick after."""
    team = Team.of()
    ball = (2400.0, 1600.0)  # in no case's scope
    team.begin({"attack-1": (-900.0, 0.0, 0.0), "attack-2": (2000.0, 1400.0, 0.0)}, ball)
    poses = {"attack-2": (2000.0, 1400.0, 0.0), "attack-1": (-900.0, 0.0, 0.0)}  # 2 plays first
    a = team.brains["attack-1"]
    assert a.election.fence == (1, "attack-1") and a.election.coordinator == "attack-2"
    for _ in range(20):
        team.step(poses, ball)
        if team.sent(EpochEnded):
            break
    (ended,) = team.sent(EpochEnded)
    assert ended.sender == "attack-2" and a.election.fence == (1, "attack-1")
    assert round(ended.time * 10) == team.tick  # sent in the tick just played
    for _ in range(10):
        team.step(poses, ball)
        if a.election.fence == (2, "attack-1"):
            break
    elected = [m for m in team.sent(CoordinatorElected) if m.fence == (2, "attack-1")]
    assert elected and elected[0].time > ended.time
