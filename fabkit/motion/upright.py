"""Where the unfolding ends: the shape in the input's own orientation, up staying up.

The unfolding (``fabkit.unfold/1``) keeps its root panel where the print put it and turns
everything else about the hinges, so the shape it ends in is placed by the root's stacked
pose. Rooted on the stacking's root that is whatever the root's face happened to be in the
input (upside down, on its side). :func:`unfold_root` roots it instead on a panel whose
stacked pose differs from its pose in the input by a turn about the vertical only (a face of
the input that is horizontal and lies the same way up in the print): the shape then ends
standing as the input stands, and the last frame *is* the folded files (folded.3mf, .stl,
.step; unfold-format.md: no rigid fit in between). Among those panels it prefers no turn at
all (then the shape is the input's, moved), then half a turn, then a quarter; then the one
whose shape stands nearest the bed without going under it (a floor panel printed low).
"""

from __future__ import annotations

import numpy as np

from fabkit.fabrication.assembly import Assembly


def _snap(r: np.ndarray, tol: float = 1e-2) -> np.ndarray:
    """r rounded to the signed permutation matrix it is within ``tol`` of (voxel models fold
    back exactly onto the axes; rounding keeps their faces exactly level), else r."""
    q = np.round(r)
    ok = (np.abs(r - q).max() < tol and np.all(np.abs(q).sum(axis=0) == 1)
          and np.all(np.abs(q).sum(axis=1) == 1))
    return q if ok else r


def face_frames(verts: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(F, 3, 3) orthonormal frames of the input's quads, columns (vertex 0 -> 1, vertex
    0 -> 3 made orthogonal, normal by the right-hand rule): the panel's local axes."""
    q = verts[faces]
    a = q[:, 1] - q[:, 0]
    b = q[:, 3] - q[:, 0]
    a /= np.linalg.norm(a, axis=1, keepdims=True)
    n = np.cross(a, b)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    return np.stack([a, np.cross(n, a), n], axis=2)


def input_rotation(asm: Assembly) -> np.ndarray:
    """3x3 proper rotation R taking the folded state (t = 1) to the input's orientation.

    Every panel's local frame is its face's frame in the input (local vertex k is the face's
    vertex k, front = the right-hand normal), so each panel i gives R_i = B_i A_i^T (B: the
    face's axes in the input, A: the panel's axes folded); R is their chordal mean (the
    rotation nearest to sum R_i, by SVD), exact when the folded state has every 3D angle right
    (voxel models) and a least-squares fit for bent quads. Cost: O(F).
    """
    st = asm.stacking
    verts = np.asarray(st.surface.vertices, dtype=float)
    faces = np.asarray(st.surface.faces)
    b = face_frames(verts, faces)
    a = asm.panel_frames(1.0)[:, :3, :3]
    m = (b @ np.transpose(a, (0, 2, 1))).sum(axis=0)
    u, _, vt = np.linalg.svd(m)
    d = np.sign(np.linalg.det(u @ vt)) or 1.0
    return _snap(u @ np.diag([1.0, 1.0, d]) @ vt)


def _turn_class(z: np.ndarray, tol: float = 1e-6) -> int:
    """0: z is the identity, 1: half a turn about the vertical, 2: a quarter turn, 3: any
    other turn about the vertical, 4: not a turn about the vertical (up does not stay up)."""
    if abs(z[2, 2] - 1.0) > tol or np.abs(z[:2, 2]).max() > tol:
        return 4
    if np.abs(z - np.eye(3)).max() < tol:
        return 0
    if abs(z[0, 0] + 1.0) < tol and abs(z[1, 1] + 1.0) < tol:
        return 1
    if abs(z[0, 0]) < tol and abs(z[1, 1]) < tol:
        return 2
    return 3


def unfold_root(asm: Assembly) -> int:
    """The panel the unfolding keeps fixed (module doc): a panel whose stacked pose is its
    input pose turned about the vertical, the least turn first, then the shape standing
    nearest the bed (lowest panel corner at z >= -1e-6 first, then the lowest), then the
    lowest level, then the panel number. Without any such panel (up cannot stay up), the
    panel with the least tilt. Deterministic; cost O(F C) float operations (F panels, C of
    them with the least turn or tilt) in matrix products of 256 panels at a time."""
    st = asm.stacking
    stacked = asm.panel_frames(0.0)
    folded = asm.panel_frames(1.0)
    r_in = input_rotation(asm)
    zs = stacked[:, :3, :3] @ np.transpose(folded[:, :3, :3], (0, 2, 1)) @ r_in.T
    zs = np.array([_snap(z) for z in zs])
    # corners of every panel's slab in its own frame (the bodies' bulk)
    s, t = asm.builder.s, asm.builder.t
    corners = np.array([[x, y, w, 1.0] for x in (0.0, s) for y in (0.0, s) for w in (0.0, t)])
    world = (folded @ corners.T)[:, :3, :].transpose(1, 0, 2).reshape(3, -1)  # (3, 8F)
    turns = [_turn_class(z) for z in zs]
    tilts = [0.0 if c < 4 else round(float(np.arccos(np.clip(z[2, 2], -1.0, 1.0))), 6)
             for c, z in zip(turns, zs, strict=True)]
    first = min(zip(turns, tilts, strict=True))  # the key's first two terms: only these
    cand = np.array([i for i in range(st.n) if (turns[i], tilts[i]) == first])
    height = (stacked[cand] @ np.linalg.inv(folded[cand]))[:, 2, :]  # their anchors' z rows
    lows = np.concatenate([(h[:, :3] @ world + h[:, 3:]).min(axis=1)  # 256 anchors at once
                           for h in np.array_split(height, max(1, -(-len(cand) // 256)))])
    best = None
    for i, low in zip(cand.tolist(), lows.tolist(), strict=True):
        key = (first[0], first[1], low < -1e-6, round(abs(low), 6), asm.poses[i].z, i)
        if best is None or key < best[0]:
            best = (key, i)
    return int(best[1])


def folded_transforms(asm: Assembly, root: int | None = None) -> np.ndarray:
    """(B, 4, 4) every body in the shape as the unfolding rooted on ``root`` (default
    :func:`unfold_root`) ends it: the 3D state moved rigidly so that the root panel lies
    where the print has it. Cost: O(B)."""
    r = unfold_root(asm) if root is None else root
    anchor = asm.panel_frames(0.0)[r] @ np.linalg.inv(asm.panel_frames(1.0)[r])
    return anchor @ asm.transforms(1.0)
