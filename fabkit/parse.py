"""The one safe integer parse of every reader and option: bounded before it is converted.

Python refuses to convert a string of more than 4300 digits (ValueError, a traceback), and a
huge but legal integer makes arrays, loops or products explode later. Every integer fabkit reads
from text (voxel lists, OBJ indices, ``--grid``, ``--piles`` and the other integer options,
JSON files: stacking roots, tree files, run folders) goes through :func:`parse_int`, which
checks the length first (cheap) and refuses anything beyond :data:`MAX_INT` with one line.
"""

from __future__ import annotations

import argparse
import re
from collections.abc import Callable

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
