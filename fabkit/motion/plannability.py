"""Plannability: a cheap forecast of whether the unfolding planner opens every hinge.

The planner (planner.py) turns one hinge at a time, its subtree rigid, monotonely from the
stacked state to the 3D angle. Two things make it stall, and both are read here from the
stacking alone (the stacked cells and levels, the tree, the dual graph's dihedrals), without
one collision test:

1. **Swing load** (:func:`swing_load`): a hinge that turns a big subtree through a big angle
   sweeps a big volume through the rest of the stack, and a turn of 270 degrees (a 180-degree
   fold that ends at a 90-degree corner) passes its subtree under the axis. The load is

       L = (1/n) sum over hinges h of min(|S_h|, n - |S_h|) * |turn_h| / 90

   (S_h the panels on the child side; either side may be the one that moves): the mean
   number of quarter turns a panel is swept through, weighted by the smaller side. Deep,
   chain-like trees have a high load (every hinge of a chain turns half the model), shallow
   bushy ones a low load. Measured against the planner (session 6, fdm-pla, the planner's
   default budget, the stacking a build takes): the planned stackings have L = 9.3-11.2
   (mountain-34 k=2 11.24, donut-32 k=2 10.50, donut-32 k=4 rank 2 9.25, panel-81 k=4 11.19);
   the blocked tall ones L = 24.6-49.0 (table-154 k=4 exact 24.62, poly100 k=2/4/6 inexact
   27.3/30.6/49.0). Between 11.2 and 24.6 nothing is measured yet; below 11.2 the planner
   can still stall on a scrape (donut-32 k=4 ranks 1 and 3: L = 8.4 and 8.2, blocked by
   overlaps of 1-50 mm^3 at knuckles), which no count of cells sees. :data:`LOAD_PLANNED`
   is the highest load a plan was found at.
2. **Deadlocks of interleaved piles** (:func:`plannability`'s ``stuck``): a panel packed a
   level from its neighbour can only start to turn away from it, and sweeps its pile's
   column on that side, so every panel above it (or below) that does not turn with it must
   have moved first. When a column holds pieces of different subtrees on top of each other
   (piles interleaved by side-hinge branches: table-154 k=4 exact has 45 pieces beyond one
   per pile), a lower piece may have to swing up through an upper one whose 90-degree side
   hinge can only turn it down through the lower one.
   - *Swing*: hinge h turns its child c first up or down: a valley or mountain fold away
     from its parent (the child is the level above or below), a side fold by the sign of
     its turn (``fabkit.kinematics``: a positive angle folds the child towards the parent's
     back) and the parent's facing (checked against the planner's kinematics on every
     turning hinge of the measured stackings). A panel of S_h on the child's side of the
     axis line starts the same way, one across the line the other way.
   - *Contacts*: (q, u) with q in S_h, u not, in one cell, u on the side q starts towards
     and q the nearest such panel of S_h to u.
   - *Fixpoint*: h opens when each of its contacts is separated by an opened hinge (one on
     the tree path between q and u other than h, which has moved one of them). From the
     hinges without contacts this grows to a least fixpoint; the turning hinges outside it
     are *stuck*, each waiting, directly or through a chain, for a hinge that waits for it.
   It is a necessary condition only (it ignores where a turned piece lands and the
   planner's parking): on the measured stackings, table-154 k=4 exact included, no hinge
   is stuck, so the deadlock is not what stalls them at this resolution; it stays as the
   cheap test of the interleaving the solver can avoid, with ``interleaved`` and
   ``contacts`` (the panels in the way of some first swing) as its figures.

How to call it (the solver's search, issue 12.3 / 10.4): ``plannability(stacking, graph)``
returns a :class:`Plannability`; sort candidates by its ``key`` (stuck hinges, then swing
load: lower is more plannable) or read ``score`` (1 / (1 + load / LOAD_PLANNED) with 0 when
a hinge is stuck). :func:`swing_load` alone is O(n). Cost of :func:`plannability`: O(H n)
numpy operations (H turning hinges) plus the fixpoint rounds: 5-50 ms at 32-154 panels and
about 0.17 s at 462 panels on this machine; it changes nothing it is given (deterministic).
"""

from __future__ import annotations

from dataclasses import dataclass

import networkx as nx
import numpy as np

from fabkit.kinematics import CORNERS, FOLD_ANGLE, poses_of
from fabkit.stacking.model import Stacking

LOAD_PLANNED = 11.24
"""The highest swing load (module doc) at which the planner found a plan (mountain-34 k=2);
the lowest at which it stalled on a tall stacking is 24.62 (table-154 k=4 exact)."""


@dataclass(frozen=True)
class Plannability:
    """The forecast of :func:`plannability`.

    ``load``: the swing load (:func:`swing_load`); ``turning``: hinges whose 3D angle differs
    from the stacked one (the planner turns them); ``stuck``: (parent, child) of the turning
    hinges outside the deadlock fixpoint, in child order; ``waits``: per stuck hinge
    (parent, child, the lowest-numbered panel still in its way); ``interleaved``: pile
    pieces beyond one per pile (a piece is a run of one cell's levels joined by valley and
    mountain folds); ``contacts``: (q, u) pairs of every first swing (module doc).
    """

    load: float
    turning: int
    stuck: tuple[tuple[int, int], ...]
    interleaved: int
    contacts: int
    waits: tuple[tuple[int, int, int], ...] = ()

    @property
    def key(self) -> tuple[int, float]:
        """Sort key, lower is more plannable: (stuck hinges, swing load)."""
        return (len(self.stuck), round(self.load, 9))

    @property
    def score(self) -> float:
        """In (0, 1], higher is more plannable: 1 / (1 + load / LOAD_PLANNED), 0.0 when a
        hinge is stuck; above 0.5 (load <= LOAD_PLANNED) every measured stacking of a tall
        model would be in the planned range, below 0.31 (load >= 24.6) it stalled."""
        return 0.0 if self.stuck else 1.0 / (1.0 + self.load / LOAD_PLANNED)

    @property
    def likely(self) -> bool:
        """No stuck hinge and a load no higher than a planned stacking's (LOAD_PLANNED)."""
        return not self.stuck and self.load <= LOAD_PLANNED

    def as_dict(self) -> dict:
        """JSON-ready figures (run.json, benches)."""
        return {"score": round(self.score, 6), "load": round(self.load, 4),
                "likely": self.likely, "turning": self.turning, "stuck": len(self.stuck),
                "interleaved": self.interleaved, "contacts": self.contacts}


def swing_load(stacking: Stacking, graph: nx.Graph | None = None) -> float:
    """The swing load L of ``stacking`` (module doc, 1.): mean quarter turns a panel is swept
    through, weighted by the smaller side of each hinge. Cost: O(n)."""
    if graph is None:
        from fabkit.graph import dual_graph

        graph = dual_graph(stacking.surface)
    return _load(stacking, graph, _sizes(stacking.tree))


def _sizes(tree) -> list[int]:
    size = [1] * tree.n
    for c in reversed(tree.order[1:]):
        size[tree.parent[c]] += size[c]
    return size


def _load(stacking: Stacking, graph: nx.Graph, size: list[int]) -> float:
    tree = stacking.tree
    n = stacking.n
    total = 0
    for c in tree.order[1:]:
        p = tree.parent[c]
        turn = abs(turn_degrees(tree.folds[c], graph.edges[p, c]["dihedral"])) // 90
        total += min(size[c], n - size[c]) * turn
    return total / n if n else 0.0


def turn_degrees(fold: str, dihedral: float) -> int:
    """The planner's turn of a hinge (degrees, a multiple of 90): its 3D angle (the dual
    graph's ``dihedral``) minus its stacked angle (:data:`fabkit.kinematics.FOLD_ANGLE`)."""
    return int(90 * round((dihedral - np.degrees(FOLD_ANGLE[fold])) / 90))


def plannability(stacking: Stacking, graph: nx.Graph | None = None) -> Plannability:
    """The forecast (module doc) for ``stacking``; ``graph``: its dual graph (computed when
    None). Deterministic; cost O(H n) integer operations (numpy per hinge) plus the fixpoint,
    no geometry beyond the stacked cells and levels."""
    if graph is None:
        from fabkit.graph import dual_graph

        graph = dual_graph(stacking.surface)
    n = stacking.n
    tree = stacking.tree
    poses = poses_of(stacking.stacked)
    z = np.array([p.z for p in poses], dtype=np.int64)
    cxy = np.array([[p.x, p.y] for p in poses], dtype=np.int64)
    _, cell = np.unique(cxy, axis=0, return_inverse=True)
    cell = cell.reshape(-1)
    parent = np.array(tree.parent, dtype=np.int64)
    tin, tout, by_tin = _euler(tree.children, tree.root, n)
    owners: list[int] = []
    pairs: list[tuple[np.ndarray, np.ndarray]] = []
    for c in tree.order[1:]:
        p = int(parent[c])
        d = graph.edges[p, c]
        fold = tree.folds[c]
        turn = turn_degrees(fold, d["dihedral"])
        if turn == 0:
            continue
        # the child's first motion: away from its parent (a 180-degree fold), or for a side
        # fold towards the parent's back for a positive turn (kinematics), up when f < 0
        up = -int(np.sign(turn)) * poses[p].f if fold == "side" else int(np.sign(z[c] - z[p]))
        # the axis line: the parent's side a, on the cell boundary line across = coord
        a = d["sides"][p]
        e0 = CORNERS[poses[p].corner_index(a)]
        e1 = CORNERS[poses[p].corner_index((a + 1) % 4)]
        k = 0 if e0[0] == e1[0] else 1
        coord = int(cxy[p, k]) + e0[k]
        side = np.where(cxy[:, k] >= coord, 1, -1)  # every cell lies on one side of it
        inside = np.zeros(n, bool)
        inside[by_tin[tin[c]:tout[c]]] = True
        sub = np.flatnonzero(inside)
        dirs = up * side[sub] * side[c]
        movers, blocked = _contacts(cell, z, sub, dirs, np.flatnonzero(~inside))
        owners.append(c)
        pairs.append((movers, blocked))
    stuck, waits = _fixpoint(n, owners, pairs, tin, tout, by_tin)
    return Plannability(
        _load(stacking, graph, _sizes(tree)), len(owners),
        tuple((int(parent[c]), c) for c in stuck),
        _interleaved(stacking, poses), int(sum(len(b) for _, b in pairs)),
        tuple((int(parent[c]), c, waits[c]) for c in stuck))


def _contacts(cell: np.ndarray, z: np.ndarray, sub: np.ndarray, dirs: np.ndarray,
              rest: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(mover q, blocker u) pairs of one hinge: u of ``rest`` (the panels that stay) lies
    in the cell of a panel q of ``sub`` (those that turn, each starting up or down as
    ``dirs``) on the side q starts towards; q is the nearest such panel below (above) u.
    Cost: O(n log n) (a sort and a binary search per direction)."""
    span = int(z.max()) + 2 if len(z) else 1
    qs, us = [], []
    for sign in (1, -1):
        mv = sub[dirs == sign]
        if len(mv) == 0:
            continue
        key = cell[mv] * span + z[mv] * sign
        order = np.argsort(key, kind="stable")
        key, mv = key[order], mv[order]
        ku = cell[rest] * span + z[rest] * sign
        at = np.searchsorted(key, ku, side="left") - 1  # the nearest mover before u
        ok = at >= 0
        ok[ok] &= cell[mv[at[ok]]] == cell[rest[ok]]
        qs.append(mv[at[ok]])
        us.append(rest[ok])
    if not qs:
        z0 = np.zeros(0, np.int64)
        return z0, z0
    return np.concatenate(qs), np.concatenate(us)


def _euler(children, root: int, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(tin, tout, panel by tin) of a depth-first tour: the subtree of c is by_tin[tin[c]:
    tout[c]]. Iterative, children in id order."""
    tin = np.zeros(n, np.int64)
    tout = np.zeros(n, np.int64)
    by_tin = np.zeros(n, np.int64)
    t = 0
    stack = [(root, False)]
    while stack:
        v, done = stack.pop()
        if done:
            tout[v] = t
            continue
        tin[v] = t
        by_tin[t] = v
        t += 1
        stack.append((v, True))
        for k in reversed(children[v]):
            stack.append((k, False))
    return tin, tout, by_tin


def _interleaved(stacking: Stacking, poses) -> int:
    """Pile pieces beyond one per occupied cell: runs of a cell's levels joined by the tree's
    valley and mountain folds (a piece is entered once, by a side fold or at the root)."""
    entries = sum(1 for h in stacking.hinges if h.fold == "side") + 1
    return int(entries - len({(p.x, p.y) for p in poses}))


def _fixpoint(n: int, owners: list[int], pairs: list[tuple[np.ndarray, np.ndarray]],
              tin: np.ndarray, tout: np.ndarray, by_tin: np.ndarray
              ) -> tuple[list[int], dict[int, int]]:
    """(children of the turning hinges outside the least fixpoint, sorted; for each, the
    first blocker still in its way).

    ``top[x]``: the deepest opened hinge (by its child) on the root path of panel x, -1 for
    none; a mover q and its blocker u are separated by an opened hinge iff top[q] != top[u]
    (once separated, always: opening c sets top to c on its subtree where it equals top[c],
    O(|S_c|)). A round tests every waiting hinge's remaining pairs at once (numpy) and opens
    all that are free, so the rounds are at most the longest waiting chain."""
    m = len(owners)
    if m == 0:
        return [], {}
    top = np.full(n, -1, np.int64)
    own = np.array(owners, np.int64)
    sizes = np.array([len(u) for _, u in pairs], np.int64)
    if sizes.sum():
        qa = np.concatenate([q for q, _ in pairs]).astype(np.int64)
        ua = np.concatenate([u for _, u in pairs]).astype(np.int64)
    else:
        qa = ua = np.zeros(0, np.int64)
    who = np.repeat(np.arange(m), sizes)
    alive = np.ones(len(ua), bool)  # pairs not yet separated
    opened = np.zeros(m, bool)
    while True:
        alive &= top[qa] == top[ua]
        left = np.bincount(who[alive], minlength=m)
        new = np.flatnonzero((left == 0) & ~opened)
        if len(new) == 0:
            break
        for i in new.tolist():
            c = int(own[i])
            span = by_tin[tin[c]:tout[c]]
            top[span[top[span] == top[c]]] = c
        opened[new] = True
    first = {int(own[i]): int(ua[alive & (who == i)].min())
             for i in np.flatnonzero(~opened).tolist()}
    return sorted(first), first
