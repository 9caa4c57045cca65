"""Who acts as coordinator when, and when the team is partitioned: read from a `Story`.

A robot acts as coordinator from a `state` entry naming itself coordinator in a state other
than INITIAL until its next `state` entry that says otherwise, and at the tick of every
`case` or `epoch_end` it sends. A process that is killed, exits or is paused stops acting at
the tick the launcher's entry falls in (the tick is inclusive: it may have acted in it); a
paused one acts again from its first entry after it resumes, if it still holds the claim,
and one resumed after its trial ended acts in that trial only at the ticks its late entries
record (what the stop interrupted). An open claim lasts to the last tick recorded in its
trial.

Partitions: a `fault` entry that partitions (`PARTITIONING`, or `data.partitions` true)
opens a window at its `phase: begin` and closes it at the next `phase: end` of the same
process and plan fault. The launcher's proxies record link faults as toggles
without a phase: `blackhole` with `on`, `latency` with `mean`, `throttle` with `rate`, and
`heal` lifts them all. A partitioning entry with no phase or toggle covers its own tick.
A window never closed lasts to the end of the run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Final

from bus.timeline import TimelineEntry
from chaos.story import Epoch, Story, coordinating, epoch_of, unplaced

# Faults under which two coordinators may be expected: the team cannot hear itself.
PARTITIONING: Final = frozenset({"partition", "blackhole", "link", "latency", "throttle", "reset"})
_TOGGLES: Final = {"blackhole": "on", "latency": "mean", "throttle": "rate"}
_NEVER: Final = (math.inf, math.inf)
_ENDS_CLAIM: Final = frozenset({"kill", "exit", "pause"})

Position = tuple[float, float]  # (trial rank, tick): comparable across trials
Robot = tuple[str, str]  # (name, incarnation)


@dataclass(frozen=True)
class Stint:
    """Ticks `first`..`last` (inclusive) of `trial` in which a robot acts as coordinator."""

    robot: str
    incarnation: str
    trial: int
    first: int
    last: int
    epoch: Epoch
    evidence: TimelineEntry


@dataclass(frozen=True)
class Window:
    begin: Position
    end: Position

    def covers(self, position: Position) -> bool:
        return self.begin <= position <= self.end


@dataclass
class Coordinators:
    stints: list[Stint]
    # seq of a kill or pause entry → the stint its victim was in when it came (open claim).
    struck: dict[int, Stint]
    # seq of a process entry → the victim's newest epoch so far (from its states and sends).
    epochs: dict[int, Epoch]
    # Acts as coordinator in no trial (before the robot's first percept): not in any stint.
    unplaced: list[TimelineEntry]


def coordinators(story: Story) -> Coordinators:
    stints: list[Stint] = []
    open_: dict[Robot, Stint] = {}
    held: dict[Robot, Stint] = {}  # the claims of paused robots
    newest: dict[Robot, Epoch] = {}
    struck: dict[int, Stint] = {}
    epochs: dict[int, Epoch] = {}
    lost: list[TimelineEntry] = []
    resumed_late: dict[Robot, int] = {}  # → the trial that ended while it was paused

    def close(robot: Robot, last: int) -> Stint:
        stint = open_.pop(robot)
        if last >= stint.first:
            stints.append(replace(stint, last=last))
        return stint

    for seq, entry in enumerate(story.entries):
        if entry.kind == "process":
            event = entry.data["event"]
            victims = [
                r
                for r in {*open_, *held, *newest}
                if r[0] == entry.process and entry.incarnation in ("", r[1])
            ]
            epochs[seq] = max((newest.get(r, (0, "")) for r in victims), default=(0, ""))
            if event not in _ENDS_CLAIM:
                continue
            place = story.places[seq]
            for robot in victims:
                if robot in held and event != "pause":
                    del held[robot]
                if robot not in open_:
                    continue
                trial = open_[robot].trial
                same = place.trial == trial and place.tick is not None
                last = place.tick if same and place.tick is not None else story.last_tick[trial]
                ended = story.trial_ends.get(trial, len(story.entries)) < seq
                if event != "exit" and same and not ended:
                    struck[seq] = open_[robot]
                claim = close(robot, last)
                if event == "pause":
                    held[robot] = claim
            continue
        if entry.kind not in ("state", "send"):
            continue
        robot = (entry.process, entry.incarnation)
        epoch = epoch_of(entry)
        newest[robot] = max(epoch, newest.get(robot, epoch))
        if entry.trial is None or entry.tick is None or unplaced(entry):
            if _acts(entry):
                lost.append(entry)
            continue
        paused = held.pop(robot, None)
        if paused is not None and paused.trial == entry.trial:
            # Running again after a pause, and still believing it coordinates.
            open_[robot] = replace(paused, first=entry.tick, evidence=entry)
            if story.trial_ends.get(entry.trial, len(story.entries)) < seq:
                # Resumed after its trial ended: stopped from the pause on, it can have acted
                # in that trial only at the ticks its own late entries record (a record the
                # stop interrupted), not to the trial's last tick.
                resumed_late[robot] = entry.trial
        if entry.kind == "send":
            if _acts(entry):
                stints.append(
                    Stint(*robot, entry.trial, entry.tick, entry.tick, epoch, evidence=entry)
                )
            if resumed_late.get(robot) == entry.trial and robot in open_:
                close(robot, entry.tick)
            continue
        current = open_.get(robot)
        acting = coordinating(entry)
        if current is not None and (
            not acting or current.trial != entry.trial or current.epoch != epoch
        ):
            same_trial = current.trial == entry.trial
            close(robot, entry.tick - 1 if same_trial else story.last_tick[current.trial])
            current = None
        if acting and current is None:
            open_[robot] = Stint(*robot, entry.trial, entry.tick, entry.tick, epoch, entry)
        if resumed_late.get(robot) == entry.trial and robot in open_:
            close(robot, entry.tick)
    for robot in list(open_):
        close(robot, story.last_tick[open_[robot].trial])
    return Coordinators(stints, struck, epochs, lost)


def _acts(entry: TimelineEntry) -> bool:
    """A state entry of a coordinator in its case, or a `case` or `epoch_end` it sends."""
    if entry.kind == "send":
        return bool(entry.data["type"] in ("case", "epoch_end"))
    return coordinating(entry)


def split_brain(stints: list[Stint]) -> dict[tuple[int, int], list[Stint]]:
    """(trial, tick) → the stints of two or more different robots acting as coordinator."""
    by_trial: dict[int, list[Stint]] = {}
    for stint in stints:
        by_trial.setdefault(stint.trial, []).append(stint)
    ticks: dict[tuple[int, int], list[Stint]] = {}
    for trial, group in by_trial.items():
        for i, a in enumerate(group):
            for b in group[i + 1 :]:
                if a.robot == b.robot:
                    continue
                for tick in range(max(a.first, b.first), min(a.last, b.last) + 1):
                    both = ticks.setdefault((trial, tick), [])
                    both.extend(s for s in (a, b) if s not in both)
    return ticks


def partitions(story: Story) -> list[Window]:
    windows: list[Window] = []
    phased: dict[tuple[str, object], Position] = {}
    toggled: dict[tuple[str, object, str], Position] = {}
    for seq, entry in story.kind("fault"):
        data = entry.data
        kind = data["fault"]
        here: Position = story.position(seq)
        link = (entry.process, data.get("target"))
        if kind == "heal" and "phase" not in data:
            for key in [k for k in toggled if k[:2] == link]:
                windows.append(Window(toggled.pop(key), here))
            continue
        if kind not in PARTITIONING and data.get("partitions") is not True:
            continue
        phase = data.get("phase")
        if phase is not None:
            # Not by target: the launcher's window end names none.
            fault = (entry.process, data.get("plan_fault"))
            if phase == "begin":
                phased.setdefault(fault, here)
            elif fault in phased:
                windows.append(Window(phased.pop(fault), here))
        elif kind in _TOGGLES and _TOGGLES[kind] in data:
            toggle = (*link, kind)
            if data[_TOGGLES[kind]] in (None, False, 0):
                if toggle in toggled:
                    windows.append(Window(toggled.pop(toggle), here))
            else:
                toggled.setdefault(toggle, here)
        else:
            windows.append(Window(here, here))
    windows.extend(Window(begin, _NEVER) for begin in [*phased.values(), *toggled.values()])
    return windows
