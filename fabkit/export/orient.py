"""The folded files' placement: where the unfolding ends, upright (fabkit.motion.upright).

:func:`folded_placement` is the placement folded.3mf, folded.stl and folded.step get: the last
frame of unfold.json exactly (unfold-format.md), the unfolding rooted on a panel that keeps the
input's up direction. :func:`input_placement` is the shape in the input's own axes, on the bed
(lowest point at z = 0, box from x = y = 0): the axes the shape's size is given in.
"""

from __future__ import annotations

import numpy as np

from fabkit.fabrication.assembly import Assembly
from fabkit.motion.upright import folded_transforms, input_rotation


def placed_bounds(asm: Assembly, transforms: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi) corners of the axis-aligned box around every body placed by ``transforms``
    (exact: manifold3d's box of the placed vertices, taken on each part's convex hull, whose
    vertices are the part's own that can be extreme). Cost: O(hull vertices) per body."""
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    hulls = part_hulls(asm)
    for b, tr in zip(asm.bodies, transforms, strict=True):
        box = hulls.get(b.part).transform(np.ascontiguousarray(tr[:3, :4])).bounding_box()
        lo = np.minimum(lo, box[:3])
        hi = np.maximum(hi, box[3:])
    return lo, hi


class _Hulls:
    """Convex hulls of the assembly's parts, one per distinct part; a numbered panel shares
    its body's (PartBuilder.bracket) when the body less the whole label region has the same
    hull (the digits then lie inside it)."""

    def __init__(self, builder) -> None:
        self.builder = builder
        self.hulls: dict = {}

    def get(self, key):
        k = repr(key)
        got = self.hulls.get(k)
        if got is None:
            br = self.builder.bracket(key)
            if br is not None:
                outer, inner = (self.get(q) for q in br)
                if _same_points(outer, inner):
                    got = outer
            if got is None:
                got = self.builder.part(key).hull()
            self.hulls[k] = got
        return got


def _same_points(a, b) -> bool:
    pa = np.asarray(a.to_mesh64().vert_properties, dtype=np.float64)[:, :3]
    pb = np.asarray(b.to_mesh64().vert_properties, dtype=np.float64)[:, :3]
    return pa.shape == pb.shape and np.array_equal(pa[np.lexsort(pa.T)], pb[np.lexsort(pb.T)])


def part_hulls(asm: Assembly) -> _Hulls:
    """The parts' convex hulls (:class:`_Hulls`), kept on the assembly."""
    got = getattr(asm, "_hulls", None)
    if got is None or got.builder is not asm.builder:
        got = _Hulls(asm.builder)
        asm._hulls = got
    return got


def folded_placement(asm: Assembly) -> np.ndarray:
    """(B, 4, 4) transforms of every body in the folded files: where the unfolding of
    unfold.json ends (:func:`fabkit.motion.upright.folded_transforms`: the input's up kept,
    turned about the vertical only if no panel allows otherwise). Cost: O(F^2) small."""
    return folded_transforms(asm)


def input_placement(asm: Assembly) -> np.ndarray:
    """(B, 4, 4) transforms of every body in the folded state, turned to the input's axes
    and moved onto the bed (lowest point at z = 0, bounding box from x = y = 0): the shape's
    size in the input's axes. Cost: O(vertices)."""
    m = np.eye(4)
    m[:3, :3] = input_rotation(asm)
    fold = m @ asm.transforms(1.0)
    lo, _ = placed_bounds(asm, fold)
    shift = np.eye(4)
    shift[:3, 3] = -lo
    return shift @ fold
