"""Union-find over 0..n-1 (path halving; the smaller root wins, so results are deterministic)."""

from __future__ import annotations


class DisjointSets:
    """Disjoint sets of 0..n-1. ``find`` and ``union`` cost near O(1) amortised."""

    def __init__(self, n: int) -> None:
        self.parent = list(range(n))

    def find(self, i: int) -> int:
        parent = self.parent
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    def union(self, a: int, b: int) -> int:
        """Join the sets of a and b; returns the root of the joined set (the smaller root)."""
        ra, rb = self.find(a), self.find(b)
        if ra != rb:
            lo, hi = (ra, rb) if ra < rb else (rb, ra)
            self.parent[hi] = lo
            return lo
        return ra
