"""Liveness checkers: every trial ends, no robot waits forever, a lost coordinator is replaced.

Each takes a `Story` (see `chaos.story`) and returns a `CheckResult`; `chaos.checkers`
wraps them for a plain timeline.
"""

from __future__ import annotations

import statistics
from dataclasses import dataclass
from typing import Final

from bus.timeline import TimelineEntry
from chaos.acting import coordinators
from chaos.story import Epoch, Story, coordinating, epoch_of, unplaced, unplaced_reason
from chaos.targets import is_robot
from chaos.verdict import Bounds, CheckResult, Clock, Violation, judge, many

FAILOVER_FAULTS: Final = ("kill", "pause")


def termination(story: Story, bounds: Bounds) -> CheckResult:
    """Every trial with a referee `trial` begin has a `trial` end, and no robot stays in a
    state longer than the state's `timeout` + `bounds.state_slack` in simulated time.

    A trial without an end is a violation once the run is over (the timeline is complete)
    or once a later trial began; before that the timeline cannot tell. A trial whose referee
    was killed before its end is not (its successor plays the trial again under a new id,
    and that one must end). A stay runs from a
    robot's `state` entry to its next `state` entry in the same trial, else to the death
    (kill or exit) of its incarnation, else to the trial's end; a stay still open at the end
    of the timeline is measured to the last simulated time recorded in its trial. An entry
    of the same incarnation in the same state, epoch and case (its coordinator changed) does
    not end the stay: the robot's own timeout clock runs on. (A new epoch or case in the same
    state does: the robot went through INITIAL within the tick, unrecorded.) Time the
    robot's process spent stopped (a `pause` to its `resume`), or cut off the router by a
    link window (blackhole, reset, link-layer partition: its begin to its end), is not part
    of its stay: a SIGSTOPped robot, or one no percept reaches, keeps no clock, and what is
    checked is that once it runs again it leaves within what was left of its timeout.
    States whose timeout is None are exempt. Figures: trials begun and ended, the longest
    stay measured in each state.
    """
    found: list[tuple[int, Violation]] = []  # with the seq of the entry it starts at
    begins = sorted(story.trial_begins.items(), key=lambda item: item[1])
    for trial, seq in begins:
        if trial in story.trial_ends or _referee_killed(story, seq):
            continue
        later = any(other > seq for _, other in begins)
        if story.complete or later:
            entry = story.entries[seq]
            what = f"trial {trial} (number {entry.data['number']}) began but never ended"
            found.append((seq, Violation(entry.tick, trial, what, (entry,))))
    longest: dict[str, float] = {}
    stays, lost = _stays(story)
    for stay in stays:
        state, timeout = stay.entry.data["state"], stay.entry.data["timeout"]
        longest[state] = max(stay.seconds, longest.get(state, stay.seconds))
        if timeout is not None and stay.seconds > timeout + bounds.state_slack:
            entry = stay.entry
            what = f"{entry.process} in {state} for {stay.seconds:.1f} s (timeout {timeout:g} s)"
            shown = (entry,) if stay.until is None else (entry, stay.until)
            found.append((stay.seq, Violation(entry.tick, entry.trial, what, shown)))
    violations = [v for _, v in sorted(found, key=lambda item: item[0])]
    ended = sum(1 for trial in story.trial_begins if trial in story.trial_ends)
    return judge(
        "termination",
        violations,
        valid=f"{many(ended, 'trial')} ended, no robot stayed in a state beyond its timeout",
        unknowns=[
            *story.unknowns(("trial", "state", "process")),
            *unplaced_reason(lost, "timed state entry"),
        ],
        figures={
            "trials_begun": len(story.trial_begins),
            "trials_ended": ended,
            "longest_stay": dict(sorted(longest.items())),
        },
    )


@dataclass(frozen=True)
class _Stay:
    seq: int
    entry: TimelineEntry  # the state entry that began it
    seconds: float
    until: TimelineEntry | None  # what ended it, None while open


def _stays(story: Story) -> tuple[list[_Stay], list[TimelineEntry]]:
    """The stays measured, and the state entries with a timeout that no trial holds."""
    stays: list[_Stay] = []
    lost: list[TimelineEntry] = []
    last: dict[tuple[str, int], int] = {}  # (robot, trial) → seq of its open state entry
    frozen: dict[int, float] = {}  # seq of an open state entry → seconds its robot was stopped
    stopped: dict[tuple[str, int], float] = {}  # (robot, trial) → when its pause began
    cut: dict[tuple[str, object], list[str]] = {}  # open link windows → the robots cut off

    def leave(seq: int, end_seq: int | None, time: float | None) -> None:
        entry = story.entries[seq]
        assert entry.time is not None and entry.trial is not None  # only placed ones are kept
        until = None if end_seq is None else story.entries[end_seq]
        if time is None:
            time = story.last_time.get(entry.trial, entry.time)
        key = (entry.process, entry.trial)
        if key in stopped:  # still stopped when the stay ended: not running since the pause
            time = min(time, stopped[key])
        ran = time - entry.time - frozen.pop(seq, 0.0)
        stays.append(_Stay(seq, entry, max(0.0, ran), until))

    for seq, entry in enumerate(story.entries):
        if entry.kind == "state":
            if entry.trial is None or unplaced(entry):
                if entry.data["timeout"] is not None:
                    lost.append(entry)
                continue
            key = (entry.process, entry.trial)
            if key in last:
                if _same_stay(story.entries[last[key]], entry):
                    continue  # only its coordinator changed: the robot's clock runs on
                leave(last.pop(key), seq, entry.time)
            last[key] = seq
        elif _stops(entry) or _restarts(entry, cut):
            place = story.places[seq]
            if place.trial is None or place.time is None:
                continue
            if entry.kind == "fault":  # a link cut: its robots hear no percept, no clock
                fault = (entry.process, entry.data.get("plan_fault"))
                if entry.data.get("phase") == "begin":
                    targets = str(entry.data.get("target", ""))
                    cut[fault] = robots = [r for r in targets.split(",") if r]
                else:
                    robots = cut.pop(fault, [])
                going = entry.data.get("phase") == "begin"
            else:
                robots, going = [entry.process], entry.data["event"] == "pause"
            for name in robots:
                key = (name, place.trial)
                if going:
                    stopped.setdefault(key, place.time)
                elif key in stopped:
                    paused = place.time - stopped.pop(key)
                    if key in last:
                        frozen[last[key]] = frozen.get(last[key], 0.0) + paused
        elif entry.kind == "process" and entry.data["event"] in ("kill", "exit"):
            for key, begun in list(last.items()):
                robot = story.entries[begun]
                if key[0] == entry.process and entry.incarnation in ("", robot.incarnation):
                    place = story.places[seq]
                    at = place.time if place.trial == key[1] else None
                    leave(last.pop(key), seq, at)
        elif entry.kind == "trial" and entry.data["event"] == "end":
            for key in [k for k in last if k[1] == entry.trial]:
                leave(last.pop(key), seq, story.places[seq].time)
    for seq in last.values():
        leave(seq, None, None)
    return stays, lost


def _referee_killed(story: Story, begun: int) -> bool:
    """Whether the referee that began a trial (entry `begun`) was killed before it could
    end it: the next referee plays that trial again under a new id."""
    referee = story.entries[begun].process
    for entry in story.entries[begun + 1 :]:
        if entry.kind == "trial" and entry.process == referee and entry.data["event"] == "begin":
            return False
        if entry.kind == "process" and entry.process == referee and entry.data["event"] == "kill":
            return True
    return False


# Link faults that cut a robot off the router: no percepts reach it, so no clock runs.
_CUTTING: Final = frozenset({"blackhole", "reset", "partition"})


def _stops(entry: TimelineEntry) -> bool:
    """A pause of a robot's process, or the begin of a link window cutting robots off."""
    if entry.kind == "process":
        return bool(entry.data["event"] == "pause")
    return (
        entry.kind == "fault"
        and entry.data.get("fault") in _CUTTING
        and entry.data.get("phase") == "begin"
        and (entry.data.get("fault") != "partition" or entry.data.get("layer") == "link")
    )


def _restarts(entry: TimelineEntry, cut: dict[tuple[str, object], list[str]]) -> bool:
    """The resume of a paused process, or the end of an open link window."""
    if entry.kind == "process":
        return bool(entry.data["event"] == "resume")
    return (
        entry.kind == "fault"
        and entry.data.get("phase") == "end"
        and (entry.process, entry.data.get("plan_fault")) in cut
    )


def _same_stay(held: TimelineEntry, entry: TimelineEntry) -> bool:
    def stay(e: TimelineEntry) -> tuple[object, ...]:
        return (e.incarnation, e.data["state"], epoch_of(e), e.data["case"])

    return stay(held) == stay(entry)


def failover(story: Story, bounds: Bounds, clock: Clock) -> CheckResult:
    """After a coordinator is killed or paused, another robot takes over in time.

    A `process` `kill` or `pause` entry counts when its victim was acting as coordinator
    then (see `chaos.acting`) or the entry says `data.role == "coordinator"`. The takeover
    is the first later entry of the same trial in which another robot acts as coordinator
    under an epoch newer than the victim's: its `send` of a `case` or of an `elect` naming
    someone else than the victim, or its `state` entry naming itself coordinator outside
    INITIAL. Latency is the difference of `wall` times (clock "wall") or of simulated times
    (clock "sim"); bounds `failover_kill` and `failover_pause`. With no takeover before the
    trial ended (or before a paused victim resumed) the case is not counted if that came
    within the bound, and is a violation if it came later; with neither, it is a violation
    once the timeline runs past the bound, else unknown. A fault that leaves no robot of the
    victim's team running (the others killed or stopped already) is not counted: nobody
    could take over. Figures: the latencies of each kind (count, median, max, values) and
    how many cases were not counted.
    """
    acts = coordinators(story)
    violations: list[Violation] = []
    unknowns = story.unknowns(("process", "state", "send", "trial"))
    latencies: dict[str, list[float]] = {kind: [] for kind in FAILOVER_FAULTS}
    not_counted = 0
    for seq, entry in story.kind("process"):
        kind = entry.data["event"]
        if kind not in FAILOVER_FAULTS:
            continue
        stint = acts.struck.get(seq)
        if stint is None and entry.data.get("role") != "coordinator":
            continue
        if not _teammates_running(story, seq):
            not_counted += 1  # nobody left who could take over (killed or stopped too)
            continue
        epoch = stint.epoch if stint is not None else acts.epochs[seq]
        trial = stint.trial if stint is not None else story.places[seq].trial
        bound = bounds.failover_kill if kind == "kill" else bounds.failover_pause
        outcome = _Watch(story, seq, epoch, trial, bound, clock).follow()
        if outcome.latency is not None:
            latencies[kind].append(outcome.latency)
        if outcome.violation is not None:
            violations.append(outcome.violation)
        if outcome.unknown is not None:
            unknowns.append(outcome.unknown)
        not_counted += outcome.not_counted
    counted = sum(len(values) for values in latencies.values())
    figures: dict[str, object] = {"latencies": latencies, "not_counted": not_counted}
    for kind, values in latencies.items():
        figures[kind] = {
            "count": len(values),
            "median": statistics.median(values) if values else None,
            "max": max(values, default=None),
        }
    return judge(
        "failover",
        violations,
        valid=f"{many(counted, 'takeover')} within bounds, {not_counted} not counted",
        unknowns=unknowns,
        figures=figures,
    )


_DOWN: Final = {"kill": True, "exit": True, "pause": True, "start": False, "restart": False,
                "resume": False}  # fmt: skip


def _teammates_running(story: Story, seq: int) -> bool:
    """Whether a robot of the victim's team was running when entry `seq` struck: one seen
    in the timeline whose last process event before it was not a kill, exit or pause."""
    victim = story.entries[seq].process
    team = victim.rsplit("-", 1)[0]
    down: dict[str, bool] = {}
    seen: set[str] = set()
    for entry in story.entries[:seq]:
        if entry.process.rsplit("-", 1)[0] != team or not is_robot(entry.process):
            continue
        seen.add(entry.process)
        if entry.kind == "process" and entry.data.get("event") in _DOWN:
            down[entry.process] = _DOWN[entry.data["event"]]
    return any(not down.get(robot, False) for robot in seen - {victim})


@dataclass(frozen=True)
class _Outcome:
    latency: float | None = None
    violation: Violation | None = None
    unknown: str | None = None
    not_counted: int = 0


@dataclass(frozen=True)
class _Watch:
    """What followed one kill or pause of a coordinator (entry `seq` of the story)."""

    story: Story
    seq: int
    epoch: Epoch  # the victim's
    trial: int | None
    bound: float
    clock: Clock

    def follow(self) -> _Outcome:
        story, fault = self.story, self.story.entries[self.seq]
        if self.trial is None:
            return _Outcome(unknown=f"the {self._kind} of {fault.process} falls in no trial")
        end = story.trial_ends.get(self.trial)
        if end is not None and end < self.seq:
            return _Outcome(not_counted=1)  # its trial was over: no coordinator to replace
        start = self._moment(self.seq)
        if start is None:
            return _Outcome(unknown=f"the {self._kind} of {fault.process} has no {self._unit}")
        for later in range(self.seq + 1, len(story.entries)):
            other = story.entries[later]
            if later == end:
                return self._none_until(later, start, "the trial ended")
            if self._kind == "pause" and _resumes(other, fault):
                return self._none_until(later, start, "it resumed")
            if other.trial == self.trial and _takes_over(other, fault.process, self.epoch):
                took = self._moment(later)
                if took is None:
                    unit = self._unit
                    return _Outcome(unknown=f"the takeover from {fault.process} has no {unit}")
                latency = took - start
                if latency <= self.bound:
                    return _Outcome(latency=latency)
                late = f"{other.process} took over {latency:.3f} s after"
                return _Outcome(latency=latency, violation=self._violation(late, other))
        last = self._last_moment()
        if last is not None and last - start > self.bound:
            seen = f"the timeline ends {last - start:.3f} s after with none"
            return _Outcome(violation=self._violation(seen, None))
        return _Outcome(unknown=f"no takeover from {fault.process} yet when the timeline ends")

    def _none_until(self, seq: int, start: float, what: str) -> _Outcome:
        at = self._moment(seq)
        if at is None:
            return _Outcome(unknown=f"{what} at an entry with no {self._unit}")
        if at - start <= self.bound:
            return _Outcome(not_counted=1)
        seen = f"{what} {at - start:.3f} s after with none"
        return _Outcome(violation=self._violation(seen, self.story.entries[seq]))

    def _violation(self, seen: str, then: TimelineEntry | None) -> Violation:
        fault = self.story.entries[self.seq]
        place = self.story.places[self.seq]
        what = (
            f"no coordinator took over from {fault.process} within {self.bound:g} s "
            f"of its {self._kind} ({seen})"
        )
        return Violation(place.tick, place.trial, what, (fault,) if then is None else (fault, then))

    @property
    def _kind(self) -> str:
        return str(self.story.entries[self.seq].data["event"])

    @property
    def _unit(self) -> str:
        return "wall time" if self.clock == "wall" else "simulated time"

    def _moment(self, seq: int) -> float | None:
        if self.clock == "wall":
            return self.story.entries[seq].wall
        place = self.story.places[seq]
        return place.time if place.trial == self.trial else None

    def _last_moment(self) -> float | None:
        if self.clock == "wall":
            return max((e.wall for e in self.story.entries if e.wall is not None), default=None)
        return None if self.trial is None else self.story.last_time.get(self.trial)


def _resumes(entry: TimelineEntry, pause: TimelineEntry) -> bool:
    return (
        entry.kind == "process"
        and entry.data["event"] == "resume"
        and entry.process == pause.process
        and pause.incarnation in ("", entry.incarnation)
    )


def _takes_over(entry: TimelineEntry, victim: str, epoch: Epoch) -> bool:
    if entry.process == victim or entry.kind not in ("send", "state"):
        return False
    if epoch_of(entry) <= epoch:
        return False
    if entry.kind == "state":
        return coordinating(entry)
    kind = entry.data["type"]
    return bool(kind == "case" or (kind == "elect" and entry.data["coordinator"] != victim))
