"""Room for centred hinges (small panels, issue 11.3): one hinge per boundary and gap.

On panels too small for a hinge on its half edge, the hinge takes the middle of its edge
(fabrication.template.Template.centred). The edge-half rule that keeps the hinges of two
piles facing each other across one cell boundary apart (fabkit.stacking.clearance: opposite
halves) then no longer holds: two hinges in the same gap on one boundary, one from each side,
meet in the print (table-154 in 5 piles at 15 mm sls-nylon: 3 such pairs in the solver's
stacking, and the stacked check failed). So for centred hinges a slot is the boundary itself,

    (the two cells of the boundary, lower level of the gap),

whichever side the parent is on. :func:`centred_conflicts` lists the tree hinges that share
one; :func:`centred_clear` keeps a stacking's stacked state (its poses) and grows its tree
again with that stricter slot (clearance.clear_tree over the same usable hinges, H_exact(r)
of either gap parity for an exact stacking, as the solver's own tree search does), so the
result is as exact as the input and every centred hinge has room.
"""

from __future__ import annotations

from collections.abc import Callable

import networkx as nx

from fabkit.kinematics import DIRECTIONS, axis_face, poses_of
from fabkit.stacking.build import stacking_from_poses
from fabkit.stacking.clearance import Slot, clear_tree, exact_face, slot_function
from fabkit.stacking.exactness import exact_hinges, exactness, hanging_side_folds
from fabkit.stacking.hinges import usable_hinges
from fabkit.stacking.model import Stacking
from fabkit.tree import Tree, adjacency, breadth_first, tree_centre

BoundarySlot = tuple[tuple[int, int], tuple[int, int], int]


def boundary_slot(slot: Slot) -> BoundarySlot:
    """The centred hinge's slot of a clearance slot (x, y, j, gap): the cell boundary it lies
    on (its two cells, in order) and the gap. Cost: O(1)."""
    x, y, j, gap = slot
    dx, dy = DIRECTIONS[j]
    a, b = (x, y), (x + dx, y + dy)
    return (min(a, b), max(a, b), gap)


def _slots(graph: nx.Graph, st: Stacking) -> Callable[[int, int], Slot]:
    poses = poses_of(st.stacked)
    face = axis_face(graph, [(h.parent, h.child, h.fold) for h in st.hinges])
    return slot_function(graph, poses, face)


def centred_conflicts(st: Stacking, graph: nx.Graph | None = None
                      ) -> list[tuple[tuple[int, int], tuple[int, int]]]:
    """Pairs of tree hinges ((parent, child), (parent, child)) of ``st`` on one boundary in
    one gap (:func:`boundary_slot`): centred hinges that meet. Cost: O(n)."""
    from fabkit.graph import dual_graph

    g = dual_graph(st.surface) if graph is None else graph
    slot = _slots(g, st)
    seen: dict[BoundarySlot, tuple[int, int]] = {}
    out = []
    for h in st.hinges:
        key = boundary_slot(slot(h.parent, h.child))
        if key in seen:
            out.append((seen[key], (h.parent, h.child)))
        else:
            seen[key] = (h.parent, h.child)
    return out


def centred_clear(st: Stacking, graph: nx.Graph | None = None) -> Stacking | None:
    """``st`` itself when no two of its hinges meet centred (:func:`centred_conflicts`), else
    a stacking of the same stacked state whose tree has one hinge per boundary and gap: the
    clear breadth-first tree (clearance.clear_tree, re-rooted at its centre) of its usable
    hinges -- for an exact ``st`` of H_exact(r) for both gap parities r, with the axis face
    of r, the shallower tree that is exact, has no hanging side fold and no centred conflict
    -- or None when no such tree spans. Metrics are left empty (the caller computes them).
    Deterministic; cost: O(n) per tree grown (a few)."""
    from fabkit.graph import dual_graph

    g = dual_graph(st.surface) if graph is None else graph
    if not centred_conflicts(st, g):
        return st
    poses = poses_of(st.stacked)
    n = st.n
    usable = usable_hinges(g, poses)
    exact = exactness(st, g).exact
    options = ([(exact_hinges(g, poses, usable, r), exact_face(poses, r)) for r in (0, 1)]
               if exact else [(usable, axis_face(g, [(h.parent, h.child, h.fold)
                                                      for h in st.hinges]))])
    best: tuple[tuple[int, int], Stacking] | None = None

    def good(cand: Stacking | None) -> bool:
        return cand is not None and not centred_conflicts(cand, g) and not (
            exact and not exactness(cand, g).exact) and not hanging_side_folds(
                g, poses, cand.tree.edges())

    for hinges, face in options:
        plain = slot_function(g, poses, face)

        def slot(p: int, c: int, plain=plain) -> Slot:
            return boundary_slot(plain(p, c))  # type: ignore[return-value]

        start = tree_centre(n, hinges) if len(hinges) == n - 1 else st.root
        tree: Tree | None = clear_tree(n, hinges, start, slot)
        cand = None if tree is None else stacking_from_poses(st.surface, poses, tree)
        if not good(cand):
            cand = _repaired(st, g, poses, hinges, exact)
        if not good(cand):
            continue
        key = (cand.tree.depth, sum(cand.tree.depths))
        if best is None or key < best[0]:
            best = (key, cand)
    return None if best is None else best[1]


REPAIR_ROUNDS = 64
"""Most hinge swaps :func:`_repaired` makes (each removes at least one centred conflict)."""


def _repaired(st: Stacking, g: nx.Graph, poses, hinges, exact: bool) -> Stacking | None:
    """``st``'s tree with its centred conflicts swapped away one at a time: drop a hinge of a
    conflicting pair (pairs in order) and reconnect its two halves by the first of
    ``hinges`` (id order) whose tree has fewer conflicts and stays exact (when ``st`` is)
    without a hanging side fold; the tree is hung from its centre. None when a conflict
    cannot be swapped away. Cost: O(hinges * n) per swap."""
    n = st.n
    edges = {(min(h.parent, h.child), max(h.parent, h.child)) for h in st.hinges}
    pool = sorted({(min(u, v), max(u, v)) for u, v in hinges})

    def make(es) -> Stacking:
        return stacking_from_poses(st.surface, poses, Tree.from_edges(n, sorted(es)))

    cur = st
    for _ in range(REPAIR_ROUNDS):
        conf = centred_conflicts(cur, g)
        if not conf:
            return cur
        swapped = None
        for drop in [h for pair in conf for h in (pair[1], pair[0])]:
            e0 = (min(drop), max(drop))
            rest = edges - {e0}
            _, _, depth = breadth_first(adjacency(n, sorted(rest)), drop[0])
            for u, v in pool:
                if (u, v) in edges or (depth[u] < 0) == (depth[v] < 0):
                    continue
                cand = make(rest | {(u, v)})
                if len(centred_conflicts(cand, g)) >= len(conf):
                    continue
                if exact and not exactness(cand, g).exact:
                    continue
                if hanging_side_folds(g, poses, cand.tree.edges()):
                    continue
                swapped = (rest | {(u, v)}, cand)
                break
            if swapped:
                break
        if swapped is None:
            return None
        edges, cur = swapped
    return cur if not centred_conflicts(cur, g) else None


__all__ = ["boundary_slot", "centred_clear", "centred_conflicts"]
