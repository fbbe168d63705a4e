"""Hamiltonian path optimisation of every pile (paper Sec. 4.3, Eq. 11-12).

Eq. 12 asks, for each pile, for the Hamiltonian path of its part that maximises the matches
f_match(x) = 1 when the panels of two neighbouring piles at the same height x share a mesh
edge. The paper solved it pile by pile against a fixed parent path (brute force or a TSP
heuristic). Here all piles are built together, one level at a time (a "zipper"): at level x
each pile extends its path to the free neighbour that matches the most panels already placed
at level x in grid-adjacent piles, else by Warnsdorff's rule (fewest free neighbours, then the
one nearest a neighbouring pile's part, to keep walks along the shared boundaries where the
matches are); a stuck path is repaired by a Posa rotation. Heights equal the part sizes.
"""

from __future__ import annotations

from collections.abc import Sequence

import networkx as nx
import numpy as np


def grid_neighbours(cells: Sequence[tuple[int, int]]) -> list[list[int]]:
    """For every pile, the piles in the four neighbouring grid cells."""
    where = {c: i for i, c in enumerate(cells)}
    out = []
    for x, y in cells:
        out.append(sorted(where[c] for c in ((x + 1, y), (x - 1, y), (x, y + 1), (x, y - 1))
                          if c in where))
    return out


def grid_order(nb: Sequence[Sequence[int]], start: int) -> list[int]:
    """Piles in breadth-first order over the grid from ``start``; unreachable ones last."""
    order, seen = [start], {start}
    for i in order:
        for j in nb[i]:
            if j not in seen:
                seen.add(j)
                order.append(j)
    return order + [i for i in range(len(nb)) if i not in seen]


def count_matches(graph: nx.Graph, paths: Sequence[Sequence[int]],
                  cells: Sequence[tuple[int, int]]) -> int:
    """Sum over grid-adjacent pile pairs of sum_x f_match(x) (Eq. 11). Cost: O(k * h)."""
    nb = grid_neighbours(cells)
    total = 0
    for i, pi in enumerate(paths):
        for j in nb[i]:
            if j > i:
                pj = paths[j]
                total += sum(1 for x in range(min(len(pi), len(pj)))
                             if graph.has_edge(pi[x], pj[x]))
    return total


def zipper_paths(
    graph: nx.Graph,
    arcs: Sequence[Sequence[int]],
    cells: Sequence[tuple[int, int]],
    seed: int = 0,
    max_rotations: int | None = None,
) -> list[list[int]]:
    """One Hamiltonian path per part, built level by level to maximise Eq. 12 matches.

    ``arcs[i]`` is part i (a known Hamiltonian path of it, kept as the fallback when the
    zipper gets stuck past ``max_rotations``). Returns the paths, bottom first.
    Cost: O(n * deg) plus O(h) per rotation.
    """
    k = len(arcs)
    rng = np.random.default_rng(seed)
    part_of: dict[int, int] = {}
    for i, arc in enumerate(arcs):
        for v in arc:
            part_of[v] = i
    nb = grid_neighbours(cells)
    # mesh adjacency as plain sets: the matches and potentials below test it some 10^5 times
    # on the 2526-panel ball at k = 6, and graph.has_edge is a Python call each time
    mesh = {v: set(graph[v]) for v in part_of}
    adj_in = {v: sorted(u for u in graph[v] if part_of[u] == part_of[v]) for v in part_of}
    near = {v: sum(1 for u in graph[v] if part_of[u] in nb[part_of[v]]) for v in part_of}
    heights = [len(a) for a in arcs]
    limit = max_rotations if max_rotations is not None else 4 * max(heights) + 50
    paths: list[list[int]] = [[] for _ in range(k)]
    pos: list[dict[int, int]] = [{} for _ in range(k)]
    free_deg = {v: len(adj_in[v]) for v in part_of}
    failed = [False] * k

    def take(i: int, v: int) -> None:
        pos[i][v] = len(paths[i])
        paths[i].append(v)
        for u in adj_in[v]:
            free_deg[u] -= 1

    # Piles in breadth-first order over the grid from the pile with the most neighbours.
    order = grid_order(nb, max(range(k), key=lambda i: (len(nb[i]), -i)))
    def matches(i: int, v: int, x: int) -> int:
        return sum(1 for j in nb[i] if len(paths[j]) > x and paths[j][x] in mesh[v])

    def potential(i: int, v: int, x: int) -> int:
        """Neighbouring walks still to move at level x that could then step next to v."""
        total = 0
        for j in nb[i]:
            if len(paths[j]) == x and x < heights[j]:
                end = paths[j][-1]
                if any(u not in pos[j] and u in mesh[v] for u in adj_in[end]):
                    total += 1
        return total

    # Level 0: match an already started neighbour; the first pile starts on its boundary
    # with the next pile, so that the walks begin side by side.
    for i in order:
        nxt = [j for j in order if j in nb[i] and not paths[j]]
        cand = sorted(arcs[i], key=lambda v: (
            -matches(i, v, 0),
            -sum(1 for u in graph[v] if nxt and part_of[u] == nxt[0]),
            len(adj_in[v]), -near[v], v))
        take(i, cand[0])

    rotations = [0] * k
    for x in range(1, max(heights)):
        for i in order:
            if failed[i] or len(paths[i]) != x or x >= heights[i]:
                continue
            while True:
                end = paths[i][-1]
                free = [u for u in adj_in[end] if u not in pos[i]]
                if free:
                    last = len(paths[i]) == heights[i] - 1
                    scored = [((matches(i, u, x), potential(i, u, x)), u) for u in free]
                    best_m = max(m for m, _ in scored)
                    pick = [u for m, u in scored if m == best_m and (last or free_deg[u] > 0)]
                    if best_m == (0, 0) or not pick:
                        pick = free
                    lo = min(free_deg[u] for u in pick)
                    pick = [u for u in pick if free_deg[u] == lo]
                    hi = max(near[u] for u in pick)
                    pick = [u for u in pick if near[u] == hi]
                    take(i, pick[int(rng.integers(len(pick)))] if len(pick) > 1 else pick[0])
                    break
                rotations[i] += 1
                path = paths[i]
                opts = [pos[i][u] for u in adj_in[end] if pos[i][u] < len(path) - 2]
                if rotations[i] > limit or not opts:
                    failed[i] = True
                    break
                good = [j for j in opts if any(w not in pos[i] for w in adj_in[path[j + 1]])]
                j = max(good) if good else opts[int(rng.integers(len(opts)))]
                path[j + 1:] = path[j + 1:][::-1]
                pos[i].update(zip(path[j + 1:], range(j + 1, len(path)), strict=True))
    for i in range(k):
        if failed[i] or len(paths[i]) != heights[i]:
            paths[i] = list(arcs[i])
    return paths

