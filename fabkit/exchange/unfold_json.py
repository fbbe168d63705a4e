"""Read and write the unfolding file ``fabkit.unfold/1`` (spec ``unfold-format.md``).

Writing is byte-stable: the same :class:`~fabkit.motion.plan.Plan` always gives the same text
(fixed key order, one body / hinge / step / frame per line, angles rounded to 1e-6 degree,
axis points to 1e-6 mm). Reading checks the structure (every field present, of the right type,
finite, in range) and raises :class:`~fabkit.errors.InputError` naming the file and the field;
what the motion means (a tree, small steps, no collisions, the shape at the end) is checked by
:mod:`fabkit.checks.replay`.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from fabkit.errors import InputError
from fabkit.exchange.stacking_json import check_json_size, read_json
from fabkit.motion.plan import Plan, PlanHinge, PlanStep

FORMAT = "fabkit.unfold/1"
"""The format tag of the unfolding file."""
MAX_UNFOLD_BYTES = 256 * 2**20
"""The largest unfold.json ``fabkit check`` reads back, checked from the file's size before it
is read: a frame is about 10 bytes per hinge, so this holds 50000 frames of a 500-panel plan
(the planner's largest model); a plan of mountain-34 is under 2 MB."""

ANGLE_DIGITS = 6


_ENCODER = json.JSONEncoder(separators=(", ", ": "), allow_nan=False)


def _j(x) -> str:
    return _ENCODER.encode(x)


def _angle(x: float) -> float:
    v = round(float(x), ANGLE_DIGITS)
    return 0.0 if v == 0 else v


def _rows(items: list[str]) -> str:
    if not items:
        return "[]"
    return "[\n  " + ",\n  ".join(items) + "\n ]"


def dumps_unfold(plan: Plan) -> str:
    """The file's text for ``plan`` (keys in the spec's order). Cost: O(frames x hinges)."""
    bodies = [_j({"name": n, "carrier": c}) for n, c in plan.bodies]
    hinges = [_j({"name": h.name, "parent": h.parent, "child": h.child,
                  "axis": [[_angle(x) for x in p] for p in h.axis]}) for h in plan.hinges]
    steps = [_j({"text": s.text, "frames": [int(s.start), int(s.end)]}) for s in plan.steps]
    digits = ANGLE_DIGITS  # _angle inlined: 200 000 angles for mountain-34 k=2
    frames = [_j([0.0 if (v := round(x, digits)) == 0 else v for x in row])
              for row in np.asarray(plan.frames, dtype=float).tolist()]
    return ("{\n"
            f' "format": {_j(FORMAT)},\n'
            ' "units": "mm",\n'
            f' "root": {_j(plan.root)},\n'
            f' "bodies": {_rows(bodies)},\n'
            f' "hinges": {_rows(hinges)},\n'
            f' "steps": {_rows(steps)},\n'
            f' "frames": {_rows(frames)}\n'
            "}\n")


def write_unfold(plan: Plan, path: str | Path) -> None:
    """Write ``plan`` as ``fabkit.unfold/1`` to ``path``."""
    Path(path).write_text(dumps_unfold(plan))


def _need(cond: bool, where: str, what: str) -> None:
    if not cond:
        raise InputError(f"{where}: {what}; write it as unfold-format.md says "
                         "(or rebuild the folder)")


def _name(x, where: str) -> str:
    _need(isinstance(x, str) and x != "", where, "must be a non-empty string")
    return x


def _number(x, where: str) -> float:
    _need(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x), where,
          "must be a finite number")
    return float(x)


def _objects(d: dict, key: str, where: str, fields: str):
    """(where, entry) for every entry of the list ``d[key]``, each checked to be a JSON object
    (InputError naming ``key[i]`` and the ``fields`` it needs otherwise)."""
    for i, x in enumerate(d[key]):
        w = f"{where}: {key}[{i}]"
        _need(isinstance(x, dict), w, f"must be an object with {fields}")
        yield w, x


def plan_from_dict(d, where: str = "unfold.json") -> Plan:
    """A :class:`Plan` from the file's JSON object; InputError naming the first bad field."""
    _need(isinstance(d, dict), where, "must be a JSON object")
    _need(d.get("format") == FORMAT, f"{where}: format", f"must be {FORMAT!r}")
    _need(d.get("units") == "mm", f"{where}: units", "must be \"mm\"")
    root = _name(d.get("root"), f"{where}: root")
    for key in ("bodies", "hinges", "steps", "frames"):
        _need(isinstance(d.get(key), list), f"{where}: {key}", "must be a list")
    bodies = []
    for w, b in _objects(d, "bodies", where, "name and carrier"):
        bodies.append((_name(b.get("name"), f"{w}.name"), _name(b.get("carrier"),
                                                                 f"{w}.carrier")))
    hinges = []
    for w, h in _objects(d, "hinges", where, "name, parent, child, axis"):
        axis = h.get("axis")
        _need(isinstance(axis, list) and len(axis) == 2
              and all(isinstance(p, list) and len(p) == 3 for p in axis), f"{w}.axis",
              "must be two points [[x0, y0, z0], [x1, y1, z1]]")
        pts = tuple(tuple(_number(x, f"{w}.axis") for x in p) for p in axis)
        _need(math.dist(pts[0], pts[1]) > 1e-9, f"{w}.axis", "needs two distinct points")
        hinges.append(PlanHinge(_name(h.get("name"), f"{w}.name"),
                                _name(h.get("parent"), f"{w}.parent"),
                                _name(h.get("child"), f"{w}.child"), pts))
    nf = len(d["frames"])
    _need(nf >= 1, f"{where}: frames", "needs at least frame 0")
    rows = []
    for i, row in enumerate(d["frames"]):
        w = f"{where}: frames[{i}]"
        _need(isinstance(row, list) and len(row) == len(hinges), w,
              f"must hold one angle per hinge ({len(hinges)})")
        if all(type(x) is float or type(x) is int for x in row) and all(  # noqa: E721
                map(math.isfinite, row)):
            rows.append([float(x) for x in row])  # what _number gives, per row at once
        else:
            rows.append([_number(x, w) for x in row])
    steps = []
    for w, s in _objects(d, "steps", where, "text and frames"):
        fr = s.get("frames")
        _need(isinstance(fr, list) and len(fr) == 2
              and all(isinstance(x, int) and not isinstance(x, bool) for x in fr)
              and 0 <= fr[0] <= fr[1] < nf, f"{w}.frames",
              f"must be [first, last] frame numbers within 0..{nf - 1}")
        steps.append(PlanStep(_name(s.get("text"), f"{w}.text"), fr[0], fr[1]))
    frames = np.array(rows, dtype=float).reshape(nf, len(hinges))
    return Plan(root, bodies, hinges, steps, frames)


def read_unfold(path: str | Path) -> Plan:
    """The plan in ``path``; InputError if the file is unreadable or not ``fabkit.unfold/1``."""
    p = Path(path)
    return plan_from_dict(read_json(p, *_UNFOLD_FILE, max_bytes=MAX_UNFOLD_BYTES), str(p))


def check_unfold_size(path: str | Path) -> None:
    """InputError if the unfold.json at ``path`` is over :data:`MAX_UNFOLD_BYTES`, from its
    size (``fabkit check`` asks before any work). Cost: O(1)."""
    check_json_size(path, *_UNFOLD_FILE, max_bytes=MAX_UNFOLD_BYTES)


_UNFOLD_FILE = ("the unfolding plan", "the unfold.json of 'fabkit build' (rebuild the folder)")
