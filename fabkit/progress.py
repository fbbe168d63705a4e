"""Progress reporting without printing: the core calls a :class:`Progress`, the CLI renders it.

A step is opened with ``with progress.step("partition", total=k) as advance: advance(1)``.
The default :data:`SILENT` does nothing, so library calls stay quiet.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager


class Progress:
    """Receiver of step events; subclasses override :meth:`start`, :meth:`advance`, :meth:`end`."""

    def start(self, name: str, total: float | None) -> None:  # noqa: D401 - hook
        pass

    def advance(self, name: str, amount: float) -> None:
        pass

    def end(self, name: str) -> None:
        pass

    @contextmanager
    def step(self, name: str, total: float | None = None) -> Iterator[Callable[[float], None]]:
        self.start(name, total)
        try:
            yield lambda amount=1.0: self.advance(name, amount)
        finally:
            self.end(name)


SILENT = Progress()
