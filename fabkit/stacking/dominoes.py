"""Domino accordion: an exact stacking as one alternating Hamiltonian cycle folded in a snake.

What the level-parity rule forces (fabkit.stacking.exactness): with gap parity r, a 180-degree
hinge across a gap whose lower level has parity != r must be a flat edge. Inside a pile run
those hinges form a matching of flat edges inside the facets ("dominoes"), and the hinges
between dominoes cross gaps of parity r, where anything goes. So instead of growing piles
level by level (fabkit.stacking.ladder) the construction plans the whole stacking at once:

1. a Hamiltonian cycle C = v_0 ... v_{n-1} of the dual graph whose edges (v_{2j}, v_{2j+1})
   are all flat (:func:`alternating_cycle`; rotation-extension as in
   fabkit.stacking.hamiltonian, each extension and rotation keeping the alternation), n even;
2. C is cut into a path and folded over the pile grid like an accordion (paper Sec. 2.5.1):
   pile 1 up from level 0, a side fold at the top into pile 2, pile 2 down to level 0, a side
   fold there into pile 3, ... Heights come in equal pairs (pile 2 ends on level 0 where pile 1
   began: piles stand on the bed, without holes), each at most ceil(n / k) + 1.

Cut after a non-flat position (the path starts with a domino), the path's edges at even
positions are flat; pile heights are then even and r = 1: the steps over gaps (2j, 2j + 1)
are dominoes, the top side folds lie on levels of odd parity (corners allowed, their axis face
is up), the side folds on level 0 must be flat (the side-fold rule). Cut inside a domino, the
path starts with a single panel; heights are odd and r = 0: the steps over gaps (2j + 1,
2j + 2) are dominoes and every side fold lies on a level of parity 0. Where the side fold of a
junction goes is forced by the panel's pose (Eq. 1-2), so of all cuts (n of them, both ways
round C), pair heights and the eight symmetries of pile 1's pose, the construction takes those
whose piles walk over distinct cells of the W x D grid. It only needs each facet to hold an
even number of panels (the model has no odd facet, fabkit.stacking.sidestep.odd_facets):
table-1964 has none.

With many piles (more than WALK_PILES) a fixed list of heights almost never walks, since each
junction's direction is forced: the grid walk (:func:`_walk`) chooses the pair heights one
pair at a time instead, each choice placing the pair's two junctions and so their directions,
depth-first with backtracking inside a node budget. The walk is a forced random walk, so it
needs room: about one free cell for every two piles (table-1964 in 37 piles: none found on a
7 x 6 or 8 x 6 grid, 1-2 % of the starts on 8 x 7 and 8 x 8).

The poses are computed once for the cycle folded into one tall pile; a pile of the snake is
that fold moved by one of the eight symmetries of the square (a side fold is the 180-degree
fold mirrored across the hinge line, and Eq. 1-5 commute with the symmetries), so a candidate
layout costs O(k). The cycle's path is itself an exact tree with room for every hinge (the
witness); the solver chooses the final tree from all of H_exact(r) of the poses.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Sequence

import networkx as nx
import numpy as np

from fabkit.blossom import max_cardinality_matching
from fabkit.graph import facet_labels
from fabkit.kinematics import Pose
from fabkit.stacking.walk import DualTables, dual_tables
from fabkit.stacking.windows import join_cycles
from fabkit.tree import Tree


def rim_edges(graph: nx.Graph, sqs: Sequence[tuple[int, int, int, int]]) -> set[tuple[int, int]]:
    """Flat edges along a facet's boundary with a square across it: (a, b) of a square
    (a, b, c, d) with ab, cd flat and bc, da at corners, both ways round. Only such an edge,
    as an other-edge beside an other-edge of the next facet, lets a square move join the two
    cycles there (:func:`alternating_cycle`). Cost: O(squares)."""
    out = set()
    for a, b, c, d in sqs:
        if (graph.edges[a, b]["dihedral"] == 0 and graph.edges[c, d]["dihedral"] == 0
                and graph.edges[b, c]["dihedral"] != 0 and graph.edges[d, a]["dihedral"] != 0):
            out.update({(a, b), (b, a)})
    return out


def flat_matching(graph: nx.Graph, sqs: Sequence[tuple[int, int, int, int]],
                  rim: set[tuple[int, int]], seed: int = 0) -> list[int] | None:
    """A perfect matching of flat edges inside every facet (the dominoes): ``mate[v]``, or None
    when a facet has none (an odd facet, or a facet without a domino tiling). Each facet is a
    planar grid region, bipartite by a checkerboard colouring: Hopcroft-Karp per facet (edges
    in ``seed``'s order), then two parallel ``rim`` dominoes of a square are turned across it
    (a rim edge is better left to the other matching). Cost: O(E sqrt(n) + squares)."""
    n = graph.number_of_nodes()
    label = facet_labels(graph)
    colour = _colours(graph)
    rng = np.random.default_rng(seed)
    edges = [(u, w) for u, w, d in graph.edges(data=True) if d["dihedral"] == 0]
    by_facet: dict[int, list[tuple[int, int]]] = defaultdict(list)
    for i in rng.permutation(len(edges)):
        u, w = edges[i]
        by_facet[label[u]].append((u, w))
    mate = [-1] * n
    for f in sorted(by_facet):
        h = nx.Graph()
        h.add_edges_from(by_facet[f])
        tops = [v for v in h.nodes if colour[v] == 0]
        for a, b in nx.bipartite.hopcroft_karp_matching(h, top_nodes=tops).items():
            mate[a] = b
    if any(x < 0 for x in mate):
        return None
    for a, b, c, d in sqs:
        if (mate[a] == b and mate[c] == d and (a, b) in rim and (c, d) not in rim
                and graph.edges[b, c]["dihedral"] == 0 and graph.edges[d, a]["dihedral"] == 0):
            mate[b], mate[c], mate[d], mate[a] = c, b, a, d
    return mate


def _colours(graph: nx.Graph) -> list[int]:
    """Checkerboard colour of each panel inside its facet (2-colouring of the flat edges'
    components by breadth-first search)."""
    n = graph.number_of_nodes()
    colour = [-1] * n
    for s in range(n):
        if colour[s] >= 0:
            continue
        colour[s] = 0
        todo = [s]
        while todo:
            v = todo.pop()
            for u, d in graph[v].items():
                if d["dihedral"] == 0 and colour[u] < 0:
                    colour[u] = 1 - colour[v]
                    todo.append(u)
    return colour


def squares(tables: DualTables) -> list[tuple[int, int, int, int]]:
    """Every 4-cycle (a, b, c, d) of the dual graph, in each rotation and direction (the
    panels around a mesh vertex of valence 4). Cost: O(n deg^3)."""
    adj = tables.adj
    out = []
    for a in range(len(adj)):
        for b in adj[a]:
            for c in adj[b]:
                if c == a:
                    continue
                for d in adj[c]:
                    if d != b and d != a and a in adj[d]:
                        out.append((a, b, c, d))
    return out


class TwoFactor:
    """Disjoint alternating cycles covering every panel: ``mate`` (the dominoes, flat) and
    ``other`` (a perfect matching of the remaining edges); every cycle alternates them, so
    every cycle keeps its corner edges in ``other`` -- the form an exact accordion needs.
    ``cycle[v]`` is the id of v's cycle, ``members[id]`` its panels."""

    def __init__(self, mate: list[int], other: list[int]) -> None:
        self.mate = mate
        self.other = other
        n = len(mate)
        self.cycle = [-1] * n
        self.members: dict[int, list[int]] = {}
        for v in range(n):
            if self.cycle[v] < 0:
                self._label(v, v)

    def _label(self, v: int, cid: int) -> None:
        out = []
        x = v
        while True:
            out.append(x)
            y = self.mate[x]
            out.append(y)
            x = self.other[y]
            if x == v:
                break
        for u in out:
            self.cycle[u] = cid
        self.members[cid] = out

    def relabel(self, nodes: Sequence[int]) -> None:
        """Recompute the cycles through ``nodes`` after a move. Cost: their lengths."""
        old = {self.cycle[v] for v in nodes}
        for c in old:
            self.members.pop(c, None)
        for v in nodes:
            self.cycle[v] = -1
        for v in nodes:
            if self.cycle[v] < 0:
                self._label(v, v)
        # panels of the old cycles not reached from ``nodes`` cannot exist (they are joined)

    def count(self) -> int:
        """Number of cycles."""
        return len(self.members)

    def tour(self) -> list[int]:
        """The panels of the single cycle, v_0 v_1 = a domino, v_1 v_2 = other, ..."""
        (c,) = self.members.values()
        return list(c)


def _move(tf: TwoFactor, flat, sq) -> str | None:
    """The square move (a, b, c, d) allows: "other" when ab and cd are other-edges (they
    become bc and da), "mate" when they are dominoes and bc, da are flat; else None."""
    a, b, c, d = sq
    mate, other = tf.mate, tf.other
    if other[a] == b and other[c] == d and mate[b] != c and mate[d] != a:
        return "other"
    if mate[a] == b and mate[c] == d and c in flat[b] and a in flat[d] \
            and other[b] != c and other[d] != a:
        return "mate"
    return None


def _apply(tf: TwoFactor, kind: str, sq) -> None:
    a, b, c, d = sq
    m = tf.other if kind == "other" else tf.mate
    m[b], m[c], m[d], m[a] = c, b, a, d


def _swap(tf: TwoFactor, cid: int) -> None:
    """Exchange the dominoes and the other-edges of cycle ``cid`` (all its edges flat)."""
    cyc = tf.members[cid]
    k = len(cyc)
    for j in range(0, k, 2):
        a, b, x = cyc[j], cyc[j + 1], cyc[(j + 2) % k]
        tf.mate[b], tf.mate[x] = x, b
        tf.other[a], tf.other[b] = b, a
    tf.relabel(cyc[:1])


SMALL_FACET = 8
"""Facets of at most this many panels (the 2 x 2 ends of table legs) keep the rim edges
beside them out of new dominoes: only an other-edge there lets their cycle join."""

EXCHANGE_DEPTH = 8
"""Most other-edges an exchange (:func:`_exchange`) replaces besides the ones at x and y."""


def _exchange(tf: TwoFactor, adj, flat, x: int, y: int, avoid: set[int],
              kind: str = "other") -> bool:
    """Swap one matching along a short alternating cycle through the edge xy, found
    depth-first within EXCHANGE_DEPTH steps and off ``avoid``: with ``kind`` "other", make
    xy an other-edge (x - y - other[y] - z_1 - other[z_1] - ... - other[x] - x); with
    "mate", take the domino xy out of the dominoes (y - z_1 - mate[z_1] - ... - x, the new
    dominoes flat). New edges are neither dominoes nor other-edges. The cycles it touches
    may split or join; True when done. Cost: O(3^EXCHANGE_DEPTH)."""
    mate, other = tf.mate, tf.other
    m = other if kind == "other" else mate
    if kind == "other":
        if mate[x] == y or other[x] == y:
            return False
        start, goal = other[y], other[x]
    else:
        if mate[x] != y:
            return False
        start, goal = y, x
    used = {x, y, start, goal} | avoid
    if start in avoid or goal in avoid or (kind == "other" and len({x, y, start, goal}) < 4):
        return False
    trail: list[tuple[int, int]] = []

    def new_edge(u: int, w: int) -> bool:
        return mate[u] != w and other[u] != w and (kind == "other" or w in flat[u])

    def dfs(u: int, depth: int) -> bool:
        if goal in adj[u] and new_edge(u, goal):
            trail.append((u, goal))
            return True
        if depth == 0:
            return False
        for z in adj[u]:
            if z in used or not new_edge(u, z):
                continue
            w = m[z]
            if w in used:
                continue
            used.update((z, w))
            trail.append((u, z))
            if dfs(w, depth - 1):
                return True
            trail.pop()
            used.difference_update((z, w))
        return False

    if not dfs(start, EXCHANGE_DEPTH):
        return False
    touched = [x, y]
    if kind == "other":
        m[x], m[y] = y, x
    for u, w in trail:
        m[u], m[w] = w, u
        touched += [u, w]
    tf.relabel(touched)
    return True


def _free_other(tf: TwoFactor, adj, flat, x: int, y: int, avoid: set[int]) -> bool:
    """Make xy an other-edge, taking it out of the dominoes first when it is one."""
    if tf.other[x] == y:
        return True
    if tf.mate[x] == y and not _exchange(tf, adj, flat, x, y, avoid, "mate"):
        return False
    return _exchange(tf, adj, flat, x, y, avoid, "other")


def _join(tf: TwoFactor, flat, by_edge, adj, label, cid: int) -> bool:
    """One targeted join of cycle ``cid`` (module :func:`alternating_cycle`); True when it
    joined another cycle."""
    cyc = list(tf.members[cid])
    inside = set(cyc)
    one_facet = len({label[v] for v in cyc}) == 1
    k = len(cyc)
    for j in range(k):
        for p, q in ((cyc[j], cyc[(j + 1) % k]), (cyc[(j + 1) % k], cyc[j])):
            for y, x in by_edge.get((p, q), ()):
                if x in inside or y in inside:
                    continue
                if tf.other[p] != q:
                    if one_facet and tf.mate[p] == q:
                        _swap(tf, tf.cycle[p])
                    elif not _free_other(tf, adj, flat, p, q, {x, y}):
                        continue
                    if tf.cycle[p] == tf.cycle[x]:
                        continue
                inside = set(tf.members[tf.cycle[p]])
                if not _free_other(tf, adj, flat, x, y, inside):
                    continue
                s2 = (p, q, y, x)
                if tf.cycle[p] != tf.cycle[y] and _move(tf, flat, s2) == "other":
                    _apply(tf, "other", s2)
                    tf.relabel(s2)
                    return True
    return False


def alternating_cycles(graph: nx.Graph, seed: int = 0, passes: int = 150) -> TwoFactor | None:
    """Disjoint alternating cycles covering every panel, as few as the moves below reach
    within ``passes`` (one: a Hamiltonian cycle v_0 ... v_{n-1} whose edges (v_{2j},
    v_{2j+1}) are flat, every visit of it to a facet covering an even number of panels), or
    None when the model has no dominoes (an odd facet) or no matching of the other edges.

    Construction: dominoes M (:func:`flat_matching`), a perfect matching N of the other edges
    (fabkit.blossom, Edmonds' algorithm), so M + N is a set of disjoint alternating cycles; then
    square moves merge them -- around a mesh vertex of valence 4 with panels a, b, c, d, two
    N edges ab, cd become bc, da, or two dominoes ab, cd become the flat bc, da (both keep
    every cycle alternating; on two cycles they join them) -- and, where no merge is left,
    moves inside one cycle (kept unless they split it) and the exchange of M and N on a cycle
    inside one facet reshape the cycles next to the smallest one until a merge appears.
    ``passes`` over the squares bound the work (deterministic for the seed).
    Cost: O(passes * squares) plus O(n) per reshaping move.
    """
    n = graph.number_of_nodes()
    if n < 4 or n % 2:
        return None
    tables = dual_tables(graph)
    sqs = squares(tables)
    rim = rim_edges(graph, sqs)
    mate = flat_matching(graph, sqs, rim, seed)
    if mate is None:
        return None
    label0 = facet_labels(graph)
    size = defaultdict(int)
    for v in range(n):
        size[label0[v]] += 1
    guard = set()
    for a, b, _, d in sqs:
        if (a, b) in rim and size[label0[d]] <= SMALL_FACET:
            guard.update({(a, b), (b, a)})
    flat = [{u for u in f if (v, u) not in guard} for v, f in enumerate(tables.flat)]
    other = max_cardinality_matching(
        [[u for u in tables.adj[v] if u != mate[v]] for v in range(n)], perfect=True)
    if other is None:
        return None
    tf = TwoFactor(mate, other)
    label = facet_labels(graph)
    rng = np.random.default_rng(seed)
    by_edge: dict[tuple[int, int], list[tuple[int, int]]] = defaultdict(list)
    for a, b, c, d in sqs:
        by_edge[(a, b)].append((c, d))
    for _ in range(passes):
        if tf.count() == 1:
            break
        merged = False
        for q in rng.permutation(len(sqs)):
            sq = sqs[q]
            if tf.cycle[sq[0]] == tf.cycle[sq[2]]:
                continue
            kind = _move(tf, flat, sq)
            if kind is not None:
                _apply(tf, kind, sq)
                tf.relabel(sq)
                merged = True
        if merged:
            continue
        # no merge left: exchange M and N on cycles inside one facet, and reshape the
        # cycles around a small one (chosen at random among the smallest half)
        for c in sorted(tf.members):
            cyc = tf.members.get(c)
            if cyc is not None and len({label[v] for v in cyc}) == 1 and rng.random() < 0.5:
                _swap(tf, c)
        # then join a small cycle P to a neighbour through a square (p, q, y, x) with p, q on
        # P: first make pq an other-edge (exchange on P, inside one facet) and xy one (the
        # square move (other[y], y, x, other[x]) turns those two other-edges into yx and
        # the edge across), then the square move joins P
        for small in sorted(tf.members, key=lambda c: (len(tf.members[c]), c))[:-1]:
            if small in tf.members and _join(tf, flat, by_edge, tables.adj, label, small):
                break
    return tf


# --- the snake: the cycle folded over the pile grid -----------------------------------------

CYCLE_SEEDS = 8
"""Seeds of :func:`alternating_cycles` a snake run tries until one gives a single cycle (each
costs about 1 s on 2000 panels)."""

CYCLE_SEED_CUT = 12
"""A seed that leaves more cycles than this ends the seed loop: the join
(fabkit.stacking.windows) is needed anyway. Measured, seed by seed: table-1964 leaves 1-6
(a later seed gives one), subdivided models 1-10 up to tower-462 x2 (1848 panels; seed 2
gives one), and 11-72 on poly250 x2, fish-852 x2 and poly500 x2, where no seed of 16 gave
one."""

SLACK = 2
"""How far below ceil(n / k) + 1 a pair of piles may be cut (in steps of 2 levels)."""


def _act(s: tuple[int, int], p: Pose) -> tuple[int, int]:
    """(o, f) of pose p moved by the square symmetry s = (kind, q): kind 0 turns the cell
    corners by q (c -> c + q), kind 1 mirrors them (c -> q - c, which flips the facing)."""
    kind, q = s
    if kind == 0:
        return (p.o + q) % 4, p.f
    return (q - p.o) % 4, -p.f


def _solve(p: Pose, o: int, f: int) -> tuple[int, int]:
    """The symmetry s with _act(s, p) == (o, f)."""
    return (0, (o - p.o) % 4) if f == p.f else (1, (o + p.o) % 4)


HEIGHT_LISTS = 16
"""At most this many pile-height lists per parity (:func:`_heights`): their number grows
exponentially with the pairs (table-1964 in 43 piles: over 10^8), and each is tried at every
cut of the cycle. Up to 6 piles there are at most 3."""


def _heights(n: int, k: int, h_max: int, parity: int) -> list[list[int]]:
    """Pile heights of a snake: equal pairs (piles 2j, 2j + 1) of the given parity between
    h_max - 2 SLACK and h_max, the last pile alone when k is odd, summing to n; the first
    :data:`HEIGHT_LISTS` in depth-first order (branches that can no longer sum to n are cut:
    cost O(HEIGHT_LISTS * k * SLACK))."""
    pairs = k // 2
    lo = max(1, h_max - 2 * SLACK)
    opts = [h for h in range(lo, h_max + 1) if h % 2 == parity]
    out: list[list[int]] = []
    if not opts:
        return out
    last_lo, last_hi = (1, h_max) if k % 2 == 1 else (0, 0)

    def rec(prefix: list[int], left: int) -> None:
        if len(out) >= HEIGHT_LISTS:
            return
        rest = pairs - len(prefix)
        if not 2 * rest * opts[0] + last_lo <= left <= 2 * rest * opts[-1] + last_hi or (
                k % 2 == 0 and (left - 2 * rest * opts[0]) % 4):
            return  # cannot sum to n any more (pairs add 2 h, h of one parity: steps of 4)
        if rest == 0:
            if k % 2 == 1 and 1 <= left <= h_max:
                out.append([h for x in prefix for h in (x, x)] + [left])
            elif k % 2 == 0 and left == 0:
                out.append([h for x in prefix for h in (x, x)])
            return
        for h in opts:
            if 2 * h <= left:
                rec(prefix + [h], left - 2 * h)

    rec([], n)
    return out


def is_alternating_cycle(graph: nx.Graph, cycle: Sequence[int]) -> bool:
    """Is ``cycle`` a Hamiltonian cycle of ``graph`` whose edges (v_{2j}, v_{2j+1}) are all
    flat (the form :func:`snake_poses` folds exactly)? Cost: O(n)."""
    n = graph.number_of_nodes()
    if len(cycle) != n or n % 2 or set(cycle) != set(range(n)):
        return False
    for i in range(n):
        u, w = cycle[i], cycle[(i + 1) % n]
        if not graph.has_edge(u, w) or (i % 2 == 0 and graph.edges[u, w]["dihedral"] != 0):
            return False
    return True


def snake_poses(graph: nx.Graph, cycle: Sequence[int], k: int, grid: tuple[int, int],
                seed: int = 0, want: int = 2,
                max_levels: int | None = None) -> list[tuple[list[Pose], Tree, int]]:
    """Up to ``want`` (poses, the path's tree, gap parity r) of ``cycle`` (an alternating
    Hamiltonian cycle, :func:`alternating_cycles`) folded into k piles on the W x D ``grid``
    (module doc): every cut (offset, either way round), pair heights and symmetry of pile 1
    whose junctions step to distinct cells inside the grid, keep the side-fold rule (a side
    fold on level 0 at r = 1 is flat) and leave room for the hinges at the level-0 junctions
    (the side fold and the piles' hinges over gap 0 on different cell sides). Offsets are
    tried from a ``seed``-chosen one on. Up to WALK_PILES piles the height lists of
    :func:`_heights` are tried at every cut; above it, or where those find nothing, the grid
    walk (:func:`_walk`) from each cut within WALK_NODES pair choices; ``max_levels`` (the
    levels the printer's bed holds, fabkit.printers.SNAKE_SLACK) lets the walk's piles reach
    that many levels instead of ceil(n / k) + 1: the pair heights then have room around the
    mean n / k, which is what lets a forced walk fill a compact grid. Cost: O(n) to fold the
    cycle, O(k) per candidate, O(W D) per walk step.
    """
    from fabkit.kinematics import child_pose

    n = len(cycle)
    if not is_alternating_cycle(graph, cycle):
        return []
    h_max = -(-n // k) + 1
    tables = dual_tables(graph)
    sides = tables.sides
    w_grid, d_grid = grid
    # one-pile (o, f) of the cycle walked twice, both ways round
    walks = []
    for seq in (list(cycle), list(cycle)[::-1]):
        seq2 = seq + seq
        ps = [Pose(0, 0, 0, 0, 1)]
        for i in range(1, 2 * n):
            su, sw = sides[(seq2[i - 1], seq2[i])]
            ps.append(child_pose(ps[-1], su, sw, "valley"))
        walks.append((seq2, ps))
    rng = np.random.default_rng(seed)
    first = int(rng.integers(n))
    syms = [(kind, q) for kind in (0, 1) for q in range(4)]
    out: list[tuple[list[Pose], Tree, int]] = []

    def keep(got) -> bool:
        poses, path = got
        out.append((poses, Tree.from_edges(n, zip(path, path[1:], strict=False)), r))
        return len(out) >= want

    if k <= WALK_PILES:
        heights = {r: _heights(n, k, h_max, 0 if r == 1 else 1) for r in (0, 1)}
        for step in range(n):
            off = (first + step) % n
            r = 1 if off % 2 == 0 else 0
            for seq2, ps in walks:
                for hs in heights[r]:
                    for s1 in syms:
                        got = _layout(tables, seq2, ps, off, hs, s1, r, (w_grid, d_grid),
                                      child_pose)
                        if got is None:
                            continue
                        if keep(got):
                            return out
                        break  # one symmetry per cut and heights is enough
        if out:
            return out
    budget = [WALK_NODES]
    h_walk = max(h_max, max_levels or 0)
    for step in range(n):
        off = (first + step) % n
        r = 1 if off % 2 == 0 else 0
        for seq2, ps in walks:
            for s1 in syms:
                if budget[0] <= 0:
                    return out
                got = _walk(tables, seq2, ps, off, s1, r, (w_grid, d_grid), k, h_walk, budget,
                            child_pose)
                if got is not None:
                    if keep(_place(seq2, ps, off, *got)):
                        return out
                    break
            else:
                continue
            break  # one walk per cut
    return out


def _junction(tables, seq2, ps, off, b, sym, cell, h_here, h_next, top, r, child_pose):
    """The side fold after index ``b`` (the last panel of a pile of height ``h_here`` on
    ``cell`` whose poses are the one-pile poses moved by ``sym``; at the top of the pile when
    ``top``, else on level 0): (next pile's cell, its symmetry), or None when the fold breaks a
    rule -- a corner side fold on level 0 at r = 1 would hang (the side-fold rule), or a
    hinge over gap 0 beside it (the pile's own, or the next pile's when ``h_next`` > 1) would
    take the side fold's slot on the cell side (fabkit.stacking.clearance). Cost: O(1)."""
    from fabkit.kinematics import DIRECTIONS

    sides = tables.sides
    u, w = seq2[off + b], seq2[off + b + 1]
    o, f = _act(sym, ps[off + b])
    cx, cy = cell
    pu = Pose(cx, cy, h_here - 1 if top else 0, o, f)
    su, sw = sides[(u, w)]
    j = pu.side_direction(su)
    if not top:
        if r == 1 and tables.corner(u, w):
            return None  # a corner side fold on level 0 would hang (side-fold rule)
        if h_here > 1 and pu.side_direction(sides[(u, seq2[off + b - 1])][0]) == j:
            return None  # the pile's hinge over gap 0 takes the side fold's slot
    dx, dy = DIRECTIONS[j]
    q = child_pose(pu, su, sw, "side")
    if not top and h_next > 1 and \
            q.side_direction(sides[(w, seq2[off + b + 2])][0]) == (j + 2) % 4:
        return None
    return (cx + dx, cy + dy), _solve(ps[off + b + 1], q.o, q.f)


def _layout(tables, seq2, ps, off, hs, s1, r, grid, child_pose):
    """The poses of one snake candidate, or None (see :func:`snake_poses`)."""
    cells = [(0, 0)]
    syms = [s1]
    a = 0
    k = len(hs)
    for m in range(k - 1):
        b = a + hs[m] - 1  # last index of pile m
        got = _junction(tables, seq2, ps, off, b, syms[m], cells[m], hs[m], hs[m + 1],
                        m % 2 == 0, r, child_pose)
        if got is None or got[0] in cells:
            return None
        cells.append(got[0])
        syms.append(got[1])
        a = b + 1
    xs = [c[0] for c in cells]
    ys = [c[1] for c in cells]
    if max(xs) - min(xs) >= grid[0] or max(ys) - min(ys) >= grid[1]:
        return None
    return _place(seq2, ps, off, hs, cells, syms)


def _place(seq2, ps, off, hs, cells, syms):
    """(poses, path) of a snake whose pile m stands on ``cells[m]`` (moved so that the
    smallest x and y are 0) with ``hs[m]`` panels, moved by ``syms[m]``. Cost: O(n)."""
    n = len(seq2) // 2
    mx = min(c[0] for c in cells)
    my = min(c[1] for c in cells)
    poses: list[Pose | None] = [None] * n
    a = 0
    for m in range(len(hs)):
        cx, cy = cells[m][0] - mx, cells[m][1] - my
        for t in range(hs[m]):
            i = a + t
            o, f = _act(syms[m], ps[off + i])
            z = t if m % 2 == 0 else hs[m] - 1 - t
            poses[seq2[off + i]] = Pose(cx, cy, z, o, f)
        a += hs[m]
    path = [seq2[off + i] for i in range(n)]
    return poses, path


# --- the grid walk: many piles ---------------------------------------------------------------

WALK_PILES = 6
"""Up to this many piles the snake tries the :func:`_heights` lists at every cut (a few lists,
each laid out in O(k)); above it, and where those find nothing, the grid walk
(:func:`_walk`) chooses the heights pair by pair."""

WALK_SLACK = 4
"""How far below ceil(n / k) + 1 a pair of the grid walk may be cut (in steps of 2 levels)."""

WALK_NODES = 200_000
"""Work budget of the grid walk of one snake run: pair choices tried, over all starts."""

WALK_START_NODES = 1000
"""Pair choices one start (cut, direction, symmetry of pile 1) of the grid walk may try."""


def _sums_reach(left: int, rest: int, lo: int, hi: int, last: int) -> bool:
    """Can ``rest`` pairs of heights in lo, lo + 2, ..., hi (2 h panels each) plus, when
    ``last`` > 0, one pile of 1..``last`` panels hold exactly ``left`` panels? Cost: O(1)."""
    smin, smax = rest * lo, rest * hi  # sums S of the pairs' h: smin, smin + 2, ..., smax
    if last == 0:
        if left % 2:
            return False
        a = b = left // 2
    else:
        a, b = -((last - left) // 2), (left - 1) // 2  # 1 <= left - 2 S <= last
    a, b = max(a, smin), min(b, smax)
    if a > b:
        return False
    if (a - smin) % 2:
        a += 1
    return a <= b


def _walk(tables, seq2, ps, off, s1, r, grid, k, h_max, budget, child_pose):
    """A grid walk of the snake from cut ``off`` with pile 1 moved by ``s1`` on cell (0, 0) of
    the W x D ``grid``: (heights, cells, symmetries) or None.

    Depth-first over the pairs of piles (2j, 2j + 1): each pair's height h (parity 1 - r,
    between h_max - 2 WALK_SLACK -- or floor(n / k) - WALK_SLACK when that is lower, an
    ``h_max`` well above the mean -- and h_max, the rest still able to sum to n) puts the
    pair's two side folds at cycle positions a + h - 1 (top) and a + 2 h - 1 (level 0), and
    the pose there forces their direction (Eq. 1-2, :func:`_junction`); a choice is kept only
    when both cells are free and inside the grid and the free cells reachable from the last
    one can still take the piles left. Choices are tried in Warnsdorff's order (the cell with
    the fewest free neighbours first, then the height nearest the even share). ``budget`` is
    a one-element list of pair choices still allowed (shared by all starts of a run); one
    start tries at most WALK_START_NODES. Cost: O(choices * W * D)."""
    from fabkit.kinematics import DIRECTIONS

    n = len(seq2) // 2
    w_grid, d_grid = grid
    pairs = k // 2
    last = h_max if k % 2 else 0
    parity = 0 if r == 1 else 1
    lo = max(2, min(h_max - 2 * WALK_SLACK, n // k - WALK_SLACK))
    lo += (lo - parity) % 2
    hi = h_max - (h_max - parity) % 2
    if lo > hi or not _sums_reach(n, pairs, lo, hi, last):
        return None
    used = {(0, 0)}
    cells = [(0, 0)]
    syms = [s1]
    hs: list[int] = []
    left_here = [WALK_START_NODES]

    def free(c) -> bool:
        return 0 <= c[0] < w_grid and 0 <= c[1] < d_grid and c not in used

    def exits(c) -> int:
        return sum(free((c[0] + dx, c[1] + dy)) for dx, dy in DIRECTIONS)

    stride = d_grid + 1  # cell (x, y) is bit x * stride + y; bit y = d_grid is a guard
    inside = sum(1 << (x * stride + y) for x in range(w_grid) for y in range(d_grid))

    def room(c) -> int:
        """How many more piles a walk from head ``c`` can still take: the free cells it
        reaches, less the dead ends (one way in, counting the head) beyond the one it may
        end in. Bit masks of the grid (a flood fill of shifts): O(W D) word operations."""
        head = 1 << (c[0] * stride + c[1])
        free_m = inside & ~sum(1 << (x * stride + y) for x, y in used)
        seen = head
        while True:
            grown = seen | (((seen << 1) | (seen >> 1) | (seen << stride)
                             | (seen >> stride)) & free_m)
            if grown == seen:
                break
            seen = grown
        reached = seen & ~head
        a = free_m | head  # a reached cell's ways: its neighbours free or the head
        n1, n2, n3, n4 = a >> 1, a << 1, a >> stride, a << stride
        two = (n1 & n2) | (n1 & n3) | (n1 & n4) | (n2 & n3) | (n2 & n4) | (n3 & n4)
        dead = (reached & ~two).bit_count()
        return reached.bit_count() - max(0, dead - 1)

    def rec(a: int, left: int) -> bool:
        m = len(hs)  # the pair's first pile
        rest = pairs - m // 2
        if rest == 0:
            if last:
                hs.append(left)
            return True
        share = left / (k - m)
        choices = []
        for h in range(lo, hi + 1, 2):
            if budget[0] <= 0 or left_here[0] <= 0:
                return False
            if not _sums_reach(left - 2 * h, rest - 1, lo, hi, last):
                continue
            budget[0] -= 1
            left_here[0] -= 1
            one = _junction(tables, seq2, ps, off, a + h - 1, syms[m], cells[m], h, h, True,
                            r, child_pose)
            if one is None or not free(one[0]):
                continue
            if rest == 1 and not last:
                choices.append((0, 0, h, one, None))
                continue
            h_next = left - 2 * h if rest == 1 else lo
            used.add(one[0])
            two = _junction(tables, seq2, ps, off, a + 2 * h - 1, one[1], one[0], h, h_next,
                            False, r, child_pose)
            if two is not None and free(two[0]):
                used.add(two[0])
                if room(two[0]) >= k - m - 3:
                    choices.append((exits(two[0]), abs(h - share), h, one, two))
                used.discard(two[0])
            used.discard(one[0])
        choices.sort(key=lambda c: c[:3])
        for _, _, h, one, two in choices:
            hs.extend((h, h))
            for step in (one, two):
                if step is not None:
                    used.add(step[0])
                    cells.append(step[0])
                    syms.append(step[1])
            if rec(a + 2 * h, left - 2 * h):
                return True
            hs[-2:] = []
            for step in (one, two):
                if step is not None:
                    used.discard(step[0])
                    cells.pop()
                    syms.pop()
        return False

    if not rec(0, n):
        return None
    return hs, cells, syms


def domino_snakes(graph: nx.Graph, k: int, grid: tuple[int, int],
                  seed: int = 0,
                  max_levels: int | None = None) -> list[tuple[list[Pose], Tree, int]]:
    """The exact stackings of the domino accordion for the solver's exact variant list:
    :func:`snake_poses` of the first single cycle :func:`alternating_cycles` gives with seeds
    ``seed``, ``seed`` + 1, ... (at most CYCLE_SEEDS, and none after a seed that leaves more
    than CYCLE_SEED_CUT cycles), or [] at once when a facet is odd or n is odd (no dominoes:
    fabkit.stacking.sidestep.odd_facets). When no seed tried gives one cycle (narrow parts:
    merlons, a model split by fabkit.surface.subdivide), the fewest are joined by exact
    window re-solves (fabkit.stacking.windows.join_cycles). ``max_levels``: the grid walk's
    height cap (:func:`snake_poses`).
    Cost: up to CYCLE_SEEDS cycle searches of O(passes * squares), then the bounded join."""
    from fabkit.stacking.sidestep import odd_facets

    n = graph.number_of_nodes()
    if n % 2 or n < 4 or k < 1 or odd_facets(graph):
        return []
    fewest = None
    for j in range(CYCLE_SEEDS):
        tf = alternating_cycles(graph, seed + j)
        if tf is None:
            return []
        if tf.count() == 1:
            return snake_poses(graph, tf.tour(), k, grid, seed=seed, max_levels=max_levels)
        if fewest is None or tf.count() < fewest.count():
            fewest = tf
        if tf.count() > CYCLE_SEED_CUT:
            break
    tables = dual_tables(graph)
    joined = join_cycles(tables.adj, tables.flat, fewest.mate, fewest.other, seed)
    if joined is None:
        return []
    return snake_poses(graph, TwoFactor(*joined).tour(), k, grid, seed=seed,
                       max_levels=max_levels)


__all__ = ["TwoFactor", "alternating_cycles", "domino_snakes", "is_alternating_cycle",
           "flat_matching", "rim_edges", "snake_poses", "squares"]
