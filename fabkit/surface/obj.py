"""OBJ files -> vertices and faces; a quad OBJ -> panels (squares on a grid, one size,
read scale-free). OBJ indices follow the OBJ spec: 1-based, negative = relative to the
vertices defined so far."""

from __future__ import annotations

import math
import re
from collections.abc import Callable

import numpy as np

from fabkit.errors import InputError
from fabkit.parse import parse_int
from fabkit.surface.filetext import INTEGER, decode_text
from fabkit.surface.limits import (
    MAX_COORD,
    MAX_FACE_VERTICES,
    MAX_OBJ_FACES,
    MAX_PANELS,
    MAX_VOXELS,
)
from fabkit.surface.orient import edge_map, face_pieces, orient_consistently, refuse_pieces
from fabkit.surface.quad import QuadSurface

_TOL = 1e-4  # of a panel: axis alignment, equal sizes, landing on the grid
_FACE_LINE = re.compile(rb"^[ \t]*f[ \t]", re.M)


def parse_obj(data: bytes, label: str) -> tuple[list[list[float]], list[list[int]], list[int]]:
    """Return (vertices, faces as 0-based index lists, the line of each face)."""
    count = len(_FACE_LINE.findall(data))  # C speed: refused before any line is parsed
    if count > MAX_OBJ_FACES:
        raise InputError(f"{label}: {count} faces, more than the limit of {MAX_OBJ_FACES} for "
                         f"an OBJ file (and {MAX_PANELS} panels); simplify the mesh")
    text = decode_text(data, label, "an OBJ text file")
    verts: list[list[float]] = []
    faces: list[list[int]] = []
    lines: list[int] = []
    for ln, raw in enumerate(text.splitlines(), 1):
        parts = raw.split("#", 1)[0].split()
        if not parts:
            continue
        key = parts[0]
        if key == "v":
            try:
                xyz = [float(t) for t in parts[1:4]]
            except ValueError:
                xyz = []
            if len(xyz) != 3 or not all(math.isfinite(c) for c in xyz):
                raise InputError(f"{label}: line {ln}: a vertex needs three finite numbers "
                                 f"'v x y z' ({raw.strip()[:40]!r}); fix the line")
            verts.append(xyz)
        elif key == "f":
            if len(parts) < 4:
                raise InputError(f"{label}: line {ln}: a face needs at least three vertices "
                                 f"({raw.strip()[:40]!r}); fix the line")
            if len(parts) - 1 > MAX_FACE_VERTICES:  # refused before any triangulation
                raise InputError(f"{label}: line {ln}: a face of {len(parts) - 1} vertices; "
                                 f"fabkit reads faces of at most {MAX_FACE_VERTICES} (triangles "
                                 "and quads): triangulate the mesh first")
            idx = []
            for tok in parts[1:]:
                head = tok.split("/", 1)[0]
                if not INTEGER.fullmatch(head) or parse_int(head, f"{label}: line {ln}",
                                                         "fix the face's index") == 0:
                    raise InputError(f"{label}: line {ln}: {tok[:20]!r} is not a vertex index "
                                     "(OBJ indices are whole numbers from 1, or negative "
                                     "counting back); fix the line")
                i = parse_int(head, f"{label}: line {ln}")
                if i < 0:
                    i += len(verts)
                    if i < 0:
                        raise InputError(f"{label}: line {ln}: relative index {head} reaches "
                                         f"before the first vertex (only {len(verts)} defined "
                                         "so far); fix the face")
                else:
                    i -= 1
                idx.append(i)
            faces.append(idx)
            lines.append(ln)
            if len(faces) > MAX_VOXELS:
                raise InputError(f"{label}: more than {MAX_VOXELS} faces (line {ln}); "
                                 "simplify the mesh")
    if not faces:
        raise InputError(f"{label}: no faces ('f' lines) in the OBJ file; give a mesh with faces")
    n = len(verts)
    for idx, ln in zip(faces, lines, strict=True):
        for i in idx:
            if i >= n:
                raise InputError(f"{label}: line {ln}: face refers to vertex {i + 1}, but the "
                                 f"file has only {n} vertices; fix the face's indices")
    return verts, faces, lines


def _fmt(p) -> str:
    return "(" + ", ".join(f"{float(c):g}" for c in p) + ")"


def quad_surface(verts: list[list[float]], faces_in: list[list[int]], lines: list[int],
                  nm: str, label: str) -> QuadSurface:
    """A quad OBJ as panels: checks squares, one size, grid, manifold, one piece; orients."""
    if len(faces_in) > MAX_PANELS:
        raise InputError(f"{label}: {len(faces_in)} faces is more than the limit of "
                         f"{MAX_PANELS} panels; give a coarser model")
    V0 = np.array(verts, dtype=float)
    F = np.array(faces_in, dtype=np.int64)

    def where(f: int) -> str:
        return f"the face on line {lines[f]}"

    def refuse_first(bad: np.ndarray, what: Callable[[int], str]) -> None:
        """InputError naming the first face where ``bad`` holds (faces are checked in order)."""
        if bad.any():
            f = int(np.flatnonzero(bad)[0])
            raise InputError(f"{label}: {where(f)} {what(f)}")

    # Scale-free: work on coordinates divided by a power of two (exact) that brings the
    # largest to [1, 2), so that 1e-300 or 1e300 panels are read like unit panels (edge
    # lengths would underflow or overflow); messages show the file's own numbers.
    biggest = float(np.abs(V0[np.unique(F)]).max())
    scale = math.ldexp(1.0, math.frexp(biggest)[1] - 1) if biggest > 0 else 1.0
    V = V0 / scale
    c = V[F]
    with np.errstate(over="ignore", invalid="ignore"):
        d = np.roll(c, -1, axis=1) - c  # (F, 4, 3) edge vectors
        length = np.linalg.norm(d, axis=2)
    if not np.isfinite(length).all():  # e.g. corners at 1e300: the edge lengths overflow
        raise InputError(f"{label}: the coordinates are too large to handle (edge lengths "
                         "overflow); check the file's units")
    refuse_first((length <= 0).any(axis=1), lambda f: (
        f"repeats a corner {_fmt(c[f][0] * scale)}; give four distinct corners"))
    mag = np.abs(d)
    main = mag.argmax(axis=2)  # (F, 4) axis of each edge
    off = np.sort(mag, axis=2)[:, :, 1]  # second-largest component
    def corners(f: int) -> str:
        return " ".join(_fmt(p * scale) for p in c[f])

    refuse_first((off > _TOL * length).any(axis=1), lambda f: (
        f"is not axis-aligned (corners {corners(f)}); fabkit reads quad OBJs as square "
        "panels on a grid (export a triangle mesh, e.g. STL, to voxelize it)"))
    size = length[:, 0]
    square = (main[:, 0] != main[:, 1]) & (main[:, 0] == main[:, 2]) & (main[:, 1] == main[:, 3])
    square &= (np.abs(d[:, 0] + d[:, 2]).max(axis=1) <= _TOL * size)
    square &= (np.abs(d[:, 1] + d[:, 3]).max(axis=1) <= _TOL * size)
    refuse_first(~square, lambda f: (
        f"is not a square with its corners in order (corners {corners(f)}); give square "
        "panels, corners listed around the face"))
    refuse_first(np.abs(length[:, 0] - length[:, 1]) > _TOL * size, lambda f: (
        f"is a rectangle of {length[f, 0] * scale:g} x {length[f, 1] * scale:g}, not a "
        "square; fabkit needs identical square panels (split it into squares)"))
    values, counts = np.unique(np.round(size, 9), return_counts=True)
    unit = float(values[int(counts.argmax())])
    refuse_first((np.abs(length - unit) > _TOL * unit).any(axis=1), lambda f: (
        f"is {length[f, 0] * scale:g} x {length[f, 1] * scale:g} but most faces are "
        f"{unit * scale:g} x {unit * scale:g}; all panels must be squares of one size "
        "(split the larger faces)"))
    used = np.unique(F)
    origin = V[used].min(axis=0)
    q = (V - origin) / unit
    if np.abs(q[used]).max() > MAX_COORD:
        raise InputError(f"{label}: the model spans more than {MAX_COORD} panels of size "
                         f"{unit * scale:g}; the limit is {MAX_COORD} (check the units)")
    grid = np.round(q)
    miss = np.abs(q - grid)[used].max(axis=1)
    if miss.max() > 1e-3:
        k = int(used[int(miss.argmax())])
        raise InputError(f"{label}: vertex {k + 1} at {_fmt(V0[k])} is off the panel grid "
                         f"(panels {unit * scale:g} wide from {_fmt(origin * scale)}); move it "
                         "onto the grid")
    G = grid.astype(np.int64)
    uniq, inverse = np.unique(G[used], axis=0, return_inverse=True)
    remap = np.full(len(V), -1, dtype=np.int64)
    remap[used] = inverse.reshape(-1)
    F2 = remap[F]
    notes: list[str] = []
    merged = len(used) - len(uniq)
    if merged:
        notes.append(f"{merged} duplicate vertices (same position) were merged")
    key = np.sort(F2, axis=1)
    _, first, kinv = np.unique(key, axis=0, return_index=True, return_inverse=True)
    kinv = kinv.reshape(-1)
    dup = np.flatnonzero(first[kinv] != np.arange(len(F2)))
    if len(dup):
        f = int(dup[0])
        raise InputError(f"{label}: {where(f)} is the same square as "
                         f"{where(int(first[kinv[f]]))}; remove one of them")
    edges = edge_map(F2)
    for (u, v), uses in edges.items():
        if len(uses) > 2:
            p = origin + unit * uniq[u]
            r = origin + unit * uniq[v]
            on = ", ".join(str(lines[f]) for f, _ in uses)
            raise InputError(f"{label}: edge {_fmt(p * scale)}-{_fmt(r * scale)} is shared by "
                             f"{len(uses)} "
                             f"faces (lines {on}), not a 2-manifold; every edge may join at "
                             "most two panels (separate the parts that meet there)")
    refuse_pieces(face_pieces(len(F2), edges), label, "keep one piece in the file")
    F3, orient_notes = orient_consistently(uniq, F2, label, describe=where)
    return QuadSurface(nm, uniq, F3, tuple(notes) + orient_notes)

