"""Shared pieces of the command line: atomic output folders, progress, JSON output.

Only the CLI prints or touches the file system on the user's behalf; the core returns objects.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import sys
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from fabkit.errors import InputError
from fabkit.progress import Progress

RESULT_FILES = ("run.json", "stacking.json", "coupon.json")
"""Files that mark a folder as an earlier fabkit result, which a new run may replace."""


def check_output_dir(out: Path) -> Path:
    """Return ``out`` resolved, or refuse it (InputError) before any work is done.

    A run replaces its output folder as a whole, so ``out`` must not be a file, the current
    folder or a folder holding it, or a non-empty folder without an earlier fabkit result
    (none of RESULT_FILES in it): replacing those would delete the user's files. The nearest
    existing folder on the way to ``out`` must let a folder be made in it (tried with an
    empty folder, removed at once). Cost: O(depth of the path).
    """
    shown = str(out) or "''"
    out = Path(out).resolve()
    if out.exists() and not out.is_dir():
        raise InputError(f"{out}: exists and is not a folder; choose another --out")
    cwd = Path.cwd().resolve()
    if out == cwd or out in cwd.parents:
        raise InputError(f"--out {shown}: is the current folder or holds it; a run replaces "
                         "its --out folder as a whole, so choose a new folder")
    if out.is_dir() and any(out.iterdir()) and not any((out / f).is_file()
                                                       for f in RESULT_FILES):
        raise InputError(f"--out {shown}: folder holds files that are not a fabkit result "
                         f"(no {' or '.join(RESULT_FILES)}); a run replaces the folder as a "
                         "whole, so choose an empty or new folder")
    base = out.parent
    while not base.exists() and base != base.parent:
        base = base.parent
    if not base.is_dir():
        raise InputError(f"--out {shown}: {base} is a file, not a folder; choose another --out")
    try:  # can the folder be made there? (leaves nothing behind)
        os.rmdir(tempfile.mkdtemp(prefix=f".{out.name}.probe-", dir=base))
    except OSError as exc:
        raise InputError(f"--out {shown}: cannot create a folder in {base} "
                         f"({exc.strerror or exc}); choose a writable place") from None
    return out


@contextmanager
def atomic_output_dir(out: Path) -> Iterator[Path]:
    """Yield a temporary folder beside ``out``; on success it replaces ``out`` as a whole.

    On any error, Ctrl-C or SIGTERM the temporary folder is removed and ``out`` keeps its
    earlier results untouched. ``out`` is refused as :func:`check_output_dir` says.
    """
    shown = str(out) or "''"
    out = check_output_dir(out)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.tmp-", dir=out.parent))
        # mkdtemp makes the folder private (0700); the run folder is an ordinary one
        mask = os.umask(0)
        os.umask(mask)
        os.chmod(tmp, 0o777 & ~mask)
    except OSError as exc:
        raise InputError(f"--out {shown}: cannot create the folder ({exc.strerror or exc}); "
                         "choose a writable place") from None
    previous = signal.getsignal(signal.SIGTERM)

    def _term(signum, frame):  # turn SIGTERM into an exception so cleanup runs
        raise KeyboardInterrupt

    try:
        signal.signal(signal.SIGTERM, _term)
    except ValueError:  # not the main thread
        previous = None
    old = None
    try:
        yield tmp
        if out.exists():
            old = out.parent / f".{out.name}.old-{os.getpid()}"
            os.rename(out, old)
        os.rename(tmp, out)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    except BaseException:
        if old is not None and old.exists() and not out.exists():
            os.rename(old, out)  # interrupted between the two renames: put the old one back
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


def write_json(path: Path, data: object) -> None:
    """Write ``data`` as stable, sorted-key JSON (byte-identical for equal data)."""
    Path(path).write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")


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
