"""Balanced partition of G into k parts, each with a Hamiltonian path (paper Sec. 4.1).

The paper used generalized Fiduccia-Mattheyses and then searched a Hamiltonian path in each
part, which may fail. Here the parts are k consecutive arcs of one Hamiltonian path (a cycle
when the search can close it) of the whole of G: every part then has a Hamiltonian path by
construction (Sec. 4.5 condition 1 for paths), the sizes are within one of n/k, and the arcs of
a Warnsdorff path are bands with long shared boundaries -- many chances for matches (notes,
observation 4). Among the cut offsets of a cycle the one with the most inner edges is taken.
"""

from __future__ import annotations

from dataclasses import dataclass

import networkx as nx
import numpy as np

from fabkit.errors import InputError, SolverFailed
from fabkit.stacking.hamiltonian import close_cycle, hamiltonian_path
from fabkit.surface.quad import QuadSurface


@dataclass(frozen=True)
class Partition:
    """k parts of G. ``arcs[i]`` is a Hamiltonian path of part i; ``cyclic`` when the arcs come
    from a Hamiltonian cycle of G; ``cycles[i]`` when arc i is itself a cycle of its part."""

    arcs: tuple[tuple[int, ...], ...]
    cyclic: bool
    cycles: tuple[bool, ...] = ()

    @property
    def k(self) -> int:
        return len(self.arcs)

    def part_of(self, n: int) -> list[int]:
        out = [-1] * n
        for i, arc in enumerate(self.arcs):
            for v in arc:
                out[v] = i
        return out


def part_sizes(n: int, k: int) -> list[int]:
    """Sizes within one of n / k, larger parts first."""
    return [n // k + (1 if i < n % k else 0) for i in range(k)]


MAX_PILES = 64
"""Most piles the solver is built and measured for (issue 12.1)."""


def choose_piles(surface: QuadSurface | int, max_levels: int) -> int:
    """The fewest piles k whose stacking fits ``max_levels`` levels (``--piles auto``).

    A k-pile stacking has its piles within ceil(n/k) + 1 levels (one pile: n), so k is the
    least k >= 1 with that bound <= ``max_levels``; ``surface`` is a QuadSurface or its panel
    count n. Raises InputError (naming the limit and what to do) when max_levels < 2 on a
    model of more than one panel, or when it would need more than MAX_PILES piles. Cost: O(1).
    """
    n = surface if isinstance(surface, int) else surface.n_faces
    if max_levels >= n:
        return 1
    if max_levels < 2:
        raise InputError(f"--max-height {max_levels}: a stacking of {n} panels in several "
                         "piles needs at least 2 levels; give a larger height")
    k = -(-n // (max_levels - 1))  # ceil(n / k) <= max_levels - 1
    if k > MAX_PILES or k > n:
        raise InputError(f"--max-height {max_levels}: {n} panels need {k} piles to fit, more "
                         f"than the {MAX_PILES} the solver supports; give a larger height")
    return k


def inner_edges(graph: nx.Graph, part_of: list[int]) -> int:
    """Number of edges of G inside parts (|E| minus the cut)."""
    return sum(1 for u, v in graph.edges if part_of[u] == part_of[v])


def balanced_partition(
    graph: nx.Graph, k: int, seed: int = 0, offsets: int = 16,
    path: list[int] | None = None, max_attempts: int = 40,
) -> Partition:
    """Cut one Hamiltonian path (or cycle) of G into k arcs of balanced sizes.

    ``path`` is a Hamiltonian path of G already found (else one is searched, at most
    ``max_attempts`` restarts). Returns a :class:`Partition`; raises :class:`SolverFailed`
    when no Hamiltonian path of G is found. Cost: one path search + O(offsets * |E|).
    """
    n = graph.number_of_nodes()
    if not 1 <= k <= n:
        raise ValueError(f"k must be between 1 and {n}")
    if path is None:
        path = hamiltonian_path(graph, seed=seed, max_attempts=max_attempts)
    if path is None:
        raise SolverFailed(f"no Hamiltonian path of the model found in {max_attempts} restarts")
    rng = np.random.default_rng(seed)
    cycle = close_cycle(graph, path, rng, tries=4 * n) if n >= 4 else None
    sizes = part_sizes(n, k)
    bounds = np.cumsum([0] + sizes)

    def cut_at(seq: list[int]) -> tuple[tuple[int, ...], ...]:
        return tuple(tuple(seq[bounds[i]:bounds[i + 1]]) for i in range(k))

    if cycle is None:
        return Partition(cut_at(path), cyclic=False)
    best, best_score = None, -1
    for off in sorted({int(o) for o in np.linspace(0, n, num=min(offsets, n), endpoint=False)}):
        arcs = cut_at(cycle[off:] + cycle[:off])
        part_of = Partition(arcs, True).part_of(n)
        score = inner_edges(graph, part_of)
        if score > best_score:
            best, best_score = arcs, score
    return Partition(best, cyclic=True)


SLAB_AXES = ((1, 0, 0), (0, 1, 0), (0, 0, 1), (1, 1, 0), (1, -1, 0), (1, 0, 1), (0, 1, 1),
             (1, 0, -1), (0, 1, -1))


def slab_partition(
    graph: nx.Graph,
    centers: np.ndarray,
    k: int,
    seed: int = 0,
) -> Partition | None:
    """Cut the surface into k slabs of balanced sizes across its longest directions.

    Panels are ordered by their centre's height along an axis (ties by angle about the axis,
    so each cut runs as one arc through a slice) and cut into consecutive chunks: on a closed
    surface every slab is a band, whose Hamiltonian cycle runs round it, and neighbouring
    bands share a whole boundary loop -- where the matches of Eq. 12 are found. Axes whose
    slabs are not connected or have a panel with fewer than two neighbours in its slab are
    passed over; of the rest the one with the most inner edges is taken, and each slab gets a
    Hamiltonian cycle when the search closes one (else a path). Returns None if no axis gives
    k connected slabs with Hamiltonian paths. Cost: O(axes * (n log n + |E|)) + path searches.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    n = len(centers)
    sizes = part_sizes(n, k)
    bounds = np.cumsum([0] + sizes)
    mid = centers.mean(axis=0)
    edges = np.asarray(list(graph.edges), dtype=np.int64).reshape(-1, 2)
    eu, ev = edges[:, 0], edges[:, 1]
    size_arr = np.asarray(sizes, dtype=np.int64)
    options = []
    for axis in SLAB_AXES:
        a = np.asarray(axis, dtype=float)
        a /= np.linalg.norm(a)
        h = centers @ a
        # angle about the axis for the tie-break: two directions orthogonal to it
        b = np.cross(a, [0.0, 0.0, 1.0] if abs(a[2]) < 0.9 else [1.0, 0.0, 0.0])
        b /= np.linalg.norm(b)
        c = np.cross(a, b)
        ang = np.arctan2((centers - mid) @ c, (centers - mid) @ b)
        order = np.lexsort((ang, np.round(h, 6)))
        part_of = np.empty(n, dtype=np.int64)
        for i in range(k):
            part_of[order[bounds[i]:bounds[i + 1]]] = i
        # every slab connected, and no panel of a slab of 3+ panels with under 2 neighbours in
        # it (numpy over the edge list: the same test as per-slab subgraphs, in one pass)
        inner = part_of[eu] == part_of[ev]
        iu, iv = eu[inner], ev[inner]
        deg = np.bincount(iu, minlength=n) + np.bincount(iv, minlength=n)
        parts = connected_components(coo_matrix((np.ones(len(iu)), (iu, iv)), shape=(n, n)),
                                     directed=False)[0]
        if parts == k and bool((deg[size_arr[part_of] > 2] >= 2).all()):
            span = float(np.ptp(h))
            options.append((int(inner.sum()), span, axis, order))
    options.sort(key=lambda o: (-o[0], -o[1]))
    rng = np.random.default_rng(seed)
    for _, _, _, order in options[:4]:
        arcs, cyclic = [], True
        for i in range(k):
            nodes = order[bounds[i]:bounds[i + 1]].tolist()
            path = hamiltonian_path(graph, nodes=nodes, seed=seed, max_attempts=12)
            if path is None:
                break
            cyc = close_cycle(graph.subgraph(nodes), path, rng, tries=8 * len(nodes) + 50)
            cyclic &= cyc is not None
            arcs.append(tuple(cyc if cyc is not None else path))
        else:
            return Partition(tuple(arcs), cyclic=cyclic, cycles=tuple(
                len(a) > 2 and graph.has_edge(a[0], a[-1]) for a in arcs))
    return None
