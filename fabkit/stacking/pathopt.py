"""Hamiltonian path optimisation of every pile (paper Sec. 4.3, Eq. 11-12).

Eq. 12 asks, for each pile, for the Hamiltonian path of its part that maximises the matches
f_match(x) = 1 when the panels of two neighbouring piles at the same height x share a mesh
edge. The paper solved it pile by pile against a fixed parent path (brute force or a TSP
heuristic). Here all piles are built together, one level at a time (a "zipper"): at level x
each pile extends its path to the free neighbour that matches the most panels already placed
at level x in grid-adjacent piles, else by Warnsdorff's rule (fewest free neighbours, then the
one nearest a neighbouring pile's part, to keep walks along the shared boundaries where the
matches are); a stuck path is repaired by a Posa rotation. Heights equal the part sizes.
"""

from __future__ import annotations

from collections.abc import Sequence

import networkx as nx
import numpy as np


def grid_neighbours(cells: Sequence[tuple[int, int]]) -> list[list[int]]:
    """For every pile, the piles in the four neighbouring grid cells."""
    where = {c: i for i, c in enumerate(cells)}
    out = []
    for x, y in cells:
        out.append(sorted(where[c] for c in ((x + 1, y), (x - 1, y), (x, y + 1), (x, y - 1))
                          if c in where))
    return out


def count_matches(graph: nx.Graph, paths: Sequence[Sequence[int]],
                  cells: Sequence[tuple[int, int]]) -> int:
    """Sum over grid-adjacent pile pairs of sum_x f_match(x) (Eq. 11). Cost: O(k * h)."""
    nb = grid_neighbours(cells)
    total = 0
    for i, pi in enumerate(paths):
        for j in nb[i]:
            if j > i:
                pj = paths[j]
                total += sum(1 for x in range(min(len(pi), len(pj)))
                             if graph.has_edge(pi[x], pj[x]))
    return total


def zipper_paths(
    graph: nx.Graph,
    arcs: Sequence[Sequence[int]],
    cells: Sequence[tuple[int, int]],
    seed: int = 0,
    max_rotations: int | None = None,
    period: int = 0,
) -> list[list[int]]:
    """One Hamiltonian path per part, built level by level to maximise Eq. 12 matches.

    ``arcs[i]`` is part i (a known Hamiltonian path of it, kept as the fallback when the
    zipper gets stuck past ``max_rotations``). Returns the paths, bottom first.

    With ``period`` > 0 the pile tree's edges are coloured by depth parity and only one
    colour is active at a time, switching every ``period`` levels: a pile with two neighbours
    then walks along its boundary with one of them, in step with that neighbour's walk (a
    ladder of matches), and later along the other -- instead of being pulled both ways.
    Cost: O(n * deg) plus O(h) per rotation.
    """
    k = len(arcs)
    rng = np.random.default_rng(seed)
    part_of: dict[int, int] = {}
    for i, arc in enumerate(arcs):
        for v in arc:
            part_of[v] = i
    nb = grid_neighbours(cells)
    adj_in = {v: sorted(u for u in graph[v] if part_of[u] == part_of[v]) for v in part_of}
    near = {v: sum(1 for u in graph[v] if part_of[u] in nb[part_of[v]]) for v in part_of}
    heights = [len(a) for a in arcs]
    limit = max_rotations if max_rotations is not None else 4 * max(heights) + 50
    paths: list[list[int]] = [[] for _ in range(k)]
    pos: list[dict[int, int]] = [{} for _ in range(k)]
    free_deg = {v: len(adj_in[v]) for v in part_of}
    failed = [False] * k

    def take(i: int, v: int) -> None:
        pos[i][v] = len(paths[i])
        paths[i].append(v)
        for u in adj_in[v]:
            free_deg[u] -= 1

    # Piles in breadth-first order over the grid from the pile with the most neighbours.
    start = max(range(k), key=lambda i: (len(nb[i]), -i))
    order, seen = [start], {start}
    depth = {start: 0}
    for i in order:
        for j in nb[i]:
            if j not in seen:
                seen.add(j)
                depth[j] = depth[i] + 1
                order.append(j)
    order += [i for i in range(k) if i not in seen]
    colour = {}
    for i in range(k):
        for j in nb[i]:
            colour[(i, j)] = max(depth.get(i, 0), depth.get(j, 0)) % 2

    def active(i: int, j: int, x: int) -> bool:
        return period <= 0 or colour[(i, j)] == (x // period) % 2

    near_by_phase = [
        {v: sum(1 for u in graph[v] if part_of[u] in nb[part_of[v]]
                and (period <= 0 or colour[(part_of[v], part_of[u])] == ph)) for v in part_of}
        for ph in (0, 1)]

    def matches(i: int, v: int, x: int) -> int:
        return sum(1 for j in nb[i] if active(i, j, x) and len(paths[j]) > x
                   and graph.has_edge(v, paths[j][x]))

    def potential(i: int, v: int, x: int) -> int:
        """Neighbouring walks still to move at level x that could then step next to v."""
        total = 0
        for j in nb[i]:
            if active(i, j, x) and len(paths[j]) == x and x < heights[j]:
                end = paths[j][-1]
                if any(u not in pos[j] and graph.has_edge(u, v) for u in adj_in[end]):
                    total += 1
        return total

    # Level 0: match an already started neighbour; the first pile starts on its boundary
    # with the next pile, so that the walks begin side by side.
    for i in order:
        nxt = [j for j in order if j in nb[i] and not paths[j]]
        cand = sorted(arcs[i], key=lambda v: (
            -matches(i, v, 0),
            -sum(1 for u in graph[v] if nxt and part_of[u] == nxt[0]),
            len(adj_in[v]), -near[v], v))
        take(i, cand[0])

    rotations = [0] * k
    for x in range(1, max(heights)):
        for i in order:
            if failed[i] or len(paths[i]) != x or x >= heights[i]:
                continue
            while True:
                end = paths[i][-1]
                free = [u for u in adj_in[end] if u not in pos[i]]
                if free:
                    last = len(paths[i]) == heights[i] - 1
                    scored = [((matches(i, u, x), potential(i, u, x)), u) for u in free]
                    best_m = max(m for m, _ in scored)
                    pick = [u for m, u in scored if m == best_m and (last or free_deg[u] > 0)]
                    if best_m == (0, 0) or not pick:
                        pick = free
                    lo = min(free_deg[u] for u in pick)
                    pick = [u for u in pick if free_deg[u] == lo]
                    near_x = near_by_phase[(x // period) % 2] if period > 0 else near
                    hi = max(near_x[u] for u in pick)
                    pick = [u for u in pick if near_x[u] == hi]
                    take(i, pick[int(rng.integers(len(pick)))] if len(pick) > 1 else pick[0])
                    break
                rotations[i] += 1
                path = paths[i]
                opts = [pos[i][u] for u in adj_in[end] if pos[i][u] < len(path) - 2]
                if rotations[i] > limit or not opts:
                    failed[i] = True
                    break
                good = [j for j in opts if any(w not in pos[i] for w in adj_in[path[j + 1]])]
                j = max(good) if good else opts[int(rng.integers(len(opts)))]
                path[j + 1:] = path[j + 1:][::-1]
                for t in range(j + 1, len(path)):
                    pos[i][path[t]] = t
    for i in range(k):
        if failed[i] or len(paths[i]) != heights[i]:
            paths[i] = list(arcs[i])
    return paths


def mirror_maps(graph: nx.Graph, part_of: Sequence[int], i: int, j: int) -> dict[int, int]:
    """Reflection of part j's panels into part i across their shared boundary.

    Every mesh edge a-b with a in j, b in i starts two straight rays (enter a face through a
    side, leave through the opposite side), one into each part; the t-th panels of the two
    rays are each other's mirror image. Panels reached by several rays keep the shortest.
    Cost: O(boundary * depth).
    """
    out: dict[int, tuple[int, int]] = {}
    for a in graph.nodes:
        if part_of[a] != j:
            continue
        for b in graph[a]:
            if part_of[b] != i:
                continue
            sides = graph.edges[a, b]["sides"]
            ra, rb = _ray(graph, part_of, a, sides[a], j), _ray(graph, part_of, b, sides[b], i)
            for t, (p, q) in enumerate(zip(ra, rb, strict=False)):
                if p not in out or out[p][0] > t:
                    out[p] = (t, q)
    return {p: q for p, (_, q) in out.items()}


def _ray(graph: nx.Graph, part_of: Sequence[int], start: int, entry_side: int,
         part: int) -> list[int]:
    """Panels of ``part`` on the straight ray that enters ``start`` through ``entry_side``."""
    out = [start]
    f, s = start, entry_side
    while len(out) < 64:
        exit_side = (s + 2) % 4
        nxt = None
        for u in graph[f]:
            sides = graph.edges[f, u]["sides"]
            if sides[f] == exit_side:
                nxt = u
                s = sides[u]
                break
        if nxt is None or part_of[nxt] != part or nxt in out:
            break
        out.append(nxt)
        f = nxt
    return out


def mirror_paths(
    graph: nx.Graph,
    arcs: Sequence[Sequence[int]],
    cells: Sequence[tuple[int, int]],
    seed: int = 0,
) -> list[list[int]]:
    """Pile paths where each pile walks as the mirror image of its parent pile (Eq. 12).

    Piles are taken breadth-first over the grid from an end pile; the first walks by
    Warnsdorff's rule, every other one at level x steps to the mirror image (see
    :func:`mirror_maps`) of its parent's panel at level x when it is a free neighbour, else to
    a panel that matches it, else by Warnsdorff's rule -- so two neighbouring piles fold like
    the two halves of a symmetric strip and meet at every level where the parent touches their
    shared boundary (a ladder of bridges). A stuck walk is repaired by Posa rotations; a pile
    whose walk fails keeps its arc. Cost: O(n * deg) plus O(h) per rotation.
    """
    k = len(arcs)
    rng = np.random.default_rng(seed)
    part_of_d: dict[int, int] = {}
    for i, arc in enumerate(arcs):
        for v in arc:
            part_of_d[v] = i
    n = graph.number_of_nodes()
    part_of = [part_of_d.get(v, -1) for v in range(n)]
    nb = grid_neighbours(cells)
    touching = [[j for j in nb[i] if any(part_of[u] == j for v in arcs[i] for u in graph[v])]
                for i in range(k)]
    start = min(range(k), key=lambda i: (len(touching[i]) or 99, i))
    order, parent = [start], {start: -1}
    for i in order:
        for j in touching[i]:
            if j not in parent:
                parent[j] = i
                order.append(j)
    order += [i for i in range(k) if i not in parent]
    paths: list[list[int]] = [list(a) for a in arcs]
    for i in order:
        p = parent.get(i, -1)
        if p < 0:
            kids = [j for j in order if parent.get(j) == i]
            depth = boundary_depth(graph, part_of, i, kids[0] if kids else -1)
            walk = _guided_walk(graph, arcs[i], part_of, i, None, {}, rng, depth=depth)
        else:
            walk = _guided_walk(graph, arcs[i], part_of, i, paths[p],
                                mirror_maps(graph, part_of, i, p), rng)
        if walk is not None:
            paths[i] = walk
    return paths


def boundary_depth(graph: nx.Graph, part_of: Sequence[int], i: int, j: int) -> dict[int, int]:
    """Breadth-first distance of every panel of part i from its boundary with part j."""
    nodes = [v for v in graph.nodes if part_of[v] == i]
    frontier = [v for v in nodes if any(part_of[u] == j for u in graph[v])] if j >= 0 else []
    if not frontier:
        frontier = nodes[:1]
    depth = {v: 0 for v in frontier}
    queue = list(frontier)
    for v in queue:
        for u in graph[v]:
            if part_of[u] == i and u not in depth:
                depth[u] = depth[v] + 1
                queue.append(u)
    return depth


def _guided_walk(graph, nodes, part_of, i, guide, mirror, rng, depth=None):
    """Hamiltonian path of part i following ``guide`` through ``mirror``; None if stuck.

    Without a guide and with a ``depth`` field (distance from the boundary with the child
    pile) the walk sweeps: it keeps going deeper or shallower while it can and turns at the
    boundaries, so that it meets the child's boundary every few levels (a boustrophedon)."""
    adj = {v: sorted(u for u in graph[v] if part_of[u] == i) for v in nodes}
    h = len(nodes)
    free_deg = {v: len(adj[v]) for v in nodes}
    pos: dict[int, int] = {}
    path: list[int] = []

    def take(v: int) -> None:
        pos[v] = len(path)
        path.append(v)
        for u in adj[v]:
            free_deg[u] -= 1

    first = mirror.get(guide[0]) if guide else None
    if first is None or first not in adj:
        first = min(nodes, key=lambda v: (depth.get(v, 0) if depth else 0, len(adj[v]), v))
    take(first)
    sweep = 1
    rotations = 0
    while len(path) < h:
        x = len(path)
        end = path[-1]
        free = [u for u in adj[end] if u not in pos]
        if not free:
            rotations += 1
            opts = [pos[u] for u in adj[end] if pos[u] < len(path) - 2]
            if rotations > 4 * h + 50 or not opts:
                return None
            good = [j for j in opts if any(w not in pos for w in adj[path[j + 1]])]
            j = max(good) if good else opts[int(rng.integers(len(opts)))]
            path[j + 1:] = path[j + 1:][::-1]
            for t in range(j + 1, len(path)):
                pos[path[t]] = t
            continue
        g_x = guide[x] if guide is not None and x < len(guide) else None
        target = mirror.get(g_x) if g_x is not None else None
        last = x == h - 1

        pick = [u for u in free if u == target and (last or free_deg[u] > 0)]
        if not pick and g_x is not None:
            pick = [u for u in free if graph.has_edge(u, g_x) and (last or free_deg[u] > 0)]
        if not pick and depth is not None and guide is None:
            lone = [u for u in free if free_deg[u] == 0]
            if lone:
                pick = lone
            else:
                de = depth[end]
                ahead = [u for u in free if depth[u] == de + sweep]
                if not ahead:
                    sweep = -sweep
                    side = [u for u in free if depth[u] == de]
                    ahead = side or [u for u in free if depth[u] == de + sweep]
                if ahead:
                    lo = min(free_deg[u] for u in ahead)
                    pick = [u for u in ahead if free_deg[u] == lo]
        if not pick:
            lo = min(free_deg[u] for u in free)
            pick = [u for u in free if free_deg[u] == lo]
            if target is not None:
                near = [u for u in pick if graph.has_edge(u, target)]
                pick = near or pick
        take(pick[0] if len(pick) == 1 else pick[int(rng.integers(len(pick)))])
    return path
