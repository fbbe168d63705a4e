"""Topology checks and orientation repair of quad meshes read from files.

Used by :mod:`fabkit.surface.readers` on quad OBJ files, whose faces may come in any winding.

Repair rule (orientation): the winding of every face is propagated from face 0 across shared
edges (breadth first, in face and side order), flipping each neighbour that runs the shared
edge in the same direction, so that every edge is run in opposite directions by its two faces.
Then the whole surface gets one global side:

- closed surface (no boundary edge): fronts outward, i.e. positive signed volume;
- open surface: the sum of the face normals points along the positive direction of its
  largest axis (ties: z before y before x), so a flat panel or a bottomless terrain faces up;
  if the normals cancel (an open tube), fronts point away from the face centroid; if that
  cancels too, face 0 keeps the winding it has in the file.

A face whose required winding contradicts itself (a Moebius strip) is refused as
non-orientable. Cost of everything here: O(F).
"""

from __future__ import annotations

from collections import deque

import numpy as np

from fabkit.errors import InputError
from fabkit.unionfind import DisjointSets

EdgeMap = dict[tuple[int, int], list[tuple[int, int]]]


def edge_map(faces: np.ndarray) -> EdgeMap:
    """Return undirected edge (lo, hi) -> [(face, side), ...]; side a runs faces[a]->faces[a+1]."""
    out: EdgeMap = {}
    for fi, f in enumerate(np.asarray(faces).tolist()):
        for a in range(4):
            u, v = f[a], f[(a + 1) % 4]
            out.setdefault((u, v) if u < v else (v, u), []).append((fi, a))
    return out


def face_pieces(n_faces: int, edges: EdgeMap) -> list[list[int]]:
    """Faces grouped by edge-connectivity, as sorted lists, largest first. Cost: O(F)."""
    sets = DisjointSets(n_faces)
    for uses in edges.values():
        for f, _ in uses[1:]:
            sets.union(uses[0][0], f)
    groups: dict[int, list[int]] = {}
    for f in range(n_faces):
        groups.setdefault(sets.find(f), []).append(f)
    pieces = sorted(groups.values(), key=lambda g: (-len(g), g[0]))
    return pieces


def flip_faces(faces: np.ndarray, which: np.ndarray) -> np.ndarray:
    """Copy of ``faces`` with the rows in boolean mask ``which`` reversed (v0 kept first)."""
    out = np.array(faces, dtype=np.int64, copy=True)
    out[which] = out[which][:, [0, 3, 2, 1]]
    return out


def signed_volume6(vertices: np.ndarray, faces: np.ndarray) -> int:
    """Six times the signed volume enclosed by the quads (exact for integer vertices)."""
    v = np.asarray(vertices, dtype=np.int64)
    c = v[np.asarray(faces, dtype=np.int64)]
    t1 = np.einsum("ij,ij->i", c[:, 0], np.cross(c[:, 1], c[:, 2]))
    t2 = np.einsum("ij,ij->i", c[:, 0], np.cross(c[:, 2], c[:, 3]))
    return int(t1.sum() + t2.sum())


def _normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    c = np.asarray(vertices, dtype=np.int64)[faces]
    return np.cross(c[:, 1] - c[:, 0], c[:, 3] - c[:, 0])


def orient_consistently(
    vertices: np.ndarray,
    faces: np.ndarray,
    label: str,
    describe=lambda f: f"face {f}",
) -> tuple[np.ndarray, tuple[str, ...]]:
    """Return (faces with one consistent, globally chosen winding, notes of what was changed).

    Implements the module's repair rule. ``faces`` must be one edge-connected piece in which
    every edge lies on at most two faces. ``describe(face)`` names a face in error messages
    (for example by its line in the file). Raises :class:`InputError` if non-orientable.
    """
    faces = np.asarray(faces, dtype=np.int64)
    n = len(faces)
    edges = edge_map(faces)
    neighbours: list[list[tuple[int, bool, tuple[int, int]]]] = [[] for _ in range(n)]
    for key, uses in edges.items():
        if len(uses) == 2:
            (f, a), (g, b) = uses
            same = bool(faces[f][a] == faces[g][b])
            neighbours[f].append((g, same, key))
            neighbours[g].append((f, same, key))
    flip = np.zeros(n, dtype=bool)
    seen = np.zeros(n, dtype=bool)
    for start in range(n):
        if seen[start]:
            continue
        seen[start] = True
        queue = deque([start])
        while queue:
            f = queue.popleft()
            for g, same, key in neighbours[f]:
                want = bool(flip[f] ^ same)
                if not seen[g]:
                    seen[g] = True
                    flip[g] = want
                    queue.append(g)
                elif flip[g] != want:
                    p, q = (np.asarray(vertices)[k].tolist() for k in key)
                    raise InputError(
                        f"{label}: the surface is not orientable ({describe(f)} and "
                        f"{describe(g)} cannot agree on a front side across edge {p}-{q}, "
                        "as on a Moebius strip); give a two-sided surface"
                    )
    notes: list[str] = []
    n_flipped = int(flip.sum())
    if n_flipped > n // 2:  # keep the file's majority winding before the global choice
        flip = ~flip
        n_flipped = n - n_flipped
    out = flip_faces(faces, flip)
    if n_flipped:
        notes.append(f"{n_flipped} of {n} faces were flipped to make the orientation consistent "
                     "(propagated across shared edges)")
    closed = all(len(uses) == 2 for uses in edges.values())
    reverse = False
    if closed:
        reverse = signed_volume6(vertices, out) < 0
        reason = "fronts outward (positive signed volume)"
    else:
        normals = _normals(vertices, out)
        total = normals.sum(axis=0)
        if total.any():
            axis = max((2, 1, 0), key=lambda ax: abs(int(total[ax])))
            reverse = total[axis] < 0
            reason = f"fronts toward +{'xyz'[axis]} (the open surface's mean normal)"
        else:
            corners = np.asarray(vertices, dtype=np.int64)[out].sum(axis=1)  # 4 x centres
            s = int(np.einsum("ij,ij->", corners, normals))
            reverse = s < 0
            reason = "fronts away from the centroid"
    if reverse:
        out = flip_faces(out, np.ones(n, dtype=bool))
        notes.append(f"all faces were reversed so that the {reason}")
    return out, tuple(notes)


def refuse_pieces(pieces: list[list[int]], label: str, advice: str) -> None:
    if len(pieces) <= 1:
        return
    sizes = [len(p) for p in pieces]
    shown = ", ".join(str(s) for s in sizes[:8]) + (", ..." if len(sizes) > 8 else "")
    raise InputError(f"{label}: {len(pieces)} disconnected pieces (faces: {shown}); fabkit folds "
                     f"one connected surface: {advice}")
