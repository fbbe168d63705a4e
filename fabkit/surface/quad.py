"""The one surface type of fabkit: a quad mesh of unit axis-aligned squares.

A :class:`QuadSurface` has integer vertices and faces of four vertex indices, counter-clockwise
seen from the front (the outside of a closed surface; one consistent side of an open one).
The panel id is the face's index. Every mesh edge belongs to one or two faces, and two faces
that share an edge run it in opposite directions (paper Sec. 2.1, spec "Fields").
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from fabkit.errors import InputError


@dataclass(frozen=True, eq=False)
class QuadSurface:
    """Unit-square quad mesh.

    Attributes:
        name: model name (a built-in name, or the input file's stem).
        vertices: (V, 3) int64 corner coordinates.
        faces: (F, 4) int64 vertex indices, counter-clockwise seen from the front.
        notes: repairs applied while reading (one short line each), for the run summary.
        origin: how it was read, for a rerunnable command line: {"source", "pitch",
            "resolution"} (set by ``fabkit.load``; empty for surfaces made in code).
    """

    name: str
    vertices: np.ndarray
    faces: np.ndarray
    notes: tuple[str, ...] = field(default=())
    origin: dict = field(default_factory=dict, compare=False, repr=False)

    def __post_init__(self) -> None:
        verts = np.asarray(self.vertices, dtype=np.int64).reshape(-1, 3)
        object.__setattr__(self, "vertices", verts)
        object.__setattr__(self, "faces", np.asarray(self.faces, dtype=np.int64).reshape(-1, 4))

    @property
    def n_faces(self) -> int:
        return int(len(self.faces))

    def corners(self) -> np.ndarray:
        """(F, 4, 3) vertex coordinates of every face, in face order."""
        return self.vertices[self.faces]

    def centers(self) -> np.ndarray:
        """(F, 3) float face centres."""
        return self.corners().mean(axis=1)

    def normals(self) -> np.ndarray:
        """(F, 3) int unit front normals (right-hand rule on the vertex order)."""
        c = self.corners()
        n = np.cross(c[:, 1] - c[:, 0], c[:, 3] - c[:, 0])
        return n.astype(np.int64)

    def extents(self) -> np.ndarray:
        """(3,) extent of the vertices along x, y, z (W_m, D_m, H_m of Eq. 7-8)."""
        if len(self.vertices) == 0:
            return np.zeros(3)
        return (self.vertices.max(axis=0) - self.vertices.min(axis=0)).astype(float)

    def edge_faces(self) -> dict[tuple[int, int], list[tuple[int, int]]]:
        """Map edge (lo, hi) -> list of (face, side); side a runs faces[a] -> faces[a + 1]."""
        out: dict[tuple[int, int], list[tuple[int, int]]] = {}
        for fi, f in enumerate(self.faces.tolist()):
            for a in range(4):
                u, v = f[a], f[(a + 1) % 4]
                key = (u, v) if u < v else (v, u)
                out.setdefault(key, []).append((fi, a))
        return out


def validate(surface: QuadSurface) -> None:
    """Raise :class:`InputError` naming the first face or edge that breaks the spec's rules.

    Checks: at least one face; every face an axis-aligned unit square with distinct corners;
    every edge on one or two faces; two faces on an edge run it in opposite directions.
    Cost: O(F).
    """
    if surface.n_faces == 0:
        raise InputError(f"{surface.name}: the surface has no faces; give a model with panels")
    if surface.faces.min() < 0 or surface.faces.max() >= len(surface.vertices):
        raise InputError(f"{surface.name}: a face refers to a vertex that does not exist")
    c = surface.corners()
    d = np.roll(c, -1, axis=1) - c  # (F,4,3) edge vectors
    length = np.abs(d).sum(axis=2)
    axis_count = (d != 0).sum(axis=2)
    n = np.cross(d[:, 0], d[:, 1])
    bad = (length != 1).any(axis=1) | (axis_count != 1).any(axis=1)
    bad |= (np.abs(n).sum(axis=1) != 1)
    bad |= (d[:, 0] + d[:, 2] != 0).any(axis=1) | (d[:, 1] + d[:, 3] != 0).any(axis=1)
    if bad.any():
        fi = int(np.flatnonzero(bad)[0])
        raise InputError(
            f"{surface.name}: face {fi} is not an axis-aligned unit square "
            f"(corners {c[fi].tolist()}); fabkit needs identical square panels"
        )
    for (u, v), uses in surface.edge_faces().items():
        if len(uses) > 2:
            raise InputError(
                f"{surface.name}: edge {surface.vertices[u].tolist()}-"
                f"{surface.vertices[v].tolist()} "
                f"is shared by {len(uses)} faces (not a 2-manifold); separate the pieces there"
            )
        if len(uses) == 2:
            (f0, a0), (f1, a1) = uses
            if surface.faces[f0][a0] == surface.faces[f1][a1]:
                raise InputError(
                    f"{surface.name}: faces {f0} and {f1} run their shared edge in the same "
                    "direction (inconsistent orientation); flip one of them"
                )
