"""The single-component guarantee (paper Sec. 4.5), as a check and as a construction.

Theorem (Sec. 4.5): T_s is one connected tree if (1) every part has a Hamiltonian cycle and
(2) a placement lets every pile match its parent pile geometrically. With a cycle, a pile can
be cut anywhere, so a chosen panel w of the child pile can be brought to the level of any
panel u of its parent pile; the bridge u-w is then a side fold as soon as u's shared side faces
the child's cell, and the child pile takes the orientation the bridge gives it.

:func:`cycle_stacking` turns this proof into the pile construction: piles are placed in
breadth-first order over the grid; for a child pile every cut edge u-w to an already placed
pile whose u side faces the child's cell is a candidate bridge, and of all (bridge, direction)
candidates the one whose cycle cut gives the most usable hinges with every pile placed so far
is taken (Eq. 12 solved exactly over the cycle's 2h cuts, counted geometrically). It needs no
path optimisation, so :func:`check_guarantee` runs it as the fast check of ``--check``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import networkx as nx

from fabkit.kinematics import DIRECTIONS, Pose, child_pose, pile_poses
from fabkit.stacking.hamiltonian import hamiltonian_path
from fabkit.stacking.hinges import hinge_fits
from fabkit.stacking.pathopt import grid_neighbours


@dataclass
class GuaranteeReport:
    """What :func:`check_guarantee` found."""

    guaranteed: bool
    cycles: int
    piles: int
    connected_placement: bool
    bridges: int
    reason: str


def cycle_stacking(
    graph: nx.Graph,
    piles: Sequence[Sequence[int]],
    cells: Sequence[tuple[int, int]],
    root_orientation: int = 0,
    max_bridges: int | None = None,
) -> tuple[list[Pose], list[list[int]], list[tuple[int, int]]] | None:
    """Place piles one by one, each hung on its best bridge (see the module docstring).

    ``piles[i]`` is a Hamiltonian path of part i, read as a cycle and cut so that its panel
    next to the bridge sits at the bridge's level (a path whose ends are not adjacent then
    needs a second bridge for the segment after its seam, :func:`_attach_rest`). Returns
    (poses, paths, bridges) or None when some pile finds no bridge.
    Cost: O(sum over piles of cut * h).
    """
    n = graph.number_of_nodes()
    k = len(piles)
    nb = grid_neighbours(cells)
    part_of = [0] * n
    for i, p in enumerate(piles):
        for v in p:
            part_of[v] = i
    dir_index = {d: j for j, d in enumerate(DIRECTIONS)}
    poses: list[Pose | None] = [None] * n
    level = [0] * n
    paths: list[list[int] | None] = [None] * k
    start = max(range(k), key=lambda i: (len(nb[i]), -i))
    x, y = cells[start]
    paths[start] = list(piles[start])
    for lv, v in enumerate(paths[start]):
        level[v] = lv
    pose0 = Pose(x, y, 0, root_orientation % 4, 1)
    for v, p in zip(paths[start], pile_poses(graph, paths[start], pose0, at=0), strict=True):
        poses[v] = p
    bridges: list[tuple[int, int]] = []
    placed = {start}
    while len(placed) < k:
        best = None
        for i in sorted(set(range(k)) - placed):
            parents = [j for j in nb[i] if j in placed]
            if not parents:
                continue
            cyc = list(piles[i])
            h = len(cyc)
            where = {v: t for t, v in enumerate(cyc)}
            placed_nbrs = [j for j in nb[i] if j in placed]
            cands = []
            for j in parents:
                d = (cells[i][0] - cells[j][0], cells[i][1] - cells[j][1])
                for u in paths[j]:
                    pu = poses[u]
                    for w in graph[u]:
                        if part_of[w] != i:
                            continue
                        su = graph.edges[u, w]["sides"]
                        if pu.side_direction(su[u]) != dir_index[d] or level[u] >= h:
                            continue
                        cands.append((u, w, su))
            # Each candidate costs a pile folding: keep at most max_bridges of them, spread
            # evenly over the list (deterministic), which is ordered by the parent's levels.
            cap = max_bridges or max(30, 6000 // h)  # a fixed work budget per pile
            if len(cands) > cap:
                step_b = len(cands) / cap
                cands = [cands[int(t * step_b)] for t in range(cap)]
            for u, w, su in cands:
                pw = child_pose(poses[u], su[u], su[w], "side")
                lu = level[u]
                for step in (1, -1):
                    # cut the cycle so that w sits at u's level; a path that is not a
                    # cycle is cut the same way and its second segment needs a bridge
                    path = [cyc[(where[w] + step * (t - lu)) % h] for t in range(h)]
                    pp = _segment_poses(graph, path, lu, pw)
                    if pp is None:
                        pp = _attach_rest(graph, path, lu, pw, cells[i], placed_nbrs,
                                          paths, poses, cells, dir_index)
                        if pp is None:
                            continue
                    score = _matches(graph, path, pp, placed_nbrs, paths, poses)
                    key = (score, -i, -u, -w, step)
                    if best is None or key > best[0]:
                        best = (key, i, path, pp, (u, w))
        if best is None:
            return None
        _, i, path, pp, bridge = best
        paths[i] = path
        for lv, (v, p) in enumerate(zip(path, pp, strict=True)):
            poses[v] = p
            level[v] = lv
        bridges.append(bridge)
        placed.add(i)
    return poses, paths, bridges  # type: ignore[return-value]


def _segment_poses(graph, path, x0, pose0):
    """Poses along ``path`` from level x0 if every consecutive pair is a mesh edge, else None."""
    if all(graph.has_edge(a, b) for a, b in zip(path, path[1:], strict=False)):
        return pile_poses(graph, path, pose0, at=x0)
    return None


def _attach_rest(graph, path, x0, pose0, cell, placed_nbrs, paths, poses, cells, dir_index):
    """Poses of a pile cut into two segments at its seam: the one holding level x0 from
    ``pose0``, the other hung on a bridge from a placed neighbouring pile, or None."""
    h = len(path)
    seam = next(t for t in range(h - 1) if not graph.has_edge(path[t], path[t + 1]))
    if any(not graph.has_edge(path[t], path[t + 1]) for t in range(seam + 1, h - 1)):
        return None
    lo, hi = (0, seam + 1), (seam + 1, h)
    own, rest = (lo, hi) if x0 <= seam else (hi, lo)
    out: list = [None] * h
    seg = path[own[0]:own[1]]
    for t, p in enumerate(pile_poses(graph, seg, pose0, at=x0 - own[0])):
        out[own[0] + t] = p
    seg = path[rest[0]:rest[1]]
    for j in placed_nbrs:
        d = dir_index[(cell[0] - cells[j][0], cell[1] - cells[j][1])]
        pj = paths[j]
        for t in range(rest[0], min(rest[1], len(pj))):
            u, w = pj[t], path[t]
            if not graph.has_edge(u, w):
                continue
            su = graph.edges[u, w]["sides"]
            if poses[u].side_direction(su[u]) != d:
                continue
            pw = child_pose(poses[u], su[u], su[w], "side")
            for q, p in enumerate(pile_poses(graph, seg, pw, at=t - rest[0])):
                out[rest[0] + q] = p
            return out
    return None


def _matches(graph, path, pp, placed_nbrs, paths, poses) -> int:
    """Usable side-fold hinges between a candidate pile and the placed neighbouring piles."""
    total = 0
    for j in placed_nbrs:
        pj = paths[j]
        for x in range(min(len(path), len(pj))):
            a, b = path[x], pj[x]
            if graph.has_edge(a, b):
                tmp = {a: pp[x], b: poses[b]}
                if hinge_fits(graph, _View(tmp), a, b):
                    total += 1
    return total


class _View:
    """Minimal sequence view so hinge_fits can read two poses from a dict."""

    def __init__(self, d: dict) -> None:
        self.d = d

    def __getitem__(self, i: int) -> Pose:
        return self.d[i]


def check_guarantee(surface, k: int, grid: tuple[int, int] | None = None,
                    seed: int = 0) -> GuaranteeReport:
    """Answer whether a one-component k-pile stacking is guaranteed (Sec. 4.5), fast.

    Condition 1 is checked on the balanced partitions the solver uses (slabs, then arcs of a
    Hamiltonian cycle): does every part have a Hamiltonian cycle (or a path the cut can split)?
    Condition 2 is settled constructively: :func:`cycle_stacking` must hang every pile on a
    geometric bridge for some placement among the best of Eq. 10 and some root rotation. A
    success is a proof (the construction is a valid one-tree stacking); no path optimisation
    is run. Cost: a few path searches plus O(placements * 4 * cut * h).
    """
    from fabkit.graph import dual_graph
    from fabkit.stacking.partition import balanced_partition, slab_partition
    from fabkit.stacking.placement import default_grid, hyper_weights, ranked_placements

    g = dual_graph(surface)
    n = surface.n_faces
    if k == 1:
        path = hamiltonian_path(g, seed=seed)
        ok = path is not None
        return GuaranteeReport(ok, 0, 1, True, 0, "a Hamiltonian path was found" if ok
                               else "no Hamiltonian path found")
    grid = grid or default_grid(k)
    reasons = []
    for name in ("slab", "arc"):
        try:
            part = (slab_partition(g, surface.centers(), k, seed=seed) if name == "slab"
                    else balanced_partition(g, k, seed=seed))
        except Exception:  # no Hamiltonian path of the whole surface
            part = None
        if part is None:
            reasons.append(f"{name} partition: none with Hamiltonian parts")
            continue
        cycles = list(part.cycles) if part.cycles else [False] * k
        weights = hyper_weights(g, part.part_of(n), k)
        placements = ranked_placements(weights, grid, 6) if grid[0] * grid[1] <= 9 else []
        if not placements:
            reasons.append(f"{name} partition: no placement on {grid[0]}x{grid[1]} connects "
                           "the piles")
            continue
        for cells in placements:
            for o in range(4):
                r = cycle_stacking(g, [list(a) for a in part.arcs], cells, o)
                if r is not None:
                    return GuaranteeReport(
                        True, sum(cycles), k, True, len(r[2]),
                        f"{name} partition, {sum(cycles)}/{k} parts with Hamiltonian cycles, "
                        f"every pile hangs on a geometric bridge on the {grid[0]}x{grid[1]} grid")
        reasons.append(f"{name} partition ({sum(cycles)}/{k} cycles): some pile has no "
                       "geometric bridge in the best placements")
    return GuaranteeReport(False, 0, k, False, 0, "; ".join(reasons))
