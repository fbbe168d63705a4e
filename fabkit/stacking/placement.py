"""Pile placement on a W x D grid (paper Sec. 4.2, Eq. 10).

The parts' hypergraph G_hyper has an edge between two parts weighted by the number of edges
of G between them; a placement puts each part in its own grid cell and scores the weight of
grid-adjacent pairs. Only grid-adjacent piles can be joined by side folds (bridges), so a
placement whose positive-weight adjacencies do not connect all piles can never give one tree;
such placements rank below every connected one. Small k is searched exhaustively; past a few
thousand placements (k > 6) a greedy growth plus local moves and swaps keeps the adjacencies
that matter, for any k up to 64.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence

import networkx as nx
import numpy as np

from fabkit.kinematics import DIRECTIONS

EXHAUSTIVE = 5040
"""Largest number of placements searched exhaustively (7! : k <= 6 on its default grid)."""

STARTS = 8
"""Greedy starts of the placement heuristic (half the strongest piles, half seeded)."""


def default_grid(k: int) -> tuple[int, int]:
    """The most compact footprint for k piles: least W + D, then least W * D, W >= D."""
    best = None
    for d in range(1, k + 1):
        for w in range(d, k + 1):
            if w * d >= k:
                key = (w + d, w * d, -w)
                if best is None or key < best[0]:
                    best = (key, (w, d))
    return best[1]


def grids_to_try(k: int) -> list[tuple[int, int]]:
    """Grids the solver tries in turn when the user gives none: the most compact footprint,
    then (k > 6) the two one row or column larger -- a walk over dozens of piles that must
    fill every cell of a full grid often strands its last cells, and a few spare cells fix
    that -- then the k x 1 row."""
    w, d = default_grid(k)
    out = [(w, d)]
    if k > 6:
        out += [(w + 1, d), (w, d + 1)]
    if (k, 1) not in out:
        out.append((k, 1))
    return out


def hyper_weights(graph: nx.Graph, part_of: list[int], k: int) -> np.ndarray:
    """(k, k) symmetric matrix W(e_hyper) = |E(G_s^i, G_s^j)|."""
    w = np.zeros((k, k), dtype=np.int64)
    for u, v in graph.edges:
        a, b = part_of[u], part_of[v]
        if a != b:
            w[a, b] += 1
            w[b, a] += 1
    return w


def _grid_cells(grid: tuple[int, int]) -> list[tuple[int, int]]:
    w, d = grid
    return [(x, y) for y in range(d) for x in range(w)]


def _score(weights: np.ndarray, cells: Sequence[tuple[int, int]]) -> tuple[int, int]:
    """(1 if the positive-weight grid adjacencies connect every pile else 0, Eq. 10 total).

    Cost: O(k)."""
    k = len(cells)
    where = {c: i for i, c in enumerate(cells)}
    total = 0
    adj: list[list[int]] = [[] for _ in range(k)]
    for i, (x, y) in enumerate(cells):
        for c in ((x + 1, y), (x, y + 1)):
            j = where.get(c)
            if j is not None and weights[i, j] > 0:
                total += int(weights[i, j])
                adj[i].append(j)
                adj[j].append(i)
    seen = {0}
    todo = [0]
    while todo:
        for j in adj[todo.pop()]:
            if j not in seen:
                seen.add(j)
                todo.append(j)
    return (1 if len(seen) == k else 0, total)


def _placement_count(k: int, cells: int) -> int:
    count = 1
    for i in range(k):
        count *= cells - i
    return count


def _greedy(weights: np.ndarray, grid: tuple[int, int], first: int) -> list[tuple[int, int]]:
    """Grow a placement from pile ``first`` in the grid's most central cell: each step puts the
    unplaced pile with the largest weight to the placed piles next to a free cell there (ties:
    larger total weight, lower index), so every pile joins through a positive weight when it
    can. Cost: O(k * W * D * k) with numpy rows."""
    k = len(weights)
    all_cells = _grid_cells(grid)
    w, d = grid
    centre = ((w - 1) / 2, (d - 1) / 2)
    c0 = min(all_cells, key=lambda c: (abs(c[0] - centre[0]) + abs(c[1] - centre[1]), c[1], c[0]))
    at: dict[tuple[int, int], int] = {c0: first}
    cells: list[tuple[int, int] | None] = [None] * k
    cells[first] = c0
    free = np.ones(k, dtype=bool)
    free[first] = False
    strength = weights.sum(axis=1).astype(np.float64)
    for _ in range(k - 1):
        best = None
        for c in all_cells:
            if c in at:
                continue
            nbs = [at[nb] for dx, dy in DIRECTIONS if (nb := (c[0] + dx, c[1] + dy)) in at]
            if not nbs:
                continue
            gain = weights[:, nbs].sum(axis=1).astype(np.float64)
            gain[~free] = -1.0
            i = int(np.lexsort((np.arange(k), -strength, -gain))[0])
            key = (gain[i], len(nbs), strength[i], -i, -c[1], -c[0])
            if best is None or key > best[0]:
                best = (key, i, c)
        _, i, c = best
        at[c] = i
        cells[i] = c
        free[i] = False
    return cells  # type: ignore[return-value]


def _improve(weights: np.ndarray, grid: tuple[int, int],
             cells: list[tuple[int, int]]) -> tuple[list[tuple[int, int]], tuple[int, int]]:
    """Local search: move a pile to a free cell or swap two piles while Eq. 10 grows (the
    connectivity of the placement never lost). Returns (cells, score). Cost: O(passes * k *
    W * D) moves of O(1) each, plus O(k) per accepted move."""
    k = len(weights)
    all_cells = _grid_cells(grid)
    at = {c: i for i, c in enumerate(cells)}
    cells = list(cells)
    score = _score(weights, cells)

    def local(i: int, c: tuple[int, int]) -> int:
        return sum(int(weights[i, at[nb]]) for dx, dy in DIRECTIONS
                   if (nb := (c[0] + dx, c[1] + dy)) in at and at[nb] != i)

    improved = True
    while improved:
        improved = False
        for i in range(k):
            for c in all_cells:
                ci = cells[i]
                if c == ci:
                    continue
                j = at.get(c)
                before = local(i, ci) + (local(j, c) if j is not None else 0)
                # apply the move, measure, undo unless it is better
                at[c] = i
                if j is None:
                    del at[ci]
                else:
                    at[ci] = j
                after = local(i, c) + (local(j, ci) if j is not None else 0)
                if after > before:
                    trial = list(cells)
                    trial[i] = c
                    if j is not None:
                        trial[j] = ci
                    sc = _score(weights, trial)
                    if sc > score:
                        cells, score, improved = trial, sc, True
                        continue
                at[ci] = i
                if j is None:
                    del at[c]
                else:
                    at[c] = j
    return cells, score


def _local_optima(weights: np.ndarray, grid: tuple[int, int], seed: int,
                  starts: int) -> list[tuple[tuple[int, int], list[tuple[int, int]]]]:
    """(score, cells) of greedy + local search from ``starts`` first piles: the strongest
    piles, then seeded random ones. Deterministic for a seed."""
    k = len(weights)
    order = [int(i) for i in np.argsort(-weights.sum(axis=1), kind="stable")]
    rng = np.random.default_rng(seed)
    firsts = order[: max(1, starts // 2)]
    rest = [i for i in order if i not in firsts]
    while len(firsts) < min(starts, k) and rest:
        firsts.append(rest.pop(int(rng.integers(len(rest)))))
    # the snake (boustrophedon) in pile order: connected whenever consecutive piles touch,
    # as the arcs of one Hamiltonian cycle always do
    w, d = grid
    snake = [(x if y % 2 == 0 else w - 1 - x, y) for y in range(d) for x in range(w)][:k]
    out = [_improve(weights, grid, snake)[::-1]]
    for f in firsts:
        cells, sc = _improve(weights, grid, _greedy(weights, grid, f))
        out.append((sc, cells))
    return out


def ranked_placements(
    weights: np.ndarray, grid: tuple[int, int], limit: int = 6, seed: int = 0
) -> list[list[tuple[int, int]]]:
    """The ``limit`` best connected placements by Eq. 10, best first.

    Exhaustive over every injective placement while there are at most EXHAUSTIVE of them
    (k <= 6 on the default grids); beyond, the distinct local optima of :func:`place_piles`'
    heuristic from several starts. Cost: O(min(P(W*D, k), EXHAUSTIVE) * k) or O(starts *
    heuristic).
    """
    k = len(weights)
    all_cells = _grid_cells(grid)
    scored = []
    if _placement_count(k, len(all_cells)) <= EXHAUSTIVE:
        for cells in itertools.permutations(all_cells, k):
            sc = _score(weights, cells)
            if sc[0]:
                scored.append((sc, cells))
    else:
        seen = set()
        for sc, cells in _local_optima(weights, grid, seed, max(limit, STARTS)):
            if sc[0] and tuple(cells) not in seen:
                seen.add(tuple(cells))
                scored.append((sc, tuple(cells)))
    scored.sort(key=lambda t: (-t[0][0], -t[0][1], t[1]))
    return [list(c) for _, c in scored[:limit]]


def place_piles(
    weights: np.ndarray, grid: tuple[int, int], seed: int = 0, exhaustive_limit: int = EXHAUSTIVE
) -> list[tuple[int, int]]:
    """Cell of every pile maximising Eq. 10, connected placements first.

    Exhaustive over all injective placements when there are at most ``exhaustive_limit``
    (k <= 6 on the default grids), otherwise a heuristic that keeps the pile adjacencies that
    matter: greedy growth from a central cell (each step the pile most strongly tied to the
    placed ones, next to them) from STARTS first piles (half the strongest, half seeded), the
    snake of the piles in order, each followed by moves and swaps while Eq. 10 grows. Any k
    up to 64 on any grid. Cost: exhaustive
    O(P(W*D, k) * k); heuristic O(starts * passes * k * W * D).
    """
    k = len(weights)
    all_cells = _grid_cells(grid)
    if _placement_count(k, len(all_cells)) <= exhaustive_limit:
        best, best_score = None, None
        for cells in itertools.permutations(all_cells, k):
            sc = _score(weights, cells)
            if best_score is None or sc > best_score:
                best, best_score = cells, sc
        return list(best)
    best = max(_local_optima(weights, grid, seed, STARTS), key=lambda t: t[0])
    return list(best[1])
