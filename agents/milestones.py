"""Protocol milestones: the lines a robot process prints as its CBR brain moves on.

They are the process's observable protocol trace (tests and operators wait on them);
nothing extra goes on the wire.
"""

from __future__ import annotations

from collections.abc import Callable

from agents.brain import Brain
from agents.cbr_attacker import CBRAttacker
from agents.election import Fence
from bus.messages import Abort, CaseAssigned, Message

# How many epochs' cases to remember: enough to name the current one, bounded.
_CASES_KEPT = 16


class Milestones:
    """Prints a line whenever the CBR brain's state, epoch, case or coordinator changes.

    These lines are the process's observable protocol trace (tests and operators wait on
    them); nothing extra goes on the wire. A robot outside the case knows the case of its
    epoch only from the CaseAssigned it heard, so the cases seen per epoch are kept here.
    """

    def __init__(self, brain: Brain, emit: Callable[[str], None]) -> None:
        self._brain = brain if isinstance(brain, CBRAttacker) else None
        self._emit = emit
        self._cases: dict[Fence, str] = {}
        self._last: tuple[str, Fence, str | None, str | None] | None = None

    def heard(self, message: Message) -> None:
        """A coordination message that reached the brain."""
        if isinstance(message, CaseAssigned):
            self._cases[message.fence] = message.case_id
            while len(self._cases) > _CASES_KEPT:
                del self._cases[next(iter(self._cases))]

    def sent(self, message: Message) -> None:
        """A coordination message the brain sent."""
        self.heard(message)
        if isinstance(message, Abort):
            self._emit(f"abort {message.robot} epoch={_fence(message.fence)} {message.reason}")

    def check(self, at: tuple[int, int] | None) -> None:
        """Print what changed since the last check; `at` is the (trial, tick) last answered."""
        brain = self._brain
        if brain is None:
            return
        reuse = brain.reuse
        case = None if reuse is None else self._cases.get(reuse.fence)
        if reuse is not None and reuse.play is not None:
            case = reuse.play.case.id
        now = (brain.state, brain.election.fence, case, brain.election.coordinator)
        if now != self._last:
            self._last = now
            state, fence, case_id, coordinator = now
            trial, tick = at if at is not None else (-1, -1)
            self._emit(
                f"state {brain.name} {state} epoch={_fence(fence)} case={case_id or '-'} "
                f"coordinator={coordinator or '-'} trial={trial} tick={tick}"
            )


def _fence(fence: Fence) -> str:
    return f"({fence[0]},{fence[1] or '-'})"
