"""From stacked poses and a tree of usable hinges to a :class:`Stacking` (Q_s "derived in linear
time", Sec. 4.4), the root at the tree's centre (the reference node v_r) unless given."""

from __future__ import annotations

from collections.abc import Sequence

from fabkit.kinematics import Pose, folds_from_poses, stacked_corners
from fabkit.stacking.model import Hinge, Stacking
from fabkit.surface.quad import QuadSurface
from fabkit.tree import Tree


def normalise_poses(poses: Sequence[Pose]) -> list[Pose]:
    """Shift every pose so that the lowest cell is (0, 0) and the lowest level 0."""
    x0 = min(p.x for p in poses)
    y0 = min(p.y for p in poses)
    z0 = min(p.z for p in poses)
    return [Pose(p.x - x0, p.y - y0, p.z - z0, p.o, p.f) for p in poses]


def stacking_from_poses(
    surface: QuadSurface,
    poses: Sequence[Pose],
    tree: Tree,
    metrics: dict | None = None,
) -> Stacking:
    """The stacking of ``tree`` in the stacked state ``poses``: names each hinge's fold.

    ``poses`` must already satisfy the rules on every edge (the caller's construction does);
    this only names the folds (rule 5), normalises the poses and fills ``stacked``.
    Cost: O(n).
    """
    if tree.n != surface.n_faces:
        raise ValueError(f"a tree on {tree.n} panels for a model of {surface.n_faces}")
    poses = normalise_poses(poses)
    order = tree.edges()
    folds = folds_from_poses(poses, order)
    hinges = tuple(Hinge(p, c, f) for (p, c), f in zip(order, folds, strict=True))
    return Stacking(surface=surface, root=tree.root, hinges=hinges,
                    stacked=stacked_corners(poses), metrics=dict(metrics or {}))
