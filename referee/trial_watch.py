"""One trial as the referee watches it, sans-I/O (DESIGN.md §8).

`TrialWatch` is fed the bus messages and the current wall time and says which controls to
publish. Controls may be lost (chaos drops messages), so a reset or a start that is not
confirmed within `RESEND_AFTER` is sent again; both are idempotent in the simulator. Besides
the simulator's events it overhears the attack team: the cases its coordinators send
(Table 3) and each attacker's last belief of the trial, which counts its back-ups (Table 2).
All of it, with the simulator's frames of the true world, also goes into the trial's trace
(`referee.trace`), which `trace()` gives as the blob the store keeps.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Final, Literal

from bus.messages import (
    Abort,
    Belief,
    CaseAssigned,
    ControlCommand,
    CoordinationMessage,
    ScenarioSpec,
    SimEvent,
    SimStatus,
    TrialControl,
    WorldFrame,
)
from referee.errors import RefereeError
from referee.records import Approach, TrialRecord
from referee.rules import SAME_CONTACT, TRIAL_TIMEOUT, PossessionRule, TrialJudge
from referee.trace import TraceRecorder, encode

REFEREE_NAME: Final = "referee"
# Wall seconds before an unconfirmed reset, start or stop is sent again.
RESEND_AFTER: Final = 1.0
# How many times the last trial's stop is sent before the referee leaves anyway.
STOP_TRIES: Final = 3

Phase = Literal["resetting", "starting", "playing", "ended"]


@dataclass(frozen=True)
class TrialPlan:
    """One trial to play: where it goes in the run, and its id on the bus."""

    scenario_key: str
    scenario: ScenarioSpec
    approach: Approach
    number: int
    seed: int
    wire: int

    def control(self, command: ControlCommand) -> TrialControl:
        reset = command == "reset"
        return TrialControl(
            sender=REFEREE_NAME,
            time=0.0,
            command=command,
            trial=self.wire,
            seed=self.seed if reset else 0,
            scenario=self.scenario if reset else None,
            approach=self.approach,
            number=self.number,
        )


@dataclass
class TrialWatch:
    """One trial from reset to outcome. Every input says what to publish (maybe nothing)."""

    plan: TrialPlan
    timeout: float = TRIAL_TIMEOUT
    possession: PossessionRule = "window"
    possession_window: float = SAME_CONTACT
    phase: Phase = "resetting"
    judge: TrialJudge = field(init=False)
    tracer: TraceRecorder = field(init=False)
    clock: str = ""
    stopped: bool = False
    started_at: float | None = None
    ended_at: float | None = None
    backups: dict[str, int] = field(default_factory=dict)
    cases: list[CaseAssigned] = field(default_factory=list)
    aborts: int = 0
    repairs: int = 0  # times the world contradicted the trial and was started again
    _contradicted_since: float | None = None
    _sent: tuple[ControlCommand, float, int] | None = None
    _trial_of: dict[str, int] = field(default_factory=dict)
    _heard: set[tuple[object, ...]] = field(default_factory=set)

    def __post_init__(self) -> None:
        self._from_scratch()

    def _from_scratch(self) -> None:
        """A judge and a trace that have seen nothing of the trial yet."""
        self.judge = TrialJudge(
            timeout=self.timeout, possession=self.possession, window=self.possession_window
        )
        plan = self.plan
        self.tracer = TraceRecorder(plan.scenario_key, plan.approach, plan.number)

    @property
    def outcome(self) -> str | None:
        return self.judge.outcome

    def begin(self, now: float) -> list[TrialControl]:
        return self._send("reset", now)

    def due(self, now: float) -> list[TrialControl]:
        """The control to send again if its confirmation is overdue."""
        if self._sent is None:
            return []
        command, at, tries = self._sent
        if now - at < RESEND_AFTER:
            return []
        if command == "stop" and tries >= STOP_TRIES:
            self._sent = None  # the next trial's reset stops the world anyway
            return []
        return self._send(command, now, tries + 1)

    def next_due(self) -> float | None:
        """When `due` may have something to send, in wall time; None: nothing to confirm."""
        if self._sent is None:
            return None
        return self._sent[1] + RESEND_AFTER

    # --- the simulator ----------------------------------------------------------------

    def on_event(self, event: SimEvent, now: float) -> list[TrialControl]:
        if event.trial != self.plan.wire:
            return []
        if event.kind == "reset":
            return self._reset_seen(now)
        if event.kind == "start":
            self._start_seen(now)
        elif event.kind == "stop" and self.phase == "ended":
            self._stop_seen()
        if self.phase != "playing":
            return []
        self.tracer.on_event(event)
        if self.judge.observe(event) is not None:
            return self._end(now)
        return []

    def on_frame(self, frame: WorldFrame) -> None:
        """The true world of a tick: into the trace while the trial plays (and the frame
        where it ended, which comes after the ending event)."""
        if frame.trial == self.plan.wire and frame.playing and self.phase in ("playing", "ended"):
            self.tracer.on_frame(frame)

    def on_status(self, status: SimStatus, now: float) -> list[TrialControl]:
        if status.trial != self.plan.wire:
            return []
        self.clock = status.clock
        if self.phase == "resetting" and not status.playing:
            # The reset happened even if its event was lost on the way.
            return self._reset_seen(now)
        if status.playing:
            self._start_seen(now)
            self._contradicted_since = None
        elif self.phase == "ended":
            self._stop_seen()
        elif self.phase == "playing":
            return self._contradicted(status, now)
        if self.phase == "playing" and self.judge.tick(status.time) is not None:
            return self._end(now)
        return []

    def _contradicted(self, status: SimStatus, now: float) -> list[TrialControl]:
        """The world of our trial stands still while we think it plays: a lost or refused
        start, a stray stop, a simulator that rebuilt the world. One late status can say so
        too, so the contradiction must last `RESEND_AFTER`; then the trial is started again
        (from scratch if the world is back at its first tick)."""
        if self._contradicted_since is None:
            self._contradicted_since = now
        if now - self._contradicted_since < RESEND_AFTER:
            return []
        self._contradicted_since = None
        self.repairs += 1
        if status.tick == 0:
            self._from_scratch()
        self.phase = "starting"
        return self._send("start", now)

    # --- what the referee overhears of the attack team ---------------------------------

    def on_belief(self, belief: Belief) -> None:
        self._trial_of[belief.robot] = belief.trial
        if belief.trial == self.plan.wire and self.phase != "ended":
            self.backups[belief.robot] = belief.backups
            if self.phase == "playing":
                self.tracer.on_belief(belief)

    def on_coordination(self, message: CoordinationMessage) -> None:
        """Count cases and aborts of this trial, each once however often it is heard."""
        # Coordination messages carry no trial: a robot's are this trial's once its beliefs
        # are (it publishes its belief after its messages, in order, on the same session).
        if self.phase == "ended" or self._trial_of.get(message.sender) != self.plan.wire:
            return
        self.tracer.on_coordination(message)
        if isinstance(message, CaseAssigned):
            heard = ("case", message.sender, message.fence, message.case_id)
            if heard not in self._heard:
                self._heard.add(heard)
                self.cases.append(message)
        elif isinstance(message, Abort):
            heard = ("abort", message.robot, message.fence, message.reason)
            if heard not in self._heard:
                self._heard.add(heard)
                self.aborts += 1

    # --- the result -------------------------------------------------------------------

    def record(self) -> TrialRecord:
        judge, plan = self.judge, self.plan
        if judge.outcome is None:
            raise RefereeError(f"trial {plan.number} has not ended")
        multiple = sum(1 for case in self.cases if len(case.roles) > 1)
        wall = 0.0
        if self.started_at is not None and self.ended_at is not None:
            wall = max(0.0, self.ended_at - self.started_at)
        return TrialRecord(
            scenario=plan.scenario_key,
            approach=plan.approach,
            number=plan.number,
            seed=plan.seed,
            outcome=judge.outcome,
            duration=judge.ended_at if judge.ended_at is not None else 0.0,
            defender_possession=judge.defender_possession,
            backups=dict(sorted(self.backups.items())),
            single_cases=len(self.cases) - multiple,
            multiple_cases=multiple,
            aborts=self.aborts,
            detail={
                "cases": [case.case_id for case in self.cases],
                "possession": judge.possession_counts,
                "wire_trial": plan.wire,
                "clock": self.clock,
                "wall_seconds": round(wall, 3),
            },
        )

    def trace(self) -> bytes:
        """The trial's trace as the blob the store keeps (`referee.trace.encode`)."""
        return encode(self.tracer.finish(self.judge.outcome))

    # --- inside -----------------------------------------------------------------------

    def _reset_seen(self, now: float) -> list[TrialControl]:
        if self.phase != "resetting":
            return []  # a second reset event: the answer to a reset sent twice
        self.phase = "starting"
        return self._send("start", now)

    def _start_seen(self, now: float) -> None:
        if self.phase == "starting":
            self.phase = "playing"
            self.started_at = now
            self._sent = None

    def _stop_seen(self) -> None:
        self.stopped = True
        self._sent = None

    def _end(self, now: float) -> list[TrialControl]:
        self.phase = "ended"
        self.ended_at = now
        return self._send("stop", now)

    def _send(self, command: ControlCommand, now: float, tries: int = 1) -> list[TrialControl]:
        self._sent = (command, now, tries)
        return [self.plan.control(command)]


# --- readiness ----------------------------------------------------------------------------
