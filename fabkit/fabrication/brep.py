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
class Loops:
    """The faces of a :class:`Brep` as flat arrays: ``normals`` (F, 3) the unit outward
    normal of every face; face f's loops are ``face_loops[f]:face_loops[f + 1]`` (outer loop
    first), loop l's signed edge references ``edges[loop_edges[l]:loop_edges[l + 1]]``."""

    normals: np.ndarray
    face_loops: np.ndarray
    loop_edges: np.ndarray
    edges: np.ndarray

    @classmethod
    def of(cls, faces: list) -> Loops:
        """The arrays of a face list as :attr:`Brep.faces` has it."""
        loops = [lp for _, ls in faces for lp in ls]
        return cls(np.array([f[0] for f in faces], dtype=np.float64).reshape(-1, 3),
                   np.cumsum([0] + [len(ls) for _, ls in faces]).astype(np.int64),
                   np.cumsum([0] + [len(lp) for lp in loops]).astype(np.int64),
                   np.array([e for lp in loops for e in lp], dtype=np.int64))


class Brep:
    """A closed polyhedral B-rep. ``points`` (P, 3): its vertices; ``edges`` (E, 2): vertex
    indices (start, end) of straight edges; ``faces``: per face (unit outward normal (3,),
    loops), each loop a list of signed edge references (e + 1: edge e from start to end,
    -(e + 1): reversed), counter-clockwise about the normal for the outer loop (the first)
    and clockwise for holes. ``loops``: the same faces as flat arrays (:class:`Loops`, what
    the STEP writer reads); either one is given, the other made from it when asked."""

    __slots__ = ("points", "edges", "_faces", "_loops")

    def __init__(self, points: np.ndarray, edges: np.ndarray, faces: list | None = None,
                 loops: Loops | None = None) -> None:
        if (faces is None) == (loops is None):
            raise ValueError("Brep: give faces or loops")
        self.points, self.edges, self._faces, self._loops = points, edges, faces, loops

    @property
    def faces(self) -> list[tuple[np.ndarray, list[list[int]]]]:
        if self._faces is None:
            lp = self._loops
            seq, le, fl = lp.edges.tolist(), lp.loop_edges.tolist(), lp.face_loops.tolist()
            self._faces = [(lp.normals[f], [seq[le[k]:le[k + 1]]
                                            for k in range(fl[f], fl[f + 1])])
                           for f in range(len(lp.normals))]
        return self._faces

    @property
    def loops(self) -> Loops:
        if self._loops is None:
            self._loops = Loops.of(self._faces)
        return self._loops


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
    return breps_from_meshes([(v, t)])[0]


def breps_from_meshes(meshes: list[tuple[np.ndarray, np.ndarray]]) -> list[Brep]:
    """:func:`brep_from_mesh` of every mesh (vertices, triangles) of ``meshes``, worked out
    on all of them at once as one mesh of disjoint pieces and cut apart: every step is per
    triangle, per region or per loop, and every order is by the first triangle or half-edge
    met, so each B-rep is the one its mesh gives alone (the same arrays) at a fraction of the
    numpy calls per part. Cost: O(T log T) for the T triangles of all meshes together."""
    vs = [np.asarray(v, dtype=np.float64).reshape(-1, 3) for v, _ in meshes]
    ts = [np.asarray(t, dtype=np.int64).reshape(-1, 3) for _, t in meshes]
    voff = np.r_[0, np.cumsum([len(v) for v in vs])].astype(np.int64)
    toff = np.r_[0, np.cumsum([len(t) for t in ts])].astype(np.int64)
    v = np.concatenate(vs) if vs else np.zeros((0, 3))
    t = (np.concatenate([t + o for t, o in zip(ts, voff[:-1].tolist(), strict=True)])
         if ts else np.zeros((0, 3), dtype=np.int64))
    points_idx, edges, loops, face_tri = _brep_arrays(v, t)
    n = len(meshes)
    ps = np.searchsorted(points_idx, voff)  # each mesh's points, edges, faces: contiguous
    mesh_of_edge = np.searchsorted(voff, points_idx[edges[:, 0]], side="right") - 1
    es = np.searchsorted(mesh_of_edge, np.arange(n + 1))
    fs = np.searchsorted(face_tri, toff)
    fl, le, seq = loops.face_loops, loops.loop_edges, loops.edges
    out = []
    for i in range(n):
        p0, p1, e0, e1, f0, f1 = (int(x) for x in (ps[i], ps[i + 1], es[i], es[i + 1],
                                                   fs[i], fs[i + 1]))
        l0, l1 = int(fl[f0]), int(fl[f1])
        s0, s1 = int(le[l0]), int(le[l1])
        part = seq[s0:s1]
        out.append(Brep(v[points_idx[p0:p1]], edges[e0:e1] - p0, loops=Loops(
            loops.normals[f0:f1], fl[f0:f1 + 1] - l0, le[l0:l1 + 1] - s0,
            np.where(part > 0, part - e0, part + e0))))
    return out


def _brep_arrays(v: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, Loops,
                                                         np.ndarray]:
    """(the vertices kept, as indices into ``v``, sorted; the edges (E, 2) as positions in
    that list; the faces' :class:`Loops`; each face's first triangle) of the closed mesh
    ``v``, ``t`` (:func:`brep_from_mesh`, before the points are taken out)."""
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
    pos = np.full(3 * nt, -1, dtype=np.int64)
    pos[bh] = np.arange(len(bh))
    succ = pos[nxt[bh]]  # the boundary's next half-edge, as positions in bh (a permutation)
    for _ in range(3):
        seg = _segments(bh, succ, tail, head, kept)
        off = _off_line(v, seg, tail[bh], head[bh])
        if not len(off):
            break
        kept[off] = True  # a vertex off its chain's line stays a corner (near-coplanar faces)
    seg_id, first_pos, last_pos = seg
    first_h, last_h = bh[first_pos], bh[last_pos]
    ns = len(first_pos)
    points_idx = np.unique(tail[first_h])
    back = seg_id[pos[twin[last_h]]]  # the segment along the same edge the other way
    # a segment makes a new edge unless its twin (met first) made it: the twins pair up
    new = np.arange(ns) < back
    edge_no = np.cumsum(new) - 1
    signed = np.where(new, edge_no + 1, -(edge_no[back] + 1))
    edges = np.column_stack([np.searchsorted(points_idx, tail[first_h[new]]),
                             np.searchsorted(points_idx, head[last_h[new]])])
    # loops: segments chained by nxt, each from its least segment, in the order of that one;
    # faces: regions in the order of their first triangle, each with its loops, outer
    # (largest area) first
    lead, step = _cycles(seg_id[succ[last_pos]])
    order = np.lexsort((step, lead))
    starts = np.flatnonzero(step[order] == 0)  # where each loop begins in ``order``
    loop_region = hl[first_h[order[starts]]]
    by_face = np.lexsort((starts, first[loop_region]))  # loops grouped by face, in order
    face_of = loop_region[by_face]
    face_start = np.flatnonzero(np.r_[True, face_of[1:] != face_of[:-1]]).tolist()
    ends = np.r_[starts[1:], ns]
    seq = signed.astype(np.int64)[order]
    # the outer loop (largest area) first in a face of several loops, ties in by_face order
    rank = np.arange(len(by_face))
    multi = np.flatnonzero(np.diff(np.r_[face_start, len(by_face)]) > 1).tolist()
    if multi:
        sums = np.add.reduceat(_cross_rolled(v[tail[first_h[order]]], starts), starts, axis=0)
        bounds = face_start + [len(by_face)]
        for f in multi:
            loops = by_face[bounds[f]:bounds[f + 1]]
            normal = region_normal[first[face_of[bounds[f]]]]
            areas = [0.5 * float(np.dot(sums[k], normal)) for k in loops]
            rank[bounds[f]:bounds[f + 1]] = [bounds[f] + i for i in
                                              sorted(range(len(loops)), key=lambda i: -areas[i])]
    loop_ids = by_face[rank]  # every loop in its face's order
    lengths = (ends - starts)[loop_ids]
    loop_edges = np.r_[0, np.cumsum(lengths)].astype(np.int64)
    take = np.repeat(starts[loop_ids] - loop_edges[:-1], lengths) + np.arange(int(loop_edges[-1]))
    normals = region_normal[first[face_of[face_start]]].reshape(-1, 3)
    loops = Loops(normals, np.r_[face_start, len(by_face)].astype(np.int64), loop_edges,
                  seq[take])
    return (points_idx, edges.astype(np.int64).reshape(-1, 2), loops,
            first[face_of[face_start]].reshape(-1))


def _cycles(follow: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(the least element of every element's cycle of the permutation ``follow``, the steps
    from it to the element along ``follow``). Cost: O(n log n) in numpy (pointer jumping)."""
    n = len(follow)
    lead, jump = np.arange(n), follow.copy()
    while True:  # the least over 2^k steps ahead, k = 0, 1, ...: until it holds still
        nxt = np.minimum(lead, lead[jump])
        if np.array_equal(nxt, lead):
            break
        lead, jump = nxt, jump[jump]
    prev = np.empty(n, dtype=np.int64)
    prev[follow] = np.arange(n)
    done = lead == np.arange(n)
    anc = np.where(done, np.arange(n), prev)
    step = (~done).astype(np.int64)
    while True:
        up = anc != lead
        if not up.any():
            return lead, step
        step = step + np.where(up, step[anc], 0)
        anc = np.where(up, anc[anc], anc)


def _cross_rolled(p: np.ndarray, starts: np.ndarray) -> np.ndarray:
    """p[i] x p[i + 1] for the polygons laid end to end in ``p`` (each from ``starts``,
    its last corner crossed with its first): numpy.cross component by component, so
    a polygon's sum is the floats :func:`numpy.cross` would give."""
    nxt = np.arange(len(p)) + 1
    ends = np.r_[starts[1:], len(p)]
    nxt[ends - 1] = starts
    q = p[nxt]
    cr = np.empty_like(p)
    cr[:, 0] = p[:, 1] * q[:, 2] - p[:, 2] * q[:, 1]
    cr[:, 1] = p[:, 2] * q[:, 0] - p[:, 0] * q[:, 2]
    cr[:, 2] = p[:, 0] * q[:, 1] - p[:, 1] * q[:, 0]
    return cr


def _segments(bh: np.ndarray, succ: np.ndarray, tail: np.ndarray, head: np.ndarray,
              kept: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The boundary (half-edges ``bh``, ascending; ``succ``: the position in ``bh`` of each
    one's next) cut at kept vertices into straight segments, numbered in the order of their
    first half-edge: (the segment of every position, each segment's first and last
    position). A loop with no kept vertex gets all its vertices kept first (``kept`` is
    updated in place). Cost: O(B log B) in numpy (pointer jumping along the loops)."""
    nb = len(bh)
    prev = np.empty(nb, dtype=np.int64)
    prev[succ] = np.arange(nb)
    while True:
        start = kept[tail[bh]]
        anc = np.where(start, np.arange(nb), prev)  # nearest segment start, going back
        for _ in range(max(1, int(nb).bit_length() + 1)):
            up = ~start[anc]
            if not up.any():
                break
            anc = np.where(up, anc[anc], anc)
        loose = ~start[anc]
        if not loose.any():
            break
        kept[tail[bh[loose]]] = True  # closed chains without a corner: every vertex is one
    first_pos = np.flatnonzero(start)
    seg_id = np.cumsum(start)[anc] - 1
    last_pos = np.flatnonzero(kept[head[bh]])  # a segment ends where the next one starts
    last_pos = last_pos[np.argsort(seg_id[last_pos], kind="stable")]
    return seg_id, first_pos, last_pos


def _off_line(v: np.ndarray, seg: tuple[np.ndarray, np.ndarray, np.ndarray],
              tail: np.ndarray, head: np.ndarray) -> np.ndarray:
    """Inner vertices (heads of all but a segment's last half-edge) farther than LINE_TOL
    from the line through their segment's ends (``seg``: :func:`_segments`; ``tail``,
    ``head``: the vertices of the boundary half-edges by position)."""
    seg_id, first_pos, last_pos = seg
    inner_pos = np.ones(len(seg_id), dtype=bool)
    inner_pos[last_pos] = False
    if not inner_pos.any():
        return np.zeros(0, dtype=np.int64)
    s = seg_id[inner_pos]
    inner = head[inner_pos]
    a, d = v[tail[first_pos[s]]], v[head[last_pos[s]]] - v[tail[first_pos[s]]]
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    r = v[inner] - a
    dist = np.linalg.norm(r - np.einsum("ij,ij->i", r, d)[:, None] * d, axis=1)
    return inner[dist > LINE_TOL]


__all__ = ["Brep", "Loops", "brep_from_mesh", "breps_from_meshes"]
