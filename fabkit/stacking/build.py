"""From stacked poses and a tree of usable hinges to a :class:`Stacking` (Q_s "derived in linear
time", Sec. 4.4), with the root chosen as the reference node v_r that minimises tree depth."""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence

import networkx as nx
import numpy as np

from fabkit.kinematics import Pose, folds_from_poses, stacked_corners, tree_parents
from fabkit.stacking.model import Hinge, Stacking
from fabkit.surface.quad import QuadSurface


def _bfs_depths(adj: list[list[int]], source: int) -> list[int]:
    depth = [-1] * len(adj)
    depth[source] = 0
    queue = deque([source])
    while queue:
        u = queue.popleft()
        for v in adj[u]:
            if depth[v] < 0:
                depth[v] = depth[u] + 1
                queue.append(v)
    return depth


def choose_root(n: int, edges: Sequence[tuple[int, int]]) -> int:
    """The tree's centre: the panel of least eccentricity (= least tree depth as root).

    Of two centres, the one with the smaller sum of depths (less accumulated position error,
    spec ``position_error``). Cost: O(n) (three breadth-first searches).
    """
    adj: list[list[int]] = [[] for _ in range(n)]
    for u, v in edges:
        adj[u].append(v)
        adj[v].append(u)
    d0 = _bfs_depths(adj, 0)
    a = int(np.argmax(d0))
    da = _bfs_depths(adj, a)
    b = int(np.argmax(da))
    db = _bfs_depths(adj, b)
    ecc = np.maximum(np.array(da), np.array(db))
    centres = np.flatnonzero(ecc == ecc.min()).tolist()
    if len(centres) == 1:
        return int(centres[0])
    return min(centres, key=lambda c: (sum(_bfs_depths(adj, c)), c))


def normalise_poses(poses: Sequence[Pose]) -> list[Pose]:
    """Shift every pose so that the lowest cell is (0, 0) and the lowest level 0."""
    x0 = min(p.x for p in poses)
    y0 = min(p.y for p in poses)
    z0 = min(p.z for p in poses)
    return [Pose(p.x - x0, p.y - y0, p.z - z0, p.o, p.f) for p in poses]


def stacking_from_poses(
    surface: QuadSurface,
    graph: nx.Graph,
    poses: Sequence[Pose],
    edges: Sequence[tuple[int, int]],
    root: int | None = None,
    metrics: dict | None = None,
) -> Stacking:
    """Orient the tree ``edges`` from ``root`` (the centre when None) and derive each fold.

    ``poses`` must already satisfy the rules on every edge (the caller's construction does);
    this only names the folds (rule 5) and fills ``stacked``. Cost: O(n).
    """
    n = surface.n_faces
    if len(edges) != n - 1:
        raise ValueError(f"a tree on {n} panels has {n - 1} hinges, got {len(edges)}")
    poses = normalise_poses(poses)
    r = choose_root(n, edges) if root is None else root
    parent = tree_parents(n, r, edges)
    if any(p == -2 for p in parent):
        raise ValueError("the hinges do not form one connected tree")
    order = sorted((parent[c], c) for c in range(n) if c != r)
    folds = folds_from_poses(poses, order)
    hinges = tuple(Hinge(p, c, f) for (p, c), f in zip(order, folds, strict=True))
    return Stacking(surface=surface, root=r, hinges=hinges, stacked=stacked_corners(poses),
                    metrics=dict(metrics or {}))
