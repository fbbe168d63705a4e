"""The dual graph as plain tables for the exact walks (fabkit.stacking.ladder, .sidestep).

Both walks look up, in their innermost loops, a panel's neighbours, its neighbours across flat
edges (the only 180-degree steps allowed at gaps of the wrong parity, EXACTNESS.md 3) and the
two sides a mesh edge joins (for the poses of paper Sec. 2.3, Eq. 1-5); networkx edge look-ups
there cost more than the search itself. One set-up serves both.
"""

from __future__ import annotations

from dataclasses import dataclass

import networkx as nx


@dataclass(frozen=True)
class DualTables:
    """``adj[v]``: v's neighbours, sorted; ``flat[v]``: those across flat (dihedral 0) edges;
    ``sides[(u, w)]``: (u's side, w's side) of their shared mesh edge; ``dihedral[(u, w)]``:
    the model's angle there (0, +90, -90), both keyed both ways."""

    adj: list[list[int]]
    flat: list[list[int]]
    sides: dict[tuple[int, int], tuple[int, int]]
    dihedral: dict[tuple[int, int], float]

    def corner(self, u: int, w: int) -> bool:
        """Do mesh neighbours u, w meet at a 90-degree model corner?"""
        return self.dihedral[(u, w)] != 0


def dual_tables(graph: nx.Graph) -> DualTables:
    """The tables of ``graph`` (fabkit.graph.dual_graph). Cost: O(n + edges)."""
    n = graph.number_of_nodes()
    adj = [sorted(graph[v]) for v in range(n)]
    sides: dict[tuple[int, int], tuple[int, int]] = {}
    dihedral: dict[tuple[int, int], float] = {}
    for u, w, d in graph.edges(data=True):
        s = d["sides"]
        sides[(u, w)] = (s[u], s[w])
        sides[(w, u)] = (s[w], s[u])
        dihedral[(u, w)] = dihedral[(w, u)] = d["dihedral"]
    flat = [[u for u in adj[v] if dihedral[(v, u)] == 0] for v in range(n)]
    return DualTables(adj, flat, sides, dihedral)


__all__ = ["DualTables", "dual_tables"]
