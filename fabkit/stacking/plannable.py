"""Plannability as a solver constraint (issue 12.3): trees whose piles are not interleaved.

An unfolding plan (fabkit.motion) turns one hinge at a time and carries the hinge's subtree
rigidly about its axis. Where it gets stuck (docs/fabrication-benchmarks.md, the motion
notes: table-154 k=4) is a pile that holds, bottom to top, pieces of different subtrees, each
entering the pile sideways from the next pile by a 90-degree side fold: such a hinge turns one
way only, so the piece must swing through the piece above it or below it.

Inside a pile a tree hinge joins two consecutive levels (a valley or mountain fold), so the
tree cut at its side folds falls into *pile pieces*, runs of consecutive levels of one pile.
A side fold whose mesh edge is flat (dihedral 0, :func:`fabkit.graph.dual_graph`) does not
turn at all in the unfolding (its two panels are coplanar both stacked and in 3D): the two
pieces it joins move as one. So the pieces that can interleave are the ones entered by a
*turning* side fold (dihedral +-90). Their number is the cheap plannability score used
inside the search (:func:`turning_side_folds`, lower is better): the candidate ranking puts
it first (fabkit.stacking.solver) and the final tree choice from the usable hinges avoids
such hinges where another hinge of H closes the same cycle (fabkit.stacking.chaintree, the
``cost`` of a hinge). A caller may rank by another tree score instead (the solver's
``plan_score``): ``fabkit.pipeline`` passes the motion planner's forecast
(fabkit.motion.plannability: stuck hinges, then the swing load), which this package cannot
import (motion sits above the core).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import networkx as nx

from fabkit.kinematics import Pose
from fabkit.surface.quad import QuadSurface
from fabkit.tree import Tree


def turning_side(graph: nx.Graph, poses: Sequence[Pose], u: int, w: int) -> bool:
    """True when mesh edge (u, w) is a side fold in ``poses`` (same level) whose 3D angle is
    not flat (so the unfolding must turn it). Cost: O(1)."""
    return poses[u].z == poses[w].z and graph.edges[u, w]["dihedral"] != 0


def turning_hinges(graph: nx.Graph, poses: Sequence[Pose],
                   hinges: Iterable[tuple[int, int]]) -> frozenset[tuple[int, int]]:
    """The hinges (u < w) of ``hinges`` that are turning side folds: the chain tree's hinge
    cost 1 (every other hinge costs 0). Cost: O(|hinges|)."""
    return frozenset((min(u, w), max(u, w)) for u, w in hinges
                     if turning_side(graph, poses, u, w))


def turning_side_folds(graph: nx.Graph, poses: Sequence[Pose], tree: Tree) -> int:
    """The plannability score of ``tree`` in ``poses``: its pile pieces entered from another
    pile by a turning side fold (one per such tree hinge); 0 when every pile piece is joined
    to the rest by valley, mountain or flat side folds only. Cost: O(n)."""
    return sum(1 for u, w in tree.edges() if turning_side(graph, poses, u, w))


def turning_score(surface: QuadSurface, graph: nx.Graph, poses: Sequence[Pose],
                  tree: Tree) -> int:
    """:func:`turning_side_folds` in the solver's ``plan_score`` form (the surface is not
    needed). Cost: O(n)."""
    del surface  # the form of the solver's plan_score; this score reads the graph only
    return turning_side_folds(graph, poses, tree)


__all__ = ["turning_hinges", "turning_score", "turning_side", "turning_side_folds"]
