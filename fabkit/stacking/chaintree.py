"""The final tree T_s chosen for short chains (paper Sec. 2.4, Fig. 14) from all usable hinges.

Any spanning tree of the usable hinges H of a stacked state is a valid stacking
(``../shared/notes/stacking-observations.md`` 1), so the tree is a free last choice. The
breadth-first tree from the centre (:func:`fabkit.stacking.hinges.best_tree`) is the
shallowest, but it drops the hinges of H where the breadth-first fronts meet, and on a pile
pair joined by two side folds at levels x1 < x2 the fronts meet exactly at the side fold of
x2 (both ways round the cycle are x2 - x1 + 1 hinges long): one panel of it keeps two
hinges, not three, and the chain through it is not cut.

The chain components are what is left of T_s after removing its high-degree nodes S (three
or more hinges); for a tree their number is

    c = 1 - |S| + sum_{s in S} deg(s) - e(S, S),

(contract each component of S and of the rest: a tree of e(S, rest) edges), and the average
chain ``avg_chain`` = (n - |S|) / c. :func:`chain_tree` raises c by edge swaps: put a hinge of
H not in the tree in, take out the edge of its cycle that gains the most components, then
adds the least to the sum of depths (the position error grows with depth, Sec. 2.3), and
repeats while a swap gains (components first, then depth). Every tree it returns is still a
spanning tree of H.

With a hinge ``cost`` (the plannability constraint of issue 12.3: the turning side folds,
fabkit.stacking.plannable), a swap is ranked by the cost it saves first: a costly tree hinge
is swapped out for a free hinge of H that closes a cycle through it even when that loses chain
components, and no swap brings a costly hinge in unless it takes one out.
"""

from __future__ import annotations

from collections.abc import Sequence
from collections.abc import Set as AbstractSet

from fabkit.tree import Tree

MAX_PASSES = 6
"""Passes over the hinges of H outside the tree (each pass tries every one once); a work
budget, so the tree is the same on any machine."""


def chain_count(tree: Tree) -> int:
    """The number of chain components of ``tree`` (the module formula). Cost: O(n)."""
    deg = tree.degrees
    s = [d >= 3 for d in deg]
    c = 1 - sum(s) + sum(d for d, hi in zip(deg, s, strict=True) if hi)
    c -= sum(1 for u, w in tree.edges() if s[u] and s[w])
    return c if any(s) else 1


def _local(nodes, deg, adj_t) -> int:
    """The part of the component count that ``nodes`` and their tree edges contribute:
    sum over nodes in S of deg - 1, minus the S-S tree edges touching them (each once)."""
    total = 0
    seen = set()
    for v in nodes:
        if deg[v] >= 3:
            total += deg[v] - 1
            for x in adj_t[v]:
                if deg[x] >= 3:
                    e = (v, x) if v < x else (x, v)
                    if e not in seen:
                        seen.add(e)
                        total -= 1
    return total


def chain_tree(n: int, hinges: Sequence[tuple[int, int]], tree: Tree,
               passes: int = MAX_PASSES,
               cost: AbstractSet[tuple[int, int]] | None = None) -> Tree:
    """A spanning tree of ``hinges`` (usable hinges H, which ``tree`` spans) with at least as
    many chain components as ``tree``, and for as many, no greater sum of depths; hung from
    its centre.

    Each swap: a hinge e = (u, w) of H outside the tree; the tree path u .. w (its cycle);
    for every edge f = (a, b) of that path the gain in components (only the degrees and tree
    edges at u, w, a and b change, :func:`_local`) and the change of the depth sum (the part
    of the tree that f cut off hangs from e instead, re-rooted: each panel of it hanging off
    the path at path panel p moves from depth d_p to depth(u) + 1 + depth(w) - d_p). The best
    swap by (gain, -depth change) is made when it gains. Deterministic (H sorted, ties by
    position on the path). Cost: O(passes * |H - T| * (n + cycle)).
    """
    edges = {(min(u, w), max(u, w)) for u, w in tree.edges()}
    extra = sorted({(min(u, w), max(u, w)) for u, w in hinges} - edges)
    if not extra:
        return tree
    root = tree.root
    cur = tree
    views = _views(cur)
    for _ in range(passes):
        improved = False
        for e in extra:
            if e in edges:
                continue
            swap = _best_swap(cur, e, *views, cost=cost)
            if swap is None:
                continue
            edges.discard(swap)
            edges.add(e)
            cur = Tree.from_edges(n, edges, root)
            views = _views(cur)
            improved = True
        extra = sorted({(min(u, w), max(u, w)) for u, w in hinges} - edges)
        if not improved:
            break
    if cur is tree:
        return tree
    return Tree.from_edges(n, edges)


def _views(t: Tree) -> tuple[list[int], list[int], list[list[int]]]:
    """(degrees, subtree sizes, tree adjacency) of ``t``, which every swap test reads (the
    degrees and adjacency are changed and restored by it). Cost: O(n)."""
    par = t.parent
    adj_t = [list(t.children[v]) + ([par[v]] if par[v] >= 0 else []) for v in range(t.n)]
    return list(t.degrees), _sizes(t), adj_t


def _best_swap(t: Tree, e: tuple[int, int], deg: list[int], size: list[int],
               adj_t: list[list[int]],
               cost: AbstractSet[tuple[int, int]] | None = None) -> tuple[int, int] | None:
    """The tree edge to swap out for ``e`` (see :func:`chain_tree`), or None when no swap
    saves cost, gains components or, for as many, lowers the depth sum. Cost: O(cycle)."""
    par, dep = t.parent, t.depths
    u, w = e
    costly = cost if cost is not None else frozenset()
    cost_e = 1 if e in costly else 0
    # the two halves of the cycle: u .. lca and w .. lca, each listed from its end upwards
    a, b = u, w
    up_u, up_w = [u], [w]
    while a != b:
        if dep[a] >= dep[b]:
            a = par[a]
            up_u.append(a)
        else:
            b = par[b]
            up_w.append(b)
    best = None
    for side, other, path in ((w, u, up_w), (u, w, up_u)):
        # f = (path[i], path[i + 1]): the subtree of path[i] re-hangs from ``other`` via e
        base = dep[other] + 1 + dep[side]
        shift = 0  # depth change of the cut-off part, accumulated from path[0] upwards
        for i in range(len(path) - 1):
            p = path[i]
            hang = size[p] - (size[path[i - 1]] if i > 0 else 0)
            shift += (base - 2 * dep[p]) * hang
            x, y = p, path[i + 1]
            nodes = {u, w, x, y}
            before = _local(nodes, deg, adj_t)
            deg[u] += 1
            deg[w] += 1
            deg[x] -= 1
            deg[y] -= 1
            adj_t[u].append(w)
            adj_t[w].append(u)
            adj_t[x].remove(y)
            adj_t[y].remove(x)
            after = _local(nodes, deg, adj_t)
            adj_t[x].append(y)
            adj_t[y].append(x)
            adj_t[u].remove(w)
            adj_t[w].remove(u)
            deg[u] -= 1
            deg[w] -= 1
            deg[x] += 1
            deg[y] += 1
            f = (min(x, y), max(x, y))
            key = ((1 if f in costly else 0) - cost_e, after - before, -shift)
            if key > (0, 0, 0) and (best is None or key > best[0]):
                best = (key, f)
    return None if best is None else best[1]


def _sizes(t: Tree) -> list[int]:
    """Panels in the subtree of every panel. Cost: O(n)."""
    size = [1] * t.n
    for v in reversed(t.order):
        p = t.parent[v]
        if p >= 0:
            size[p] += size[v]
    return size


__all__ = ["MAX_PASSES", "chain_count", "chain_tree"]
