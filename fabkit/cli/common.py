"""Shared pieces of the command line: progress on the terminal, JSON output.

Only the CLI prints; the run folder is written by the library's edge (``fabkit.export.folder``).
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from fabkit.progress import Progress


class TerminalProgress(Progress):
    """Rich progress bars on a terminal, plain ``step ... done (s)`` lines otherwise."""

    def __init__(self, enabled: bool = True, stream=None) -> None:
        self.stream = stream or sys.stderr
        self.enabled = enabled
        self.tty = enabled and self.stream.isatty()
        self._t0: dict[str, float] = {}
        self._bar = None
        self._tasks: dict[str, int] = {}
        if self.tty:
            from rich.console import Console
            from rich.progress import BarColumn, TextColumn, TimeElapsedColumn
            from rich.progress import Progress as RichProgress

            self._bar = RichProgress(TextColumn("{task.description:<18}"), BarColumn(),
                                     TimeElapsedColumn(), console=Console(file=self.stream),
                                     transient=False)

    def start(self, name: str, total: float | None) -> None:
        if not self.enabled:
            return
        self._t0[name] = time.perf_counter()
        if self._bar is not None:
            if not self._bar.live.is_started:
                self._bar.start()
            self._tasks[name] = self._bar.add_task(name, total=total)
        else:
            print(f"{name} ...", file=self.stream, flush=True)

    def advance(self, name: str, amount: float) -> None:
        if self._bar is not None and name in self._tasks:
            self._bar.advance(self._tasks[name], amount)

    def end(self, name: str) -> None:
        if not self.enabled:
            return
        dt = time.perf_counter() - self._t0.pop(name, time.perf_counter())
        if self._bar is not None and name in self._tasks:
            task = self._tasks.pop(name)
            total = self._bar.tasks[task].total or 1
            self._bar.update(task, completed=total, total=total)
            if not self._tasks:
                self._bar.stop()
        else:
            print(f"{name} done ({dt:.2f} s)", file=self.stream, flush=True)


def emit(args, human: str, data: dict) -> None:
    """Print the command's result: ``data`` as JSON with ``--json``, else the human text."""
    if getattr(args, "json", False):
        print(json.dumps(data, indent=1, sort_keys=True, default=_jsonable))
    else:
        print(human)


def _jsonable(o):
    import numpy as np

    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, np.floating):
        return float(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(type(o).__name__)
