"""Pile placement on a W x D grid (paper Sec. 4.2, Eq. 10).

The parts' hypergraph G_hyper has an edge between two parts weighted by the number of edges
of G between them; a placement puts each part in its own grid cell and scores the weight of
grid-adjacent pairs. Only grid-adjacent piles can be joined by side folds (bridges), so a
placement whose positive-weight adjacencies do not connect all piles can never give one tree;
such placements rank below every connected one.
"""

from __future__ import annotations

import itertools
import re

import networkx as nx
import numpy as np

from fabkit.errors import InputError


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


def parse_grid(text: str, k: int) -> tuple[int, int]:
    """Parse ``--grid WxD`` and check it holds k piles; InputError otherwise."""
    m = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", text or "")
    if not m:
        raise InputError(f"--grid {text!r}: expected W x D, for example 2x2 or 3x1")
    w, d = int(m.group(1)), int(m.group(2))
    if w < 1 or d < 1:
        raise InputError(f"--grid {text}: both sides must be at least 1")
    if w * d < k:
        raise InputError(f"--grid {text}: {w * d} cells cannot hold {k} piles; "
                         f"use a grid of at least {k} cells or fewer --piles")
    return w, d


def hyper_weights(graph: nx.Graph, part_of: list[int], k: int) -> np.ndarray:
    """(k, k) symmetric matrix W(e_hyper) = |E(G_s^i, G_s^j)|."""
    w = np.zeros((k, k), dtype=np.int64)
    for u, v in graph.edges:
        a, b = part_of[u], part_of[v]
        if a != b:
            w[a, b] += 1
            w[b, a] += 1
    return w


def _score(weights: np.ndarray, cells: tuple[tuple[int, int], ...]) -> tuple[int, int]:
    k = len(cells)
    where = {c: i for i, c in enumerate(cells)}
    total = 0
    g = nx.Graph()
    g.add_nodes_from(range(k))
    for i, (x, y) in enumerate(cells):
        for c in ((x + 1, y), (x, y + 1)):
            j = where.get(c)
            if j is not None and weights[i, j] > 0:
                total += int(weights[i, j])
                g.add_edge(i, j)
    return (1 if nx.is_connected(g) else 0, total)


def ranked_placements(
    weights: np.ndarray, grid: tuple[int, int], limit: int = 6
) -> list[list[tuple[int, int]]]:
    """The ``limit`` best placements by Eq. 10 (connected first), up to grid symmetry-free
    duplicates of equal score; exhaustive, so only for small k. Cost: O(P(W*D, k) * k)."""
    k = len(weights)
    w, d = grid
    all_cells = [(x, y) for y in range(d) for x in range(w)]
    scored = []
    for cells in itertools.permutations(all_cells, k):
        sc = _score(weights, cells)
        if sc[0]:
            scored.append((sc, cells))
    scored.sort(key=lambda t: (-t[0][0], -t[0][1], t[1]))
    return [list(c) for _, c in scored[:limit]]


def place_piles(
    weights: np.ndarray, grid: tuple[int, int], seed: int = 0, exhaustive_limit: int = 200_000
) -> list[tuple[int, int]]:
    """Cell of every pile maximising Eq. 10, connected placements first.

    Exhaustive over all injective placements when there are at most ``exhaustive_limit``
    (k <= 6 on the default grids: at most 720), otherwise pairwise-swap hill climbing from
    seeded random starts. Cost: O(P(W*D, k) * k) exhaustive.
    """
    k = len(weights)
    w, d = grid
    all_cells = [(x, y) for y in range(d) for x in range(w)]
    count = 1
    for i in range(k):
        count *= len(all_cells) - i
    best, best_score = None, None
    if count <= exhaustive_limit:
        for cells in itertools.permutations(all_cells, k):
            sc = _score(weights, cells)
            if best_score is None or sc > best_score:
                best, best_score = cells, sc
        return list(best)
    rng = np.random.default_rng(seed)
    for _ in range(8):
        cells = [all_cells[i] for i in rng.permutation(len(all_cells))[:k]]
        sc = _score(weights, tuple(cells))
        improved = True
        while improved:
            improved = False
            for i in range(k):
                for c in all_cells:
                    trial = list(cells)
                    if c in trial:
                        j = trial.index(c)
                        trial[i], trial[j] = trial[j], trial[i]
                    else:
                        trial[i] = c
                    s2 = _score(weights, tuple(trial))
                    if s2 > sc:
                        cells, sc, improved = trial, s2, True
        if best_score is None or sc > best_score:
            best, best_score = tuple(cells), sc
    return list(best)
