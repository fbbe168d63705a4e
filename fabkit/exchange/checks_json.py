"""The validated reader of a build folder's ``checks.json`` (``fabkit.checks/1``, written by
:meth:`fabkit.checks.run.ChecksReport.to_dict`), read back by ``fabkit report``.

Every field the report uses is checked for its type and vocabulary before it is used, so a
damaged or crafted file is one line, exit 2, never a KeyError, TypeError or a page that shows
half of it.
"""

from __future__ import annotations

import math
from pathlib import Path

from fabkit.errors import InputError
from fabkit.exchange.stacking_json import read_json

FORMAT = "fabkit.checks/1"
STATUSES = ("ok", "finding", "failed")
"""The one status vocabulary of checks (the same words in command output, file and report)."""
MAX_CHECKS = 256
"""More check entries than fabkit has checks by far (about a dozen)."""
_GIVE = "the checks.json fabkit wrote (rerun 'fabkit check DIR' to rewrite it)"


def _bad(path: Path, field: str, what: str) -> InputError:
    return InputError(f"{path}: field {field!r} {what}; give {_GIVE}")


def _finite(x) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x)


def read_checks_file(path: str | Path) -> dict | None:
    """The checks.json at ``path`` as a dict (None when there is none), its fields checked:
    ``format`` is :data:`FORMAT`, ``status`` and each entry's ``status`` are one of
    :data:`STATUSES`, each of the at most :data:`MAX_CHECKS` entries has a string ``name``,
    an object ``measured``, a list of strings ``worst`` and a finite ``seconds`` >= 0.
    InputError (one line naming the field) otherwise. Cost: O(file size)."""
    path = Path(path)
    if not path.is_file():
        return None
    d = read_json(path, "the checks file", _GIVE)
    if not isinstance(d, dict):
        raise InputError(f"{path}: not a JSON object (found {type(d).__name__}); give {_GIVE}")
    if d.get("format") != FORMAT:
        raise _bad(path, "format", f"is {str(d.get('format'))[:40]!r}, expected {FORMAT!r}")
    if "status" in d and d["status"] not in STATUSES:
        raise _bad(path, "status", f"must be one of {', '.join(STATUSES)}")
    if "ok" in d and not isinstance(d["ok"], bool):
        raise _bad(path, "ok", "must be true or false")
    for key in ("model", "template"):
        if key in d and not isinstance(d[key], str):
            raise _bad(path, key, "must be a string")
    if "notes" in d and not (isinstance(d["notes"], list)
                             and all(isinstance(n, str) for n in d["notes"])):
        raise _bad(path, "notes", "must be a list of strings")
    checks = d.get("checks")
    if not isinstance(checks, list):
        raise _bad(path, "checks", "must be a list of check entries")
    if len(checks) > MAX_CHECKS:
        raise _bad(path, "checks", f"has {len(checks)} entries, more than the {MAX_CHECKS} a "
                   "build writes")
    for i, c in enumerate(checks):
        w = f"checks[{i}]"
        if not isinstance(c, dict):
            raise _bad(path, w, "must be an object {name, status, measured, worst, seconds}")
        if not isinstance(c.get("name"), str) or not c["name"]:
            raise _bad(path, f"{w}.name", "must be a non-empty string")
        if c.get("status") not in STATUSES:
            raise _bad(path, f"{w}.status", f"must be one of {', '.join(STATUSES)}")
        if not isinstance(c.get("measured", {}), dict):
            raise _bad(path, f"{w}.measured", "must be an object")
        worst = c.get("worst", [])
        if not (isinstance(worst, list) and all(isinstance(x, str) for x in worst)):
            raise _bad(path, f"{w}.worst", "must be a list of strings")
        if "seconds" in c and not (_finite(c["seconds"]) and c["seconds"] >= 0):
            raise _bad(path, f"{w}.seconds", "must be a finite number >= 0")
    return d
