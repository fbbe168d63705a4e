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

        Depth-first over the order positions, each step: undo the last placement at this
        position, take its next fold, count the node (and look at the budget), place it,
        then record a leaf or descend when the bound allows. Updates ``stats`` (nodes,
        pruned, dead, collisions, leaves, improvements, first_leaf_nodes, timed_out)."""
        if self.n == 1:
            stats["leaves"] += 1
            return [(0, 0, 0, 0, 1)]
        br = _Branch(self)
        best = _Best(max_piles + 1, stats["nodes"])
        budget = _Budget(limit, node_limit, progress_advance)
        opts: list[list] = [[] for _ in range(self.n)]
        ptr = [0] * self.n
        stop = False
        k = 1
        opts[1] = br.options(1)
        while k >= 1:
            if br.placed[k]:
                br.undo(k)
            if stop or ptr[k] == len(opts[k]):
                k -= 1
                continue
            option = opts[k][ptr[k]]
            ptr[k] += 1
            if budget.spent():
                stop = True
                continue
            br.place(k, option)
            if k == self.n - 1:  # a leaf: a complete stacked state
                stop = best.offer(br, budget.nodes, self.lower)
                continue
            if not self._bound_allows(br, k, best):
                continue
            k += 1
            opts[k] = br.options(k)
            ptr[k] = 0
        self._count(stats, br, best, budget)
        return best.poses

    def _bound_allows(self, br: _Branch, k: int, best: _Best) -> bool:
        """Whether the branch with positions <= k placed can still beat ``best``: the node
        lower bound (module docstring) on piles, then on levels; counts dead and pruned."""
        forced = br.forced_piles(self.frontier[k + 1])
        if forced is None:
            br.dead += 1
            return False
        bound_p = max(br.piles + forced, self.lower)
        if bound_p > best.piles or (
                bound_p == best.piles
                and max(br.zmax - br.zmin + 1, -(-self.n // best.piles)) >= best.levels):
            br.pruned += 1
            return False
        return True

    @staticmethod
    def _count(stats: dict, br: _Branch, best: _Best, budget: _Budget) -> None:
        """Add one run's counters to ``stats``."""
        stats["nodes"] += budget.nodes
        stats["pruned"] += br.pruned
        stats["dead"] += br.dead
        stats["collisions"] += br.hits
        stats["leaves"] += best.leaves
        stats["improvements"] += best.improvements
        stats["timed_out"] = stats["timed_out"] or budget.timed_out
        if best.first_leaf >= 0 and stats["first_leaf_nodes"] < 0:
            stats["first_leaf_nodes"] = best.first_leaf


class _Budget:
    """Nodes of one run, and the look at the node limit, the clock and progress every
    ``_CHECK_EVERY`` nodes (fewer when the node limit is smaller)."""

    def __init__(self, limit: TimeLimit, node_limit: int | None, progress_advance) -> None:
        self.limit, self.node_limit, self.advance = limit, node_limit, progress_advance
        self.every = _CHECK_EVERY if node_limit is None else max(1, min(_CHECK_EVERY,
                                                                         node_limit))
        self.next_check = self.every
        self.nodes = 0
        self.timed_out = False

    def spent(self) -> bool:
        """Count one node; True when the node limit or the time limit has run out."""
        self.nodes += 1
        if self.nodes < self.next_check:
            return False
        self.next_check += self.every
        self.advance(self.every)
        if ((self.node_limit is not None and self.nodes >= self.node_limit)
                or self.limit.expired()):
            self.timed_out = True
        return self.timed_out


class _Best:
    """The incumbent: fewest piles, then fewest levels, its poses, and the leaf counters."""

    def __init__(self, piles: int, nodes_before: int) -> None:
        self.piles, self.levels = piles, 0
        self.poses: list[tuple] | None = None
        self.leaves = self.improvements = 0
        self.first_leaf = -1  # nodes (over every run) until the first improving leaf
        self.nodes_before = nodes_before

    def offer(self, br: _Branch, nodes: int, lower: int) -> bool:
        """Take the complete branch ``br`` when it is better; True when it meets the global
        lower bound (optimal: the search can stop)."""
        self.leaves += 1
        lev = br.zmax - br.zmin + 1
        if not (br.piles < self.piles or (br.piles == self.piles and lev < self.levels)):
            return False
        self.piles, self.levels = br.piles, lev
        self.poses = list(zip(br.xs, br.ys, br.zs, br.os_, br.fs, strict=True))
        self.improvements += 1
        if self.first_leaf < 0:
            self.first_leaf = self.nodes_before + nodes
        return self.piles <= lower and self.levels <= math.ceil(len(br.xs) / self.piles)


class _Branch:
    """The stacked state along the current branch: poses by order position, the occupied
    (x, y, level)s, panels per cell, piles, the level span, the first vertical fold, and the
    placements' counters (hits: collisions; dead, pruned: cut by the bound)."""

    def __init__(self, search: _Search) -> None:
        n = search.n
        self.moves, self.ppos = search.moves, search.ppos
        self.xs, self.ys, self.zs, self.os_, self.fs = [0] * n, [0] * n, [0] * n, [0] * n, [1] * n
        self.occ: set[tuple[int, int, int]] = {(0, 0, 0)}
        self.cnt: dict[tuple[int, int], int] = {(0, 0): 1}
        self.piles, self.zmin, self.zmax = 1, 0, 0
        self.vert_used_at = -1  # order position of the first vertical fold, or -1
        self.placed = [False] * n
        self.saved = [(0, 0, 0)] * n  # (piles, zmin, zmax) before placing position k
        self.hits = self.dead = self.pruned = 0

    def options(self, k: int) -> list:
        """The folds of position k from its placed parent that do not collide, as sorted
        (opens a new pile, levels added, fold, x, y, z, o, f); the mountain fold is left out
        until the branch has a vertical fold (mirror symmetry)."""
        j = self.ppos[k]
        px, py, pz = self.xs[j], self.ys[j], self.zs[j]
        row = self.moves[k][self.os_[j] + (4 if self.fs[j] < 0 else 0)]
        occ, cnt, zmin, zmax = self.occ, self.cnt, self.zmin, self.zmax
        out = []
        for fold in (_VALLEY, _MOUNTAIN, _SIDE) if self.vert_used_at >= 0 else (_VALLEY, _SIDE):
            dx, dy, dz, o, f = row[fold]
            x, y, z = px + dx, py + dy, pz + dz
            if (x, y, z) in occ:
                self.hits += 1
                continue
            out.append((0 if (x, y) in cnt else 1, max(0, zmin - z, z - zmax), fold,
                        x, y, z, o, f))
        out.sort()
        return out

    def place(self, k: int, option: tuple) -> None:
        """Put position k at ``option``'s pose (from :meth:`options`)."""
        new, _, fold, x, y, z, o, f = option
        self.saved[k] = (self.piles, self.zmin, self.zmax)
        self.xs[k], self.ys[k], self.zs[k], self.os_[k], self.fs[k] = x, y, z, o, f
        self.occ.add((x, y, z))
        cnt = self.cnt
        cnt[(x, y)] = cnt.get((x, y), 0) + 1
        self.piles += new
        if z < self.zmin:
            self.zmin = z
        elif z > self.zmax:
            self.zmax = z
        if fold != _SIDE and self.vert_used_at < 0:
            self.vert_used_at = k
        self.placed[k] = True

    def undo(self, k: int) -> None:
        """Take position k off again (the inverse of :meth:`place`)."""
        x, y, cnt = self.xs[k], self.ys[k], self.cnt
        self.occ.discard((x, y, self.zs[k]))
        c = cnt[(x, y)] - 1
        if c:
            cnt[(x, y)] = c
        else:
            del cnt[(x, y)]
        self.piles, self.zmin, self.zmax = self.saved[k]
        if self.vert_used_at == k:
            self.vert_used_at = -1
        self.placed[k] = False

    def forced_piles(self, frontier: tuple) -> int | None:
        """New piles the pending children of the ``frontier`` panels force (the node lower
        bound of the module docstring), or None when one panel's children cannot all be
        placed (more blocked sideways than free vertical slots). Cost: O(pending children)."""
        forced = 0
        occ, cnt, moves, xs, ys, zs = self.occ, self.cnt, self.moves, self.xs, self.ys, self.zs
        for j, pend in frontier:
            vx, vy, vz = xs[j], ys[j], zs[j]
            free = ((vx, vy, vz + 1) not in occ) + ((vx, vy, vz - 1) not in occ)
            blocked = fresh = 0
            row = self.os_[j] + (4 if self.fs[j] < 0 else 0)
            for c in pend:
                dx, dy, _, _, _ = moves[c][row][_SIDE]
                if (vx + dx, vy + dy, vz) in occ:
                    blocked += 1
                elif (vx + dx, vy + dy) not in cnt:
                    fresh += 1
            if blocked > free:
                return None
            if fresh - (free - blocked) > forced:
                forced = fresh - (free - blocked)
        return forced


def stack_given_tree(
    surface: QuadSurface,
    tree: Tree,
    graph: nx.Graph | None = None,
    time_limit: TimeLimit | float | None = None,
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
    the caller). Cost: exponential worst case, bounded by ``node_limit`` (and ``time_limit``).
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
