"""The tree T_s: one type for a spanning tree of panels hanging from a root (paper Sec. 2.2).

Everywhere fabkit handles a tree -- the solver's candidate trees, a stacking's hinges, a tree
file given by the user, folding out in 3D, the figures of merit -- it is a :class:`Tree`:
panels 0..n-1, a root, the parent of every panel (-1 at the root) and, once a stacked state
names them, the fold of the hinge into every child (valley, mountain or side, spec rule 5).
Children are kept in panel-id order, so the breadth-first order (and everything that walks
the tree in it) is a function of the tree alone.

The module also holds the one breadth-first search over an adjacency list
(:func:`breadth_first`) and the tree centre (:func:`tree_centre`), which the trees are built
from. Costs: every constructor and every derived view is O(n); views are computed once.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np


def adjacency(n: int, edges: Iterable[tuple[int, int]], sort: bool = False) -> list[list[int]]:
    """Undirected adjacency lists of panels 0..n-1 (neighbours in edge order, or sorted)."""
    adj: list[list[int]] = [[] for _ in range(n)]
    for u, v in edges:
        adj[u].append(v)
        adj[v].append(u)
    if sort:
        for a in adj:
            a.sort()
    return adj


def breadth_first(adj: Sequence[Sequence[int]], root: int) -> tuple[list[int], list[int],
                                                                     list[int]]:
    """Breadth-first search from ``root``: (order, parent, depth) of the reached panels.

    ``adj[u]`` lists u's neighbours (or, for a directed search, its children), visited in
    list order. ``parent`` is -1 at the root and at panels not reached; ``depth`` is -1 at
    panels not reached. Cost: O(n + edges).
    """
    n = len(adj)
    parent = [-1] * n
    depth = [-1] * n
    depth[root] = 0
    order = [root]
    i = 0
    while i < len(order):
        u = order[i]
        i += 1
        du = depth[u] + 1
        for v in adj[u]:
            if depth[v] < 0:
                depth[v] = du
                parent[v] = u
                order.append(v)
    return order, parent, depth


def tree_centre(n: int, edges: Iterable[tuple[int, int]]) -> int:
    """The centre of the tree ``edges`` on panels 0..n-1: least eccentricity (= least tree
    depth as root), of two centres the one with the smaller sum of depths (less accumulated
    position error, spec ``position_error``), then the smaller id. The reference node v_r of
    Sec. 4.4. Cost: O(n) (three or four breadth-first searches)."""
    adj = adjacency(n, edges)
    d0 = breadth_first(adj, 0)[2]
    a = int(np.argmax(d0))
    da = breadth_first(adj, a)[2]
    b = int(np.argmax(da))
    db = breadth_first(adj, b)[2]
    ecc = np.maximum(np.array(da), np.array(db))
    centres = np.flatnonzero(ecc == ecc.min()).tolist()
    if len(centres) == 1:
        return int(centres[0])
    return min(centres, key=lambda c: (sum(breadth_first(adj, c)[2]), c))


@dataclass(frozen=True, eq=False)
class Tree:
    """A spanning tree of panels 0..n-1 hanging from ``root``.

    ``parent[c]`` is c's parent (-1 at the root). ``folds[c]`` is the stacked fold of the hinge
    into c (None at the root), or ``folds`` is None when no stacked state names them yet.
    Construct with :meth:`from_edges`, :meth:`from_hinges` or :meth:`from_parents`; each
    raises ValueError when the data is not one tree spanning every panel.
    """

    n: int
    root: int
    parent: tuple[int, ...]
    folds: tuple[str | None, ...] | None = None

    def __post_init__(self) -> None:
        if len(self.parent) != self.n or not (0 <= self.root < self.n or self.n == 0):
            raise ValueError("parent must list a parent for each of the n panels")
        if self.folds is not None and len(self.folds) != self.n:
            raise ValueError("folds must list a fold for each of the n panels")
        roots = [c for c, p in enumerate(self.parent) if p < 0]
        if self.n and roots != [self.root]:
            raise ValueError("parent must give one root (-1) and a parent for every panel")
        if any(p >= self.n for p in self.parent):
            raise ValueError("parent refers to a panel that does not exist")
        if self.n and len(self.order) != self.n:
            raise ValueError("the hinges do not reach every panel from the root (a cycle)")

    # ----------------------------------------------------------------------- constructors

    @classmethod
    def from_edges(cls, n: int, edges: Iterable[tuple[int, int]],
                   root: int | None = None) -> Tree:
        """The undirected tree ``edges`` hung from ``root`` (its centre when None)."""
        edges = list(edges)
        if len(edges) != n - 1:
            raise ValueError(f"a tree on {n} panels has {n - 1} hinges, got {len(edges)}")
        r = tree_centre(n, edges) if root is None else root
        order, parent, _ = breadth_first(adjacency(n, edges), r)
        if len(order) != n:
            raise ValueError("the hinges do not form one connected tree")
        return cls(n, r, tuple(parent))

    @classmethod
    def from_hinges(cls, n: int, root: int, hinges: Iterable) -> Tree:
        """The tree of ``hinges``: (parent, child, fold) triples or objects with ``parent``,
        ``child`` and ``fold`` (``fabkit.stacking.model.Hinge``)."""
        parent = [-1] * n
        folds: list[str | None] = [None] * n
        for h in hinges:
            p, c, fold = (h.parent, h.child, h.fold) if hasattr(h, "child") else h
            if parent[c] >= 0 or c == root:
                raise ValueError(f"panel {c} is the child of more than one hinge")
            parent[c], folds[c] = p, fold
        return cls(n, root, tuple(parent), tuple(folds))

    @classmethod
    def from_parents(cls, parent: Sequence[int]) -> Tree:
        """The tree of a parent array (-1 at the root)."""
        par = [int(p) for p in parent]
        roots = [c for c, p in enumerate(par) if p < 0]
        if len(roots) != 1:
            raise ValueError("parent must give one root (-1) and a parent for every panel")
        return cls(len(par), roots[0], tuple(par))

    # ----------------------------------------------------------------------- views, O(n)

    @cached_property
    def children(self) -> tuple[tuple[int, ...], ...]:
        """Children of every panel, in panel-id order."""
        kids: list[list[int]] = [[] for _ in range(self.n)]
        for c, p in enumerate(self.parent):
            if p >= 0:
                kids[p].append(c)
        return tuple(tuple(k) for k in kids)

    @cached_property
    def order(self) -> tuple[int, ...]:
        """Panels in breadth-first order from the root (children in id order)."""
        if self.n == 0:
            return ()
        return tuple(breadth_first(self.children, self.root)[0])

    @cached_property
    def depths(self) -> tuple[int, ...]:
        """Hinges between the root and every panel."""
        d = [0] * self.n
        for c in self.order[1:]:
            d[c] = d[self.parent[c]] + 1
        return tuple(d)

    @property
    def depth(self) -> int:
        """The most hinges between the root and any panel (spec ``tree_depth``; 0 for one)."""
        return max(self.depths, default=0)

    @cached_property
    def degrees(self) -> tuple[int, ...]:
        """Hinges of every panel (its tree degree)."""
        deg = [len(k) for k in self.children]
        for c, p in enumerate(self.parent):
            if p >= 0:
                deg[c] += 1
        return tuple(deg)

    def edges(self) -> list[tuple[int, int]]:
        """The hinges as (parent, child), sorted (the order of a stacking file's hinges)."""
        return sorted((p, c) for c, p in enumerate(self.parent) if p >= 0)

    def hinges(self) -> list[tuple[int, int, str | None]]:
        """The hinges as (parent, child, fold), sorted by (parent, child)."""
        folds = self.folds or (None,) * self.n
        return [(p, c, folds[c]) for p, c in self.edges()]

    def centre(self) -> int:
        """This tree's centre (:func:`tree_centre`); independent of the root."""
        return tree_centre(self.n, self.edges())
