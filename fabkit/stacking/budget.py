"""Work budgets and the wall-clock limit: the same stacking on any machine (issue 12.5).

Every search of the solver stops on counted work -- restarts and rotations of the path
search, search nodes, seeds, placements -- so for a given input, options and seed its result
does not depend on the machine's speed or load. The user's ``--time-limit`` is a
:class:`TimeLimit`: it is looked at only to cut a run short, and when it does, ``hit`` says
so; the run record (``run.json``) and the terminal report it, since a cut run may differ from
an uncut one.
"""

from __future__ import annotations

import math
import time


class TimeLimit:
    """A wall-clock limit that only cuts a run short, and remembers that it did.

    ``seconds`` is the limit (``inf``: never cut); the clock starts at construction.
    :meth:`expired` costs one clock read.
    """

    def __init__(self, seconds: float = math.inf) -> None:
        self.seconds = float(seconds)
        self.start = time.perf_counter()
        self.hit = False

    def expired(self) -> bool:
        """True (and ``hit`` set for good) once ``seconds`` have passed since the start."""
        if not self.hit and self.seconds != math.inf and \
                time.perf_counter() - self.start > self.seconds:
            self.hit = True
        return self.hit

    def elapsed(self) -> float:
        """Seconds since the start (for messages only, never for a decision)."""
        return time.perf_counter() - self.start


NEVER = TimeLimit()
"""A limit that never cuts (the default of every search)."""


def as_limit(limit: TimeLimit | float | None) -> TimeLimit:
    """``limit`` as a TimeLimit: None -> never, a number -> that many seconds from now."""
    if limit is None:
        return TimeLimit()
    if isinstance(limit, TimeLimit):
        return limit
    return TimeLimit(limit)


__all__ = ["NEVER", "TimeLimit", "as_limit"]
