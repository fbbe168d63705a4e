"""Hamiltonian stacking into k piles: one Hamiltonian path folded like an accordion.

The path goes up pile 0, crosses to pile 1 by a side fold at the top, goes down pile 1, crosses
to pile 2 at the bottom, and so on (the multi-pile Hamiltonian stacking the paper cites as
[XWH*17], Sec. 2.5.1). The side of the last panel of a pile that it shares with the next panel
faces some direction; the next pile stands in that cell, so the piles walk over the W x D grid.
A depth-first search over the root's turn and small shifts of every cut (heights within one of
ceil(n/k)) finds a walk that stays on the grid. It is the solver's fallback: it always gives
one tree when it succeeds, and the usable hinges of its stacked state (fabkit.stacking.hinges)
often hold bridges beyond the junctions.
"""

from __future__ import annotations

from collections.abc import Sequence

import networkx as nx

from fabkit.kinematics import DIRECTIONS, Pose, child_pose
from fabkit.stacking.partition import part_sizes


def accordion_poses(
    graph: nx.Graph,
    path: Sequence[int],
    k: int,
    grid: tuple[int, int],
    max_nodes: int = 20000,
) -> list[Pose] | None:
    """Poses of ``path`` folded into k piles on the grid, or None when no walk fits.

    Pile heights stay within [ceil(n/k) - 1, ceil(n/k) + 1]. Cost: O(k * 3^k * 4) pile
    foldings of O(n / k) each in the worst case, bounded by ``max_nodes`` search nodes.
    """
    n = len(path)
    ideal = part_sizes(n, k)
    lo, hi = max(1, max(ideal) - 1), max(ideal) + 1
    w, d = grid
    budget = [max_nodes]

    def fold_pile(start_pose: Pose, a: int, b: int, up: bool) -> list[Pose]:
        out = [start_pose]
        p = start_pose
        for t in range(a + 1, b):
            u, v = path[t - 1], path[t]
            sides = graph.edges[u, v]["sides"]
            go_up_valley = p.f == 1
            fold = ("valley" if go_up_valley else "mountain") if up else (
                "mountain" if go_up_valley else "valley")
            p = child_pose(p, sides[u], sides[v], fold)
            out.append(p)
        return out

    def search(i: int, a: int, pose: Pose, used: set[tuple[int, int]], acc: list[Pose]):
        budget[0] -= 1
        if budget[0] < 0:
            return None
        remaining = k - i
        for h in sorted(range(lo, hi + 1), key=lambda h: (abs(h - ideal[i]), h)):
            b = a + h
            rest = n - b
            if remaining == 1 and b != n:
                continue
            if remaining > 1 and not (lo * (remaining - 1) <= rest <= hi * (remaining - 1)):
                continue
            poses = fold_pile(pose, a, b, up=(i % 2 == 0))
            if b == n:
                return acc + poses
            u, v = path[b - 1], path[b]
            if not graph.has_edge(u, v):
                return None
            last = poses[-1]
            sides = graph.edges[u, v]["sides"]
            j = last.side_direction(sides[u])
            nxt = (last.x + DIRECTIONS[j][0], last.y + DIRECTIONS[j][1])
            if not (0 <= nxt[0] < w and 0 <= nxt[1] < d) or nxt in used:
                continue
            first = child_pose(last, sides[u], sides[v], "side")
            r = search(i + 1, b, first, used | {nxt}, acc + poses)
            if r is not None:
                return r
        return None

    for x0 in range(w):
        for y0 in range(d):
            for o in range(4):
                r = search(0, 0, Pose(x0, y0, 0, o, 1), {(x0, y0)}, [])
                if r is not None:
                    out: list[Pose | None] = [None] * n
                    for v, p in zip(path, r, strict=True):
                        out[v] = p
                    return out  # type: ignore[return-value]
    return None
