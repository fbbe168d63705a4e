"""The run folder at the library's edge: refuse a bad output folder, replace it atomically.

A run writes into a temporary folder beside ``out`` and renames it over ``out`` only when every
file was written, so a failed or interrupted run leaves the earlier result as it was.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import signal
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from fabkit.errors import InputError
from fabkit.parse import MAX_NAME_BYTES, check_path

MARKER = ".fabkit-run"
"""The file every run writes into its folder: the only sign that a folder is an earlier fabkit
result a new run may replace (a file named run.json alone is not: it may be anyone's)."""

RUN_FORMAT = "fabkit.run/1"
"""The marker's format and version (``{"format": RUN_FORMAT, "tool": "fabkit"}``; a
temporary folder's marker also names the ``pid`` writing it)."""

_MARKER_LIMIT = 4096  # bytes: a marker is one short line; a bigger file is not ours


def read_marker(folder: Path) -> dict | None:
    """Return ``folder``'s fabkit marker (a dict with format RUN_FORMAT and tool "fabkit"),
    or None when it has none or its marker file is not fabkit's. Cost: one small read."""
    path = Path(folder) / MARKER
    try:
        if not path.is_file() or path.stat().st_size > _MARKER_LIMIT:
            return None
        data = json.loads(path.read_bytes().decode("utf-8"))
    except (OSError, ValueError):
        return None
    if isinstance(data, dict) and data.get("format") == RUN_FORMAT \
            and data.get("tool") == "fabkit":
        return data
    return None


def is_run_folder(folder: Path) -> bool:
    """True when ``folder`` carries fabkit's run marker (:func:`read_marker`)."""
    return read_marker(folder) is not None


_SUFFIX_BYTES = 24  # ".tmp-" / ".old-<pid>" / ".probe-" and mkdtemp's 8 random characters


def temp_stem(out: Path) -> str:
    """The name part of ``out``'s hidden temporary folders (``.STEM.tmp-*``, ``.STEM.old-*``):
    ``out``'s name, or when that is too long for a suffix to fit the name limit, its start and a
    hash of the whole (the same for the same name, so a later run finds the stale ones)."""
    name = Path(out).name
    if len(os.fsencode(name)) + 1 + _SUFFIX_BYTES <= MAX_NAME_BYTES:
        return name
    digest = hashlib.sha256(os.fsencode(name)).hexdigest()[:12]
    head = os.fsencode(name)[:MAX_NAME_BYTES - 1 - _SUFFIX_BYTES - 13]
    return head.decode("utf-8", "ignore") + "~" + digest


def _write_marker(folder: Path, pid: int | None = None) -> None:
    data = {"format": RUN_FORMAT, "tool": "fabkit"}
    if pid is not None:
        data["pid"] = pid
    (folder / MARKER).write_text(json.dumps(data, sort_keys=True) + "\n")


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError, ValueError):
        return pid > 0 and not isinstance(pid, bool)  # someone else's live process
    return True


def remove_stale_temporaries(out: Path) -> list[Path]:
    """Remove the hidden temporary folders that a killed run (SIGKILL, SIGHUP, power loss)
    left beside ``out``: ``.NAME.tmp-*`` and ``.NAME.old-*`` folders carrying fabkit's marker
    whose writing process is dead. Anything else beside ``out`` is left alone. A stale
    ``.old-`` folder is the earlier result; when ``out`` itself is gone it is put back.
    Returns the folders removed. Cost: one listing of ``out``'s parent."""
    out = Path(out)
    stem = temp_stem(out)
    removed: list[Path] = []
    try:
        siblings = list(out.parent.iterdir()) if out.parent.is_dir() else []
    except OSError:
        return removed
    for p in sorted(siblings):
        name = p.name
        is_tmp = name.startswith(f".{stem}.tmp-")
        if not (is_tmp or name.startswith(f".{stem}.old-")):
            continue
        if p.is_symlink() or not p.is_dir():
            continue
        marker = read_marker(p)
        if marker is None:
            continue
        if is_tmp:
            pid = marker.get("pid")
        else:
            tail = name[len(f".{stem}.old-"):]
            pid = int(tail) if tail.isdigit() and len(tail) <= 10 else None
        if not isinstance(pid, int) or isinstance(pid, bool) or _pid_alive(pid):
            continue
        if not is_tmp and not out.exists():
            os.rename(p, out)  # killed between the two renames: the earlier result returns
            continue
        shutil.rmtree(p, ignore_errors=True)
        removed.append(p)
    return removed


def check_output_dir(out: Path) -> Path:
    """Return ``out`` resolved, or refuse it (InputError) before any work is done.

    A run replaces its output folder as a whole, so ``out`` must not be a file, the current
    folder or a folder holding it, or a non-empty folder without an earlier fabkit result
    (no fabkit marker, :data:`MARKER`, in it): replacing those would delete the user's files.
    Nor may it be a mount point (a run replaces the folder by renaming, which a mount point
    refuses after all the work), and its names must fit the file system's limits
    (:func:`fabkit.parse.check_path`). The nearest existing folder on the way to ``out`` must
    let a folder be made in it (tried with an empty folder, removed at once).
    Cost: O(depth of the path).
    """
    shown = str(out) or "''"
    check_path(out, "--out")
    try:
        out = Path(out).resolve()
    except OSError as exc:
        raise InputError(f"--out {shown}: cannot be reached ({exc.strerror or exc}); "
                         "choose another --out") from None
    check_path(out, "--out")
    if out.exists() and not out.is_dir():
        raise InputError(f"{out}: exists and is not a folder; choose another --out")
    cwd = Path.cwd().resolve()
    if out == cwd or out in cwd.parents:
        raise InputError(f"--out {shown}: is the current folder or holds it; a run replaces "
                         "its --out folder as a whole, so choose a new folder")
    if out.is_dir() and any(out.iterdir()) and not is_run_folder(out):
        raise InputError(f"--out {shown}: folder holds files that are not a fabkit result "
                         f"(no fabkit marker {MARKER}); a run replaces the folder as a "
                         "whole, so choose an empty or new folder")
    if out.is_dir() and os.path.ismount(out):
        raise InputError(f"--out {shown}: is a mount point; a run replaces its --out folder "
                         "by renaming, which a mount point does not allow, so choose a folder "
                         "inside it")
    base = out.parent
    while not base.exists() and base != base.parent:
        base = base.parent
    if not base.is_dir():
        raise InputError(f"--out {shown}: {base} is a file, not a folder; choose another --out")
    try:  # can the folder be made there? (leaves nothing behind)
        os.rmdir(tempfile.mkdtemp(prefix=f".{temp_stem(out)}.probe-", dir=base))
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
        remove_stale_temporaries(out)
        tmp = Path(tempfile.mkdtemp(prefix=f".{temp_stem(out)}.tmp-", dir=out.parent))
        _write_marker(tmp, pid=os.getpid())  # a later run may remove it once this pid is dead
        # mkdtemp makes the folder private (0700); the run folder is an ordinary one
        mask = os.umask(0)
        os.umask(mask)
        os.chmod(tmp, 0o777 & ~mask)
    except OSError as exc:
        raise InputError(f"--out {shown}: cannot create the folder ({exc.strerror or exc}); "
                         "choose a writable place") from None
    caught = (signal.SIGTERM, signal.SIGHUP)
    previous = {s: signal.getsignal(s) for s in caught}

    def _term(_signum, _frame):  # turn SIGTERM/SIGHUP into an exception so cleanup runs
        raise KeyboardInterrupt

    try:
        for s in caught:
            signal.signal(s, _term)
    except ValueError:  # not the main thread
        previous = {}
    old = None
    try:
        yield tmp
        _write_marker(tmp)  # the finished folder's marker: the same bytes in every run
        if out.exists():
            old = out.parent / f".{temp_stem(out)}.old-{os.getpid()}"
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
        for s, handler in previous.items():
            signal.signal(s, handler if handler is not None else signal.SIG_DFL)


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
