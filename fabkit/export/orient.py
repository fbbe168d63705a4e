"""The folded (3D) state in the input's own orientation, standing on the bed.

The unfolding keeps the root panel where the stacked state put it, so the folded shape comes
out turned however the root's face happened to lie in the input. :func:`folded_placement`
finds the rotation that takes the folded panels back to the input's axes (up stays up) and
puts the shape on the bed at z = 0.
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


def _face_frames(verts: np.ndarray, faces: np.ndarray) -> np.ndarray:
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
    b = _face_frames(verts, faces)
    a = asm.panel_frames(1.0)[:, :3, :3]
    m = (b @ np.transpose(a, (0, 2, 1))).sum(axis=0)
    u, _, vt = np.linalg.svd(m)
    d = np.sign(np.linalg.det(u @ vt)) or 1.0
    return _snap(u @ np.diag([1.0, 1.0, d]) @ vt)


def placed_bounds(asm: Assembly, transforms: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi) corners of the axis-aligned box around every body placed by ``transforms``
    (exact: manifold3d's box of the placed vertices). Cost: O(vertices)."""
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    for b, tr in zip(asm.bodies, transforms, strict=True):
        box = asm.part(b).transform(np.ascontiguousarray(tr[:3, :4])).bounding_box()
        lo = np.minimum(lo, box[:3])
        hi = np.maximum(hi, box[3:])
    return lo, hi


def folded_placement(asm: Assembly) -> np.ndarray:
    """(B, 4, 4) transforms of every body in the folded state, turned to the input's
    orientation and moved onto the bed (lowest point at z = 0, bounding box from x = y = 0).
    Cost: O(vertices)."""
    m = np.eye(4)
    m[:3, :3] = input_rotation(asm)
    fold = m @ asm.transforms(1.0)
    lo, _ = placed_bounds(asm, fold)
    shift = np.eye(4)
    shift[:3, 3] = -lo
    return shift @ fold
