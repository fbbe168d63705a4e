"""Usable hinges H of a stacked state (paper Sec. 2.2 rules as a local test per mesh edge).

Once every panel's pose is fixed, a mesh edge is a usable hinge exactly when its two panels
keep rules 4 and 5 on their own (``../shared/notes/stacking-observations.md`` 1), so any
spanning tree of H is a valid stackable unfolding T_s.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import networkx as nx

from fabkit.kinematics import Pose, child_pose
from fabkit.tree import Tree, adjacency, breadth_first


def hinge_fits(graph: nx.Graph, poses: Sequence[Pose], u: int, w: int) -> bool:
    """True when mesh neighbours u, w can be hinged in their stacked poses (rules 4-5)."""
    pu, pw = poses[u], poses[w]
    sides = graph.edges[u, w]["sides"]
    if pu.z == pw.z:
        fold = "side"
    elif pw.z - pu.z == pu.f:
        fold = "valley"
    elif pw.z - pu.z == -pu.f:
        fold = "mountain"
    else:
        return False
    return child_pose(pu, sides[u], sides[w], fold) == pw


def usable_hinges(graph: nx.Graph, poses: Sequence[Pose]) -> list[tuple[int, int]]:
    """Every mesh edge (u < w) that is a usable hinge in ``poses``. Cost: O(|E|)."""
    return [(u, w) if u < w else (w, u) for u, w in graph.edges if hinge_fits(graph, poses, u, w)]


def bfs_tree(n: int, edges: Sequence[tuple[int, int]], root: int) -> Tree | None:
    """Breadth-first spanning tree of ``edges`` from ``root`` (least depth for that root),
    or None when the edges do not connect all n panels. Neighbours are taken in id order.
    Cost: O(n + edges)."""
    order, parent, _ = breadth_first(adjacency(n, edges, sort=True), root)
    return Tree(n, root, tuple(parent)) if len(order) == n else None


def best_tree(n: int, hinges: Sequence[tuple[int, int]], start: int) -> Tree:
    """T_s: the breadth-first tree of the usable hinges from their centre (the reference node
    v_r, Sec. 4.4); ``hinges`` must connect all n panels. Cost: O(n) per round of
    :func:`recentred`."""
    tree = bfs_tree(n, hinges, start)
    return recentred(tree, lambda root: bfs_tree(n, hinges, root))


def recentred(tree: Tree, grow: Callable[[int], Tree | None]) -> Tree:
    """``tree`` re-rooted at its centre: ``grow(root)`` (a spanning tree from that root, or
    None) is called at the tree's centre until the centre stops moving, the new tree is deeper
    or none spans (at most 4 rounds). Cost: 4 calls of ``grow`` and O(n) each."""
    for _ in range(4):
        c = tree.centre()
        if c == tree.root:
            break
        cand = grow(c)
        if cand is None or cand.depth > tree.depth:
            break
        tree = cand
    return tree
