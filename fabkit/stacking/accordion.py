"""Hamiltonian stacking into k piles: one Hamiltonian path folded like an accordion.

The path goes up pile 1, crosses to pile 2 by a side fold at the top, goes down pile 2, crosses
to pile 3 at the bottom, and so on (the multi-pile Hamiltonian stacking the paper cites as
[XWH*17], Sec. 2.5.1). The side of the last panel of a pile that it shares with the next panel
faces some direction; the next pile stands in that cell, so the piles walk over the W x D grid.
Where a pile is cut decides that direction, so a depth-first search over the cut of every pile
(heights between ceil(n/k) - 3 and ceil(n/k) + 1, the rest always fitting into the piles left)
looks for a walk that stays on the grid and visits each cell once, trying first the cell with
the fewest free grid neighbours (Warnsdorff's rule on the grid: the walk sweeps the grid instead
of cutting it in two), which lets it reach dozens of piles. It is the solver's fallback: it
always gives one tree when it succeeds, and the usable hinges of its stacked state
(fabkit.stacking.hinges) often hold bridges beyond the junctions.
"""

from __future__ import annotations

from collections.abc import Sequence

import networkx as nx

from fabkit.kinematics import DIRECTIONS, Pose, child_pose, pile_poses

SLACK = 3
"""How far below ceil(n/k) a pile may be cut (heights stay at most ceil(n/k) + 1)."""

STEP_MIN = 200
"""Least search nodes given to one start (cell, orientation of pile 1)."""


def accordion_poses(
    graph: nx.Graph,
    path: Sequence[int],
    k: int,
    grid: tuple[int, int],
    max_nodes: int = 4000,
) -> list[Pose] | None:
    """Poses of ``path`` folded into k piles on the grid, or None when no walk fits.

    Pile heights stay within [ceil(n/k) - SLACK, ceil(n/k) + 1]. Cost: one pile folding of
    O(n / k) per search node, at most ``max_nodes`` nodes (a work budget: the answer does not
    depend on the machine).
    """
    n = len(path)
    ideal = -(-n // k)
    lo, hi = max(1, ideal - SLACK), ideal + 1
    w, d = grid
    budget = [max_nodes]
    total = [max_nodes]
    out: list[Pose] = []

    folded: dict[tuple, list[Pose]] = {}

    def fold_cached(start_pose: Pose, a: int, b: int, up: bool) -> list[Pose]:
        # the search comes back to one (cut, pose) by many routes: fold each pile once
        key = (start_pose, a, b, up)
        res = folded.get(key)
        if res is None:
            res = folded[key] = pile_poses(graph, path[a:b], start_pose, up=up)
        return res

    spare = w * d - k

    def reachable(c: tuple[int, int], used: set) -> tuple[int, int]:
        """(free cells reachable from c through free cells, those with one free neighbour)."""
        seen = {c}
        todo = [c]
        ends = 0
        while todo:
            x, y = todo.pop()
            deg = 0
            for dx, dy in DIRECTIONS:
                nb = (x + dx, y + dy)
                if nb == c:
                    deg += 1  # the walk can enter from c itself
                elif 0 <= nb[0] < w and 0 <= nb[1] < d and nb not in used:
                    deg += 1
                    if nb not in seen:
                        seen.add(nb)
                        todo.append(nb)
            if deg <= 1 and (x, y) != c:
                ends += 1
        return len(seen) - 1, ends

    def free_around(c: tuple[int, int], used: set) -> int:
        return sum(1 for dx, dy in DIRECTIONS
                   if 0 <= c[0] + dx < w and 0 <= c[1] + dy < d and (c[0] + dx, c[1] + dy)
                   not in used)

    def search(i: int, a: int, pose: Pose, used: set[tuple[int, int]]) -> bool:
        budget[0] -= 1
        if budget[0] < 0:
            return False
        remaining = k - i
        up = i % 2 == 0
        if remaining == 1:
            if not 1 <= n - a <= hi:
                return False
            out.extend(pile_poses(graph, path[a:n], pose, up=up))
            return True
        poses = fold_cached(pose, a, min(n, a + hi), up)
        target = round((n - a) / remaining)
        options = []
        for h in range(lo, hi + 1):
            b = a + h
            rest = n - b
            if not (lo * (remaining - 1) <= rest <= hi * (remaining - 1)) or rest < 1:
                continue
            u, v = path[b - 1], path[b]
            if not graph.has_edge(u, v):
                return False
            last = poses[h - 1]
            sides = graph.edges[u, v]["sides"]
            dx, dy = DIRECTIONS[last.side_direction(sides[u])]
            nxt = (last.x + dx, last.y + dy)
            if not (0 <= nxt[0] < w and 0 <= nxt[1] < d) or nxt in used:
                continue
            taken = used | {nxt}
            free = free_around(nxt, taken)
            # the walk must still reach the cells of the piles left: prune the cut that
            # strands them (or, on a full grid, leaves two dead ends)
            room, ends = reachable(nxt, taken)
            if room < remaining - 2 or (spare == 0 and ends > 1):
                continue
            # a dead end only for the last pile; else the cell with the fewest ways on
            rank = free if free > 0 or remaining == 2 else 5
            options.append((rank, abs(h - target), h, nxt, last, sides, u, v))
        options.sort(key=lambda t: t[:3])
        for _, _, h, nxt, last, sides, u, v in options:
            first = child_pose(last, sides[u], sides[v], "side")
            mark = len(out)
            out.extend(poses[:h])
            used.add(nxt)
            if search(i + 1, a + h, first, used):
                return True
            used.discard(nxt)
            del out[mark:]
            if budget[0] < 0:
                return False
        return False

    cells = [(x, y) for y in range(d) for x in range(w)]
    # corners first: a walk that sweeps the grid starts at one
    cells.sort(key=lambda c: (free_around(c, set()), c[1], c[0]))
    starts = [(c, o) for c in cells for o in range(4)]
    # each start gets a share of the budget: a walk that went wrong early is abandoned
    # instead of exhausting the whole budget in one subtree
    share = max(STEP_MIN, max_nodes // min(len(starts), 16))
    for (x0, y0), o in starts:
        if total[0] <= 0:
            return None
        budget[0] = min(share, total[0])
        spent = budget[0]
        found = search(0, 0, Pose(x0, y0, 0, o, 1), {(x0, y0)})
        total[0] -= spent - max(0, budget[0])
        if found:
            res: list[Pose | None] = [None] * n
            for v, p in zip(path, out, strict=True):
                res[v] = p
            return res  # type: ignore[return-value]
        out.clear()
    return None
