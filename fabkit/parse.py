"""The one safe integer parse of every reader and option: bounded before it is converted.

Python refuses to convert a string of more than 4300 digits (ValueError, a traceback), and a
huge but legal integer makes arrays, loops or products explode later. Every integer fabkit reads
from text (voxel lists, OBJ indices, ``--grid``, ``--piles`` and the other integer options,
JSON files: stacking roots, tree files, run folders) goes through :func:`parse_int`, which
checks the length first (cheap) and refuses anything beyond :data:`MAX_INT` with one line.
Every path given on the command line goes through :func:`check_path` (the file system's own
name and path length limits, checked before the path is used).
"""

from __future__ import annotations

import argparse
import os
import re
from collections.abc import Callable
from pathlib import Path

from fabkit.errors import InputError

MAX_INT_DIGITS = 15
"""The longest integer (in decimal digits, sign apart) fabkit reads anywhere."""

MAX_INT = 10**MAX_INT_DIGITS - 1
"""The largest magnitude of an integer fabkit reads (999 999 999 999 999): far above every
limit of a model, file or option, far below what makes Python or numpy fail."""

_DIGITS = re.compile(r"[0-9]+")


def parse_int(text: str, what: str, fix: str = "give a smaller whole number") -> int:
    """``text`` (spaces around allowed, an optional sign) as an int, or InputError
    ``"<what>: ...; <fix>"`` when it is not a whole number or has more than MAX_INT_DIGITS
    digits. Cost: O(len(text)); never converts more than MAX_INT_DIGITS digits."""
    s = str(text).strip()
    body = s[1:] if s[:1] in ("+", "-") else s
    shown = s[:20] + ("..." if len(s) > 20 else "")
    if not _DIGITS.fullmatch(body):
        raise InputError(f"{what}: {shown!r} is not a whole number; {fix}")
    if len(body) > MAX_INT_DIGITS:
        raise InputError(f"{what}: integer of {len(body)} digits ({shown}) beyond the limit "
                         f"of {MAX_INT_DIGITS} digits; {fix}")
    return int(s)


def json_int_hook(what: str) -> Callable[[str], int]:
    """A ``json.loads(parse_int=...)`` hook: integers of a JSON file through :func:`parse_int`
    (``what`` names the file), so an overlong integer is one line, not a traceback."""
    return lambda s: parse_int(s, what, "the file holds an integer no fabkit file has; "
                               "give the file fabkit wrote")


def int_option(text: str) -> int:
    """argparse ``type=`` for integer options: :func:`parse_int` with argparse's message."""
    try:
        return parse_int(text, "value", "give a whole number")
    except InputError as exc:
        raise argparse.ArgumentTypeError(str(exc).removeprefix("value: ")) from None


MAX_NAME_BYTES = 255
"""The longest name of one file or folder (bytes, as the file system stores it): NAME_MAX of
ext4, APFS, NTFS and most others."""

MAX_PATH_BYTES = 4095
"""The longest path (bytes) fabkit accepts: PATH_MAX (4096) less its terminating NUL."""


def check_path(text: str | os.PathLike, what: str) -> Path:
    """``text`` as a Path, or InputError ``"<what> <text>: ..."`` when the operating system
    could never open it: a NUL byte, a name (one component) longer than
    :data:`MAX_NAME_BYTES` bytes or a path longer than :data:`MAX_PATH_BYTES` bytes. The
    limits are the file system's own, so a name it accepts is never refused; checked before
    any file is touched (an overlong name otherwise fails late, as an OSError). Cost:
    O(len(text))."""
    s = os.fspath(text)
    shown = s[:40] + ("..." if len(s) > 40 else "")
    where = f"{what} {shown}" if what else shown
    if "\x00" in s:
        raise InputError(f"{where}: a path cannot hold a NUL byte; give a real path")
    try:
        raw = os.fsencode(s)
    except UnicodeEncodeError:
        raise InputError(f"{where}: the path cannot be encoded for the file system; give a "
                         "path of ordinary characters") from None
    if len(raw) > MAX_PATH_BYTES:
        raise InputError(f"{where}: a path of {len(raw)} bytes is longer than the limit of "
                         f"{MAX_PATH_BYTES}; give a shorter path")
    for part in raw.split(b"/"):
        if len(part) > MAX_NAME_BYTES:
            raise InputError(f"{where}: a name of {len(part)} bytes in the path is longer than "
                             f"the limit of {MAX_NAME_BYTES} bytes for one file or folder name; "
                             "give a shorter name")
    return Path(s)


def path_option(text: str) -> str:
    """argparse ``type=`` for path arguments: :func:`check_path` with argparse's message."""
    try:
        check_path(text, "")
    except InputError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return text
