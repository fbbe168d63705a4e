"""Exact piles built level by level: rails up the piles, rungs (side folds) between them.

An exact stacking (fabkit.stacking.exactness) may fold a 90-degree model corner by 180 degrees
only across level gaps (z, z + 1) with z of parity r; at the other gaps a pile must continue
over a flat edge. Facets of one panel (all four edges at corners) can therefore never sit
inside a pile run: they are entered or left by side folds. So the piles are grown together,
one level at a time (like fabkit.stacking.lockstep), with poses fixed as they go: at level z
every pile takes one unclaimed panel, hung either

- on its own panel at z - 1 by a valley/mountain fold (a rail step; across a corner only when
  (z - 1) % 2 == r), or
- on a panel already placed at level z in a grid-adjacent pile, across that panel's side that
  faces this pile (a rung: a side fold; its direction is forced by the pose, paper Sec. 2.3
  Eq. 1-2; across a corner only when z % 2 == r, where the hinge's axis face is up and its
  knuckles print on the panels instead of hanging under them: the side-fold rule of
  fabkit.stacking.exactness).

Level 0 is a net of side folds from a start panel. Within a level the most constrained pile
goes first; a panel is chosen by (a panel left with no other free neighbour first, then
Warnsdorff's rule: fewest unclaimed neighbours; before a wrong-parity gap, one with a flat
unclaimed neighbour to continue over; then most same-level neighbours in adjacent piles, the
matches of Eq. 11). A pile that can take no panel ends there (no holes: piles stand on level
0 and are gap-free). Two prunes cut dead branches at once instead of levels later: a pocket
of unclaimed panels that no live pile top touches can never be entered (a pile only takes a
neighbour of a top), and a new top cannot serve more dead-end neighbours than its one rail
and the rungs still open on its level. Every placed panel hangs on a placed one, so a run
that claims every panel is one exact tree; the final tree is then chosen from all of H_exact(r).

Room for the thick hinges is part of the search (fabkit.stacking.clearance): a panel is only
hung by a hinge whose slot (parent cell, side, gap) no earlier hinge of the run took, so the
run's own tree is clear -- a witness the final tree choice can fall back on.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Sequence

import networkx as nx
import numpy as np

from fabkit.graph import facet_labels
from fabkit.kinematics import DIRECTIONS, Pose, child_pose
from fabkit.stacking.clearance import Slot, exact_face, hinge_slot
from fabkit.stacking.pathopt import grid_neighbours
from fabkit.stacking.walk import dual_tables
from fabkit.tree import Tree


def ladder_starts(graph: nx.Graph, k: int, r: int) -> list[int]:
    """Panels a k-pile ladder of gap parity ``r`` can start from, in id order. With r = 1
    level 0 has the wrong parity: its rungs may cross flat edges only (the side-fold rule), so
    its k panels lie in one facet of at least k panels; with r = 0 any panel. Cost: O(n)."""
    n = graph.number_of_nodes()
    if r == 0:
        return list(range(n))
    facet = facet_labels(graph)
    size = Counter(facet)
    return [v for v in range(n) if size[facet[v]] >= k]



def thin_graph(g: nx.Graph) -> nx.Graph:
    """The dual graph with every edge flat (dihedral 0): :func:`ladder_poses` on it is a
    *thin-panel ladder*. Thin panels have no level-parity rule and no side-fold rule (both
    exist for the thickness, fabkit.stacking.exactness), so every rail step and every rung
    may cross any mesh edge; poses follow from the panels' sides alone
    (kinematics.child_pose), so the run is a valid stacked state of the real model, and its
    tree is chosen from the real graph's usable hinges (the solver's variants; the doubled
    piles of fabkit.stacking.doubling). Cost: O(|E|) (a copy)."""
    thin = g.copy()
    for u, w in thin.edges:
        thin.edges[u, w]["dihedral"] = 0
    return thin

def ladder_poses(
    graph: nx.Graph,
    cells: Sequence[tuple[int, int]],
    height: int,
    r: int,
    seed: int = 0,
    start: int | None = None,
    orientation: int = 0,
    max_nodes: int | None = None,
    beam: int = 3,
    allowed: Callable[[int, Pose, int, Pose, int], bool] | None = None,
) -> tuple[list[Pose], Tree] | None:
    """(poses, the run's own tree) of an exact k-pile stacking grown level by level in which
    no two tree hinges share a slot (fabkit.stacking.clearance), or None when none was found.

    ``cells`` are the k pile cells, ``height`` the most panels per pile, ``r`` the gap parity
    at which corners may be folded by 180 degrees. A depth-first search with backtracking over
    the choice of each pile's panel (or its end) at each level, within ``max_nodes`` panels
    placed (default min(20 n + 2000, 10000)): deterministic for the arguments, never timed.
    ``allowed`` (parent, its pose, child, its pose, the parent side's grid direction) -> bool,
    when given, is a further test every rail step and rung must pass (the doubled piles of
    fabkit.stacking.doubling: only hinges whose block halves meet).
    Cost: O(max_nodes * deg * k).
    """
    n = graph.number_of_nodes()
    k = len(cells)
    rng = np.random.default_rng(seed)
    tables = dual_tables(graph)
    adj, flat, sides, dihedral = tables.adj, tables.flat, tables.sides, tables.dihedral
    where = {c: i for i, c in enumerate(cells)}
    nb = grid_neighbours(cells)
    ideal = -(-n // k)
    budget = [min(20 * n + 2000, 10_000) if max_nodes is None else max_nodes]
    udeg = [len(a) for a in adj]
    uflat = [len(f) for f in flat]
    claimed = [False] * n
    poses: list[Pose | None] = [None] * n
    tops: list[int | None] = [None] * k
    heights = [0] * k
    ended = [False] * k
    level_panel: list[int | None] = [None] * k
    left = [n]
    noise = rng.random(n)
    pile_of_top: dict[int, int] = {}
    # the run's tree and the hinge slots it takes; the axis face follows from r with the
    # start panel facing up on level 0
    parent = [-1] * n
    taken: set[Slot] = set()
    face = exact_face([Pose(0, 0, 0, 0, 1)], r)

    def claim(i: int, v: int, p: Pose, by: tuple[int, Slot] | None = None) -> int | None:
        old = tops[i]
        if by is not None:
            parent[v] = by[0]
            taken.add(by[1])
        claimed[v] = True
        poses[v] = p
        tops[i] = v
        pile_of_top[v] = i
        heights[i] += 1
        level_panel[i] = v
        left[0] -= 1
        for u in adj[v]:
            udeg[u] -= 1
        for u in flat[v]:
            uflat[u] -= 1
        return old

    def unclaim(i: int, v: int, old: int | None, by: tuple[int, Slot] | None) -> None:
        if by is not None:
            parent[v] = -1
            taken.discard(by[1])
        del pile_of_top[v]
        claimed[v] = False
        poses[v] = None
        tops[i] = old
        heights[i] -= 1
        level_panel[i] = None
        left[0] += 1
        for u in adj[v]:
            udeg[u] += 1
        for u in flat[v]:
            uflat[u] += 1

    def options(i: int, z: int) -> list[tuple[int, Pose, tuple[int, Slot]]]:
        """(panel, pose, (parent, slot)) of every way pile i can take a panel on level z
        by a hinge whose slot is free."""
        out = []
        t = tops[i]
        if t is not None and z > 0:
            pt = poses[t]
            for w in (adj[t] if (z - 1) % 2 == r else flat[t]):
                if not claimed[w]:
                    sq, sw = sides[(t, w)]
                    p = child_pose(pt, sq, sw, "valley" if pt.f > 0 else "mountain")
                    if allowed is not None and not allowed(t, pt, w, p, pt.side_direction(sq)):
                        continue
                    s = hinge_slot(pt, p, sq, dihedral[(t, w)], face)
                    if s not in taken:
                        out.append((w, p, (t, s)))
        # a rung across a corner only where the axis face is up (z % 2 == r): elsewhere its
        # knuckles would hang under the panels (exactness, side-fold rule)
        rung_to = adj if z % 2 == r else flat
        for j in nb[i]:
            q = level_panel[j]
            if q is None:
                continue
            pq = poses[q]
            for w in rung_to[q]:
                if claimed[w]:
                    continue
                sq, sw = sides[(q, w)]
                dx, dy = DIRECTIONS[pq.side_direction(sq)]
                if where.get((pq.x + dx, pq.y + dy)) == i:
                    p = child_pose(pq, sq, sw, "side")
                    if allowed is not None and not allowed(q, pq, w, p, pq.side_direction(sq)):
                        continue
                    s = hinge_slot(pq, p, sq, dihedral[(q, w)], face)
                    if s not in taken:
                        out.append((w, p, (q, s)))
        return out

    def ranked(i: int, z: int, opts: list[tuple[int, Pose]]) -> list:
        wrong_next = z % 2 != r  # the gap (z, z + 1): climb over a flat edge only

        def key(o):
            w = o[0]
            climb = uflat[w] > 0 if wrong_next else udeg[w] > 0
            matches = sum(1 for j in nb[i] if level_panel[j] is not None
                          and graph.has_edge(w, level_panel[j]))
            return (udeg[w] > 0, not climb, udeg[w], -matches, noise[w])

        out = sorted(opts, key=key)
        seen, uniq = set(), []
        for o in out:
            if o[0] not in seen:
                seen.add(o[0])
                uniq.append(o)
        return uniq

    def capacity() -> int:
        return sum(height - heights[i] for i in range(k) if not ended[i])

    def live_top(t: int) -> bool:
        i = pile_of_top.get(t)
        return i is not None and tops[i] == t and not ended[i]

    def lost_pocket(t: int) -> bool:
        """Has panel t, no longer a live pile top, left a pocket of unclaimed panels that no
        live top touches? No pile can ever enter it: a pile takes only a neighbour of its own
        top (a rail) or of a neighbouring pile's newest panel, itself a top (a rung). Cost:
        the pockets' sizes, usually a few panels (the search stops at the first live top)."""
        for x in adj[t]:
            if claimed[x]:
                continue
            seen = {x}
            todo = [x]
            alive = False
            while todo and not alive:
                y = todo.pop()
                for u in adj[y]:
                    if claimed[u]:
                        if live_top(u):
                            alive = True
                            break
                    elif u not in seen:
                        seen.add(u)
                        todo.append(u)
            if not alive:
                return True
        return False

    def crowded(i: int, v: int, z: int) -> bool:
        """Does v, pile i's new top on level z, hold more dead-end neighbours (no unclaimed
        neighbour and no other live top) than one rail and the rungs of the neighbouring piles
        still to place on this level can take, or one across a corner that v cannot cross
        (z % 2 != r: neither rail nor rung may cross a corner there)?"""
        lone = [x for x in adj[v] if not claimed[x] and udeg[x] == 0
                and not any(u != v and live_top(u) for u in adj[x])]
        if z % 2 != r and any(dihedral[(v, x)] != 0 for x in lone):
            return True  # v may leave its level only over flat edges: that panel is lost
        return len(lone) > 1 + sum(1 for j in nb[i] if level_panel[j] is None and not ended[j])

    def next_choice(z: int):
        """(z, pile, alternatives) of the next decision, advancing levels; None when done."""
        while True:
            pending = [i for i in range(k) if not ended[i] and level_panel[i] is None
                       and heights[i] < height]
            if left[0] == 0:
                return None
            if not pending:
                if all(level_panel[i] is None for i in range(k)):
                    return "dead"
                return ("level", z)
            best = None
            for i in pending:
                opts = ranked(i, z, options(i, z))
                # a pile with no panel now may get a rung once its neighbours are placed
                key = (not opts, len(opts), i)
                if best is None or key < best[0]:
                    best = (key, i, opts)
            _, i, opts = best
            alts: list = list(opts[:beam])
            if z > 0 and (heights[i] >= ideal - 1 or not opts):
                alts.append(None)  # end this pile here
            if not alts:
                return "dead"  # every pile needs a panel on level 0
            return (z, i, alts)

    # level 0 starts from the start panel in pile 0's cell
    s0 = int(rng.integers(n)) if start is None else start
    z = 0
    # the first of the 4 turns of the start panel, from ``orientation`` on, that gives every
    # pile a way onto level 0 (at r = 1 only flat rungs may leave it)
    for turn in range(4):
        claim(0, s0, Pose(cells[0][0], cells[0][1], 0, (orientation + turn) % 4, 1))
        pending_choice = next_choice(z)
        if pending_choice != "dead":
            break
        unclaim(0, s0, None, None)
    # frames: [z, pile, alternatives, next index, undo record, saved level panels]
    stack: list[list] = []
    while True:
        if pending_choice is None:
            return poses, Tree(n, s0, tuple(parent))  # type: ignore[return-value]
        if pending_choice == "dead" or (isinstance(pending_choice, tuple)
                                        and pending_choice[0] == "level"):
            if pending_choice != "dead":
                # next level: remember this level's panels for the undo
                stack.append(["level", z, list(level_panel)])
                for i in range(k):
                    level_panel[i] = None
                z += 1
                pending_choice = next_choice(z)
                continue
            # dead end: undo to the last frame with an alternative left
            pending_choice = None
            while stack:
                fr = stack[-1]
                if fr[0] == "level":
                    stack.pop()
                    z = fr[1]
                    level_panel[:] = fr[2]
                    continue
                zz, i, alts, idx, undo = fr
                if undo is not None:
                    kind, v, old, by = undo
                    if kind == "claim":
                        unclaim(i, v, old, by)
                    else:
                        ended[i] = False
                    fr[4] = None
                if idx < len(alts) and budget[0] > 0:
                    pending_choice = (zz, i, alts)
                    break
                stack.pop()
            if pending_choice is None:
                return None
            # re-enter the frame below with its next alternative
            zz, i, alts = pending_choice
            fr = stack[-1]
            idx = fr[3]
        else:
            zz, i, alts = pending_choice
            stack.append([zz, i, alts, 0, None])
            fr = stack[-1]
            idx = 0
        alt = alts[idx]
        fr[3] = idx + 1
        budget[0] -= 1
        if alt is None:
            ended[i] = True
            fr[4] = ("end", i, None, None)
            ok = capacity() >= left[0] and (tops[i] is None or not lost_pocket(tops[i]))
        else:
            w, p, by = alt
            old = claim(i, w, p, by)
            fr[4] = ("claim", w, old, by)
            ok = (capacity() >= left[0] and not crowded(i, w, zz)
                  and (old is None or not lost_pocket(old)))
        pending_choice = next_choice(zz) if ok else "dead"

