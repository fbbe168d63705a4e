"""Figures of merit of a stacking (paper Sec. 2.3-2.4; spec "Figures of merit").

One module that both the solver and :mod:`fabkit.stacking.verify` use, so that the numbers in a
stacking file, in benchmarks and in ``fabkit verify`` mean the same thing.

Definitions (n panels; a panel's *cell* is the (min x, min y) of its stacked square, its *level*
the stacked z; *hinges of a panel* = its degree in the tree T_s):

- ``panels`` = n; ``piles`` = k = number of distinct occupied cells;
- ``pile_heights`` = number of panels in each pile, piles sorted by cell (x, then y);
- ``max_height`` = max(pile_heights); ``ideal_height`` = ceil(n / k);
- ``levels`` = highest level - lowest level + 1 (over all panels);
- ``footprint`` = [W_s, D_s] = (max cell x - min cell x + 1, max cell y - min cell y + 1);
- ``vr`` (Eq. 7) = (W_s * D_s * levels * tau) / (W_m * D_m * H_m);
- ``cr`` (Eq. 8) = (W_s + D_s + levels * tau) / (W_m + D_m + H_m);
  W_m, D_m, H_m = max(extent of the model's vertices along x, y, z, tau) (so a flat model has
  H_m = tau), tau = panel thickness in panel units (default 0.05 as in the paper's Fig. 11);
- ``hdn`` = number of panels with three or four hinges (high-degree nodes);
- chain components = connected components of T_s after removing every panel with >= 3 hinges
  (:func:`chain_components`); ``chains`` their number, ``avg_chain`` their mean size in panels,
  ``avg_chain_norm`` = avg_chain / n (a single Hamiltonian pile scores 1.0), ``max_chain`` the
  largest size;
- ``tree_depth`` = the most hinges between the root and any panel (``Tree.depth``);
- ``position_error`` = mean displacement of panel centres in the folded 3D state under hinge
  noise N(0, 0.01 rad) (:func:`position_error`; Sec. 2.3, Fig. 3).

All results are plain Python ints, floats and lists (JSON-ready); floats are rounded to
:data:`DIGITS` significant digits (:func:`round_float`) so that reruns give identical files.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from fabkit.stacking.model import Stacking
from fabkit.surface.quad import QuadSurface
from fabkit.tree import Tree
from fabkit.unionfind import DisjointSets

DIGITS = 8
"""Significant digits kept in float figures of merit."""
TAU = 0.05
"""Default panel thickness in panel units (paper Fig. 11)."""
SIGMA = 0.01
"""Standard deviation of the hinge-angle noise of ``position_error``, radians (paper Fig. 3)."""


def round_float(x: float, digits: int = DIGITS) -> float:
    """``x`` rounded to ``digits`` significant digits, as a plain float (stable across reruns)."""
    x = float(x)
    if not math.isfinite(x) or x == 0.0:
        return 0.0 if x == 0.0 else x
    return float(f"{x:.{digits}g}")


def chain_components(tree: Tree) -> list[list[int]]:
    """Chain components of T_s (Sec. 2.4).

    Returns the connected components of the tree after removing every panel with three or more
    hinges (tree degree >= 3), each as a sorted list of panels, the list ordered by smallest
    panel. If no panel has three hinges, the whole tree is one chain. Removed panels belong to
    no component. Cost: O(n) (union-find in pure Python; about 1 ms at n = 2000).
    """
    deg = tree.degrees
    sets = DisjointSets(tree.n)
    for u, v in tree.edges():
        if deg[u] < 3 and deg[v] < 3:
            sets.union(u, v)
    groups: dict[int, list[int]] = {}
    for i in range(tree.n):
        if deg[i] < 3:
            groups.setdefault(sets.find(i), []).append(i)
    return sorted(groups.values(), key=lambda g: g[0])


def tree_metrics(tree: Tree) -> dict:
    """``hdn``, ``chains``, ``avg_chain``, ``avg_chain_norm``, ``max_chain``, ``tree_depth``.

    See the module docstring for the definitions. Cost: O(n).
    """
    n = tree.n
    sizes = [len(c) for c in chain_components(tree)]
    avg = sum(sizes) / len(sizes) if sizes else 0.0
    return {
        "hdn": sum(1 for x in tree.degrees if x >= 3),
        "chains": len(sizes),
        "avg_chain": round_float(avg),
        "avg_chain_norm": round_float(avg / n) if n else 0.0,
        "max_chain": max(sizes) if sizes else 0,
        "tree_depth": tree.depth,
    }


def pile_metrics(cells: np.ndarray, levels: np.ndarray) -> dict:
    """``panels``, ``piles``, ``pile_heights``, ``max_height``, ``ideal_height``, ``levels``,
    ``footprint`` from the (n, 2) stacked cells and (n,) levels. Cost: O(n log n) (sorting)."""
    cells = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
    levels = np.asarray(levels, dtype=np.int64).reshape(-1)
    n = len(cells)
    if n == 0:
        return {"panels": 0, "piles": 0, "pile_heights": [], "max_height": 0,
                "ideal_height": 0, "levels": 0, "footprint": [0, 0]}
    _, counts = np.unique(cells, axis=0, return_counts=True)  # rows sorted by x, then y
    k = len(counts)
    ext = cells.max(axis=0) - cells.min(axis=0) + 1
    return {
        "panels": n,
        "piles": k,
        "pile_heights": [int(c) for c in counts],
        "max_height": int(counts.max()),
        "ideal_height": -(-n // k),
        "levels": int(levels.max() - levels.min() + 1),
        "footprint": [int(ext[0]), int(ext[1])],
    }


def compactness(footprint: Sequence[int], levels: int, extents: Sequence[float],
                tau: float = TAU) -> dict:
    """``vr`` (Eq. 7) and ``cr`` (Eq. 8) of a stacking.

    ``footprint`` = [W_s, D_s], ``levels`` the stacked height in levels, ``extents`` the
    model's (W, D, H) vertex extents; each model extent is raised to at least ``tau``.
    Stacked height is levels * tau. Cost: O(1).
    """
    ws, ds = float(footprint[0]), float(footprint[1])
    wm, dm, hm = (max(float(e), tau) for e in extents)
    hs = levels * tau
    return {
        "vr": round_float(ws * ds * hs / (wm * dm * hm)),
        "cr": round_float((ws + ds + hs) / (wm + dm + hm)),
    }


def _hinge_sides(faces: np.ndarray, parent: np.ndarray, kids: np.ndarray) -> np.ndarray:
    """Side a of each parent that carries the hinge to its child (the graph's ``sides[p]``)."""
    fp, fc = faces[parent[kids]], faces[kids]
    in_child = (fp[:, :, None] == fc[:, None, :]).any(axis=2)  # (m, 4)
    both = in_child & np.roll(in_child, -1, axis=1)  # side a: vertices a and a+1 in the child
    if not both.any(axis=1).all():
        bad = int(kids[np.flatnonzero(~both.any(axis=1))[0]])
        raise ValueError(f"panel {bad} and its parent share no mesh edge")
    return both.argmax(axis=1)


def _axis_rotations(points: np.ndarray, axes: np.ndarray, angles: np.ndarray):
    """Rotations by ``angles`` (m, T) about the lines through ``points`` (m, 3) along ``axes``
    (m, 3): returns rot (m, T, 3, 3) and shift (m, T, 3) with x -> rot @ x + shift."""
    u = axes / np.linalg.norm(axes, axis=1, keepdims=True)
    c, s = np.cos(angles), np.sin(angles)
    k = 1.0 - c
    ux, uy, uz = (u[:, i, None] for i in range(3))
    rot = np.empty(angles.shape + (3, 3))
    rot[..., 0, 0] = c + ux * ux * k
    rot[..., 0, 1] = ux * uy * k - uz * s
    rot[..., 0, 2] = ux * uz * k + uy * s
    rot[..., 1, 0] = uy * ux * k + uz * s
    rot[..., 1, 1] = c + uy * uy * k
    rot[..., 1, 2] = uy * uz * k - ux * s
    rot[..., 2, 0] = uz * ux * k - uy * s
    rot[..., 2, 1] = uz * uy * k + ux * s
    rot[..., 2, 2] = c + uz * uz * k
    shift = points[:, None, :] - (rot @ points[:, None, :, None])[..., 0]
    return rot, shift


def centre_displacements(surface: QuadSurface, tree: Tree, offsets: np.ndarray) -> np.ndarray:
    """(T, F) distance each panel centre moves when hinges sit ``offsets`` (T, F) radians away
    from their 3D angles and ``tree`` is folded out from its root.

    Same transforms as :func:`fabkit.kinematics.fold_out` (child = parent @ rotation about the
    parent's side a, directed faces[a] -> faces[a+1]; the root fixed), composed in
    O(sqrt(depth)) batched numpy steps instead of one Python step per panel: with block length
    B = ceil(sqrt(depth)), (1) every panel's transform relative to its anchor (the ancestor at
    the last depth that is a multiple of B above it) is built depth-slice by depth-slice inside
    all blocks at once (B steps), (2) the anchors at depths B, 2B, ... get world transforms
    (depth / B steps), (3) all panels get anchor @ relative in one step. About 2 * T * F
    3x3 compositions. Cost: O(T * F) numpy work + O(F) Python; about 20-30 ms at F = 2000,
    T = 16 for a chain or a bushy tree alike. Raises ValueError if the tree is not on the
    model's panels or joins panels that share no mesh edge.
    """
    n = surface.n_faces
    if tree.n != n:
        raise ValueError(f"a tree on {tree.n} panels for a model of {n}")
    par = np.asarray(tree.parent, dtype=np.int64)
    offsets = np.atleast_2d(np.asarray(offsets, dtype=float))
    t = offsets.shape[0]
    order, depth_list = tree.order, tree.depths
    kids = np.flatnonzero(par >= 0)
    faces = surface.faces
    v = surface.vertices.astype(float)
    # Each hinge as rot (F, T, 3, 3) and shift (F, T, 3) about the parent's side a.
    rot = np.broadcast_to(np.eye(3), (n, t, 3, 3)).copy()
    shift = np.zeros((n, t, 3))
    if len(kids):
        a = _hinge_sides(faces, par, kids)
        fp = faces[par[kids]]
        rows = np.arange(len(kids))
        point = v[fp[rows, a]]
        axis = v[fp[rows, (a + 1) % 4]] - point
        rot[kids], shift[kids] = _axis_rotations(point, axis, offsets[:, kids].T)
    depth = np.asarray(depth_list, dtype=np.int64)
    dmax = int(depth.max(initial=0))
    block = max(1, math.isqrt(max(dmax - 1, 0)) + 1)
    # (1) relative to the anchor: panels at depth d with (d - 1) % B == j, parent at slice j - 1.
    key = np.where(depth > 0, (depth - 1) % block, -1)
    for j in range(1, block):
        idx = np.flatnonzero(key == j)
        if len(idx) == 0:
            break
        up = par[idx]
        r_up = rot[up]
        shift[idx] = (r_up @ shift[idx][..., None])[..., 0] + shift[up]
        rot[idx] = r_up @ rot[idx]
    # Anchor of each panel: its ancestor at depth B * floor((d - 1) / B).
    anchor = [-1] * n
    for u in order[1:]:
        p = int(par[u])
        anchor[u] = p if depth_list[p] % block == 0 else anchor[p]
    anc = np.asarray(anchor, dtype=np.int64)
    # (2) world transforms of the anchors at depth B, 2B, ... in order of depth.
    for d in range(block, dmax + 1, block):
        idx = np.flatnonzero(depth == d)
        up = anc[idx]
        if d > block:
            r_up = rot[up]
            shift[idx] = (r_up @ shift[idx][..., None])[..., 0] + shift[up]
            rot[idx] = r_up @ rot[idx]
    # (3) everything else: world = anchor's world @ relative (anchors at depth 0 are the root).
    idx = np.flatnonzero((depth > 0) & (depth % block != 0) & (depth > block))
    if len(idx):
        up = anc[idx]
        r_up = rot[up]
        shift[idx] = (r_up @ shift[idx][..., None])[..., 0] + shift[up]
        rot[idx] = r_up @ rot[idx]
    c = surface.centers()
    moved = (rot @ c[:, None, :, None])[..., 0] + shift  # (F, T, 3)
    return np.linalg.norm(moved - c[:, None, :], axis=2).T


def root_spread(surface: QuadSurface, tree: Tree) -> np.ndarray:
    """(F,) the first-order expected squared centre displacement summed over all panels, per
    unit hinge-noise variance, when ``tree`` (its edges) is hung from each panel as the root.

    A small hinge offset eps about the axis of hinge h moves every panel on the far side of h
    from the root by eps * dist(centre, axis_h) to first order, so E sum |d|^2 / sigma^2 =
    sum_h sum_{p beyond h} dist^2(c_p, axis_h): the same for the root's side and the other
    side of each hinge except which side counts. Each side's sum is a quadratic form of its
    panels' count, first and second moments of the centres (subtree sums), so every root's
    figure follows from its parent's by one step across the hinge (re-rooting): O(F) numpy
    work, about 5 ms at F = 850. The spread ranks roots for ``position_error`` (correlation
    0.93-0.98 over the roots of thin ladder trees of ~850 panels, whose position error
    varies 2x with the root), without the noise sample. Raises ValueError like
    :func:`centre_displacements`."""
    n = surface.n_faces
    if tree.n != n:
        raise ValueError(f"a tree on {tree.n} panels for a model of {n}")
    par = np.asarray(tree.parent, dtype=np.int64)
    kids = np.flatnonzero(par >= 0)
    c = surface.centers()
    out = np.zeros(n)
    if len(kids) == 0:
        return out
    faces = surface.faces
    v = surface.vertices.astype(float)
    a = _hinge_sides(faces, par, kids)
    fp = faces[par[kids]]
    rows = np.arange(len(kids))
    o = np.zeros((n, 3))
    u = np.zeros((n, 3))
    o[kids] = v[fp[rows, a]]
    d = v[fp[rows, (a + 1) % 4]] - o[kids]
    u[kids] = d / np.linalg.norm(d, axis=1, keepdims=True)
    # subtree moments (count, sum of centres, sum of c c^T), children before parents
    count = np.ones(n)
    first = c.copy()
    second = c[:, :, None] * c[:, None, :]
    for x in reversed(tree.order):
        p = tree.parent[x]
        if p >= 0:
            count[p] += count[x]
            first[p] += first[x]
            second[p] += second[x]
    proj = np.eye(3)[None] - u[:, :, None] * u[:, None, :]  # (I - u u^T) per hinge

    def spread(cnt, m1, m2):
        # sum over a side of (c - o)^T P (c - o) = tr(P M2) - 2 o^T P m1 + cnt o^T P o
        return (np.einsum("nij,nji->n", proj, m2) - 2 * np.einsum("ni,nij,nj->n", o, proj, m1)
                + cnt * np.einsum("ni,nij,nj->n", o, proj, o))

    r = tree.root
    below = spread(count, first, second)
    above = spread(count[r] - count, first[r] - first, second[r] - second)
    out[r] = below[kids].sum()
    for x in tree.order[1:]:
        out[x] = out[tree.parent[x]] + above[x] - below[x]
    return out


def position_error(surface: QuadSurface, tree: Tree, trials: int = 16, seed: int = 0,
                   sigma: float = SIGMA) -> float:
    """Mean distance (panel units) panel centres move in the folded 3D state under hinge noise.

    Every hinge angle gets independent N(0, ``sigma``) noise (offsets drawn as one (trials, F)
    array from ``numpy.random.default_rng(seed)``, the root's column unused), ``tree`` is
    folded out from the root as in
    :func:`fabkit.kinematics.fold_out`, and the distances are averaged over all F panels (the
    root contributes 0) and all trials (paper Sec. 2.3, Fig. 3). Deterministic for a seed.
    The hinge sides are read from the faces (no dual graph needed). Returns a float rounded
    to DIGITS significant digits. Cost: O(trials * F) numpy work, about 20-30 ms at F = 2000,
    trials = 16 on one core (see :func:`centre_displacements`).
    """
    n = surface.n_faces
    if n == 0 or trials <= 0:
        return 0.0
    rng = np.random.default_rng(seed)
    offsets = rng.normal(0.0, sigma, size=(trials, n))
    return round_float(float(centre_displacements(surface, tree, offsets).mean()))


def compute_metrics(st: Stacking, tau: float = TAU, trials: int = 16, seed: int = 0) -> dict:
    """All figures of merit of ``st`` under the spec's names (module docstring), JSON-ready.

    ``tau`` is the panel thickness in panel units (Eq. 7-8); ``trials`` and ``seed`` drive
    ``position_error``. Does not include ``seconds`` (wall time belongs beside the file).
    Cost: O(n log n); about 25-35 ms at n = 2000 (dominated by ``position_error``).
    """
    out = pile_metrics(st.cells(), st.levels())
    out.update(compactness(out["footprint"], out["levels"], st.surface.extents(), tau))
    out.update(tree_metrics(st.tree))
    out["position_error"] = position_error(st.surface, st.tree, trials, seed)
    return {k: out[k] for k in METRIC_NAMES}


METRIC_NAMES = ("panels", "piles", "pile_heights", "max_height", "ideal_height", "levels",
                "footprint", "vr", "cr", "hdn", "chains", "avg_chain", "avg_chain_norm",
                "max_chain", "tree_depth", "position_error")
"""The spec's figure-of-merit names in ``metrics``, in the order compute_metrics returns them."""

EXACT_METRICS = ("panels", "piles", "pile_heights", "max_height", "ideal_height", "levels",
                 "footprint", "hdn", "chains", "avg_chain", "avg_chain_norm", "max_chain",
                 "tree_depth")
"""Metrics fixed by the file data alone (no tau, trials or seed): verify recomputes these."""
