"""Check a stacking file against every rule of ``fabkit.stacking/1``, from the file data alone.

Nothing here trusts the solver or the kinematics that made the file: each rule of the spec
(paper Sec. 2.2-2.3 written as checks) is tested directly on the numbers in the file.

Violation ``rule`` names: ``format``; ``fields`` (a top-level field missing or not an object);
``model`` (whole-number vertices, four vertex indices per face, axis-aligned unit squares,
every mesh edge on one or two faces, shared edges run in opposite directions); ``root``
(a panel id); ``hinges`` (n-1 objects with panel ids, parent and child share a mesh edge,
every non-root panel a child exactly once, the root never, fold valley/mountain/side);
``stacked`` (one entry per face of four points of three whole numbers); ``rule 1`` ..
``rule 5`` (the spec's rules); ``metrics`` (optional; must be an object without ``seconds``,
and the figures fixed by the data alone must match a recomputation -- checked only when every
other rule holds).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fabkit.stacking import metrics as _metrics
from fabkit.stacking.filedata import FORMAT, is_whole_number, stacking_to_dict
from fabkit.stacking.model import FOLDS, Stacking
from fabkit.tree import Tree, breadth_first

MAX_PER_CHECK = 10
"""Violations listed per check before the rest are summarised in one line."""


@dataclass(frozen=True)
class Violation:
    """One broken rule: ``rule`` (see the module docstring) and a message that names the
    rule, the panel(s) or hinge and what was found."""

    rule: str
    message: str

    def __str__(self) -> str:
        return self.message


class _Out:
    def __init__(self) -> None:
        self.items: list[Violation] = []
        self._count: dict[str, int] = {}

    def add(self, rule: str, message: str, check: str | None = None) -> None:
        """Add a violation; after MAX_PER_CHECK of one check only count them."""
        key = check or rule
        k = self._count.get(key, 0) + 1
        self._count[key] = k
        if k <= MAX_PER_CHECK:
            self.items.append(Violation(rule, f"{rule}: {message}"))

    def flush(self, rule: str, check: str | None, what: str) -> None:
        k = self._count.get(check or rule, 0)
        if k > MAX_PER_CHECK:
            self.items.append(Violation(rule, f"{rule}: ... and {k - MAX_PER_CHECK} more {what}"))

    def has(self, *rules: str) -> bool:
        return any(v.rule in rules for v in self.items)


def _short(x) -> str:
    s = repr(x)
    return s if len(s) <= 60 else s[:57] + "..."


def _points(rows, width: int, out: _Out, rule: str, field: str) -> np.ndarray | None:
    """(len, width) int array from a list of lists of whole numbers, else None (reported)."""
    if not isinstance(rows, list):
        out.add(rule, f"{field} is {type(rows).__name__}, expected a list")
        return None
    ok = True
    for i, r in enumerate(rows):
        if not isinstance(r, list) or len(r) != width:
            out.add(rule, f"{field}[{i}] is {_short(r)}, expected {width} numbers", field)
            ok = False
        elif not all(is_whole_number(v) for v in r):
            out.add(rule, f"{field}[{i}] = {_short(r)} has a value that is not a whole "
                    "number (|x| <= 2**40)", field)
            ok = False
    out.flush(rule, field, f"bad entries in {field}")
    if not ok:
        return None
    return np.asarray([[int(v) for v in r] for r in rows], dtype=np.int64).reshape(-1, width)


def _check_model(model, out: _Out):
    """Returns (vertices, faces, edge map) or None where the model cannot be used further."""
    if not isinstance(model, dict):
        out.add("fields", f"'model' is {type(model).__name__}, expected an object")
        return None
    for key in ("name", "vertices", "faces"):
        if key not in model:
            out.add("model", f"'model.{key}' is missing")
    if "name" in model and not isinstance(model["name"], str):
        out.add("model", f"'model.name' is {_short(model['name'])}, expected a string")
    if "vertices" not in model or "faces" not in model:
        return None
    v = _points(model["vertices"], 3, out, "model", "model.vertices")
    f = _points(model["faces"], 4, out, "model", "model.faces")
    if v is None or f is None:
        return None
    if len(f) == 0:
        out.add("model", "the model has no faces")
        return None
    bad = (f < 0) | (f >= len(v))
    if bad.any():
        for i in np.flatnonzero(bad.any(axis=1))[:MAX_PER_CHECK]:
            out.add("model", f"face {int(i)} {f[i].tolist()} refers to a vertex that does not "
                    f"exist ({len(v)} vertices)")
        return None
    c = v[f]  # (F, 4, 3)
    d = np.roll(c, -1, axis=1) - c
    length = np.abs(d).sum(axis=2)
    axis_count = (d != 0).sum(axis=2)
    normal = np.cross(d[:, 0], d[:, 1])
    square = (length == 1).all(axis=1) & (axis_count == 1).all(axis=1)
    square &= np.abs(normal).sum(axis=1) == 1
    square &= (d[:, 0] + d[:, 2] == 0).all(axis=1) & (d[:, 1] + d[:, 3] == 0).all(axis=1)
    for i in np.flatnonzero(~square):
        out.add("model", f"face {int(i)} is not an axis-aligned unit square (corners "
                f"{c[i].tolist()})", "model-square")
    out.flush("model", "model-square", "faces that are not unit squares")
    edges: dict[tuple[int, int], list[tuple[int, int]]] = {}
    for fi, face in enumerate(f.tolist()):
        for a in range(4):
            p, q = face[a], face[(a + 1) % 4]
            edges.setdefault((p, q) if p < q else (q, p), []).append((fi, a))
    for (p, q), uses in edges.items():
        faces_on = sorted({u[0] for u in uses})
        if len(uses) > 2:
            out.add("model", f"mesh edge {p}-{q} belongs to {len(uses)} face sides (faces "
                    f"{faces_on}); every edge must be on one or two faces", "model-edge")
        elif len(uses) == 2:
            (f0, a0), (f1, a1) = uses
            if f0 == f1:
                out.add("model", f"face {f0} uses mesh edge {p}-{q} twice", "model-edge")
            elif f[f0][a0] == f[f1][a1]:
                out.add("model", f"faces {f0} and {f1} run their shared edge {p}-{q} in the "
                        "same direction (they must run it in opposite directions)", "model-edge")
    out.flush("model", "model-edge", "bad mesh edges")
    return v, f, edges


def _shared_edge(f: np.ndarray, edges: dict, p: int, c: int) -> tuple[int, int] | None:
    """The mesh edge (u, v) shared by faces p and c, as p runs it (u -> v), else None."""
    fp = f[p].tolist()
    for a in range(4):
        u, w = fp[a], fp[(a + 1) % 4]
        uses = edges.get((u, w) if u < w else (w, u), ())
        if any(g == c for g, _ in uses):
            return u, w
    return None


def _check_hinges(hinges, n: int, root: int | None, f, edges, out: _Out):
    """Returns the list of usable hinges (index, parent, child, fold, shared edge or None)."""
    if not isinstance(hinges, list):
        out.add("hinges", f"'hinges' is {type(hinges).__name__}, expected a list")
        return []
    if len(hinges) != n - 1:
        out.add("hinges", f"there are {len(hinges)} hinges; a tree of {n} panels has {n - 1}")
    usable = []
    child_of: dict[int, int] = {}
    for i, h in enumerate(hinges):
        if not isinstance(h, dict):
            out.add("hinges", f"hinge {i} is {_short(h)}, expected an object", "hinge-type")
            continue
        p, c, fold = h.get("parent"), h.get("child"), h.get("fold")
        ok = True
        for key, val in (("parent", p), ("child", c)):
            if not is_whole_number(val) or not 0 <= int(val) < n:
                out.add("hinges", f"hinge {i}: {key} {_short(val)} is not a panel id 0..{n - 1}",
                        "hinge-type")
                ok = False
        if not (isinstance(fold, str) and fold in FOLDS):
            out.add("hinges", f"hinge {i}: fold {_short(fold)} is not one of valley, mountain, "
                    "side", "hinge-fold")
            fold = None
        if not ok:
            continue
        p, c = int(p), int(c)
        shared = None
        if p == c:
            out.add("hinges", f"hinge {i} joins panel {p} to itself", "hinge-edge")
        elif f is not None:
            shared = _shared_edge(f, edges, p, c)
            if shared is None:
                out.add("hinges", f"hinge {i}: parent {p} and child {c} share no mesh edge",
                        "hinge-edge")
        if c in child_of:
            out.add("hinges", f"panel {c} is the child of hinges {child_of[c]} and {i}; every "
                    "panel but the root is a child exactly once", "hinge-child")
        else:
            child_of[c] = i
        if root is not None and c == root:
            out.add("hinges", f"hinge {i} makes the root {root} a child", "hinge-child")
        usable.append((i, p, c, fold, shared))
    out.flush("hinges", "hinge-type", "hinges with bad panel ids")
    out.flush("hinges", "hinge-fold", "hinges with a bad fold")
    out.flush("hinges", "hinge-edge", "hinges across no mesh edge")
    if root is not None:
        missing = [c for c in range(n) if c != root and c not in child_of]
        if missing:
            out.add("hinges", f"{len(missing)} panel(s) are no hinge's child: "
                    f"{missing[:MAX_PER_CHECK]}{' ...' if len(missing) > MAX_PER_CHECK else ''}")
    return usable


@dataclass(frozen=True)
class _Placed:
    """The stacked squares (F, 4, 3) and what rule 1 reads from them: ``ok`` (F,) whether each
    is a stacked unit square, its ``facing`` (+-1), ``cells`` (F, 2) and ``levels`` (F,)."""

    squares: np.ndarray
    ok: np.ndarray
    facing: np.ndarray
    cells: np.ndarray
    levels: np.ndarray


def _check_squares(s: np.ndarray, out: _Out) -> _Placed:
    """Rule 1: every stacked square is a horizontal unit square with cyclic corners."""
    z = s[:, :, 2]
    d = np.roll(s[:, :, :2], -1, axis=1) - s[:, :, :2]  # (F, 4, 2) edge vectors in x, y
    unit = (np.abs(d).sum(axis=2) == 1).all(axis=1)
    closed = (d[:, 0] + d[:, 2] == 0).all(axis=1) & (d[:, 1] + d[:, 3] == 0).all(axis=1)
    cross = d[:, 0, 0] * d[:, 1, 1] - d[:, 0, 1] * d[:, 1, 0]
    flat = (z == z[:, :1]).all(axis=1)
    ok = unit & closed & (np.abs(cross) == 1) & flat
    for i in np.flatnonzero(~ok):
        why = "not horizontal" if not flat[i] else "not a unit square with corners in cyclic order"
        out.add("rule 1", f"panel {int(i)}: stacked square {s[i].tolist()} is {why}", "rule1")
    out.flush("rule 1", "rule1", "panels")
    return _Placed(s, ok, np.where(cross > 0, 1, -1), s[:, :, :2].min(axis=1), s[:, 0, 2])


def verify_dict(d) -> list[Violation]:
    """Every broken rule of the stacking file object ``d`` (empty list: the file is valid).

    ``d`` is the parsed JSON (any value; nothing is assumed about its types). Checks the
    format tag, the model, root, hinges and stacked fields, rules 1-5 of the spec and, when
    all hold, the data-determined metrics (module docstring), in that order. At most
    MAX_PER_CHECK violations per check are listed, then one line with the count. Cost: O(n).
    """
    out = _Out()
    if not isinstance(d, dict):
        return [Violation("format", f"format: the file holds {type(d).__name__}, not a JSON "
                          "object")]
    _check_format(d, out)
    model = _check_model(d["model"], out) if "model" in d else None
    f, edges = (model[1], model[2]) if model else (None, {})
    n = _panel_count(d, f)
    root = _check_root(d, n, out)
    hinges = []
    if "hinges" in d and n is not None:
        hinges = _check_hinges(d["hinges"], n, root, f, edges, out)
    squares = _check_stacked(d, n, out)
    placed = None
    if squares is not None:
        placed = _check_squares(squares, out)
        _check_rule2(placed, out)
    if root is not None and n is not None and isinstance(d.get("hinges"), list):
        _check_rule3(n, root, hinges, out)
    if placed is not None and f is not None:
        for i, p, c, fold, shared in hinges:
            if shared is not None and placed.ok[p] and placed.ok[c]:
                _check_rule4(i, p, c, shared, f, placed, out)
                _check_rule5(i, p, c, fold, placed, out)
        out.flush("rule 4", "rule4", "misaligned hinges")
        out.flush("rule 5", "rule5", "hinges whose fold does not match")
    if "metrics" in d:
        _check_metrics_field(d["metrics"], n, root, hinges, placed, out)
    return out.items


def _check_format(d: dict, out: _Out) -> None:
    """The format tag and the four required fields."""
    if d.get("format") != FORMAT:
        found = "missing" if "format" not in d else _short(d["format"])
        out.add("format", f"format is {found}, expected {FORMAT!r}")
    for key in ("model", "root", "hinges", "stacked"):
        if key not in d:
            out.add("fields", f"field {key!r} is missing")


def _panel_count(d: dict, f: np.ndarray | None) -> int | None:
    """n: the usable faces' count, else the length of a faces list that is unusable."""
    if f is not None:
        return len(f)
    if isinstance(d.get("model"), dict) and isinstance(d["model"].get("faces"), list):
        return len(d["model"]["faces"])  # faces unusable, but the panel count is still known
    return None


def _check_root(d: dict, n: int | None, out: _Out) -> int | None:
    """The root as a panel id, or None (reported when it is not one)."""
    if "root" not in d or n is None:
        return None
    r = d["root"]
    if not is_whole_number(r) or not 0 <= int(r) < n:
        out.add("root", f"root {_short(r)} is not a panel id 0..{n - 1}")
        return None
    return int(r)


def _check_stacked(d: dict, n: int | None, out: _Out) -> np.ndarray | None:
    """(n, 4, 3) stacked squares when ``stacked`` is n entries of four whole-number points."""
    if "stacked" not in d or n is None:
        return None
    st = d["stacked"]
    if not isinstance(st, list):
        out.add("stacked", f"'stacked' is {type(st).__name__}, expected a list")
        return None
    if len(st) != n:
        out.add("stacked", f"'stacked' has {len(st)} entries for {n} faces")
    rows, good = [], True
    for i, sq in enumerate(st):
        if not (isinstance(sq, list) and len(sq) == 4 and all(
                isinstance(p, list) and len(p) == 3 and all(is_whole_number(x) for x in p)
                for p in sq)):
            out.add("stacked", f"stacked[{i}] = {_short(sq)} is not four points of three"
                    " whole numbers", "stacked-entry")
            good = False
        elif good:
            rows.append([[int(x) for x in p] for p in sq])
    out.flush("stacked", "stacked-entry", "bad stacked entries")
    if good and len(st) == n:
        return np.asarray(rows, dtype=np.int64).reshape(n, 4, 3)
    return None


def _check_rule2(placed: _Placed, out: _Out) -> None:
    """Rule 2: no two panels share a cell and a level."""
    seen: dict[tuple[int, int, int], int] = {}
    for i in np.flatnonzero(placed.ok).tolist():
        key = (int(placed.cells[i, 0]), int(placed.cells[i, 1]), int(placed.levels[i]))
        if key in seen:
            out.add("rule 2", f"panels {seen[key]} and {i} share cell {key[:2]} and level "
                    f"{key[2]}", "rule2")
        else:
            seen[key] = i
    out.flush("rule 2", "rule2", "panels on an occupied place")


def _check_rule3(n: int, root: int, hinges: list, out: _Out) -> None:
    """Rule 3: the hinges reach every panel from the root (a spanning tree)."""
    children: list[list[int]] = [[] for _ in range(n)]
    for _, p, c, _, _ in hinges:
        children[p].append(c)
    reached = breadth_first(children, root)[0]
    if len(reached) != n:
        hit = set(reached)
        lost = [i for i in range(n) if i not in hit]
        out.add("rule 3", f"{len(lost)} panel(s) cannot be reached from root {root} through "
                f"the hinges (a cycle or a missing hinge): {lost[:MAX_PER_CHECK]}"
                f"{' ...' if len(lost) > MAX_PER_CHECK else ''}")


def _check_rule4(i: int, p: int, c: int, shared: tuple[int, int], f: np.ndarray,
                 placed: _Placed, out: _Out) -> None:
    """Rule 4: both shared vertices at the same (x, y) in the parent's and child's squares."""
    fp, fc = f[p].tolist(), f[c].tolist()
    for vert in shared:
        a = placed.squares[p, fp.index(vert), :2]
        b = placed.squares[c, fc.index(vert), :2]
        if (a != b).any():
            out.add("rule 4", f"hinge {i} (parent {p}, child {c}): shared vertex {vert} "
                    f"is at (x, y) {tuple(a.tolist())} in panel {p} but "
                    f"{tuple(b.tolist())} in panel {c}", "rule4")
            return


def _check_rule5(i: int, p: int, c: int, fold: str | None, placed: _Placed, out: _Out) -> None:
    """Rule 5: the fold and the relative place, level and facing agree."""
    if fold is None:
        return
    cells, levels, facing = placed.cells, placed.levels, placed.facing
    dz = int(levels[c] - levels[p])
    dxy = np.abs(cells[c] - cells[p]).sum()
    fp_, fc_ = int(facing[p]), int(facing[c])
    where = (f"hinge {i} (parent {p}, child {c}) is {fold}, but the child is "
             f"at cell {tuple(cells[c].tolist())} level {int(levels[c])} facing {fc_:+d}"
             f" and the parent at cell {tuple(cells[p].tolist())} level "
             f"{int(levels[p])} facing {fp_:+d}")
    if fold == "side":
        if dz != 0 or dxy != 1 or fp_ != fc_:
            out.add("rule 5", where + " (side: same level, neighbouring cells, same "
                    "facing)", "rule5")
    else:
        want = fp_ if fold == "valley" else -fp_
        if dxy != 0 or dz != want or fp_ == fc_:
            out.add("rule 5", where + f" ({fold}: same cell, child level - parent level"
                    f" = {want:+d}, opposite facing)", "rule5")


def _check_metrics_field(m, n: int | None, root: int | None, hinges: list,
                         placed: _Placed | None, out: _Out) -> None:
    """``metrics``: an object without wall time; its data-determined figures are recomputed
    only when every other rule holds."""
    if not isinstance(m, dict):
        out.add("metrics", f"'metrics' is {type(m).__name__}, expected an object")
        return
    if "seconds" in m:
        out.add("metrics", "'seconds' is inside the file; wall time goes beside it "
                "(e.g. run.json) so that reruns are byte-identical")
    if not out.items and placed is not None and root is not None:
        _check_metrics(m, n, root, hinges, placed.cells, placed.levels, out)


def _same(a, b) -> bool:
    if isinstance(a, bool) or isinstance(b, bool):
        return False
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, (int, float)) and isinstance(b, (int, float)):
        return math.isclose(float(a), float(b), rel_tol=1e-6, abs_tol=1e-9)
    return False


def _check_metrics(m: dict, n: int, root: int, hinges, cells, levels, out: _Out) -> None:
    """The metrics fixed by the data alone must match a recomputation (when present)."""
    want = _metrics.pile_metrics(cells, levels)
    tree = Tree.from_hinges(n, root, [(p, c, fold) for _, p, c, fold, _ in hinges])
    want.update(_metrics.tree_metrics(tree))
    for key in _metrics.EXACT_METRICS:
        if key in m and not _same(m[key], want[key]):
            out.add("metrics", f"{key} is {_short(m[key])} but the stacking has "
                    f"{_short(want[key])}")


def verify_stacking(st: Stacking) -> list[Violation]:
    """:func:`verify_dict` of the file object of ``st`` (as it would be written). Cost: O(n)."""
    return verify_dict(stacking_to_dict(st))
