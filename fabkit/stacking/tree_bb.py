"""The most compact stacked state Q_s of a given tree T_s: branch and bound (paper Sec. 3.1).

The user already has an unfolding (a spanning tree of the dual graph G) and wants the stacked
state with the fewest piles (occupied cells), ties broken by the fewest levels.

Search. The panels are placed one at a time in a fixed order, breadth-first from the root
(children by panel id). The root sits at pose (0, 0, 0, 0, +1); every other panel is folded
from its already placed parent with a valley, mountain or side fold (Eq. 1-5, three branches).
A branch dies on a collision (two panels in one cell and level, Eq. 6). Piles and levels can
only grow along a branch (Sec. 3.1), so a branch is cut as soon as a lower bound on what it can
still reach is no better than the best stacking found, (piles, levels) compared in that order.

Bounds.

- Upper bound (Eq. 9): P <= 1 + n_D3 + 2 n_D4, n_Dd the panels with d hinges in T_s (a chain
  gives 1). The search starts with it as the incumbent bound. Eq. 9 is the paper's estimate;
  if no stacking within it exists on this grid the search runs again without it (the
  statistics say ``eq9_held: False``).
- Global lower bound: a panel has two sides (front and back), so at most two of its hinged
  neighbours share its cell (one level above, one below); the others are side folds, each
  into a different neighbouring cell (its sides lie on different edges of its cell). A D3
  panel therefore forces a second pile and a D4 panel two more, so P >= 2 with a D3 panel,
  P >= 3 with a D4 panel (the paper's Fig. 6 observation). Levels >= ceil(n / P).
- Node lower bound (forward check): for every placed panel v whose children are not all
  placed, the pending children can take at most the free one of the two vertical slots of v's
  cell (levels z +- 1), and each other child goes by side fold to the fixed cell across its
  hinge side at v's level. If more children have that side cell-and-level occupied than there
  are free slots, the branch is dead. Otherwise at least ``max(0, m - (free - b))`` new piles
  are forced, where b children are blocked sideways and m would side-fold into empty cells.
  These forced cells are v's own neighbour cells, so for one v they are distinct; for two
  panels they may coincide, hence the bound is piles + the largest forced count over v
  (sound, not additive).

Symmetry. Swapping every valley for a mountain and back mirrors the stacked state in z (Eq. 3
negates dz; x, y, o and f are unchanged), keeping piles and levels, so only branches whose
first vertical fold in the order is a valley are searched.

Branch order. A child's folds are tried by (opens a new pile, levels added beyond the current
span, fold name): folds that stay in occupied cells first, so the first leaf is already good.

Cost: exponential in the worst case (3^(n-1) leaves). Measured: random spanning trees of the
~30-40 panel models (l-14, donut-32, mountain-34) are solved to proven optimality in 0.01-0.4 s
(up to ~60 000 nodes, about 150 000 nodes/s); for hundreds of panels the first leaf usually
comes after about n nodes but optimality is out of reach, and on some trees chronological
backtracking can thrash before any leaf. The search stops at ``time_limit`` (or
``node_limit``) and returns the best stacking found.
Deterministic for a node limit; with only a time limit the result can depend on machine speed
when the limit is reached (the statistics say whether optimality was proven).
"""

from __future__ import annotations

import math
import time

import networkx as nx

from fabkit.errors import InputError, SolverFailed
from fabkit.graph import dual_graph
from fabkit.kinematics import Pose, child_pose
from fabkit.progress import SILENT, Progress
from fabkit.stacking.budget import TimeLimit, as_limit
from fabkit.stacking.build import stacking_from_poses
from fabkit.stacking.model import Stacking
from fabkit.surface.quad import QuadSurface
from fabkit.tree import Tree

FOLD_NAMES = ("valley", "mountain", "side")
_VALLEY, _MOUNTAIN, _SIDE = 0, 1, 2
_CHECK_EVERY = 2048

NODE_BUDGET = 1_000_000
"""Search nodes of the branch and bound when the caller gives no ``node_limit``: a work
budget, so the stacking of a given tree is the same on any machine."""
"""Nodes between two looks at the clock (and progress updates)."""


# ------------------------------------------------------------------------------ the search


def eq9_bound(tree: Tree) -> int:
    """The upper bound of Eq. 9 on the piles of T_s: 1 + n_D3 + 2 n_D4. Cost: O(n)."""
    deg = tree.degrees
    return 1 + sum(1 for d in deg if d == 3) + 2 * sum(1 for d in deg if d >= 4)


def degree_lower_bound(tree: Tree) -> int:
    """Least piles of any stacking of T_s: 3 with a D4 panel, 2 with a D3 panel, else 1."""
    deg = tree.degrees
    top = max(deg, default=0)
    return 3 if top >= 4 else 2 if top == 3 else 1


class _Search:
    """Depth-first branch and bound over the panels in breadth-first order (module docstring)."""

    def __init__(self, g: nx.Graph, tree: Tree) -> None:
        self.n = n = tree.n
        parent, children = tree.parent, tree.children
        self.order = order = tree.order
        self.pos = pos = [0] * n
        for k, v in enumerate(order):
            pos[v] = k
        self.ppos = [pos[parent[v]] if k else -1 for k, v in enumerate(order)]
        # moves[k][o + 4 * (f < 0)] = ((dx, dy, dz, o, f) for valley, mountain, side): the child
        # order[k]'s pose relative to its parent's cell for each parent orientation and facing.
        self.moves: list[tuple | None] = [None] * n
        for k in range(1, n):
            c = order[k]
            p = parent[c]
            sides = g.edges[p, c]["sides"]
            table = []
            for fp in (1, -1):
                for op in range(4):
                    pp = Pose(0, 0, 0, op, fp)
                    row = []
                    for fold in FOLD_NAMES:
                        q = child_pose(pp, sides[p], sides[c], fold)
                        row.append((q.x, q.y, q.z, q.o, q.f))
                    table.append(tuple(row))
            # index op + 4 * (fp < 0): fp = 1 rows come first
            self.moves[k] = tuple(table)
        # frontier[k]: placed panels (order positions < k) with children at positions >= k,
        # as (position, child positions >= k).
        kids_pos = [[pos[c] for c in children[v]] for v in order]
        self.frontier: list[tuple] = [()] * (n + 1)
        for k in range(1, n + 1):
            lo = self.ppos[k] if k < n else n
            self.frontier[k] = tuple(
                (j, tuple(c for c in kids_pos[j] if c >= k))
                for j in range(lo, k) if kids_pos[j] and kids_pos[j][-1] >= k)
        self.upper = eq9_bound(tree)
        self.lower = degree_lower_bound(tree)

    def run(self, max_piles: int, limit: TimeLimit, node_limit: int | None,
            progress_advance, stats: dict) -> list[tuple] | None:
        """Best poses (x, y, z, o, f) in order positions with piles <= max_piles, or None.

        Updates ``stats`` (nodes, pruned, collisions, leaves, improvements, timed_out)."""
        n = self.n
        order_len = n
        moves, frontier, ppos = self.moves, self.frontier, self.ppos
        lower = self.lower
        xs = [0] * n
        ys = [0] * n
        zs = [0] * n
        os_ = [0] * n
        fs = [1] * n
        occ: set[tuple[int, int, int]] = {(0, 0, 0)}
        cnt: dict[tuple[int, int], int] = {(0, 0): 1}
        best_p, best_l = max_piles + 1, 0
        best: list[tuple] | None = None
        if n == 1:
            stats["leaves"] += 1
            return [(0, 0, 0, 0, 1)]
        piles = 1
        zmin = zmax = 0
        vert_used_at = -1  # order position of the first vertical fold on this branch, or -1
        nodes = pruned = collisions = leaves = improvements = 0
        first_leaf = -1
        opts: list[list] = [[] for _ in range(n)]
        ptr = [0] * n
        placed = [False] * n
        saved = [(0, 0, 0)] * n  # (piles, zmin, zmax) before placing position k
        every = _CHECK_EVERY if node_limit is None else max(1, min(_CHECK_EVERY, node_limit))
        next_check = every
        timed_out = False
        stop = False

        hits = [0]  # branches that die on a collision

        def options(k: int) -> list:
            j = ppos[k]
            px, py, pz = xs[j], ys[j], zs[j]
            row = moves[k][os_[j] + (4 if fs[j] < 0 else 0)]
            out = []
            for fold in (_VALLEY, _MOUNTAIN, _SIDE):
                if fold == _MOUNTAIN and vert_used_at < 0:
                    continue  # mirror symmetry: the first vertical fold is a valley
                dx, dy, dz, o, f = row[fold]
                x, y, z = px + dx, py + dy, pz + dz
                if (x, y, z) in occ:
                    hits[0] += 1
                    continue
                new = 0 if (x, y) in cnt else 1
                ext = max(0, zmin - z, z - zmax)
                out.append((new, ext, fold, x, y, z, o, f))
            out.sort()
            return out

        k = 1
        opts[1] = options(1)
        while k >= 1:
            if placed[k]:  # undo position k
                key = (xs[k], ys[k])
                occ.discard((xs[k], ys[k], zs[k]))
                c = cnt[key] - 1
                if c:
                    cnt[key] = c
                else:
                    del cnt[key]
                piles, zmin, zmax = saved[k]
                if vert_used_at == k:
                    vert_used_at = -1
                placed[k] = False
            if stop or ptr[k] == len(opts[k]):
                k -= 1
                continue
            new, _, fold, x, y, z, o, f = opts[k][ptr[k]]
            ptr[k] += 1
            nodes += 1
            if nodes >= next_check:
                next_check += every
                progress_advance(every)
                if (node_limit is not None and nodes >= node_limit) or limit.expired():
                    timed_out = True
                    stop = True
                    continue
            saved[k] = (piles, zmin, zmax)
            xs[k], ys[k], zs[k], os_[k], fs[k] = x, y, z, o, f
            occ.add((x, y, z))
            key = (x, y)
            cnt[key] = cnt.get(key, 0) + 1
            piles += new
            if z < zmin:
                zmin = z
            elif z > zmax:
                zmax = z
            if fold != _SIDE and vert_used_at < 0:
                vert_used_at = k
            placed[k] = True
            if k == order_len - 1:  # a leaf: a complete stacked state
                leaves += 1
                lev = zmax - zmin + 1
                if piles < best_p or (piles == best_p and lev < best_l):
                    best_p, best_l = piles, lev
                    best = [(xs[i], ys[i], zs[i], os_[i], fs[i]) for i in range(n)]
                    improvements += 1
                    if first_leaf < 0:
                        first_leaf = stats["nodes"] + nodes
                    if best_p <= lower and best_l <= math.ceil(n / best_p):
                        stop = True  # meets the global lower bound: optimal
                continue
            # bound: forced new piles from the frontier of position k + 1
            forced = 0
            dead = False
            for j, pend in frontier[k + 1]:
                vx, vy, vz = xs[j], ys[j], zs[j]
                free = ((vx, vy, vz + 1) not in occ) + ((vx, vy, vz - 1) not in occ)
                b = m = 0
                of = os_[j] + (4 if fs[j] < 0 else 0)
                for c in pend:
                    dx, dy, _, _, _ = moves[c][of][_SIDE]
                    sx, sy = vx + dx, vy + dy
                    if (sx, sy, vz) in occ:
                        b += 1
                    elif (sx, sy) not in cnt:
                        m += 1
                if b > free:
                    dead = True
                    break
                extra = m - (free - b)
                if extra > forced:
                    forced = extra
            if dead:
                collisions += 1
                continue
            bound_p = piles + forced
            if bound_p < lower:
                bound_p = lower
            if bound_p > best_p:
                pruned += 1
                continue
            if bound_p == best_p:
                lev_lb = max(zmax - zmin + 1, -(-n // best_p))
                if lev_lb >= best_l:
                    pruned += 1
                    continue
            k += 1
            opts[k] = options(k)
            ptr[k] = 0
        stats["nodes"] += nodes
        stats["pruned"] += pruned
        stats["dead"] += collisions
        stats["collisions"] += hits[0]
        stats["leaves"] += leaves
        stats["improvements"] += improvements
        stats["timed_out"] = stats["timed_out"] or timed_out
        if first_leaf >= 0 and stats["first_leaf_nodes"] < 0:
            stats["first_leaf_nodes"] = first_leaf
        return best


def stack_given_tree(
    surface: QuadSurface,
    tree: Tree,
    graph: nx.Graph | None = None,
    time_limit: TimeLimit | float | None = 60.0,
    progress: Progress = SILENT,
    stats: dict | None = None,
    node_limit: int | None = NODE_BUDGET,
) -> Stacking:
    """The most compact stacking of the given tree: fewest piles, then fewest levels (Sec. 3.1).

    ``tree`` is T_s hung from its root (a tree file is read by
    :func:`fabkit.exchange.tree_json.load_tree`). Branch and bound as in the module docstring,
    starting from the Eq. 9 bound. When ``node_limit`` search nodes (a work budget: the same
    answer on any machine) or the ``time_limit`` (seconds or a
    :class:`~fabkit.stacking.budget.TimeLimit`; it only cuts the search short, and then
    ``time_limit_hit`` in ``stats`` says so) run out, returns the best stacking found so far
    (always a valid one); raises
    :class:`SolverFailed` only when none was found. If ``stats`` is a dict it receives the
    search statistics: ``nodes`` (placements tried), ``pruned`` (cut by the bound), ``dead``
    (cut by a collision forced ahead), ``collisions`` (branches that put two panels in one
    cell and level), ``leaves``, ``improvements``, ``first_leaf_nodes`` (nodes until the first
    complete stacked state, -1 if none), ``eq9_bound``,
    ``lower_bound``, ``eq9_held``, ``piles``, ``levels``, ``timed_out``, ``optimal`` (proven)
    and ``seconds``. ``metrics`` of the result is left empty (spec figures only, computed by
    the caller). Cost: exponential worst case, bounded by ``time_limit``.
    """
    t0 = time.perf_counter()
    g = dual_graph(surface) if graph is None else graph
    n = surface.n_faces
    if n == 0:
        raise InputError(f"{surface.name}: the model has no panels; give a model with faces")
    if tree.n != n:
        raise InputError(f"{surface.name}: the tree has {tree.n} panels, the model {n}; "
                         "give a tree of this model")
    search = _Search(g, tree)
    st = {"nodes": 0, "pruned": 0, "dead": 0, "collisions": 0, "leaves": 0, "improvements": 0,
          "eq9_bound": search.upper, "lower_bound": search.lower, "eq9_held": True,
          "timed_out": False, "first_leaf_nodes": -1}
    limit = as_limit(time_limit)
    with progress.step("tree branch and bound", total=None) as advance:
        best = search.run(search.upper, limit, node_limit, advance, st)
        if best is None and not st["timed_out"]:
            st["eq9_held"] = False  # no stacking within Eq. 9 on this grid: search on
            left = None if node_limit is None else max(1, node_limit - st["nodes"])
            best = search.run(n, limit, left, advance, st)
    st["time_limit_hit"] = limit.hit
    seconds = time.perf_counter() - t0
    st["seconds"] = round(seconds, 3)
    if best is None:
        st["optimal"] = False
        if stats is not None:
            stats.update(st)
        raise SolverFailed(
            f"{surface.name}: no stacking of the given tree found in {seconds:.1f} s "
            f"({st['nodes']} search nodes); give a longer --time-limit")
    poses = [Pose(0, 0, 0, 0, 1)] * n
    for k, (x, y, z, o, f) in enumerate(best):
        poses[search.order[k]] = Pose(x, y, z, o, f)
    out = stacking_from_poses(surface, poses, Tree(n, tree.root, tree.parent))
    cells = {(p.x, p.y) for p in poses}
    st["piles"] = len(cells)
    st["levels"] = max(p.z for p in poses) - min(p.z for p in poses) + 1
    st["optimal"] = not st["timed_out"]
    if stats is not None:
        stats.update(st)
    return out


__all__ = ["degree_lower_bound", "eq9_bound", "stack_given_tree"]
