"""Partition and path optimisation in one pass: k pile walks in lockstep (Sec. 4.1 + 4.3).

The paper partitions G first and then looks, pile by pile, for the Hamiltonian path that
matches its parent pile best (Eq. 12). Matches need two panels of grid-adjacent piles that
share a mesh edge to sit at the same level, i.e. the two walks must pass the shared boundary
at the same time -- which independent walks rarely do. Here the piles grow together: walker i
owns grid cell i, and at every level each walker claims one unclaimed neighbour of its path's
end, preferring (1) a panel that matches panels already claimed at this level by walkers in
grid-adjacent cells, (2) one next to where such a walker can still step (so that it can match
next), then (3) Warnsdorff's rule over the unclaimed panels (fewest unclaimed neighbours), so
the walks travel side by side like the rails of a ladder. A stuck walk is repaired by Posa
rotations. Each walk's panels are its part (sizes within one of n/k by construction) and the
walk is its Hamiltonian path, so heights are exact. An attempt fails when panels are left that
no walk can reach; the caller then tries another seed or the arc partition.
"""

from __future__ import annotations

from collections.abc import Sequence

import networkx as nx
import numpy as np

from fabkit.stacking.partition import part_sizes
from fabkit.stacking.pathopt import grid_neighbours, grid_order


def lockstep_paths(
    graph: nx.Graph,
    cells: Sequence[tuple[int, int]],
    seed: int = 0,
    start: int | None = None,
) -> list[list[int]] | None:
    """k pile walks covering G, one per grid cell, or None if the walks got stuck.

    A walk is a sequence of pile segments: consecutive panels share a mesh edge except where
    a stuck walk jumped to a new segment (joined to the tree by a bridge, never by a pile
    edge).
    Cost: O(n * deg * k) plus O(h) per rotation.
    """
    n = graph.number_of_nodes()
    k = len(cells)
    rng = np.random.default_rng(seed)
    nb = grid_neighbours(cells)
    adj = {v: sorted(graph[v]) for v in graph.nodes}
    sizes = part_sizes(n, k)
    owner = [-1] * n
    udeg = [len(adj[v]) for v in range(n)]  # unclaimed neighbours
    paths: list[list[int]] = [[] for _ in range(k)]
    pos: list[dict[int, int]] = [{} for _ in range(k)]

    def claim(i: int, v: int) -> None:
        owner[v] = i
        pos[i][v] = len(paths[i])
        paths[i].append(v)
        for u in adj[v]:
            udeg[u] -= 1

    # starts: walker 0 at a seed panel, the others on panels next to their grid neighbours' starts
    s0 = int(rng.integers(n)) if start is None else start
    order = grid_order(nb, 0)
    claim(order[0], s0)
    for i in order[1:]:
        placed = [paths[j][0] for j in nb[i] if paths[j]]
        best, best_key = None, None
        # candidates: unclaimed panels within distance 2 of the placed starts
        cand = set()
        for p in placed or [s0]:
            for u in adj[p]:
                cand.add(u)
                cand.update(adj[u])
        for c in sorted(cand):
            if owner[c] >= 0:
                continue
            key = (sum(1 for p in placed if graph.has_edge(c, p)), -udeg[c], -c)
            if best_key is None or key > best_key:
                best, best_key = c, key
        if best is None:
            free = [v for v in range(n) if owner[v] < 0]
            if not free:
                return None
            best = free[int(rng.integers(len(free)))]
        claim(i, best)

    def level_match(i: int, c: int, x: int) -> int:
        return sum(1 for j in nb[i] if len(paths[j]) > x and graph.has_edge(c, paths[j][x]))

    def potential(i: int, c: int, x: int) -> int:
        total = 0
        for j in nb[i]:
            if len(paths[j]) == x and len(paths[j]) < sizes[j]:
                end = paths[j][-1]
                if any(owner[u] < 0 and u != c and graph.has_edge(u, c) for u in adj[end]):
                    total += 1
        return total

    def rotate(i: int) -> bool:
        path = paths[i]
        end = path[-1]
        opts = [pos[i][u] for u in adj[end] if owner[u] == i and pos[i][u] < len(path) - 2]
        good = [j for j in opts if udeg[path[j + 1]] > 0]
        if not good:
            # two-step search: a rotation whose new end can rotate to a good end
            for j in opts:
                trial = path[: j + 1] + path[j + 1:][::-1]
                e2 = trial[-1]
                p2 = {v: t for t, v in enumerate(trial)}
                o2 = [p2[u] for u in adj[e2] if owner[u] == i and p2[u] < len(trial) - 2]
                if any(udeg[trial[t + 1]] > 0 for t in o2):
                    path[:] = trial
                    for t, v in enumerate(path):
                        pos[i][v] = t
                    return rotate(i)
            return False
        j = max(good)
        path[j + 1:] = path[j + 1:][::-1]
        for t in range(j + 1, len(path)):
            pos[i][path[t]] = t
        return True

    def jump_target(i: int, x: int) -> int | None:
        best, best_key = None, None
        for j in nb[i]:
            for lv in (x, x - 1):
                if 0 <= lv < len(paths[j]):
                    for u in adj[paths[j][lv]]:
                        if owner[u] < 0:
                            key = (lv == x, -udeg[u], -u)
                            if best_key is None or key > best_key:
                                best, best_key = u, key
        if best is not None:
            return best
        free = [v for v in range(n) if owner[v] < 0]
        if not free:
            return None
        return min(free, key=lambda v: (udeg[v], v))

    jumps = [0]
    stuck = [False] * k
    for x in range(1, max(sizes)):
        for i in order:
            if stuck[i] or len(paths[i]) != x or x >= sizes[i]:
                continue
            for _ in range(3):
                end = paths[i][-1]
                free = [u for u in adj[end] if owner[u] < 0]
                if free:
                    break
                if not rotate(i):
                    free = []
                    break
            if not free:
                # Jump: start a new pile segment on an unclaimed panel, preferably one that
                # matches a grid-adjacent walker at this level (its bridge to the tree).
                target = jump_target(i, x)
                if target is None:
                    stuck[i] = True
                    continue
                claim(i, target)
                jumps[0] += 1
                continue
            # a free panel with no other unclaimed neighbour must be taken now or be lost
            lone = [u for u in free if udeg[u] == 0]
            if lone:
                claim(i, lone[0])
                continue
            scored = []
            for c in free:
                scored.append((level_match(i, c, x), potential(i, c, x), -udeg[c],
                               float(rng.random()), c))
            scored.sort(reverse=True)
            claim(i, scored[0][4])
    if any(owner[v] < 0 for v in range(n)) or any(
            len(p) != s for p, s in zip(paths, sizes, strict=True)):
        return None
    return paths

