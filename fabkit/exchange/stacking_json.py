"""Read and write the stacking file ``fabkit.stacking/1`` (spec ``stacking-format.md``).

The file's data (format tag, whole numbers, the JSON object of a stacking) is defined in the
core, :mod:`fabkit.stacking.filedata`; this module turns it into text and files and back.
Writing is byte-stable: the same :class:`~fabkit.stacking.model.Stacking` always gives the same
text (fixed key order, one vertex / face / hinge / stacked square per line, metric floats
rounded to :data:`fabkit.stacking.metrics.DIGITS` significant digits, ``seconds`` and any other
wall-time entry left out). Reading checks the structure (fields present, of the right type and
in range) and raises :class:`~fabkit.errors.InputError` naming the file and the field; the
stacking rules themselves are checked by :mod:`fabkit.stacking.verify`.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from pathlib import Path

import numpy as np

from fabkit.errors import InputError
from fabkit.parse import check_path, json_int_hook
from fabkit.stacking.filedata import (  # the file's data; re-exported for the readers here
    FORMAT,
    TIME_KEYS,
    is_whole_number,
    stacking_to_dict,
)
from fabkit.stacking.model import FOLDS, Hinge, Stacking
from fabkit.surface.limits import MAX_PANELS
from fabkit.surface.quad import QuadSurface


def _j(x) -> str:
    return json.dumps(x, separators=(", ", ": "), sort_keys=True, allow_nan=False)


def _rows(items: list, indent: str) -> str:
    if not items:
        return "[]"
    inner = (",\n" + indent + " ").join(_j(x) for x in items)
    return "[\n" + indent + " " + inner + "\n" + indent + "]"


def dumps_stacking(st: Stacking) -> str:
    """The stacking file text of ``st``: valid JSON, one entry per line, ending in a newline.

    Byte-identical for equal stackings (see the module docstring). Cost: O(n).
    """
    d = stacking_to_dict(st)
    m = d["model"]
    lines = [
        "{",
        f' "format": {_j(d["format"])},',
        ' "model": {',
        f'  "name": {_j(m["name"])},',
        f'  "vertices": {_rows(m["vertices"], "  ")},',
        f'  "faces": {_rows(m["faces"], "  ")}',
        " },",
        f' "root": {_j(d["root"])},',
        f' "hinges": {_rows(d["hinges"], " ")},',
        f' "stacked": {_rows(d["stacked"], " ")}' + ("," if "metrics" in d else ""),
    ]
    if "metrics" in d:
        items = [f"  {_j(k)}: {_j(v)}" for k, v in d["metrics"].items()]
        lines.append(' "metrics": {\n' + ",\n".join(items) + "\n }")
    lines.append("}")
    return "\n".join(lines) + "\n"


def write_stacking(st: Stacking, path: str | os.PathLike) -> Path:
    """Write ``st`` to ``path`` (atomically: a temporary file beside it, then renamed).

    Returns the path. Cost: O(n).
    """
    path = Path(path)
    text = dumps_stacking(st)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent or ".")
    mask = os.umask(0)
    os.umask(mask)
    os.fchmod(fd, 0o666 & ~mask)  # mkstemp makes the file private (0600)
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="\n") as fh:
            fh.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


MAX_JSON_BYTES = 8 * 2**20
"""The largest JSON file fabkit reads back (stacking, tree, run, checks, template): the
stacking file of a MAX_PANELS model is about 4 MB; parsed JSON takes about ten times its
size in memory and a second per 10 MB, so the limit is checked from the file's size before
it is read."""


def check_json_size(path: str | os.PathLike, what: str, give: str,
                    max_bytes: int = MAX_JSON_BYTES) -> None:
    """InputError (one line) if the file at ``path`` is larger than ``max_bytes``, from its
    size alone (the file is not read): a limit checked before the work it limits. Cost: O(1)."""
    check_path(path, "")
    try:
        size = os.stat(path).st_size
    except OSError:
        size = 0  # the read names the problem
    if size > max_bytes:
        typical = (f"the file of a {MAX_PANELS}-panel model is about 4 MB"
                   if max_bytes == MAX_JSON_BYTES else "the files fabkit writes are smaller")
        raise InputError(f"{path}: {size} bytes is more than the limit of {max_bytes} "
                         f"bytes for {what} ({typical}); give {give}")


def read_json(path: str | os.PathLike, what: str, give: str,
              max_bytes: int = MAX_JSON_BYTES) -> object:
    """The parsed JSON of the file at ``path``; InputError (one line) if it cannot be read,
    or is larger than ``max_bytes`` (:data:`MAX_JSON_BYTES`; checked from its size, before
    reading).

    ``what`` names the file in messages ("the stacking file"), ``give`` says what to give
    instead ("the path of a stacking.json"). Cost: O(file size).
    """
    check_json_size(path, what, give, max_bytes)
    try:
        text = Path(path).read_text(encoding="utf-8-sig")  # a leading BOM is no content
    except (OSError, UnicodeDecodeError) as exc:
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
        raise InputError(f"{path}: cannot read {what} ({reason}); give {give}") from None
    try:
        return json.loads(text, parse_int=json_int_hook(str(path)),
                          parse_float=_finite_float(str(path), give),
                          parse_constant=_no_constant(str(path), give))
    except json.JSONDecodeError as exc:
        raise InputError(f"{path}: not JSON ({exc.msg} at line {exc.lineno} column {exc.colno});"
                         f" give {give}") from None
    except RecursionError:
        raise InputError(f"{path}: not JSON (nested too deeply); give {give}") from None


def _finite_float(path: str, give: str):
    def parse(text: str) -> float:
        v = float(text)
        if not math.isfinite(v):  # 1e999 parses as inf: no fabkit file holds one
            raise InputError(f"{path}: the number {text[:30]} is beyond the range of a float; "
                             f"give {give}")
        return v
    return parse


def _no_constant(path: str, give: str):
    def parse(text: str) -> float:  # NaN, Infinity: Python's extension, not JSON
        raise InputError(f"{path}: {text} is not a JSON number (fabkit writes none); give "
                         f"{give}")
    return parse


def load_stacking_dict(path: str | os.PathLike) -> dict:
    """The JSON object of the stacking file at ``path``.

    Raises InputError (one line naming the file) if it cannot be read, is not JSON, is not a
    JSON object, or its ``format`` is not ``fabkit.stacking/1``. Cost: O(file size).
    """
    d = read_json(path, "the stacking file", f"a {FORMAT} file")
    if not isinstance(d, dict):
        raise InputError(f"{path}: not a JSON object (found {type(d).__name__}); "
                         f"give a {FORMAT} file")
    if d.get("format") != FORMAT:
        found = "missing" if "format" not in d else repr(d.get("format"))[:60]
        raise InputError(f"{path}: format is {found}, expected {FORMAT!r}; "
                         "give a stacking file written by fabkit stack")
    check_counts(d, str(path))
    return d


def check_counts(d: dict, name: str) -> None:
    """Refuse a stacking file's object whose lists are longer than a model fabkit reads
    (:data:`~fabkit.surface.readers.MAX_PANELS` panels): counted before any array is made or
    rule checked (a 1-million-panel file took 7 GB in verify). Cost: O(1)."""
    model = d.get("model") if isinstance(d.get("model"), dict) else {}
    for field, rows, most in (("model.faces", model.get("faces"), MAX_PANELS),
                              ("model.vertices", model.get("vertices"), 4 * MAX_PANELS),
                              ("hinges", d.get("hinges"), MAX_PANELS),
                              ("stacked", d.get("stacked"), MAX_PANELS)):
        if isinstance(rows, list) and len(rows) > most:
            raise _bad(name, field, f"has {len(rows)} entries, more than the limit of {most} "
                       f"(fabkit reads models of at most {MAX_PANELS} panels)")


def _bad(name: str, field: str, what: str) -> InputError:
    return InputError(f"{name}: field {field!r} {what}; fix or re-create the stacking file")


def _whole_row(x, width: int) -> bool:
    return isinstance(x, list) and len(x) == width and all(map(is_whole_number, x))


def _int_rows(x, width: int, name: str, field: str, depth: int = 1) -> np.ndarray:
    """Parse a list of rows of ``width`` whole numbers (``depth`` 2: rows of four such points).

    Returns an int64 array of shape (len, width) or (len, 4, width); InputError otherwise."""
    if not isinstance(x, list):
        raise _bad(name, field, f"is {type(x).__name__}, expected a list")
    rule = f"must be {width} whole numbers (|x| <= 2**40)"
    for i, row in enumerate(x):
        if depth == 1:
            if not _whole_row(row, width):
                raise _bad(name, f"{field}[{i}]", rule)
            continue
        if not (isinstance(row, list) and len(row) == 4):
            raise _bad(name, f"{field}[{i}]", "must be a list of four points")
        for j, p in enumerate(row):
            if not _whole_row(p, width):
                raise _bad(name, f"{field}[{i}][{j}]", rule)
    shape = (len(x), width) if depth == 1 else (len(x), 4, width)
    flat = [int(v) for row in x for v in (row if depth == 1 else (c for p in row for c in p))]
    return np.asarray(flat, dtype=np.int64).reshape(shape)


def stacking_from_dict(d: dict, name: str = "stacking") -> Stacking:
    """A :class:`Stacking` from the file's JSON object ``d`` (``name``: the file, for messages).

    Checks structure only: every field present and of the right type, whole numbers where the
    spec says so, face/panel indices in range, one ``stacked`` entry per face; ``fold`` must be
    a string (its value is a rule, left to verify). Raises InputError naming the field.
    ``metrics`` is kept as given (minus ``seconds``). Cost: O(n).
    """
    if not isinstance(d, dict):
        raise InputError(f"{name}: not a JSON object; give a {FORMAT} file")
    for key in ("model", "root", "hinges", "stacked"):
        if key not in d:
            raise _bad(name, key, "is missing")
    model = d["model"]
    if not isinstance(model, dict):
        raise _bad(name, "model", "is not an object")
    for key in ("name", "vertices", "faces"):
        if key not in model:
            raise _bad(name, f"model.{key}", "is missing")
    if not isinstance(model["name"], str):
        raise _bad(name, "model.name", "is not a string")
    check_counts(d, name)
    vertices = _int_rows(model["vertices"], 3, name, "model.vertices")
    faces = _int_rows(model["faces"], 4, name, "model.faces")
    if faces.size and (faces.min() < 0 or faces.max() >= len(vertices)):
        i = int(np.flatnonzero(((faces < 0) | (faces >= len(vertices))).any(axis=1))[0])
        raise _bad(name, f"model.faces[{i}]", "refers to a vertex that does not exist")
    n = len(faces)
    root = d["root"]
    if not is_whole_number(root) or not 0 <= int(root) < n:
        raise _bad(name, "root", f"must be a panel id 0..{n - 1}, found {root!r}"[:120])
    if not isinstance(d["hinges"], list):
        raise _bad(name, "hinges", "is not a list")
    hinges = []
    for i, h in enumerate(d["hinges"]):
        if not isinstance(h, dict):
            raise _bad(name, f"hinges[{i}]", "is not an object")
        for key in ("parent", "child"):
            if key not in h:
                raise _bad(name, f"hinges[{i}].{key}", "is missing")
            if not is_whole_number(h[key]) or not 0 <= int(h[key]) < n:
                raise _bad(name, f"hinges[{i}].{key}", f"must be a panel id 0..{n - 1}")
        if h.get("fold") not in FOLDS:
            raise _bad(name, f"hinges[{i}].fold", f"must be one of {', '.join(FOLDS)}, found "
                       f"{h.get('fold')!r}"[:80])
        p, c = int(h["parent"]), int(h["child"])
        if len(set(faces[p].tolist()) & set(faces[c].tolist())) != 2:
            raise _bad(name, f"hinges[{i}]", f"panels {p} and {c} share no edge (a hinge joins "
                       "two adjacent panels)")
        hinges.append(Hinge(int(h["parent"]), int(h["child"]), h["fold"]))
    stacked = _int_rows(d["stacked"], 3, name, "stacked", depth=2)
    if len(stacked) != n:
        raise _bad(name, "stacked", f"has {len(stacked)} entries for {n} faces")
    metrics = d.get("metrics", {})
    if not isinstance(metrics, dict):
        raise _bad(name, "metrics", "is not an object")
    surface = QuadSurface(name=model["name"], vertices=vertices.reshape(-1, 3),
                          faces=faces.reshape(-1, 4))
    return Stacking(surface=surface, root=int(root), hinges=tuple(hinges),
                    stacked=stacked.reshape(-1, 4, 3),
                    metrics={k: v for k, v in metrics.items() if k not in TIME_KEYS})


def read_stacking(path: str | os.PathLike) -> Stacking:
    """:func:`load_stacking_dict` then :func:`stacking_from_dict` (structure only, no rules)."""
    return stacking_from_dict(load_stacking_dict(path), str(path))


def read_verified_stacking(path: str | os.PathLike, give: str = "rebuild the folder") -> Stacking:
    """The stacking at ``path`` read back for use (``fabkit report``, ``fabkit check``): the
    file's structure (:func:`read_stacking`) and every rule of the format
    (:func:`fabkit.stacking.verify.verify_dict`: a tree of hinges between adjacent panels,
    unit squares that do not overlap, ...), so that nothing downstream meets a stacking
    fabkit could not have written. InputError naming the first broken rule otherwise, one
    line. Cost: O(n)."""
    from fabkit.stacking.verify import verify_dict

    d = load_stacking_dict(path)
    st = stacking_from_dict(d, str(path))  # the structure first: messages name the field
    broken = verify_dict(d)
    if broken:
        more = f" (and {len(broken) - 1} more; 'fabkit verify' lists them)" if len(broken) > 1 \
            else ""
        raise InputError(f"{path}: {broken[0].message[:200]}{more}; {give}")
    return st
