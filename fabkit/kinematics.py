"""Kinematics of stacking (paper Sec. 2.3, Eq. 1-6) and of the folded 3D state.

Stacked state. A panel's pose is p = [x, y, z, o, f]: its cell (x, y), its level z, its
orientation o (quarter turns) and its facing f (+1 front up). Vertex i of the panel sits at
cell corner ``CORNERS[(o + f * i) % 4]`` -- the eight symmetries of the square. Corner edge j
runs ``CORNERS[j] -> CORNERS[j + 1]`` and faces ``DIRECTIONS[j]``.

3D state. Every hinge turns its child about the shared mesh edge, directed along the parent's
boundary (parent vertex a -> a + 1); a positive angle folds the child towards the parent's back
(the spec's sign: q = +pi mountain, q = -pi valley). The 3D angle of a hinge is the dual
graph's ``dihedral``; the model itself is the configuration where every hinge is at its
dihedral.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import networkx as nx
import numpy as np

from fabkit.surface.quad import QuadSurface
from fabkit.tree import Tree

CORNERS = ((0, 0), (1, 0), (1, 1), (0, 1))
DIRECTIONS = ((0, -1), (1, 0), (0, 1), (-1, 0))
FOLD_ANGLE = {"valley": -np.pi, "mountain": np.pi, "side": 0.0}


@dataclass(frozen=True)
class Pose:
    """Stacked-state pose p = [x, y, z, o, f] of one panel (Sec. 2.3)."""

    x: int
    y: int
    z: int
    o: int
    f: int

    def corner_index(self, vertex: int) -> int:
        """Cell corner (0..3) that panel vertex ``vertex`` occupies."""
        return (self.o + self.f * vertex) % 4

    def side_direction(self, side: int) -> int:
        """Corner edge j (index into DIRECTIONS) that panel side ``side`` lies on."""
        k0 = self.corner_index(side)
        return k0 if self.f > 0 else (k0 - 1) % 4

    def corners(self) -> np.ndarray:
        """(4, 3) integer positions of the panel's vertices, in face order."""
        out = np.empty((4, 3), dtype=np.int64)
        for i in range(4):
            cx, cy = CORNERS[self.corner_index(i)]
            out[i] = (self.x + cx, self.y + cy, self.z)
        return out


def child_pose(parent: Pose, parent_side: int, child_side: int, fold: str) -> Pose:
    """Stacked pose of a child hinged on ``parent_side`` of the parent (Eq. 1-5).

    With s = q / pi: Eq. 1-2 move the child one cell across the parent's side when s = 0
    (side fold) and keep the cell when s = +-1; Eq. 3 changes the level by -s * f (valley
    puts the child on the parent's front side: level + f); Eq. 5 flips the facing when s = +-1;
    Eq. 4 is solved here in closed form by making the shared edge's two vertices coincide
    (rule 4). Child vertex ``child_side + 1`` is parent vertex ``parent_side``.
    """
    k0 = parent.corner_index(parent_side)
    j = parent.side_direction(parent_side)
    if fold == "side":
        dx, dy = DIRECTIONS[j]
        f = parent.f
        o = ((2 * j - 1 - k0) - f * (child_side + 1)) % 4
        return Pose(parent.x + dx, parent.y + dy, parent.z, o, f)
    if fold not in ("valley", "mountain"):
        raise ValueError(f"unknown fold {fold!r}")
    f = -parent.f
    o = (k0 - f * (child_side + 1)) % 4
    dz = parent.f if fold == "valley" else -parent.f
    return Pose(parent.x, parent.y, parent.z + dz, o, f)


def pose_from_square(corners: np.ndarray) -> Pose | None:
    """Inverse of :meth:`Pose.corners`: the pose of a stacked square, or None if it is not one.

    ``corners`` is (4, 3); it must be a horizontal unit square on the integer grid with its
    corners in cyclic order (spec rule 1).
    """
    c = np.asarray(corners)
    if c.shape != (4, 3) or len(set(c[:, 2].tolist())) != 1:
        return None
    x, y = int(c[:, 0].min()), int(c[:, 1].min())
    z = int(c[0, 2])
    lookup = {CORNERS[k]: k for k in range(4)}
    try:
        ks = [lookup[(int(p[0]) - x, int(p[1]) - y)] for p in c]
    except KeyError:
        return None
    for f in (1, -1):
        o = ks[0]
        if all((o + f * i) % 4 == ks[i] for i in range(4)):
            return Pose(x, y, z, o, f)
    return None


def stack_tree(graph: nx.Graph, tree: Tree, root_pose: Pose) -> list[Pose]:
    """Poses of every panel when ``tree`` (with its folds) is folded from ``root_pose``
    (Eq. 1-5), in breadth-first order from the root.

    Cost: O(n). Raises ValueError if a hinge joins panels that share no mesh edge or the tree
    names no folds.
    """
    if tree.folds is None:
        raise ValueError("the tree names no folds")
    poses: list[Pose] = [root_pose] * tree.n
    for c in tree.order[1:]:
        p = tree.parent[c]
        if not graph.has_edge(p, c):
            raise ValueError(f"panels {p} and {c} share no mesh edge")
        sides = graph.edges[p, c]["sides"]
        poses[c] = child_pose(poses[p], sides[p], sides[c], tree.folds[c])
    return poses


def pile_poses(graph: nx.Graph, path: Sequence[int], pose: Pose, at: int = 0,
               up: bool = True) -> list[Pose]:
    """Poses of ``path`` folded into one pile: ``path[at]`` at ``pose``, every later panel one
    level up (down when not ``up``), every earlier one one level the other way.

    Each fold is the one that moves the child that way (Sec. 2.2 rules 2-3): valley when the
    step goes towards the panel's front (level + facing), else mountain. Consecutive panels
    must share a mesh edge. Returns one pose per panel of ``path``. Cost: O(len(path)).
    """
    out: list[Pose] = [pose] * len(path)
    step = 1 if up else -1
    for t in range(at + 1, len(path)):
        out[t] = _pile_step(graph, path[t - 1], path[t], out[t - 1], step)
    for t in range(at - 1, -1, -1):
        out[t] = _pile_step(graph, path[t + 1], path[t], out[t + 1], -step)
    return out


def _pile_step(graph: nx.Graph, u: int, v: int, pu: Pose, dz: int) -> Pose:
    """Pose of v hinged to u (at ``pu``) one level ``dz`` (+-1) away in the same cell."""
    sides = graph.edges[u, v]["sides"]
    return child_pose(pu, sides[u], sides[v], "valley" if pu.f == dz else "mountain")


def stacked_corners(poses: Sequence[Pose]) -> np.ndarray:
    """(F, 4, 3) stacked vertex positions, in face order (the spec's ``stacked``)."""
    return np.stack([p.corners() for p in poses]) if poses else np.zeros((0, 4, 3), np.int64)


def folds_from_poses(poses: Sequence[Pose], edges: Iterable[tuple[int, int]]) -> list[str]:
    """Back from poses to the stacked fold of each (parent, child) hinge (rule 5)."""
    out = []
    for p, c in edges:
        pp, pc = poses[p], poses[c]
        if pp.z == pc.z:
            out.append("side")
        else:
            out.append("valley" if pc.z - pp.z == pp.f else "mountain")
    return out


def axis_rotations(points: np.ndarray, axes: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """(T, 4, 4) rotations by ``angles`` (T,) about the line through ``points`` along ``axes``
    (right-hand rule; Rodrigues' formula). Cost: O(T)."""
    u = axes / np.linalg.norm(axes, axis=-1, keepdims=True)
    c, s = np.cos(angles), np.sin(angles)
    ux, uy, uz = u[..., 0], u[..., 1], u[..., 2]
    r = np.empty(angles.shape + (3, 3))
    r[..., 0, 0] = c + ux * ux * (1 - c)
    r[..., 0, 1] = ux * uy * (1 - c) - uz * s
    r[..., 0, 2] = ux * uz * (1 - c) + uy * s
    r[..., 1, 0] = uy * ux * (1 - c) + uz * s
    r[..., 1, 1] = c + uy * uy * (1 - c)
    r[..., 1, 2] = uy * uz * (1 - c) - ux * s
    r[..., 2, 0] = uz * ux * (1 - c) - uy * s
    r[..., 2, 1] = uz * uy * (1 - c) + ux * s
    r[..., 2, 2] = c + uz * uz * (1 - c)
    m = np.zeros(angles.shape + (4, 4))
    m[..., :3, :3] = r
    m[..., :3, 3] = points - np.einsum("...ij,...j->...i", r, points)
    m[..., 3, 3] = 1.0
    return m


def fold_out(
    surface: QuadSurface,
    graph: nx.Graph,
    tree: Tree,
    offsets: np.ndarray,
) -> np.ndarray:
    """Rigid transforms of every panel when each hinge sits ``offsets`` away from its 3D angle.

    ``offsets`` is (T, F) radians (the root's column is ignored), T independent
    configurations. Returns (T, F, 4, 4) transforms of the model's panels, the root fixed.
    Offsets of zero give identities (the 3D state); an offset of q - dihedral puts a hinge at
    angle q. Cost: O(T * F).
    """
    n = surface.n_faces
    offsets = np.atleast_2d(np.asarray(offsets, dtype=float))
    t = offsets.shape[0]
    out = np.empty((t, n, 4, 4))
    out[:, tree.root] = np.eye(4)
    v = surface.vertices.astype(float)
    for c in tree.order[1:]:
        p = tree.parent[c]
        a = graph.edges[p, c]["sides"][p]
        f = surface.faces[p]
        point, axis = v[f[a]], v[f[(a + 1) % 4]] - v[f[a]]
        out[:, c] = out[:, p] @ axis_rotations(point, axis, offsets[:, c])
    return out


def hinge_offsets_to(graph: nx.Graph, tree: Tree, angles: dict[int, float]) -> np.ndarray:
    """(F,) offsets from the 3D state that put each child's hinge at ``angles[child]`` radians."""
    off = np.zeros(tree.n)
    for c, p in enumerate(tree.parent):
        if p >= 0:
            off[c] = angles[c] - np.deg2rad(graph.edges[p, c]["dihedral"])
    return off


# --- Thick panels: the stacked state as physical placements and hinge axes ----------------
#
# A panel body is built in its local frame: vertex 0 at the origin, vertex 1 at (s, 0, 0),
# vertex 3 at (0, s, 0), front towards +w; the slab occupies [0, s]^2 x [0, t]. In the stacked
# state cell (x, y) spans [x P + e, x P + e + s] with P = s + 2e, so every hinge axis lies on a
# cell boundary line, e beyond both panels' edges; level z spans [z p, z p + t], p = t + g.
# A 180-degree hinge's axis sits mid-gap between its two levels; a side fold's axis mid-gap
# above or below its level, beyond the stacking's axis face (axis_face). Rotating about such
# an axis by 180 degrees maps one level onto the next, and from the flat state by +-90 degrees
# clears the parent once e >= t + g/2
# (../shared/notes/thick-panels.md).


@dataclass(frozen=True)
class Dimensions:
    """Physical sizes of the stacked state: panel edge s, thickness t, gap g, hinge offset e."""

    edge: float
    thickness: float
    gap: float
    offset: float

    @property
    def pitch(self) -> float:
        """Level spacing p = t + g."""
        return self.thickness + self.gap

    @property
    def cell(self) -> float:
        """Cell spacing P = s + 2e (also the panel spacing of the unfolded 3D state)."""
        return self.edge + 2 * self.offset


@dataclass(frozen=True)
class HingeAxis:
    """A hinge's axis in the stacked state and its two angles (spec sign, radians).

    ``side`` is "front" or "back": the face of both panels beyond which the axis lies, at
    local height t + g/2 (front) or -g/2 (back). ``direction`` runs along the parent's side
    (parent vertex a -> a + 1); turning the child by +angle about it folds the child towards
    the parent's back.
    """

    parent: int
    child: int
    parent_side: int
    child_side: int
    point: np.ndarray
    direction: np.ndarray
    side: str
    stacked_angle: float
    folded_angle: float


def axis_face(graph: nx.Graph, hinges: Sequence[tuple[int, int, str]]) -> str:
    """The stacking's axis face: "front" or "back", the face beyond which its 90-degree
    hinges' axes lie (EXACTNESS.md 1, 4; the offset-panel technique of thick origami).

    It is the fold of the tree's 180-degree hinges whose model dihedral is +-90 degrees
    (valley: front, mountain: back); none: front. A stacking that mixes both is not exact
    (its cut edges miss by about a pitch, the shape check measures it); it gets the face of
    the majority, front on a tie. Cost: O(hinges).
    """
    votes = {"valley": 0, "mountain": 0}
    for p, c, fold in hinges:
        if fold in votes and abs(graph.edges[p, c]["dihedral"]) == 90:
            votes[fold] += 1
    return "back" if votes["mountain"] > votes["valley"] else "front"


def hinge_side(fold: str, face: str, dihedral: float = 90.0, parent_facing: int = 1) -> str:
    """Which face of the panels a hinge's axis lies beyond: a valley fold's on the front, a
    mountain fold's on the back (mid-gap between the two stacked panels); a side fold across a
    90-degree model edge on the stacking's axis ``face`` (see :func:`axis_face`), a flat side
    fold (exact on either face) on the face that is up in the stack (its hinge then prints on
    top of its panels instead of hanging under them)."""
    if fold == "valley":
        return "front"
    if fold == "mountain":
        return "back"
    if abs(dihedral) == 90:
        return face
    return "front" if parent_facing > 0 else "back"


def stacked_frame(pose: Pose, dims: Dimensions) -> np.ndarray:
    """4x4 transform from a panel's local frame to its stacked-state placement."""
    s, e, t = dims.edge, dims.offset, dims.thickness
    c0 = np.array(CORNERS[pose.corner_index(0)], dtype=float)
    c1 = np.array(CORNERS[pose.corner_index(1)], dtype=float)
    c3 = np.array(CORNERS[pose.corner_index(3)], dtype=float)
    m = np.eye(4)
    m[:2, 0] = c1 - c0
    m[:2, 1] = c3 - c0
    m[2, 2] = float(pose.f)
    m[0, 3] = pose.x * dims.cell + e + c0[0] * s
    m[1, 3] = pose.y * dims.cell + e + c0[1] * s
    m[2, 3] = pose.z * dims.pitch + (0.0 if pose.f > 0 else t)
    return m


def poses_of(stacked: np.ndarray) -> list[Pose]:
    """Poses of every stacked square (rule 1); ValueError if one is not a stacked square."""
    out = []
    for i, sq in enumerate(np.asarray(stacked)):
        p = pose_from_square(sq)
        if p is None:
            raise ValueError(f"panel {i} is not a stacked unit square")
        out.append(p)
    return out


def hinge_axes(
    graph: nx.Graph, poses: Sequence[Pose], hinges: Sequence[tuple[int, int, str]],
    dims: Dimensions, face: str | None = None,
) -> list[HingeAxis]:
    """Axis of every hinge (parent, child, fold) in the stacked state, in hinge order.

    180-degree folds: mid-gap between the two levels. Side folds: g/2 beyond the face that
    :func:`hinge_side` gives (for 90-degree edges the axis face ``face``, default
    :func:`axis_face` of the hinges), above their level when that face is up (facing f > 0
    and front, or f < 0 and back), else below. With every
    90-degree hinge on one face the folded state is the model scaled by P, every panel offset
    to one side of the surface (EXACTNESS.md 1). Cost: O(hinges).
    """
    face = face or axis_face(graph, hinges)
    out = []
    for p, c, fold in hinges:
        sides = graph.edges[p, c]["sides"]
        a, b = sides[p], sides[c]
        pp, pc = poses[p], poses[c]
        sq = pp.corners()
        pa, pb = sq[a, :2].astype(float), sq[(a + 1) % 4, :2].astype(float)
        # the shared edge lies on a cell boundary line: map it to the mm grid of cell lines
        point = np.array([pa[0] * dims.cell, pa[1] * dims.cell, 0.0])
        direction = np.array([pb[0] - pa[0], pb[1] - pa[1], 0.0])
        side = hinge_side(fold, face, graph.edges[p, c]["dihedral"], pp.f)
        if fold != "side":
            point[2] = max(pp.z, pc.z) * dims.pitch - dims.gap / 2
        elif (side == "front") == (pp.f > 0):  # the axis face is up
            point[2] = pp.z * dims.pitch + dims.thickness + dims.gap / 2
        else:
            point[2] = pp.z * dims.pitch - dims.gap / 2
        out.append(HingeAxis(p, c, a, b, point, direction, side,
                             float(FOLD_ANGLE[fold]),
                             float(np.deg2rad(graph.edges[p, c]["dihedral"]))))
    return out


def unfold_frames(
    frames: np.ndarray, axes: Sequence[HingeAxis], root: int, t: float
) -> np.ndarray:
    """Placements at fraction ``t`` of the straight unfolding (0 stacked, 1 the 3D state).

    Every hinge turns by t * (folded_angle - stacked_angle) about its axis, the root fixed:
    T_c(t) = T_p(t) T_p(0)^-1 R(axis, angle) T_c(0). ``frames`` are the stacked placements
    (F, 4, 4). Cost: O(F).
    """
    n = len(frames)
    by_child: dict[int, HingeAxis] = {h.child: h for h in axes}
    tree = Tree.from_hinges(n, root, [(h.parent, h.child, None) for h in axes])
    out = np.array(frames, dtype=float, copy=True)
    inv = np.linalg.inv(frames)
    for c in tree.order[1:]:
        h = by_child[c]
        p = h.parent
        angle = t * (h.folded_angle - h.stacked_angle)
        rot = axis_rotations(h.point, h.direction, np.array(angle))
        out[c] = out[p] @ inv[p] @ rot @ frames[c]
    return out
