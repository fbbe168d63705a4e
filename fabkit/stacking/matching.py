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


def grow_tree(
    graph: nx.Graph,
    paths: Sequence[Sequence[int]],
    cells: Sequence[tuple[int, int]],
    root: int,
    root_orientation: int = 0,
) -> tuple[list[Pose | None], list[tuple[int, int]]]:
    """Grow a tree of foldable hinges from ``root``; returns (poses, edges).

    Panels that no bridge could reach keep pose None (the caller then tries another root or
    partition: a forest is never returned as a tree). Cost: O(n + matches).
    """
    n = graph.number_of_nodes()
    pile_of = [0] * n
    level_of = [0] * n
    for i, path in enumerate(paths):
        for x, v in enumerate(path):
            pile_of[v], level_of[v] = i, x
    where = {c: i for i, c in enumerate(cells)}
    dir_index = {d: j for j, d in enumerate(DIRECTIONS)}
    side_cands: list[list[tuple[int, int]]] = [[] for _ in range(n)]
    for i, (x, y) in enumerate(cells):
        for (dx, dy), j in ((d, where.get((x + d[0], y + d[1]))) for d in DIRECTIONS):
            if j is None:
                continue
            pi, pj = paths[i], paths[j]
            for lvl in range(min(len(pi), len(pj))):
                if graph.has_edge(pi[lvl], pj[lvl]):
                    side_cands[pi[lvl]].append((pj[lvl], dir_index[(dx, dy)]))
    poses: list[Pose | None] = [None] * n
    cx, cy = cells[pile_of[root]]
    z = level_of[root]
    poses[root] = Pose(cx, cy, z, root_orientation % 4, 1 if z % 2 == 0 else -1)
    edges: list[tuple[int, int]] = []
    queue = deque([root])
    while queue:
        u = queue.popleft()
        pu = poses[u]
        for w, d in side_cands[u]:
            if poses[w] is None:
                sides = graph.edges[u, w]["sides"]
                if pu.side_direction(sides[u]) == d:
                    poses[w] = child_pose(pu, sides[u], sides[w], "side")
                    edges.append((u, w))
                    queue.append(w)
        path = paths[pile_of[u]]
        x = level_of[u]
        for nx_ in (x - 1, x + 1):
            if 0 <= nx_ < len(path) and poses[path[nx_]] is None and graph.has_edge(u, path[nx_]):
                w = path[nx_]
                sides = graph.edges[u, w]["sides"]
                fold = "valley" if nx_ - x == pu.f else "mountain"
                poses[w] = child_pose(pu, sides[u], sides[w], fold)
                edges.append((u, w))
                queue.append(w)
    return poses, edges


def segments_of(graph: nx.Graph, path: Sequence[int]) -> list[tuple[int, int]]:
    """Maximal runs [start, end) of a pile path whose consecutive panels share a mesh edge."""
    out, a = [], 0
    for x in range(1, len(path) + 1):
        if x == len(path) or not graph.has_edge(path[x - 1], path[x]):
            out.append((a, x))
            a = x
    return out


def rotate_pose(p: Pose, r: int) -> Pose:
    """The pose turned by r quarter turns about the vertical through its cell centre."""
    return Pose(p.x, p.y, p.z, (p.o + r) % 4, p.f)


def assign_rotations(
    graph: nx.Graph,
    paths: Sequence[Sequence[int]],
    cells: Sequence[tuple[int, int]],
) -> list[Pose] | None:
    """Turn every pile segment so that the most matches become bridges, one tree overall.

    A pile segment folds rigidly, so its panels' poses are fixed up to one quarter-turn r of
    the whole segment about its cell's vertical axis (notes, observation 3). A topological
    match u-w (Eq. 11) is a usable side fold for exactly one pair (r_u, r_w) of its segments'
    turns (f_geo_match, Sec. 4.4). Pairs of segments are taken by how many matches a turn pair
    makes usable, largest first, and merged with union-find when consistent with the turns
    already fixed (a greedy maximum-weight consistent spanning structure). Returns the poses,
    or None when the segments cannot all be joined. Cost: O(n + matches log matches).
    """
    n = graph.number_of_nodes()
    seg_of = [0] * n
    canon: list[Pose | None] = [None] * n
    nseg = 0
    for i, path in enumerate(paths):
        cx, cy = cells[i]
        for a, b in segments_of(graph, path):
            z = a
            p = Pose(cx, cy, z, 0, 1 if z % 2 == 0 else -1)
            canon[path[a]] = p
            seg_of[path[a]] = nseg
            for x in range(a + 1, b):
                u, w = path[x - 1], path[x]
                sides = graph.edges[u, w]["sides"]
                p = child_pose(p, sides[u], sides[w], "valley" if p.f == 1 else "mountain")
                canon[w] = p
                seg_of[w] = nseg
            nseg += 1
    where = {c: i for i, c in enumerate(cells)}
    dir_index = {d: j for j, d in enumerate(DIRECTIONS)}
    bins: dict[tuple[int, int, int, int], int] = {}
    for i, (x, y) in enumerate(cells):
        for d in DIRECTIONS:
            j = where.get((x + d[0], y + d[1]))
            if j is None or j < i:
                continue
            pi, pj = paths[i], paths[j]
            for lvl in range(min(len(pi), len(pj))):
                u, w = pi[lvl], pj[lvl]
                if not graph.has_edge(u, w):
                    continue
                sides = graph.edges[u, w]["sides"]
                cu = canon[u]
                # r_u such that u's shared side faces w's cell, then the r_w that w's pose needs
                ru = (dir_index[d] - cu.side_direction(sides[u])) % 4
                target = child_pose(rotate_pose(cu, ru), sides[u], sides[w], "side")
                rw = (target.o - canon[w].o) % 4
                if rotate_pose(canon[w], rw) != target:
                    continue
                key = (seg_of[u], ru, seg_of[w], rw)
                bins[key] = bins.get(key, 0) + 1
    rot = [-1] * nseg
    parent = list(range(nseg))

    def find(a: int) -> int:
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    # Bigger bins first (ties by segment ids: deterministic). A segment joined by a bridge has
    # its turn fixed for good, because a bridge pins the absolute turns of both its segments;
    # only a segment still alone may take the turn a bin asks for.
    for (sa, ra, sb, rb), _ in sorted(bins.items(), key=lambda t: (-t[1], t[0])):
        if rot[sa] not in (-1, ra) or rot[sb] not in (-1, rb):
            continue
        fa, fb = find(sa), find(sb)
        if fa == fb:
            continue
        rot[sa], rot[sb] = ra, rb
        parent[fa] = fb
    if len({find(s) for s in range(nseg)}) != 1:
        return None
    return [rotate_pose(canon[v], max(rot[seg_of[v]], 0)) for v in range(n)]


def canonical_poses(graph: nx.Graph, paths: Sequence[Sequence[int]]) -> list[Pose] | None:
    """Poses of single-segment piles, each pile in cell (0, 0) with its bottom unturned.

    None when some pile path has two consecutive panels that share no mesh edge.
    """
    n = graph.number_of_nodes()
    out: list[Pose | None] = [None] * n
    for path in paths:
        p = Pose(0, 0, 0, 0, 1)
        out[path[0]] = p
        for u, w in zip(path, path[1:], strict=False):
            if not graph.has_edge(u, w):
                return None
            sides = graph.edges[u, w]["sides"]
            p = child_pose(p, sides[u], sides[w], "valley" if p.f == 1 else "mountain")
            out[w] = p
    return out  # type: ignore[return-value]


def geometric_placement(
    graph: nx.Graph,
    paths: Sequence[Sequence[int]],
    grid: tuple[int, int],
    max_leaves: int = 20000,
) -> list[Pose] | None:
    """Place and turn whole piles so that the most matches become bridges (Eq. 10 + 13).

    The paper places piles first (by cut weights, Eq. 10) and then fixes orientations. But a
    match u-w at level x becomes a side fold only if u's shared side faces w's pile: in pile
    i's own frame each match has a class (the direction D its side faces, the quarter turn
    dr of pile j relative to pile i). Choosing a class for a pair of piles fixes where pile j
    stands next to pile i and how it is turned, so the placement follows the matches: a
    depth-first search over the piles, each joined to an already placed pile through one of
    that pair's largest classes, keeps the footprint within ``grid`` (either way round) and
    maximises the matches whose classes agree with the placement. Returns the poses, or None.
    Cost: O(matches) to count classes plus the search (at most ``max_leaves`` leaves).
    """
    canon = canonical_poses(graph, paths)
    if canon is None:
        return None
    k = len(paths)
    h = [len(p) for p in paths]
    classes: dict[tuple[int, int], dict[tuple[int, int], int]] = {}
    for i in range(k):
        for j in range(k):
            if i == j:
                continue
            pi, pj = paths[i], paths[j]
            cnt: dict[tuple[int, int], int] = {}
            for x in range(min(h[i], h[j])):
                u, w = pi[x], pj[x]
                if not graph.has_edge(u, w):
                    continue
                sides = graph.edges[u, w]["sides"]
                cu = canon[u]
                d0 = cu.side_direction(sides[u])
                target = child_pose(cu, sides[u], sides[w], "side")
                dr = (target.o - canon[w].o) % 4
                if rotate_pose(canon[w], dr) != Pose(canon[w].x + 0, canon[w].y, canon[w].z,
                                                      target.o, target.f):
                    continue
                cnt[(d0, dr)] = cnt.get((d0, dr), 0) + 1
            if cnt:
                classes[(i, j)] = cnt
    if not classes:
        return None
    top = {key: sorted(c.items(), key=lambda t: (-t[1], t[0]))[:3] for key, c in classes.items()}
    w_max, d_max = max(grid), min(grid)
    best: list = [None, -1]
    leaves = [0]

    def fits(cells: list) -> bool:
        xs = [c[0] for c in cells if c is not None]
        ys = [c[1] for c in cells if c is not None]
        a, b = max(xs) - min(xs) + 1, max(ys) - min(ys) + 1
        return max(a, b) <= w_max and min(a, b) <= d_max

    def score(cells, rot) -> int:
        total = 0
        for (i, j), cnt in classes.items():
            if i < j and cells[i] is not None and cells[j] is not None:
                dx, dy = cells[j][0] - cells[i][0], cells[j][1] - cells[i][1]
                if abs(dx) + abs(dy) != 1:
                    continue
                d = DIRECTIONS.index((dx, dy))
                total += cnt.get(((d - rot[i]) % 4, (rot[j] - rot[i]) % 4), 0)
        return total

    def search(cells: list, rot: list, placed: list[int]) -> None:
        if leaves[0] >= max_leaves:
            return
        if len(placed) == k:
            leaves[0] += 1
            sc = score(cells, rot)
            if sc > best[1]:
                best[0], best[1] = (list(cells), list(rot)), sc
            return
        # the next pile: the unplaced one with the most matches to the placed ones
        cand = []
        for j in range(k):
            if cells[j] is not None:
                continue
            opts = []
            for i in placed:
                for (d0, dr), c in top.get((i, j), []):
                    d = (d0 + rot[i]) % 4
                    cell = (cells[i][0] + DIRECTIONS[d][0], cells[i][1] + DIRECTIONS[d][1])
                    opts.append((c, cell, (rot[i] + dr) % 4))
            if opts:
                cand.append((sum(o[0] for o in opts), j, opts))
        if not cand:
            return
        cand.sort(key=lambda t: (-t[0], t[1]))
        _, j, opts = cand[0]
        occupied = {c for c in cells if c is not None}
        for _, cell, r in sorted(opts, key=lambda t: (-t[0], t[1], t[2])):
            if cell in occupied:
                continue
            cells[j], rot[j] = cell, r
            if fits(cells):
                search(cells, rot, placed + [j])
            cells[j], rot[j] = None, 0

    start = max(range(k), key=lambda i: (sum(sum(c.values()) for (a, _), c in classes.items()
                                             if a == i), -i))
    cells0: list = [None] * k
    cells0[start] = (0, 0)
    search(cells0, [0] * k, [start])
    if best[0] is None:
        return None
    cells, rot = best[0]
    x0 = min(c[0] for c in cells)
    y0 = min(c[1] for c in cells)
    out: list[Pose | None] = [None] * graph.number_of_nodes()
    for i, path in enumerate(paths):
        cx, cy = cells[i][0] - x0, cells[i][1] - y0
        for v in path:
            p = _turn_about_cell(canon[v], rot[i])
            out[v] = Pose(cx, cy, p.z, p.o, p.f)
    return out  # type: ignore[return-value]


def _turn_about_cell(p: Pose, r: int) -> Pose:
    return Pose(p.x, p.y, p.z, (p.o + r) % 4, p.f)
