"""Geometric matching, bridges and the tree T_s (paper Sec. 4.4, Eq. 13).

The piles' paths fix every panel's cell and level; what is left is each panel's orientation
in its cell, and which edges become hinges. A tree is grown breadth-first from a reference
panel: a pile edge (the next panel of the path, one level up or down) can always be folded and
carries the orientation along; a topological match (Eq. 11) to a panel at the same level of a
grid-adjacent pile becomes a bridge -- a side fold -- exactly when the placed panel's shared
side faces that pile (f_geo_match = 1). The bridged panel's pile segment then takes the
orientation the bridge gives it: this is the paper's "break P_i and rotate the segment", done
implicitly, and the pile edges not taken are its E_break. The result is a valid stacked state
whose usable hinges H (fabkit.stacking.hinges) usually hold many more bridges than the grown
tree; the final T_s is a breadth-first tree of H from its centre.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence

import networkx as nx

from fabkit.kinematics import DIRECTIONS, Pose, child_pose
from fabkit.stacking.exactness import side_allowed, step_allowed
from fabkit.unionfind import DisjointSets


class Layout:
    """What every tree grown on one set of pile paths shares (computed once, O(n + matches)):
    each panel's pile and level, its topological matches (Eq. 11) to same-level panels of
    grid-adjacent piles with the direction they lie in, and its pile edges with their sides."""

    def __init__(self, graph: nx.Graph, paths: Sequence[Sequence[int]],
                 cells: Sequence[tuple[int, int]]) -> None:
        n = graph.number_of_nodes()
        self.cells = cells
        self.pile_of = pile_of = [0] * n
        self.level_of = level_of = [0] * n
        for i, path in enumerate(paths):
            for x, v in enumerate(path):
                pile_of[v], level_of[v] = i, x
        where = {c: i for i, c in enumerate(cells)}
        dir_index = {d: j for j, d in enumerate(DIRECTIONS)}
        # side_cands[u]: (w, direction, side of u, side of w)
        self.side_cands: list[list[tuple[int, int, int, int]]] = [[] for _ in range(n)]
        for i, (x, y) in enumerate(cells):
            for (dx, dy), j in ((d, where.get((x + d[0], y + d[1]))) for d in DIRECTIONS):
                if j is None:
                    continue
                pi, pj = paths[i], paths[j]
                for lvl in range(min(len(pi), len(pj))):
                    u, w = pi[lvl], pj[lvl]
                    if graph.has_edge(u, w):
                        sides = graph.edges[u, w]["sides"]
                        self.side_cands[u].append((w, dir_index[(dx, dy)], sides[u], sides[w]))
        # pile_steps[u]: (w, level of w, side of u, side of w) for the path neighbours of u
        # that share a mesh edge with it
        self.pile_steps: list[list[tuple[int, int, int, int]]] = [[] for _ in range(n)]
        for path in paths:
            for x in range(len(path) - 1):
                u, w = path[x], path[x + 1]
                if graph.has_edge(u, w):
                    sides = graph.edges[u, w]["sides"]
                    self.pile_steps[u].append((w, x + 1, sides[u], sides[w]))
                    self.pile_steps[w].append((u, x, sides[w], sides[u]))
        for steps in self.pile_steps:
            steps.sort(key=lambda s: s[1])  # the level below first, as the search did

    def may_connect(self) -> bool:
        """Whether the pile edges and topological matches join all panels: :func:`grow_tree`
        grows along those alone (a match only when it faces the right way), so when they do
        not, no root or orientation gives a spanning tree. Cost: O(n + matches)."""
        n = len(self.pile_of)
        sets = DisjointSets(n)
        parts = n
        for u in range(n):
            for w, *_ in self.pile_steps[u] + self.side_cands[u]:
                if sets.find(u) != sets.find(w):
                    sets.union(u, w)
                    parts -= 1
        return parts == 1


def grow_tree(
    graph: nx.Graph,
    paths: Sequence[Sequence[int]],
    cells: Sequence[tuple[int, int]],
    root: int,
    root_orientation: int = 0,
    parity: int | None = None,
    layout: Layout | None = None,
) -> tuple[list[Pose | None], list[tuple[int, int]]]:
    """Grow a tree of foldable hinges from ``root``; returns (poses, edges).

    Panels that no bridge could reach keep pose None (the caller then tries another root or
    partition: a forest is never returned as a tree). With ``parity`` r, a pile edge across a
    90-degree corner is folded only across a gap whose lower level has parity r (an exact
    stacking, fabkit.stacking.exactness); the others are left to bridges, and a bridge across a
    corner is taken only on a level of parity r (the side-fold rule). ``layout`` is the paths'
    :class:`Layout` when the caller grows several trees on them. Cost: O(n + matches).
    """
    lay = Layout(graph, paths, cells) if layout is None else layout
    n = graph.number_of_nodes()
    level_of = lay.level_of
    poses: list[Pose | None] = [None] * n
    cx, cy = lay.cells[lay.pile_of[root]]
    z = level_of[root]
    poses[root] = Pose(cx, cy, z, root_orientation % 4, 1 if z % 2 == 0 else -1)
    edges: list[tuple[int, int]] = []
    queue = deque([root])
    while queue:
        u = queue.popleft()
        pu = poses[u]
        for w, d, su, sw in lay.side_cands[u]:
            if poses[w] is None and pu.side_direction(su) == d and (
                    parity is None or side_allowed(graph, u, w, pu.z, parity)):
                poses[w] = child_pose(pu, su, sw, "side")
                edges.append((u, w))
                queue.append(w)
        x = level_of[u]
        for w, xw, su, sw in lay.pile_steps[u]:
            if poses[w] is None:
                if parity is not None and not step_allowed(graph, u, w, min(x, xw), parity):
                    continue
                fold = "valley" if xw - x == pu.f else "mountain"
                poses[w] = child_pose(pu, su, sw, fold)
                edges.append((u, w))
                queue.append(w)
    return poses, edges


BREAK = 1
"""What a break of a pile (one more segment) costs in :func:`plan_segments`' score, against
SIDE_FOLD per usable side fold: a break only to gain a side fold, and the fewest breaks."""

SIDE_FOLD = 1000



def plan_segments(votes: Sequence[tuple[int, int, object]], lo: int, hi: int,
                  seam: int = -1) -> tuple[int, list[tuple[int, int, int, object]]] | None:
    """The best way to break pile levels lo..hi into segments, each turned by its own quarter
    turns and hung on side folds (the paper's E_break, Eq. 13, solved exactly).

    ``votes`` [(level, turn, bridge)] in level order: the bridge (a side fold to a placed
    panel at that level) is usable when its segment is turned by ``turn`` quarter turns.
    Every segment must hold a usable bridge (it hangs on it); a segment boundary lies between
    two votes of different levels, always at ``seam`` (>= 0: levels seam and seam + 1 share
    no mesh edge), half-way between the two votes otherwise (shorter hanging chains). Score:
    SIDE_FOLD per usable bridge minus BREAK per break. Returns (score, [(first level, last
    level, turn, anchor bridge)]) or None when no segmentation hangs every segment (a seamless
    part without a vote). A dynamic programme over the votes with 4 turn states.
    Cost: O(votes * 4).
    """
    m = len(votes)
    if m == 0 or (seam >= 0 and not votes[0][0] <= seam < votes[-1][0]):
        return None  # no vote, or a part on one side of the seam without one
    # dp[v][rho] = (score, anchored, back) for vote v in a segment of turn rho
    dp: list[list[tuple | None]] = [[None] * 4 for _ in range(m)]
    for rho in range(4):
        hit = votes[0][1] == rho
        dp[0][rho] = (SIDE_FOLD if hit else 0, hit, None)
    for v in range(1, m):
        lv, lp = votes[v][0], votes[v - 1][0]
        must = seam >= 0 and lp <= seam < lv  # the seam lies between: a break
        can = lv > lp
        prev_best = None  # the best anchored state before v, to break from
        for rho in range(4):
            st = dp[v - 1][rho]
            if st is not None and st[1] and (prev_best is None or st[0] > prev_best[0]):
                prev_best = (st[0], rho)
        for rho in range(4):
            hit = votes[v][1] == rho
            gain = SIDE_FOLD if hit else 0
            opts = []
            st = dp[v - 1][rho]
            if st is not None and not must:
                opts.append((st[0] + gain, st[1] or hit, (rho, False)))
            if can and prev_best is not None:
                opts.append((prev_best[0] + gain - BREAK, hit, (prev_best[1], True)))
            if opts:
                dp[v][rho] = max(opts, key=lambda o: (o[0], o[1]))
    end = None
    for rho in range(4):
        st = dp[m - 1][rho]
        if st is not None and st[1] and (end is None or st[0] > end[0]):
            end = (st[0], rho)
    if end is None:
        return None
    # walk back: the turn of each vote, and the votes that start a segment
    rho = end[1]
    assign = [0] * m
    starts = []
    for v in range(m - 1, -1, -1):
        assign[v] = rho
        back = dp[v][rho][2]
        if back is None:
            break
        rho, broke = back
        if broke:
            starts.append(v)
    starts.reverse()
    segs = []
    first, lo_seg = 0, lo
    for s in starts + [m]:
        rho = assign[first]
        anchor = next(votes[t][2] for t in range(first, s) if votes[t][1] == rho)
        if s < m:
            a, b = votes[s - 1][0], votes[s][0]
            last = seam if a <= seam < b else (a + b) // 2
        else:
            last = hi
        segs.append((lo_seg, last, rho, anchor))
        lo_seg, first = last + 1, s
    return end[0], segs
