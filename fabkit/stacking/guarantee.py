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
import numpy as np

from fabkit.kinematics import DIRECTIONS, Pose, child_pose, pile_poses
from fabkit.stacking.hamiltonian import hamiltonian_path
from fabkit.stacking.matching import plan_segments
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
    segments: bool = True,
    parts: Parts | None = None,
) -> tuple[list[Pose], list[list[int]], list[tuple[int, int]]] | None:
    """Place piles one by one, each hung on its best bridge (see the module docstring).

    ``piles[i]`` is a Hamiltonian path of part i, read as a cycle and cut so that its panel
    next to the bridge sits at the bridge's level (a path whose ends are not adjacent then
    needs a second bridge for the segment after its seam, :class:`_Cycle`). Returns
    (poses, paths, bridges) or None when some pile finds no bridge.

    With ``segments`` (the default) a pile is not hung rigidly on one bridge: it is the
    paper's E_break of Eq. 13 solved exactly for each cut of its cycle, by
    :func:`_segment_cut` -- the pile is broken into segments, each turned by its own quarter
    turns and hung on the bridges that then fit, so that the most side folds to the placed
    piles are usable (each one a high-degree node, the chains short). Without, the pile is
    one segment hung on the bridge whose cut gives the most usable side folds. ``parts``
    (:class:`Parts` of ``piles``) when the caller cuts one partition several times.
    Cost: O(sum over piles of candidates * (h + cut)) in numpy and counting; a pile's
    candidates are scored again only after one of its grid neighbours was placed.
    """
    n = graph.number_of_nodes()
    k = len(piles)
    nb = grid_neighbours(cells)
    parts = Parts(graph, piles) if parts is None else parts
    part_of, cross, cycles = parts.part_of, parts.cross, parts.cycles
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
    cache: dict[int, tuple | None] = {}  # pile -> its best (key, ...) for the placed piles
    while len(placed) < k:
        best = None
        for i in sorted(set(range(k)) - placed):
            parents = [j for j in nb[i] if j in placed]
            if not parents:
                continue
            if i not in cache:
                cache[i] = (_segment_cut(i, cycles[i], parents, cells, poses, level, cross,
                                         dir_index) if segments else
                            _best_cut(graph, i, cycles[i], parents, cells, paths, poses,
                                      level, cross, part_of, dir_index, max_bridges))
            cand = cache[i]
            if cand is not None and (best is None or cand[0] > best[0]):
                best = cand
        if best is None:
            return None
        _, i, path, pp, hung = best
        paths[i] = path
        for lv, (v, p) in enumerate(zip(path, pp, strict=True)):
            poses[v] = p
            level[v] = lv
        bridges.extend(hung if segments else [hung])
        placed.add(i)
        for j in nb[i]:  # their placed neighbours changed: score them again
            cache.pop(j, None)
    return poses, paths, bridges  # type: ignore[return-value]


class Parts:
    """What every cycle cut of one partition shares (computed once, O(|E| + n)): each
    panel's part, the cut edges between every two parts as (a in part i, b in part j, side of
    a, side of b), and each part's :class:`_Cycle`."""

    def __init__(self, graph: nx.Graph, piles: Sequence[Sequence[int]]) -> None:
        self.part_of = part_of = [0] * graph.number_of_nodes()
        for i, p in enumerate(piles):
            for v in p:
                part_of[v] = i
        self.cross: dict[tuple[int, int], list[tuple[int, int, int, int]]] = {}
        for a, b, sides in graph.edges(data="sides"):
            i, j = part_of[a], part_of[b]
            if i != j:
                self.cross.setdefault((i, j), []).append((a, b, sides[a], sides[b]))
                self.cross.setdefault((j, i), []).append((b, a, sides[b], sides[a]))
        self.cycles = [_Cycle(graph, p) for p in piles]


def _best_cut(graph, i, cyc, parents, cells, paths, poses, level, cross, part_of, dir_index,
              max_bridges):
    """The best (key, i, path, poses, bridge) of pile i over its candidate bridges and both
    directions of its cycle, or None: the score is the usable side folds to the placed
    neighbouring piles (Eq. 12 counted geometrically), ties by (-i, -u, -w, step)."""
    h = cyc.h
    cands = []
    for j in parents:
        d = dir_index[(cells[i][0] - cells[j][0], cells[i][1] - cells[j][1])]
        for u in paths[j]:
            pu = poses[u]
            for w in graph[u]:
                if part_of[w] != i:
                    continue
                su = graph.edges[u, w]["sides"]
                if pu.side_direction(su[u]) != d or level[u] >= h:
                    continue
                cands.append((u, w, su))
    # Each candidate costs a pile folding: keep at most max_bridges of them, spread
    # evenly over the list (deterministic), which is ordered by the parent's levels.
    cap = max_bridges or max(30, 6000 // h)  # a fixed work budget per pile
    if len(cands) > cap:
        step_b = len(cands) / cap
        cands = [cands[int(t * step_b)] for t in range(cap)]
    # cut edges to the placed neighbouring piles, for the score and the second bridge
    links = [(cells[j], cross.get((i, j), [])) for j in parents]
    best = None
    for u, w, su in cands:
        pw = child_pose(poses[u], su[u], su[w], "side")
        lu = level[u]
        for step in (1, -1):
            # cut the cycle so that w sits at u's level; a path that is not a cycle is cut
            # the same way and its second segment needs a bridge
            cut = cyc.cut(w, lu, step)
            if cut is None:
                continue
            fold = cut.fold(lu, pw, cells[i], links, poses, level, dir_index)
            if fold is None:
                continue
            score = _matches(cut, fold, links, poses, level)
            key = (score, -i, -u, -w, step)
            if best is None or key > best[0]:
                best = (key, i, cut, fold, (u, w))
    if best is None:
        return None
    key, i, cut, fold, bridge = best
    return key, i, cut.path(), cut.poses(fold), bridge


def _segment_cut(i, cyc, parents, cells, poses, level, cross, dir_index):
    """The best (key, i, path, poses, anchors) of pile i, or None: over every cut of its
    cycle with a usable bridge, the segmentation of Eq. 13 with the most usable side folds to
    the placed neighbouring piles.

    A bridge (b in a placed pile, a in pile i, b's side facing pile i's cell) fixes a's pose
    and level: it votes for the one cut of the cycle that puts a on b's level, and for one
    quarter turn rho of a's segment (relative to the cut folded from orientation 0; facings
    alternate with the level on every pile alike, so only the turn is free). For each voted
    cut a dynamic programme over its votes in level order chooses where to break the pile and
    each segment's turn: every segment holds at least one satisfied vote (it hangs on that
    side fold), a seam (two panels of the cut that share no mesh edge) is always a break, and
    the score is fabkit.stacking.matching.plan_segments'. Breaks go half-way
    between the last vote of a segment and the first of the next (shorter hanging chains).
    Key: (score, -i, -first panel's cycle index, step). Cost: O(cut edges) for the votes plus
    O(h) numpy and O(votes) per voted cut.
    """
    h = cyc.h
    votes: dict[tuple[int, int], list[tuple[int, int, Pose, tuple[int, int]]]] = {}
    for j in parents:
        cj = cells[j]
        d = dir_index[(cells[i][0] - cj[0], cells[i][1] - cj[1])]
        for a, b, sa, sb in cross.get((i, j), []):
            lb = level[b]
            pb = poses[b]
            if lb >= h or pb.side_direction(sb) != d:
                continue
            pa = child_pose(pb, sb, sa, "side")
            for step in (1, -1):
                q0 = (cyc.where[a] - step * lb) % h
                votes.setdefault((q0, step), []).append((lb, a, pa, (b, a)))
    best = None
    for (q0, step), vs in sorted(votes.items()):
        cut = cyc.cut(cyc.cyc[q0], 0, step)
        if cut is None:
            continue
        vs.sort(key=lambda t: (t[0], t[1]))
        plan = _segment_plan(cut, vs)
        if plan is None:
            continue
        key = (plan[0], -i, -q0, step)
        if best is None or key > best[0]:
            best = (key, cut, plan)
    if best is None:
        return None
    key, cut, (_, segs) = best
    fold = []
    anchors = []
    x, y = cells[i]
    for lo, hi, rho, anchor in segs:
        # the segment's first panel as its part of the cut folds it from orientation 0,
        # turned by rho; every pile has facing (-1)^level (the start pile's)
        base = cut.pose_at([cut.part_fold(lo)], lo)
        fold.append((lo, hi, lo, Pose(x, y, lo, (base.o + rho) % 4, base.f)))
        anchors.append(anchor)
    return key, i, cut.path(), cut.poses(fold), anchors


def _segment_plan(cut, vs):
    """(score, [(first level, last level, turn, anchor bridge)]) of the best segmentation of
    ``cut`` for the votes ``vs`` [(level, panel, pose, bridge)] in level order, or None when a
    seamless part of the cut holds no vote (it could not hang). See :func:`_segment_cut`."""
    h = cut.cycle.h
    seam = cut.seam
    turns = []
    for lv, _, pa, _ in vs:
        # each vote's turn: its pose against the cut's own fold of its part from orientation 0
        base = cut.pose_at([cut.part_fold(lv)], lv)
        turns.append((pa.o - base.o) % 4)
    return plan_segments([(v[0], t, v[3]) for v, t in zip(vs, turns, strict=True)], 0, h - 1,
                         seam)


class _Cycle:
    """Part i's Hamiltonian path read as a cycle, for cutting it fast: ``inc[q]`` is the
    orientation increment s_a + s_b + 1 of the hinge cyc[q] - cyc[q + 1] (a 180-degree fold
    turns (o, f) into (o + f (s_a + s_b + 1), -f), :func:`fabkit.kinematics.child_pose`),
    -1 where the two panels share no mesh edge (the seam of a path)."""

    def __init__(self, graph: nx.Graph, cyc: Sequence[int]) -> None:
        self.cyc = np.asarray(cyc, dtype=np.int64)
        self.h = h = len(cyc)
        self.where = {v: t for t, v in enumerate(cyc)}
        inc = np.full(h, -1, dtype=np.int64)
        for q in range(h):
            a, b = cyc[q], cyc[(q + 1) % h]
            if h > 1 and graph.has_edge(a, b):
                sides = graph.edges[a, b]["sides"]
                inc[q] = sides[a] + sides[b] + 1
        self.inc = inc
        self._cuts: dict[tuple[int, int], _Cut | None] = {}

    def cut(self, w: int, lu: int, step: int) -> _Cut | None:
        """The cyclic sequence with w at level lu, running ``step`` (+-1); None when it holds
        two seams (it cannot be folded as one pile plus one hung segment).

        The cut depends only on the cycle index q0 at level 0 and ``step`` (level t holds
        cyc[(q0 + step t) mod h]), and the candidates of one pile share most: each is made
        once and kept, up to CUT_CACHE panel levels of cuts per cycle (on the 2526-panel ball
        at k = 6, 3977 cuts made of 16986 asked for)."""
        h = self.h
        key = ((self.where[w] - step * lu) % h, step)
        if key in self._cuts:
            return self._cuts[key]
        t = np.arange(h)
        q = (self.where[w] + step * (t - lu)) % h  # path[t] = cyc[q[t]]
        inc = self.inc[q[:-1] if step == 1 else (q[:-1] - 1) % h]
        seams = np.flatnonzero(inc < 0)
        out = None if len(seams) > 1 else _Cut(self, q, inc, int(seams[0]) if len(seams)
                                                else -1, *key)
        if (len(self._cuts) + 1) * h <= CUT_CACHE:
            self._cuts[key] = out
        return out


CUT_CACHE = 1 << 20
"""Most panel levels of cuts (cuts times h) one :class:`_Cycle` keeps: 16 MB of arrays."""


class _Cut:
    """One cut of a :class:`_Cycle`: level t holds cyc[q[t]]; ``seam`` is the level after
    which the sequence is not a mesh path (-1: none)."""

    def __init__(self, cycle: _Cycle, q, inc, seam: int, q0: int, step: int) -> None:
        self.cycle, self.q, self.seam = cycle, q, seam
        h = cycle.h
        sign = np.where(np.arange(h - 1) % 2 == 0, 1, -1)
        # A[t] = sum_{s < t} (-1)^s inc[s] (inc 0 across the seam, never used across it)
        self.A = np.concatenate(([0], np.cumsum(sign * np.maximum(inc, 0))))
        self.step = step
        # level t holds cyc[(q0 + step t) mod h], so panel v is on (step (where[v] - q0)) mod h
        self._where, self._h, self._base = cycle.where, h, -step * q0

    def level_of(self, v: int) -> int:
        """The level of panel v of this pile."""
        return (self.step * self._where[v] + self._base) % self._h

    def path(self) -> list[int]:
        return self.cycle.cyc[self.q].tolist()

    def fold(self, lu, pw, cell, links, poses, level, dir_index):
        """Anchors [(first level, last level, anchor level, anchor pose)] of the pile's
        segments: the one holding level lu at ``pw``; across a seam, the other hung on the
        first bridge from a placed neighbouring pile (in the neighbours' order, then by
        level) whose side faces this cell; None when it has none."""
        h = self.cycle.h
        if self.seam < 0:
            return [(0, h - 1, lu, pw)]
        lo, hi = (0, self.seam), (self.seam + 1, h - 1)
        own, rest = (lo, hi) if lu <= self.seam else (hi, lo)
        out = [(own[0], own[1], lu, pw)]
        for cj, edges in links:
            d = dir_index[(cell[0] - cj[0], cell[1] - cj[1])]
            best = None
            for a, b, sa, sb in edges:
                t = self.level_of(a)
                if not rest[0] <= t <= rest[1] or level[b] != t:
                    continue
                if poses[b].side_direction(sb) != d:
                    continue
                if best is None or t < best[0]:
                    best = (t, b, sb, sa)
            if best is not None:
                t, b, sb, sa = best
                out.append((rest[0], rest[1], t, child_pose(poses[b], sb, sa, "side")))
                return out
        return None

    def part_fold(self, t: int) -> tuple[int, int, int, Pose]:
        """The seamless part holding level t as one fold segment from orientation 0 at its
        first level, facing (-1)^level (cell (0, 0))."""
        h, seam = self.cycle.h, self.seam
        lo, hi = (0, h - 1) if seam < 0 else (0, seam) if t <= seam else (seam + 1, h - 1)
        return (lo, hi, lo, Pose(0, 0, lo, 0, 1 if lo % 2 == 0 else -1))

    def pose_at(self, fold, t: int) -> Pose:
        """Pose of the panel at level t (the segment's anchor pose carried along its folds)."""
        for lo, hi, a, pa in fold:
            if lo <= t <= hi:
                f0 = pa.f if a % 2 == 0 else -pa.f
                o = (pa.o + f0 * int(self.A[t] - self.A[a])) % 4
                f = pa.f if (t - a) % 2 == 0 else -pa.f
                return Pose(pa.x, pa.y, pa.z + t - a, o, f)
        raise ValueError(t)

    def poses(self, fold) -> list[Pose]:
        """The pose of every level, bottom first."""
        out = []
        for lo, hi, a, pa in fold:
            t = np.arange(lo, hi + 1)
            f0 = pa.f if a % 2 == 0 else -pa.f
            o = (pa.o + f0 * (self.A[lo:hi + 1] - self.A[a])) % 4
            f = np.where((t - a) % 2 == 0, pa.f, -pa.f)
            out.append((lo, [Pose(pa.x, pa.y, pa.z + int(tt) - a, int(oo), int(ff))
                             for tt, oo, ff in zip(t, o, f, strict=True)]))
        out.sort(key=lambda s: s[0])
        return [p for _, seg in out for p in seg]


def _matches(cut, fold, links, poses, level) -> int:
    """Usable side-fold hinges between a candidate pile and the placed neighbouring piles."""
    total = 0
    for _, edges in links:
        for a, b, sa, sb in edges:
            t = cut.level_of(a)
            if level[b] != t:
                continue
            pa = cut.pose_at(fold, t)
            if child_pose(pa, sa, sb, "side") == poses[b]:
                total += 1
    return total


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
