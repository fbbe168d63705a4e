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
    edge). Level by level, every walker that still has panels to claim takes one step
    (:meth:`_Walks.step`). Cost: O(n * deg * k) plus O(h) per rotation.
    """
    walks = _Walks(graph, cells, seed)
    if not walks.place_starts(start):
        return None
    for x in range(1, max(walks.sizes)):
        for i in walks.order:
            if not walks.stuck[i] and len(walks.paths[i]) == x < walks.sizes[i]:
                walks.step(i, x)
    return walks.paths if walks.complete() else None


class _Walks:
    """The k walks and who owns which panel; each method is one step of the module docstring.

    ``paths[i]`` is walker i's walk, ``pos[i]`` the index of each of its panels in it,
    ``owner[v]`` the walker that claimed v (-1: unclaimed), ``udeg[v]`` v's unclaimed
    neighbours, ``sizes[i]`` the panels walker i must claim (its pile height).
    """

    def __init__(self, graph: nx.Graph, cells: Sequence[tuple[int, int]], seed: int) -> None:
        self.graph = graph
        self.n = n = graph.number_of_nodes()
        self.k = k = len(cells)
        self.rng = np.random.default_rng(seed)
        self.nb = grid_neighbours(cells)
        self.adj = {v: sorted(graph[v]) for v in graph.nodes}
        self.sizes = part_sizes(n, k)
        self.owner = [-1] * n
        self.udeg = [len(self.adj[v]) for v in range(n)]
        self.paths: list[list[int]] = [[] for _ in range(k)]
        self.pos: list[dict[int, int]] = [{} for _ in range(k)]
        self.stuck = [False] * k
        self.order: list[int] = []

    def claim(self, i: int, v: int) -> None:
        """Walker i takes panel v as the next panel of its walk."""
        self.owner[v] = i
        self.pos[i][v] = len(self.paths[i])
        self.paths[i].append(v)
        for u in self.adj[v]:
            self.udeg[u] -= 1

    def place_starts(self, start: int | None) -> bool:
        """Walker 0 starts at ``start`` (a seeded panel when None); the others, in breadth-first
        order over the grid, on the unclaimed panel within distance 2 of their grid
        neighbours' starts that touches most of them (then fewest unclaimed neighbours).
        False when no panel is left for a walker."""
        s0 = int(self.rng.integers(self.n)) if start is None else start
        self.order = grid_order(self.nb, 0)
        self.claim(self.order[0], s0)
        for i in self.order[1:]:
            placed = [self.paths[j][0] for j in self.nb[i] if self.paths[j]]
            best = self._start_near(placed or [s0], placed)
            if best is None:
                free = [v for v in range(self.n) if self.owner[v] < 0]
                if not free:
                    return False
                best = free[int(self.rng.integers(len(free)))]
            self.claim(i, best)
        return True

    def _start_near(self, around: list[int], placed: list[int]) -> int | None:
        """The best unclaimed start within distance 2 of ``around`` (see place_starts)."""
        cand = set()
        for p in around:
            for u in self.adj[p]:
                cand.add(u)
                cand.update(self.adj[u])
        best, best_key = None, None
        for c in sorted(cand):
            if self.owner[c] >= 0:
                continue
            key = (sum(1 for p in placed if self.graph.has_edge(c, p)), -self.udeg[c], -c)
            if best_key is None or key > best_key:
                best, best_key = c, key
        return best

    def step(self, i: int, x: int) -> None:
        """Walker i claims its panel at level x: a free neighbour of its end (after up to three
        rotations), else it jumps to a new segment, else it is stuck."""
        free = self._free_after_rotations(i)
        if not free:
            # Jump: start a new pile segment on an unclaimed panel, preferably one that
            # matches a grid-adjacent walker at this level (its bridge to the tree).
            target = self.jump_target(i, x)
            if target is None:
                self.stuck[i] = True
            else:
                self.claim(i, target)
            return
        # a free panel with no other unclaimed neighbour must be taken now or be lost
        lone = [u for u in free if self.udeg[u] == 0]
        if lone:
            self.claim(i, lone[0])
            return
        scored = [(self.level_match(i, c, x), self.potential(i, c, x), -self.udeg[c],
                   float(self.rng.random()), c) for c in free]
        scored.sort(reverse=True)
        self.claim(i, scored[0][4])

    def _free_after_rotations(self, i: int) -> list[int]:
        """Unclaimed neighbours of walker i's end, rotating a stuck walk up to three times."""
        free: list[int] = []
        for _ in range(3):
            end = self.paths[i][-1]
            free = [u for u in self.adj[end] if self.owner[u] < 0]
            if free or not self.rotate(i):
                break
        return free

    def level_match(self, i: int, c: int, x: int) -> int:
        """Grid-adjacent walkers whose level-x panel shares a mesh edge with c (Eq. 11)."""
        return sum(1 for j in self.nb[i]
                   if len(self.paths[j]) > x and self.graph.has_edge(c, self.paths[j][x]))

    def potential(self, i: int, c: int, x: int) -> int:
        """Grid-adjacent walkers still to move at level x that could then step next to c."""
        total = 0
        for j in self.nb[i]:
            if len(self.paths[j]) == x and len(self.paths[j]) < self.sizes[j]:
                end = self.paths[j][-1]
                if any(self.owner[u] < 0 and u != c and self.graph.has_edge(u, c)
                       for u in self.adj[end]):
                    total += 1
        return total

    def rotate(self, i: int) -> bool:
        """One Posa rotation of walker i's walk to an end with unclaimed neighbours (looking two
        rotations ahead); False when none leads to one."""
        path = self.paths[i]
        good = [j for j in self._rotations(i, path) if self.udeg[path[j + 1]] > 0]
        if not good:
            for j in self._rotations(i, path):
                trial = path[: j + 1] + path[j + 1:][::-1]
                p2 = {v: t for t, v in enumerate(trial)}
                if any(self.udeg[trial[t + 1]] > 0 for t in self._rotations(i, trial, p2)):
                    path[:] = trial
                    for t, v in enumerate(path):
                        self.pos[i][v] = t
                    return self.rotate(i)
            return False
        j = max(good)
        path[j + 1:] = path[j + 1:][::-1]
        for t in range(j + 1, len(path)):
            self.pos[i][path[t]] = t
        return True

    def _rotations(self, i: int, path: list[int], pos: dict[int, int] | None = None
                   ) -> list[int]:
        """Indices j where the end of ``path`` is adjacent to path[j] (j < len - 2): reversing
        path[j + 1:] makes path[j + 1] the new end."""
        pos = self.pos[i] if pos is None else pos
        return [pos[u] for u in self.adj[path[-1]] if self.owner[u] == i and pos[u] < len(path) - 2]

    def jump_target(self, i: int, x: int) -> int | None:
        """Where a stuck walker i starts a new segment: an unclaimed neighbour of a grid-adjacent
        walker's panel at level x (then x - 1), else the unclaimed panel with the fewest
        unclaimed neighbours; None when every panel is claimed."""
        best, best_key = None, None
        for j in self.nb[i]:
            for lv in (x, x - 1):
                if 0 <= lv < len(self.paths[j]):
                    for u in self.adj[self.paths[j][lv]]:
                        if self.owner[u] < 0:
                            key = (lv == x, -self.udeg[u], -u)
                            if best_key is None or key > best_key:
                                best, best_key = u, key
        if best is not None:
            return best
        free = [v for v in range(self.n) if self.owner[v] < 0]
        if not free:
            return None
        return min(free, key=lambda v: (self.udeg[v], v))

    def complete(self) -> bool:
        """Every panel claimed and every walk as long as its pile."""
        return all(o >= 0 for o in self.owner) and all(
            len(p) == s for p, s in zip(self.paths, self.sizes, strict=True))
