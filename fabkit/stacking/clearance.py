"""Room for thick hinges in the stacked state: every hinge needs its own slot.

A thick hinge's axis lies on a cell boundary line, mid-gap between two levels (kinematics
.hinge_axes): a 180-degree fold in the gap it crosses, a side fold in the gap above its level
when its axis face is up and in the gap below otherwise (kinematics.hinge_side). Along the
line, a hinge takes the LEFT half of the edge as seen from its parent looking outward across it
(the edge-half rule of fabrication/assembly.py). So a hinge occupies the slot

    (parent's cell x, y;  outward grid direction j;  lower level of its gap)

and two tree hinges in one slot collide in the print (the stacked check finds their knuckles
and pins overlapping): two side folds from one cell across one boundary at levels z and
z + 1 whose axes meet in the gap between, or a side fold and a 180-degree fold of the
parent's pile in the same gap on the same side. Hinges from opposite sides of a boundary take
opposite halves and never meet; two hinges of one pile on one side are a gap apart at least.

Only tree hinges are built, and a side fold's slot depends on which panel is the parent, so
the rule is a constraint on the tree: :func:`clear_tree` grows T_s breadth-first over the
usable hinges and skips any hinge whose slot is taken; the exact ladder keeps its own
construction tree clear too (fabkit.stacking.ladder), a witness that a clear tree exists.

The 3D state has slots too: where two voxels meet only along a model edge the surface keeps
one edge per voxel sheet (the graph's ``ends``), and the hinges of both edges turn about one
line. A hinge there takes the half of the line at the end its edge-half rule gives (the
parent's side from ``faces[a]`` to ``faces[a + 1]``: the end ``faces[a + 1]`` when the parent
faces up in the stack, else ``faces[a]``), its :func:`folded_slot_function`; two tree hinges
in one folded slot interpenetrate when the shape is unfolded (the folded check finds their
knuckles overlapping), so :func:`clear_tree` and :func:`conflicts` keep both kinds of slot.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import networkx as nx

from fabkit.kinematics import Pose, axis_face, folds_from_poses, hinge_side
from fabkit.stacking.hinges import recentred
from fabkit.tree import Tree, adjacency, tree_centre

Slot = tuple[int, int, int, int]


def hinge_slot(parent: Pose, child: Pose, parent_side: int, dihedral: float,
               face: str) -> Slot:
    """The slot (x, y, j, gap) a hinge from ``parent`` (across its side ``parent_side``) to
    ``child`` takes in the stacked state, for the stacking's axis ``face``. Cost: O(1)."""
    j = parent.side_direction(parent_side)
    if parent.z != child.z:
        return (parent.x, parent.y, j, min(parent.z, child.z))
    side = hinge_side("side", face, dihedral, parent.f)
    up = (side == "front") == (parent.f > 0)
    return (parent.x, parent.y, j, parent.z if up else parent.z - 1)


def exact_face(poses: Sequence[Pose], r: int) -> str:
    """The axis face of an exact stacking of gap parity ``r`` with these poses: its 90-degree
    180-degree folds are valleys (front) iff the lower panel of a parity-r gap faces up, i.e.
    iff sigma * (-1)^r = +1 with sigma = f * (-1)^z the same for every panel (EXACTNESS.md 2).
    A tree with no such fold has the face "front" (kinematics.axis_face); :func:`conflicts`
    of the final tree checks that case. Cost: O(1)."""
    p = poses[0]
    sigma = p.f * (-1) ** (p.z % 2)
    return "front" if sigma * (-1) ** r > 0 else "back"


def slot_function(graph: nx.Graph, poses: Sequence[Pose],
                  face: str) -> Callable[[int, int], Slot]:
    """slot(parent, child) of hinges in ``poses`` (see :func:`hinge_slot`)."""

    def slot(p: int, c: int) -> Slot:
        d = graph.edges[p, c]
        return hinge_slot(poses[p], poses[c], d["sides"][p], d["dihedral"], face)

    return slot


def folded_slot_function(graph: nx.Graph,
                         poses: Sequence[Pose]) -> Callable[[int, int], tuple | None]:
    """folded(parent, child): the 3D-state slot (segment, end) of a hinge on a model edge
    that another edge shares (graph ``ends``; see the module text), or None for any other
    hinge. Cost: O(1) per call."""

    def folded(p: int, c: int) -> tuple | None:
        ends = graph.edges[p, c].get("ends")
        if ends is None:
            return None
        start, end = ends[p]
        return (min(start, end), max(start, end), end if poses[p].f > 0 else start)

    return folded


def conflicts(graph: nx.Graph, poses: Sequence[Pose],
              edges: Sequence[tuple[int, int]]) -> list[tuple[tuple[int, int], tuple[int, int]]]:
    """Pairs of tree hinges ((parent, child), (parent, child)) that share a slot, for the
    axis face the tree's own folds give (kinematics.axis_face), or a folded slot
    (:func:`folded_slot_function`). Empty: the hinges all have room. Cost: O(len(edges))."""
    folds = folds_from_poses(poses, edges)
    face = axis_face(graph, [(p, c, f) for (p, c), f in zip(edges, folds, strict=True)])
    slot = slot_function(graph, poses, face)
    folded = folded_slot_function(graph, poses)
    seen: dict = {}
    out = []
    for p, c in edges:
        for s in (slot(p, c), folded(p, c)):
            if s is None:
                continue
            if s in seen:
                out.append((seen[s], (p, c)))
            else:
                seen[s] = (p, c)
    return out


def clear_bfs_tree(n: int, hinges: Sequence[tuple[int, int]], root: int,
                   slot: Callable[[int, int], Slot],
                   folded: Callable[[int, int], tuple | None] | None = None) -> Tree | None:
    """Breadth-first spanning tree of ``hinges`` from ``root`` in which no two hinges share a
    slot, nor a ``folded`` slot (a hinge whose slot is taken is skipped; its child may still
    be reached by another), or None when such a search does not reach every panel.
    Neighbours in id order. Cost: O(n + hinges)."""
    adj = adjacency(n, hinges, sort=True)
    parent = [-1] * n
    seen = [False] * n
    seen[root] = True
    taken: set = set()
    order = [root]
    i = 0
    while i < len(order):
        u = order[i]
        i += 1
        for v in adj[u]:
            if seen[v]:
                continue
            s = slot(u, v)
            f = None if folded is None else folded(u, v)
            if s in taken or (f is not None and f in taken):
                continue
            taken.add(s)
            if f is not None:
                taken.add(f)
            seen[v] = True
            parent[v] = u
            order.append(v)
    return Tree(n, root, tuple(parent)) if len(order) == n else None


def clear_tree(n: int, hinges: Sequence[tuple[int, int]], start: int,
               slot: Callable[[int, int], Slot],
               folded: Callable[[int, int], tuple | None] | None = None) -> Tree | None:
    """T_s with room for every hinge: the clear breadth-first tree (:func:`clear_bfs_tree`,
    with the ``folded`` slots too) re-rooted at its centre (hinges.recentred, as
    hinges.best_tree does), or None when none from ``start`` spans. Cost: O(n) per round."""
    tree = clear_bfs_tree(n, hinges, start, slot, folded)
    if tree is None:
        return None
    return recentred(tree, lambda root: clear_bfs_tree(n, hinges, root, slot, folded))


def clear_exact_tree(graph: nx.Graph, poses: Sequence[Pose],
                     hinges: Sequence[tuple[int, int]], r: int) -> Tree | None:
    """The clear tree of H_exact(r) ``hinges`` (fabkit.stacking.exactness.exact_hinges) of
    the stacked state ``poses``: :func:`clear_tree` from the hinges' centre (from panel 0 when
    they are more than a tree) with both kinds of slot, the stacked one for the axis face of r
    (:func:`exact_face`) and the 3D state's :func:`folded_slot_function`. The one way the
    solver and the doubled piles (fabkit.stacking.doubling) grow an exact tree, so they never
    disagree about a state. Returns None when no such tree spans. Cost: O(n + hinges) per
    root tried (clear_tree)."""
    n = graph.number_of_nodes()
    start = tree_centre(n, hinges) if len(hinges) == n - 1 else 0
    return clear_tree(n, hinges, start, slot_function(graph, poses, exact_face(poses, r)),
                      folded_slot_function(graph, poses))


__all__ = ["Slot", "clear_bfs_tree", "clear_exact_tree", "clear_tree", "conflicts",
           "exact_face", "folded_slot_function", "hinge_slot", "slot_function"]
