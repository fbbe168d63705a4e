"""The run folder at the library's edge: refuse a bad output folder, replace it atomically.

A run writes into a temporary folder beside ``out`` and renames it over ``out`` only when every
file was written, so a failed or interrupted run leaves the earlier result as it was.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from fabkit.errors import InputError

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

    def _term(_signum, _frame):  # turn SIGTERM into an exception so cleanup runs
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


def replace_file(path: Path, data: object) -> Path:
    """Write ``data`` as :func:`write_json` does into a temporary file beside ``path`` and
    rename it over ``path``: a reader sees the old file or the new one, never half of one."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(json.dumps(data, indent=1, sort_keys=True) + "\n")
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path
