"""The validated reader of a run folder's ``run.json`` and ``template.json`` (read back by
``fabkit report`` and ``fabkit check``): wrong types are one line, exit 2, never a KeyError or
TypeError deep in the report."""

from __future__ import annotations

from pathlib import Path

from fabkit.errors import InputError
from fabkit.exchange.stacking_json import read_json

_NUMBER = (int, float)
RUN_FIELDS: dict[str, tuple[type, ...]] = {
    "fabkit": (str,), "input": (str,), "model": (str,), "command": (str,),
    "options": (dict,), "metrics": (dict,), "timings": (dict,), "exports": (dict,),
    "exact": (dict, type(None)), "baseline": (dict, type(None)),
    "seconds": _NUMBER, "time_limit_hit": (bool,), "stacking_rank": (int,),
    "template": (str,), "argv": (list,), "notes": (list,), "files": (list,),
    "overrides": (list,), "motion": (dict, type(None)),
}
"""The fields of run.json fabkit reads back, with the types it wrote (others are ignored)."""


def read_run(path: str | Path) -> dict:
    """The record of the run.json at ``path`` (``{}`` when there is none), checked field by
    field against :data:`RUN_FIELDS`; InputError (one line naming the field) otherwise.
    Cost: O(file size)."""
    path = Path(path)
    if not path.is_file():
        return {}
    d = read_json(path, "the run record", "the run.json fabkit wrote (or remove it)")
    if not isinstance(d, dict):
        raise InputError(f"{path}: not a JSON object; give the run.json fabkit wrote "
                         "(or remove it)")
    for key, types in RUN_FIELDS.items():
        if key in d and (not isinstance(d[key], types)
                         or (types == _NUMBER and isinstance(d[key], bool))):
            want = " or ".join("null" if t is type(None) else t.__name__ for t in types)
            raise InputError(f"{path}: field {key!r} is {type(d[key]).__name__}, expected "
                             f"{want}; give the run.json fabkit wrote (or remove it)")
    for key in ("argv", "files", "notes", "overrides"):
        if key in d and not all(isinstance(x, str) for x in d[key]):
            raise InputError(f"{path}: field {key!r} must be a list of strings; give the "
                             "run.json fabkit wrote (or remove it)")
    return d


def read_template_fields(path: str | Path) -> dict | None:
    """The fields of the template.json at ``path`` (None when there is none), validated by
    the template rules (``fabrication.template.validate_template``): the same refusal as a
    template given to ``fabkit build``. Cost: O(file size)."""
    from fabkit.fabrication.template import template_from_fields

    path = Path(path)
    if not path.is_file():
        return None
    d = read_json(path, "the template file", "a folder written by 'fabkit build'")
    if not isinstance(d, dict):
        raise InputError(f"{path}: not a JSON object; rebuild the folder with 'fabkit build'")
    template_from_fields(d, where=str(path))
    return d
