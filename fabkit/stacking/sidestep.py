"""Exact accordion with side steps: one walk over the panels folded into the pile grid.

The accordion (fabkit.stacking.accordion) folds one Hamiltonian path up pile 1, across to
pile 2 by a side fold, down pile 2, and so on. In an exact stacking (fabkit.stacking.exactness)
a 180-degree step across a 90-degree model corner may only cross a level gap (z, z + 1) with
z of parity r, so where the walk meets a corner at a gap of the wrong parity it steps sideways
into a neighbouring pile with a side fold instead (across a corner only on a level of parity
r, where the hinge's axis face is up: the side-fold rule of fabkit.stacking.exactness), or
takes a flat edge, or turns down. The side step's direction is forced by the panel's pose (a
side fold crosses the shared side, which faces one grid direction), so the walk and its moves
are found together by a depth-first search with backtracking over (next panel, up / down /
side) inside the pile grid and the height limit ceil(n / k) + 1 (paper Sec. 2.3, Eq. 1-5 for
the poses; Sec. 2.5.1 for the accordion).

The walk is itself a spanning tree of hinges that are all exact, so a walk that covers every
panel is an exact stacking; the final tree is then chosen from all of H_exact(r).
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence

import networkx as nx
import numpy as np

from fabkit.graph import facet_labels
from fabkit.kinematics import DIRECTIONS, Pose, child_pose
from fabkit.stacking.walk import dual_tables


def walk_poses(
    graph: nx.Graph,
    cells: Sequence[tuple[int, int]],
    height: int,
    r: int,
    seed: int = 0,
    max_nodes: int = 200_000,
    starts: int = 4,
) -> list[Pose] | None:
    """Poses of a walk over every panel inside ``cells`` x levels [0, height), or None.

    Every 180-degree step of the walk across a 90-degree corner crosses a gap whose lower level
    has parity ``r``; side steps go to grid-adjacent cells; no two panels share a cell and a
    level; each cell holds at most ``height`` panels. ``max_nodes`` bounds the search (moves
    tried, summed over ``starts`` start panels): the result depends on the seed and the
    budget only, never on time. Cost: O(max_nodes * deg).
    """
    n = graph.number_of_nodes()
    if n == 0:
        return []
    tables = dual_tables(graph)
    adj = tables.adj
    cellset = set(cells)
    rng = np.random.default_rng(seed)
    by_degree = sorted(range(n), key=lambda v: (len(adj[v]), v))
    picks = by_degree[: max(1, starts // 2)]
    rest = [v for v in range(n) if v not in picks]
    while len(picks) < starts and rest:
        picks.append(rest.pop(int(rng.integers(len(rest)))))
    budget = max_nodes // max(1, len(picks))
    x0, y0 = min(cells)
    for s in picks:
        out = _search(graph, tables, cellset, height, r, s, Pose(x0, y0, 0, 0, 1), rng, budget)
        if out is not None:
            return out
    return None


def _search(graph, tables, cellset, height, r, start, pose0, rng, budget):
    adj = tables.adj
    n = len(adj)
    poses: list[Pose | None] = [None] * n
    occ: dict[tuple[int, int, int], int] = {}
    count: dict[tuple[int, int], int] = dict.fromkeys(cellset, 0)
    free_deg = [len(a) for a in adj]

    def place(v: int, p: Pose) -> None:
        poses[v] = p
        occ[(p.x, p.y, p.z)] = v
        count[(p.x, p.y)] += 1
        for u in adj[v]:
            free_deg[u] -= 1

    def unplace(v: int) -> None:
        p = poses[v]
        poses[v] = None
        del occ[(p.x, p.y, p.z)]
        count[(p.x, p.y)] -= 1
        for u in adj[v]:
            free_deg[u] += 1

    def slot_free(x: int, y: int, z: int) -> bool:
        return (x, y) in cellset and 0 <= z < height and (x, y, z) not in occ \
            and count[(x, y)] < height

    def slot_degree(x: int, y: int, z: int) -> int:
        total = slot_free(x, y, z + 1) + slot_free(x, y, z - 1)
        for dx, dy in DIRECTIONS:
            total += slot_free(x + dx, y + dy, z)
        return total

    def moves(u: int, came_dz: int) -> list[tuple[int, Pose]]:
        pu = poses[u]
        out = []
        for w in adj[u]:
            if poses[w] is not None:
                continue
            su, sw = tables.sides[(u, w)]
            j = pu.side_direction(su)
            dx, dy = DIRECTIONS[j]
            cand = []
            # a side step across a corner only where the axis face is up (the side-fold
            # rule of fabkit.stacking.exactness: z % 2 == r)
            if slot_free(pu.x + dx, pu.y + dy, pu.z) and (
                    pu.z % 2 == r or not tables.corner(u, w)):
                cand.append((1, child_pose(pu, su, sw, "side")))
            for dz in (1, -1):
                lower = pu.z if dz > 0 else pu.z - 1
                if not slot_free(pu.x, pu.y, pu.z + dz):
                    continue
                if tables.corner(u, w) and lower % 2 != r:
                    continue
                fold = "valley" if dz == pu.f else "mountain"
                cand.append((0 if dz == came_dz else 2, child_pose(pu, su, sw, fold)))
            for pref, p in cand:
                # Warnsdorff on the panels first (a Hamiltonian walk must reach every panel),
                # then the slot with the fewest free neighbours (fill the pile grid tightly),
                # then keep the vertical direction (the accordion).
                out.append(((free_deg[w] - 1, slot_degree(p.x, p.y, p.z), pref,
                             float(rng.random())), w, p))
        out.sort(key=lambda t: t[0])
        return [(w, p) for _, w, p in out]

    place(start, pose0)
    stack = [(start, 1, moves(start, 1), 0)]
    placed = 1
    nodes = 0
    while stack:
        u, dz, opts, i = stack[-1]
        if placed == n:
            return poses
        if i >= len(opts) or nodes >= budget:
            stack.pop()
            if not stack or nodes >= budget:
                return None
            unplace(u)
            placed -= 1
            continue
        stack[-1] = (u, dz, opts, i + 1)
        w, p = opts[i]
        nodes += 1
        place(w, p)
        # a panel with one free neighbour left can only be the walk's last panel, one with
        # none is lost unless the walk stands next to it
        ends = 0
        for x in adj[u]:
            if poses[x] is None and not graph.has_edge(x, w):
                ends += 1 if free_deg[x] <= 1 else 0
                ends += 2 if free_deg[x] == 0 else 0
        if ends > 1:
            unplace(w)
            continue
        placed += 1
        stack.append((w, p.z - poses[u].z, moves(w, p.z - poses[u].z), 0))
    return None


def odd_facets(graph: nx.Graph) -> int:
    """Facets (maximal planar regions: components of the flat dual edges) of odd size."""
    return sum(1 for s in Counter(facet_labels(graph)).values() if s % 2)


def exact_one_pile(surface, graph: nx.Graph, seed: int = 0, max_nodes: int = 200_000):
    """An exact one-pile stacking, or SolverFailed saying why there is none.

    In one pile every visit of the path to a facet is entered and left at steps of parity r,
    so it covers an even number of panels unless it holds one of the path's two ends: more
    than two odd facets make an exact pile impossible (said at once). Otherwise the walk
    search of :func:`walk_poses` on one cell looks for the path. Cost: O(max_nodes * deg).
    """
    from fabkit.errors import SolverFailed
    from fabkit.stacking.build import stacking_from_poses
    from fabkit.stacking.exactness import exact_hinges
    from fabkit.stacking.hinges import best_tree, usable_hinges

    n = surface.n_faces
    odd = odd_facets(graph)
    if odd > 2:
        raise SolverFailed(
            f"{surface.name}: no exact stacking in 1 pile: it has {odd} facets with an odd number "
            "of panels and a pile path has 2 ends (each odd facet needs one); try --piles 2 "
            "or more, or --subdivide 2 (2 x 2 panels make every facet even)")
    for r in (0, 1):
        poses = walk_poses(graph, [(0, 0)], n, r, seed=seed, max_nodes=max_nodes)
        if poses is not None:
            hinges = exact_hinges(graph, poses, usable_hinges(graph, poses), r)
            return stacking_from_poses(surface, poses, best_tree(n, hinges, 0))
    raise SolverFailed(
        f"{surface.name}: no exact stacking in 1 pile: no path with every other step flat "
        f"was found in {max_nodes} moves per parity; try --piles 2 or more")
