"""The expanded case base, indexed by defending goal (paper §4.4)."""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path

from cbr.loader import default_case_files, load_authored
from cbr.model import Case
from cbr.symmetry import expand
from field_sim.geometry import GOALS, Goal


class CaseBase:
    """Cases in a fixed order (authored file order, each followed by its mirrors)."""

    def __init__(self, cases: Iterable[Case]) -> None:
        self.cases: tuple[Case, ...] = tuple(cases)
        self._by_id = {case.id: case for case in self.cases}
        self._by_goal: dict[Goal, tuple[Case, ...]] = {
            goal: tuple(c for c in self.cases if c.defending_goal == goal) for goal in GOALS
        }

    @classmethod
    def from_authored(cls, authored: Iterable[Case]) -> CaseBase:
        return cls(case for source in authored for case in expand(source))

    @classmethod
    def load(cls, paths: Sequence[Path] | None = None) -> CaseBase:
        """The packaged case base (or the given files), validated and expanded."""
        return cls.from_authored(load_authored(paths if paths else default_case_files()))

    def for_goal(self, goal: Goal) -> tuple[Case, ...]:
        return self._by_goal[goal]

    def __getitem__(self, case_id: str) -> Case:
        return self._by_id[case_id]

    def __contains__(self, case_id: object) -> bool:
        return case_id in self._by_id

    def __iter__(self) -> Iterator[Case]:
        return iter(self.cases)

    def __len__(self) -> int:
        return len(self.cases)
