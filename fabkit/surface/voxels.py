"""Voxel sets -> :class:`QuadSurface` (the exposed faces of the filled unit cubes).

Repair rules. Voxels that touch only along an edge or at a corner: the shared edge or corner
is duplicated, so that each voxel keeps its own sheet of surface there (the surface becomes a
2-manifold; the touching voxels are joined only where they share a face, if anywhere). Where
the two sheets are joined around the edge's ends through other voxels, duplicating cannot
separate them; then the lowest empty voxel of the four around that edge is filled. Enclosed
cavities are filled.
"""

from __future__ import annotations

import numpy as np

from fabkit.errors import InputError
from fabkit.surface.limits import MAX_BOX_CELLS, MAX_COORD, MAX_PANELS
from fabkit.surface.orient import refuse_pieces
from fabkit.surface.quad import QuadSurface
from fabkit.unionfind import DisjointSets

# (axis, sign) in a fixed order so that face numbering is deterministic.
_DIRECTIONS = ((0, 1), (0, -1), (1, 1), (1, -1), (2, 1), (2, -1))


def fill_cavities(voxels: np.ndarray) -> tuple[np.ndarray, int]:
    """Fill every empty cell not reachable from outside the bounding box (enclosed cavities).

    Returns the voxels with cavities filled and the number of cells added. A cavity's surface
    would be a separate piece that no hinge tree can reach. Cost: O(bounding-box volume).
    """
    lo = voxels.min(axis=0) - 1
    shape = tuple((voxels.max(axis=0) - lo + 2).tolist())
    grid = np.zeros(shape, dtype=bool)
    idx = voxels - lo
    grid[idx[:, 0], idx[:, 1], idx[:, 2]] = True
    from scipy import ndimage

    outside = ndimage.label(~grid)[0]
    enclosed = (~grid) & (outside != outside[0, 0, 0])
    added = int(enclosed.sum())
    if not added:
        return voxels, 0
    return np.argwhere(grid | enclosed).astype(np.int64) + lo, added


def surface_from_voxels(voxels: np.ndarray, name: str = "voxels") -> QuadSurface:
    """Return the surface of the union of unit cubes at integer positions ``voxels`` (N, 3).

    Faces point outwards; duplicate voxels are ignored; enclosed cavities are filled (their
    surfaces would be pieces no hinge can reach). Where voxels meet only along an edge or
    at a corner, vertices are split per voxel sheet (the module's repair rule), and the surface
    records a note. Cost: O(N) with hashing.
    """
    vox = np.asarray(voxels)
    if vox.ndim != 2 or vox.shape[1] != 3 or len(vox) == 0:
        raise InputError(f"{name}: no voxels given; list at least one 'x y z' voxel")
    vox = np.unique(vox.astype(np.int64), axis=0)
    box = np.prod((vox.max(axis=0) - vox.min(axis=0) + 3).astype(float))
    if box > MAX_GRID_CELLS:
        raise InputError(f"{name}: the voxels span {box:.3g} cells (limit {MAX_GRID_CELLS:.3g}); "
                         "give a more compact model or a coarser --pitch")
    vox, filled_cells = fill_cavities(vox)
    quadrants = 0
    while True:
        surface, bad = _surface(vox, name)
        if not bad:
            break
        # The surface meets itself along these edges through other voxels, so splitting the
        # edge cannot separate it: fill one empty quadrant around each such edge instead.
        add = {_empty_quadrant(p, q, vox) for p, q in bad}
        quadrants += len(add)
        vox = np.unique(np.vstack([vox, np.array(sorted(add), dtype=np.int64)]), axis=0)
        vox, extra = fill_cavities(vox)
        filled_cells += extra
    notes = surface.notes
    if quadrants:
        notes += (f"{quadrants} voxel(s) added where the surface met itself along an edge "
                  "(non-manifold edges that splitting cannot separate)",)
    if filled_cells:
        notes += (f"{filled_cells} enclosed empty voxel(s) filled "
                  "(cavity surfaces are unreachable)",)
    return QuadSurface(name=name, vertices=surface.vertices, faces=surface.faces, notes=notes)


MAX_GRID_CELLS = 2 ** 26
"""Largest padded grid (cells) cavity filling allocates (the readers refuse more than
limits.MAX_BOX_CELLS before this)."""


def _empty_quadrant(p: tuple, q: tuple, vox: np.ndarray) -> tuple[int, int, int]:
    """The lowest empty voxel of the four around the unit edge p-q."""
    filled = {tuple(v) for v in vox.tolist()} if len(vox) < 64 else None
    axis = next(a for a in range(3) if p[a] != q[a])
    lo = min(p, q)
    b, c = (axis + 1) % 3, (axis + 2) % 3
    out = []
    for db in (-1, 0):
        for dc in (-1, 0):
            v = list(lo)
            v[b] += db
            v[c] += dc
            out.append(tuple(v))
    look = filled if filled is not None else _as_set(vox)
    return min(v for v in out if v not in look)


def _as_set(vox: np.ndarray) -> set:
    return {tuple(v) for v in vox.tolist()}


def _surface(vox: np.ndarray, name: str) -> tuple[QuadSurface, list[tuple[tuple, tuple]]]:
    """Faces of ``vox`` with the edge/corner split rule; also the edges still on > 2 faces."""
    filled = {tuple(v) for v in vox.tolist()}
    corners: list[tuple[tuple[int, int, int], ...]] = []
    owner: list[int] = []
    for vi, v in enumerate(vox.tolist()):
        for axis, sign in _DIRECTIONS:
            nb = list(v)
            nb[axis] += sign
            if tuple(nb) in filled:
                continue
            b, c = (axis + 1) % 3, (axis + 2) % 3
            base = list(v)
            if sign > 0:
                base[axis] += 1
            p0 = tuple(base)
            p1 = list(base)
            p1[b] += 1
            p3 = list(base)
            p3[c] += 1
            p2 = list(p1)
            p2[c] += 1
            quad = (p0, tuple(p1), tuple(p2), tuple(p3))
            if sign < 0:
                quad = (quad[0], quad[3], quad[2], quad[1])
            corners.append(quad)
            owner.append(vi)
    # Union-find over face corners: corners of faces joined through a (paired) edge are one vertex.
    sets = DisjointSets(4 * len(corners))
    edges: dict[tuple, list[tuple[int, int]]] = {}
    for fi, quad in enumerate(corners):
        for a in range(4):
            p, q = quad[a], quad[(a + 1) % 4]
            edges.setdefault((p, q) if p < q else (q, p), []).append((fi, a))
    split = False
    for uses in edges.values():
        if len(uses) == 2:
            pairs = [(uses[0], uses[1])]
        else:  # four faces: two voxels meet only along this edge; pair the faces of each voxel
            split = True
            by_owner: dict[int, list[tuple[int, int]]] = {}
            for u in uses:
                by_owner.setdefault(owner[u[0]], []).append(u)
            pairs = [tuple(g) for g in by_owner.values() if len(g) == 2]
        for (f, a), (g, b) in pairs:
            # f runs p->q on side a (corners a, a+1); g runs q->p on side b (corners b, b+1)
            for i, j in ((4 * f + a, 4 * g + (b + 1) % 4), (4 * f + (a + 1) % 4, 4 * g + b)):
                sets.union(i, j)
    index: dict[int, int] = {}
    verts: list[tuple[int, int, int]] = []
    faces = np.empty((len(corners), 4), dtype=np.int64)
    by_point: dict[tuple, set[int]] = {}
    for fi, quad in enumerate(corners):
        for a in range(4):
            r = sets.find(4 * fi + a)
            if r not in index:
                index[r] = len(verts)
                verts.append(quad[a])
            faces[fi, a] = index[r]
            by_point.setdefault(quad[a], set()).add(index[r])
    split = split or any(len(s) > 1 for s in by_point.values())
    notes = ("voxels touching only along an edge or at a corner were separated there "
             "(shared edge/corner duplicated)",) if split else ()
    surface = QuadSurface(name=name, vertices=np.array(verts, dtype=np.int64), faces=faces,
                          notes=notes)
    bad = [(surface.vertices[u].tolist(), surface.vertices[v].tolist())
           for (u, v), uses in surface.edge_faces().items() if len(uses) > 2]
    return surface, [(tuple(a), tuple(b)) for a, b in bad]


# ----------------------------------------------------------------------------- readers


def _voxel_keys(voxels: np.ndarray) -> tuple[np.ndarray, int]:
    base = 2 * MAX_COORD + 3
    v = np.asarray(voxels, dtype=np.int64) + MAX_COORD + 1
    return (v[:, 0] * base + v[:, 1]) * base + v[:, 2], base


def voxel_pieces(voxels: np.ndarray) -> list[tuple[int, int]]:
    """Face-connected pieces of distinct ``voxels`` (N, 3), |coords| <= MAX_COORD.

    Returns (voxels, exposed faces) per piece, most faces first. Voxels that touch only along
    an edge or at a corner are in different pieces (their surfaces are split there), so this
    is the pieces of the surface before it is built. Cost: O(N log N) in numpy/scipy.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    keys, base = _voxel_keys(voxels)
    order = np.argsort(keys)
    keys = keys[order]
    n = len(keys)
    rows, cols = [], []
    exposed = np.zeros(n, dtype=np.int64)
    for step in (1, base, base * base):
        for sign in (1, -1):
            pos = np.searchsorted(keys, keys + sign * step)
            hit = pos < n
            hit[hit] = keys[pos[hit]] == keys[hit] + sign * step
            exposed += ~hit
            rows.append(np.flatnonzero(hit))
            cols.append(pos[hit])
    r, c = np.concatenate(rows), np.concatenate(cols)
    graph = coo_matrix((np.ones(len(r), dtype=np.int8), (r, c)), shape=(n, n))
    k, labels = connected_components(graph, directed=False)
    sizes = np.bincount(labels, minlength=k)
    faces = np.bincount(labels, weights=exposed, minlength=k).astype(np.int64)
    return sorted(zip(sizes.tolist(), faces.tolist(), strict=True), key=lambda p: (-p[1], -p[0]))


def limited_voxel_surface(vox: np.ndarray, nm: str, label: str,
                       notes: tuple[str, ...] = ()) -> QuadSurface:
    if len(vox) == 0:
        raise InputError(f"{label}: no voxels; give a model with filled voxels")
    vox = np.unique(np.asarray(vox, dtype=np.int64), axis=0)
    pieces = voxel_pieces(vox)
    n = sum(f for _, f in pieces)
    if n > MAX_PANELS:
        raise InputError(f"{label}: the surface would have {n} panels, more than the limit of "
                         f"{MAX_PANELS}; give a coarser model")
    if len(pieces) > 1:
        advice = ("keep one piece, or try a smaller --pitch / larger --resolution" if notes else
                  "keep one piece (voxels touching only along an edge or corner do not join)")
        refuse_pieces([[0] * f for _, f in pieces], label, advice)
    box = vox.max(axis=0) - vox.min(axis=0) + 1
    if int(np.prod(box)) > MAX_BOX_CELLS:
        raise InputError(f"{label}: the voxels span {box[0]} x {box[1]} x {box[2]}, more than "
                         f"the limit of {MAX_BOX_CELLS} cells; give a more compact model")
    s = surface_from_voxels(vox, nm)
    return QuadSurface(s.name, s.vertices, s.faces, s.notes + notes)


def voxels_inside(triangles: np.ndarray, origin: np.ndarray, pitch: float) -> np.ndarray:
    """Voxels (N, 3) whose centres ``origin + (index + 0.5) * pitch`` lie inside a closed mesh.

    ``triangles`` (T, 3, 3). Inside = odd number of triangle crossings of the vertical ray up
    from the centre; the centres are nudged by a fixed 1e-7 pitch so that rays miss mesh
    edges and vertices. A box of n x m x k pitches gives exactly n x m x k voxels. Cost:
    O(T + sum over triangles of the voxel columns under their bounding boxes + voxels).
    """
    tri = np.asarray(triangles, dtype=float)
    origin = np.asarray(origin, dtype=float)
    ext = tri.reshape(-1, 3).max(axis=0) - origin
    shape = np.maximum(np.ceil(ext / pitch - 1e-9).astype(np.int64), 1)
    nudge = pitch * 1e-7 * np.array([np.sqrt(2.0), np.sqrt(3.0)])
    q = (tri[:, :, :2] - origin[:2] - nudge) / pitch - 0.5  # column index space
    lo = np.clip(np.ceil(q.min(axis=1)), 0, shape[:2]).astype(np.int64)
    hi = np.clip(np.floor(q.max(axis=1)) + 1, 0, shape[:2]).astype(np.int64)
    nx, ny = hi[:, 0] - lo[:, 0], hi[:, 1] - lo[:, 1]
    count = np.maximum(nx, 0) * np.maximum(ny, 0)
    a, b, c = q[:, 0], q[:, 1], q[:, 2]
    det = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    live = np.flatnonzero((count > 0) & (np.abs(det) > 1e-12))
    diff = np.zeros((shape[0], shape[1], shape[2] + 1), dtype=np.int64)
    start = 0
    while start < len(live):  # chunks of triangles, a few million (triangle, column) pairs
        stop = start + 1
        total = int(count[live[start]])
        while stop < len(live) and total + count[live[stop]] <= 4_000_000:
            total += int(count[live[stop]])
            stop += 1
        t = np.repeat(live[start:stop], count[live[start:stop]])
        first = np.repeat(np.cumsum(count[live[start:stop]]) - count[live[start:stop]],
                          count[live[start:stop]])
        k = np.arange(len(t)) - first
        ix = lo[t, 0] + k // ny[t]
        iy = lo[t, 1] + k % ny[t]
        px, py = ix.astype(float), iy.astype(float)
        ta, tb, tc = a[t], b[t], c[t]
        w1 = ((tb[:, 0] - px) * (tc[:, 1] - py) - (tb[:, 1] - py) * (tc[:, 0] - px)) / det[t]
        w2 = ((tc[:, 0] - px) * (ta[:, 1] - py) - (tc[:, 1] - py) * (ta[:, 0] - px)) / det[t]
        w3 = 1.0 - w1 - w2
        hit = (w1 >= 0) & (w2 >= 0) & (w3 >= 0)
        z = (w1 * tri[t, 0, 2] + w2 * tri[t, 1, 2] + w3 * tri[t, 2, 2])[hit]
        below = np.clip(np.ceil((z - origin[2]) / pitch - 0.5), 0, shape[2]).astype(np.int64)
        np.add.at(diff, (ix[hit], iy[hit], 0), 1)
        np.add.at(diff, (ix[hit], iy[hit], below), -1)
        start = stop
    inside = (np.cumsum(diff, axis=2)[:, :, :-1] % 2) == 1
    return np.argwhere(inside).astype(np.int64)
