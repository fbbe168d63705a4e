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
    (exact: manifold3d's box of the placed vertices). Cost: O(vertices)."""
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    for b, tr in zip(asm.bodies, transforms, strict=True):
        box = asm.part(b).transform(np.ascontiguousarray(tr[:3, :4])).bounding_box()
        lo = np.minimum(lo, box[:3])
        hi = np.maximum(hi, box[3:])
    return lo, hi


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
