"""Maximum-cardinality matching on a general graph, fast for nearly perfect greedy starts.

The domino accordion (fabkit.stacking.dominoes) needs a perfect matching N of the dual-graph
edges left beside the dominoes M, once per cycle seed, so that M + N is a set of disjoint
alternating cycles (paper Sec. 2.5.1 folds one such cycle as an accordion). That graph is not
bipartite (three panels meet at a convex corner), so it needs Edmonds' blossoms; but it is
nearly 3-regular, and a greedy start that takes the panel with the fewest free neighbours
first (Karp-Sipser) leaves only a few percent of the panels unmatched. Edmonds' augmenting
paths from those few then finish the matching: one breadth-first search with blossom
contraction per free vertex, instead of networkx's weighted primal-dual blossom algorithm
(``max_weight_matching``, pure Python, about 1-2 s per seed on table-1964's 1964 panels).

The result is a plain ``mate`` list and depends only on the adjacency lists (their order
included): deterministic, no random numbers.
"""

from __future__ import annotations

import heapq
from collections.abc import Sequence


def greedy_matching(adj: Sequence[Sequence[int]]) -> list[int]:
    """A maximal matching, built minimum degree first: ``mate[v]`` (-1 when unmatched).

    Repeatedly takes the free vertex with the fewest free neighbours (ties: lowest index) and
    matches it to its free neighbour with the fewest free neighbours (ties: first in
    ``adj``), the Karp-Sipser rule that is optimal while a degree-1 vertex exists.
    Self-loops and repeated neighbours are ignored. Cost: O((V + E) log V).
    """
    n = len(adj)
    nbrs = [sorted({u for u in adj[v] if u != v}) for v in range(n)]
    order = [list(dict.fromkeys(u for u in adj[v] if u != v)) for v in range(n)]
    deg = [len(x) for x in nbrs]
    mate = [-1] * n
    heap = [(deg[v], v) for v in range(n)]
    heapq.heapify(heap)

    def take(v: int) -> None:
        for u in nbrs[v]:
            if mate[u] < 0:
                deg[u] -= 1
                heapq.heappush(heap, (deg[u], u))

    while heap:
        d, v = heapq.heappop(heap)
        if mate[v] >= 0 or d != deg[v]:
            continue  # matched already, or a stale entry
        if d == 0:
            continue  # no free neighbour left: stays unmatched here
        best = -1
        for u in order[v]:
            if mate[u] < 0 and (best < 0 or deg[u] < deg[best]):
                best = u
        mate[v], mate[best] = best, v
        take(v)
        take(best)
    return mate


def augment_from(adj: Sequence[Sequence[int]], mate: list[int], root: int) -> bool:
    """Augment ``mate`` (in place) along a shortest-search augmenting path from the free
    vertex ``root`` (Edmonds 1965: a breadth-first alternating tree, odd cycles contracted
    into blossoms through a base array); False, ``mate`` unchanged, when there is none.

    Cost: O(E + b * t) for b blossoms in a tree of t vertices; the arrays it keeps are
    touched only where the tree reaches, so a short search costs only its tree.
    """
    parent: dict[int, int] = {}  # odd vertex -> the even vertex it was reached from
    base: dict[int, int] = {root: root}  # tree vertex -> its blossom's base
    even = {root}
    queue = [root]

    def base_of(v: int) -> int:
        return base.get(v, v)

    def lca(a: int, b: int) -> int:
        seen = set()
        while True:
            a = base_of(a)
            seen.add(a)
            if mate[a] < 0:
                break
            a = parent[mate[a]]
        while True:
            b = base_of(b)
            if b in seen:
                return b
            b = parent[mate[b]]

    def mark(v: int, b: int, child: int, inside: set[int]) -> None:
        while base_of(v) != b:
            inside.add(base_of(v))
            inside.add(base_of(mate[v]))
            parent[v] = child
            child = mate[v]
            v = parent[mate[v]]

    head = 0
    while head < len(queue):
        v = queue[head]
        head += 1
        for to in adj[v]:
            if to == v or base_of(v) == base_of(to) or mate[v] == to:
                continue
            if to == root or (mate[to] >= 0 and mate[to] in parent):
                # an even-even edge: contract the odd cycle through the common base
                b = lca(v, to)
                inside: set[int] = set()
                mark(v, b, to, inside)
                mark(to, b, v, inside)
                for x in list(base):
                    if base[x] in inside:
                        base[x] = b
                        if x not in even:
                            even.add(x)
                            queue.append(x)
            elif to not in parent:
                parent[to] = v
                base.setdefault(to, to)
                if mate[to] < 0:
                    # augment along the path root ... v, to
                    x = to
                    while x >= 0:
                        p = parent[x]
                        nxt = mate[p]
                        mate[x], mate[p] = p, x
                        x = nxt
                    return True
                w = mate[to]
                base.setdefault(w, w)
                even.add(w)
                queue.append(w)
    return False


def max_cardinality_matching(adj: Sequence[Sequence[int]],
                             perfect: bool = False) -> list[int] | None:
    """A maximum-cardinality matching of the graph with adjacency lists ``adj`` (vertices
    0..len(adj)-1, each edge listed from both ends): ``mate[v]``, -1 when v stays unmatched.

    :func:`greedy_matching` first, then :func:`augment_from` each still-free vertex in index
    order. A vertex with no augmenting path now never gets one later (Edmonds' theorem), so
    one search per free vertex suffices and the result is maximum. With ``perfect`` it
    returns None at the first vertex that cannot be matched (no perfect matching exists).
    Deterministic for the lists given. Cost: O((V + E) log V) for the start plus, for each
    of the f vertices it leaves free, one search of O(E + b * t); near O(V + E) when f is a
    few percent of V, O(V * E) at worst.
    """
    mate = greedy_matching(adj)
    for v in range(len(adj)):
        if mate[v] < 0 and not augment_from(adj, mate, v) and perfect:
            return None
    return mate


def is_matching(adj: Sequence[Sequence[int]], mate: Sequence[int]) -> bool:
    """Is ``mate`` a matching of the graph (symmetric, along its edges, no self-pairs)?
    Cost: O(V + E)."""
    n = len(adj)
    if len(mate) != n:
        return False
    for v, u in enumerate(mate):
        if u < 0:
            continue
        if u >= n or u == v or mate[u] != v or u not in adj[v]:
            return False
    return True


__all__ = ["augment_from", "greedy_matching", "is_matching", "max_cardinality_matching"]
