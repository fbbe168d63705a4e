"""The B-rep of a part, read off its one mesh: planar faces, their loops, edges and vertices.

Every part's solid is evaluated once, by manifold3d from its description
(:func:`fabkit.fabrication.csg.to_manifold`); the checks measure that mesh and STL / 3MF carry
it. Its B-rep (what STEP needs) is the same polyhedron with the triangles of each planar
region merged into one face: :func:`brep_from_mesh` groups edge-adjacent coplanar triangles,
walks each region's boundary into loops (outer loop first, then holes), and drops the
vertices in the middle of straight edges (where only two faces meet), so a STEP solid has as
many faces as the part has planar facets, not triangles. No second geometry kernel is
involved: the STEP solid is the checked solid by construction (tests/test_geometry_once.py
reads it back with OpenCascade and compares). Every face of these parts is planar (prisms,
boxes, polygonal bores and pins), so nothing is lost. Cost: O(triangles) in numpy plus a
Python walk over the boundary half-edges.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

COPLANAR_COS = 1.0 - 1e-10  # triangle normals closer than this (~1.4e-5 rad) may merge
PLANE_TOL = 1e-6  # mm: every vertex of a merged face lies this close to its plane
LINE_TOL = 1e-6  # mm: a dropped vertex lies this close to its edge's line
SLIVER = 1e-7  # mm: a triangle lower than this over its longest edge has no own plane


@dataclass(frozen=True)
class Brep:
    """A closed polyhedral B-rep. ``points`` (P, 3): its vertices; ``edges`` (E, 2): vertex
    indices (start, end) of straight edges; ``faces``: per face (unit outward normal (3,),
    loops), each loop a list of signed edge references (e + 1: edge e from start to end,
    -(e + 1): reversed), counter-clockwise about the normal for the outer loop (the first)
    and clockwise for holes."""

    points: np.ndarray
    edges: np.ndarray
    faces: list[tuple[np.ndarray, list[list[int]]]]


def _regions(v: np.ndarray, t: np.ndarray, twin_tri: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(region label of every triangle, unit normal of every triangle's region): connected
    components of coplanar neighbours, split into single triangles where a component is not
    flat within PLANE_TOL; a region's normal is its largest triangle's. A sliver (height
    under SLIVER) has no reliable normal: it joins the region of a neighbour, the one across
    its longest edge first (it lies on that edge's line)."""
    p = v[t]  # (T, 3, 3)
    cr = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    area = np.linalg.norm(cr, axis=1)
    lengths = np.linalg.norm(p[:, [1, 2, 0]] - p, axis=2)  # edge k: vertex k -> k + 1
    sliver = area <= SLIVER * lengths.max(axis=1)
    n = cr / np.where(area > 0, area, 1.0)[:, None]
    nt = len(t)
    nb = twin_tri.reshape(nt, 3)
    a = np.repeat(np.arange(nt), 3)
    b = twin_tri
    ok = (a < b) & ~sliver[a] & ~sliver[b]
    a, b = a[ok], b[ok]
    same = np.einsum("ij,ij->i", n[a], n[b]) > COPLANAR_COS
    g = coo_matrix((np.ones(int(same.sum())), (a[same], b[same])), shape=(nt, nt))
    _, label = connected_components(g, directed=False)
    label = _adopt_slivers(label, sliver, nb, lengths)
    for attempt in range(3):
        rn, bad = _planes(label, n, p, area)
        if not bad.any() or attempt == 2:
            return label, rn
        # not flat: each of its triangles a face of its own (still exact), slivers adopted
        split = bad[label] & ~sliver
        label = label.copy()
        label[split] = label.max() + 1 + np.arange(int(split.sum()))
        label = _adopt_slivers(label, sliver, nb, lengths)
    raise AssertionError("unreachable")


def _planes(label: np.ndarray, n: np.ndarray, p: np.ndarray, area: np.ndarray
            ) -> tuple[np.ndarray, np.ndarray]:
    """(normal of every triangle's region: its largest triangle's, per region whether a
    vertex of it lies farther than PLANE_TOL from that plane)."""
    order = np.lexsort((-area, label))
    first = order[np.r_[True, label[order][1:] != label[order][:-1]]]
    ref = np.zeros(label.max() + 1, dtype=np.int64)
    ref[label[first]] = first
    rn, rp = n[ref[label]], p[ref[label], 0]
    dist = np.abs(np.einsum("tj,tkj->tk", rn, p - rp[:, None])).max(axis=1)
    bad = np.zeros(label.max() + 1, bool)
    bad[label[dist > PLANE_TOL]] = True
    return rn, bad


def _adopt_slivers(label: np.ndarray, sliver: np.ndarray, nb: np.ndarray,
                   lengths: np.ndarray) -> np.ndarray:
    """``label`` with every sliver given the label of a neighbour that is not a sliver (or
    already adopted), tried longest edge first; -1 marks labels still to give."""
    label = label.copy()
    todo = np.flatnonzero(sliver)
    label[todo] = -1
    pref = np.argsort(-lengths, axis=1)
    while len(todo):
        before = len(todo)
        for i in todo.tolist():
            for k in pref[i].tolist():
                if label[nb[i, k]] >= 0:
                    label[i] = label[nb[i, k]]
                    break
        todo = todo[label[todo] < 0]
        if len(todo) == before:
            raise ValueError("mesh is all slivers: no face to put them in")
    return label


def brep_from_mesh(v: np.ndarray, t: np.ndarray) -> Brep:
    """The B-rep of the closed, oriented triangle mesh (vertices ``v`` (V, 3), triangles ``t``
    (T, 3), counter-clockwise seen from outside, every edge shared by exactly two triangles;
    manifold3d's meshes are). Faces are in the order of their first triangle, loops and edges
    in the order met: deterministic for a given mesh. Cost: O(T log T)."""
    v = np.asarray(v, dtype=np.float64)
    t = np.asarray(t, dtype=np.int64)
    nv, nt = len(v), len(t)
    tail = t.reshape(-1)  # half-edge h = 3 i + k runs t[i, k] -> t[i, (k + 1) % 3]
    head = t[:, [1, 2, 0]].reshape(-1)
    key = tail * nv + head
    order = np.argsort(key)
    pos = np.searchsorted(key[order], head * nv + tail)
    twin = order[np.minimum(pos, len(order) - 1)]
    if not np.array_equal(key[twin], head * nv + tail):
        raise ValueError("mesh is not closed: an edge has no reverse")
    label, region_normal = _regions(v, t, twin // 3)
    _, first, label = np.unique(label, return_index=True, return_inverse=True)  # 0..R-1
    label = label.reshape(-1)
    hl = np.repeat(label, 3)
    boundary = hl != hl[twin]
    nxt_in_tri = 3 * (np.arange(3 * nt) // 3) + (np.arange(3 * nt) % 3 + 1) % 3
    # next boundary half-edge of the same region after h: turn about h's head inside the region
    bh = np.flatnonzero(boundary)
    c = nxt_in_tri[bh]
    todo = ~boundary[c]
    while todo.any():
        c[todo] = nxt_in_tri[twin[c[todo]]]
        todo = ~boundary[c]
    nxt = np.full(3 * nt, -1, dtype=np.int64)
    nxt[bh] = c
    # vertices kept: where other than two boundary edges meet (corners of the faces)
    kept = np.bincount(tail[bh], minlength=nv) != 2
    bh_l, nxt_l = bh.tolist(), nxt.tolist()
    tail_l, head_l, twin_l = tail.tolist(), head.tolist(), twin.tolist()
    for _ in range(3):
        segs = _segments(bh_l, nxt_l, tail_l, head_l, kept)
        off = _off_line(v, segs, tail_l, head_l)
        if not len(off):
            break
        kept[off] = True  # a vertex off its chain's line stays a corner (near-coplanar faces)
    seg_of = {}
    for s, hs in enumerate(segs):
        for h in hs:
            seg_of[h] = s
    points_idx = sorted({tail_l[hs[0]] for hs in segs})
    point_no = {p: i for i, p in enumerate(points_idx)}
    edge_of: dict[int, int] = {}
    edges: list[tuple[int, int]] = []
    signed: list[int] = []
    for s, hs in enumerate(segs):
        back = seg_of[twin_l[hs[-1]]]
        if back in edge_of:
            signed.append(-(edge_of[back] + 1))
            continue
        edge_of[s] = len(edges)
        edges.append((point_no[tail_l[hs[0]]], point_no[head_l[hs[-1]]]))
        signed.append(len(edges))
    # loops: segments chained by nxt; faces: regions, loops grouped, outer (largest area) first
    start_seg = {hs[0]: s for s, hs in enumerate(segs)}
    seen = [False] * len(segs)
    hl_l = hl.tolist()
    by_region: dict[int, list[list[int]]] = {}
    for s0 in range(len(segs)):
        if seen[s0]:
            continue
        loop, s = [], s0
        while not seen[s]:
            seen[s] = True
            loop.append(s)
            s = start_seg[nxt_l[segs[s][-1]]]
        by_region.setdefault(hl_l[segs[s0][0]], []).append(loop)
    faces = []
    for lab in sorted(by_region, key=lambda r: first[r]):
        loops = by_region[lab]
        normal = region_normal[first[lab]]
        if len(loops) > 1:
            areas = [_loop_area(v[[tail_l[segs[s][0]] for s in lp]], normal) for lp in loops]
            loops = [loops[i] for i in sorted(range(len(loops)), key=lambda i: -areas[i])]
        faces.append((normal, [[signed[s] for s in lp] for lp in loops]))
    return Brep(v[points_idx], np.asarray(edges, dtype=np.int64).reshape(-1, 2), faces)


def _segments(bh: list[int], nxt: list[int], tail: list[int], head: list[int],
              kept: np.ndarray) -> list[list[int]]:
    """The boundary cut at kept vertices: the half-edges of every straight segment, in the
    order of their first half-edge; a loop with no kept vertex gets all its vertices kept
    first."""
    keep = kept.tolist()
    out = []
    covered = 0
    for h0 in bh:
        if not keep[tail[h0]]:
            continue
        hs, h = [h0], h0
        while not keep[head[h]]:
            h = nxt[h]
            hs.append(h)
        covered += len(hs)
        out.append(hs)
    if covered < len(bh):  # closed chains without a corner: every vertex becomes one
        inside = {h for hs in out for h in hs}
        kept[[tail[h] for h in bh if h not in inside]] = True
        return _segments(bh, nxt, tail, head, kept)
    return out


def _off_line(v: np.ndarray, segs: list[list[int]], tail: list[int], head: list[int]
              ) -> np.ndarray:
    """Inner vertices (heads of all but a segment's last half-edge) farther than LINE_TOL
    from the line through their segment's ends."""
    inner, ends = [], []
    for hs in segs:
        if len(hs) > 1:
            a, z = tail[hs[0]], head[hs[-1]]
            for h in hs[:-1]:
                inner.append(head[h])
                ends.append((a, z))
    if not inner:
        return np.zeros(0, dtype=np.int64)
    e = np.asarray(ends)
    a, d = v[e[:, 0]], v[e[:, 1]] - v[e[:, 0]]
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    r = v[inner] - a
    dist = np.linalg.norm(r - np.einsum("ij,ij->i", r, d)[:, None] * d, axis=1)
    return np.asarray(inner)[dist > LINE_TOL]


def _loop_area(p: np.ndarray, normal: np.ndarray) -> float:
    """Signed area of the polygon ``p`` (its corners in order) about ``normal`` (positive:
    counter-clockwise)."""
    return 0.5 * float(np.dot(np.cross(p, np.roll(p, -1, axis=0)).sum(0), normal))


__all__ = ["Brep", "brep_from_mesh"]
