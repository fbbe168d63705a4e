"""A collision-free unfolding of a built stack: which hinges turn, in which order, how far.

Design (paper Sec. 5.3 used a discrete-domain sampling-based planner [XL15]: Xi and Lien,
"Continuous unfolding of polyhedra - a motion planning approach", IROS 2015, which restricts
every link's angle to a discrete set and searches that lattice). Here the lattice is the same
idea, searched greedily in the order of the tree:

- **Configuration**: one angle per hinge, turned from the stacked state (0) towards its 3D
  angle ``folded - stacked`` (a multiple of 90 degrees). Angles only grow in magnitude
  (monotone: a hinge never closes again), so every accepted move is progress and the search
  ends.
- **Moves**: one hinge turns while everything else stays; its subtree (the child panel, the
  panels hanging from it, their pins) turns rigidly about the hinge's axis as it is at that
  moment (carried by the parent). A move goes either all the way to the hinge's 3D angle, or,
  when that collides, to the last 45-degree waypoint before the first collision ("parking": a
  panel standing at 90 degrees is out of the pile's way), to be finished later.
- **Order**: the first move that is free is taken, and after every accepted move the list
  is tried again from the start, in one of two orders. *Root first* (breadth-first in the
  tree): a subtree still folded is compact, so it sweeps a small volume; it plans the small
  models (mountain-34, donut-32, panel-81). *Top first* (the child panel's level in the
  stack, highest first: the piles peeled from the top, the sequential pile-by-pile order):
  on tall piles whose branches interleave it opens far more. Why root first gets stuck there
  (table-154 k=4, exact: four piles of 35-40 levels, 6.5 mm a level on 63 mm panels, the root
  at level 18): the tree climbs each pile in short branches that enter it sideways from the
  next pile (36 flat side hinges and 12 at 90 degrees tie the piles level by level), so a
  pile holds, bottom to top, pieces of different subtrees; a lower piece must swing up
  through the piece above it (panel-0002 at level 23 against panel-0000 at 24: 1.2e3 mm^3
  after 2 degrees), the upper piece down through the lower one (a 90-degree side hinge can
  only turn its own way). Root first turns the big lower subtrees first and parks them
  standing in the upper pieces' way; it stalled at 60 of 153 hinges (93 opened), top first
  opens 132 with the same budget. Root first runs first (its plans of the small models
  are kept as they were), within ROOT_FIRST_BUDGET; when it gets stuck the search starts
  again with the hinges that blocked moved to the front of the order (they turn while there
  is more room), up to three times; then top first, restarted the same way, in the rest of
  the budget. Leaves first (every subtree unfolded before it turns) was
  measured worse: mountain-34 k=2 28 of 32 turning hinges against 31 of 32 root first,
  donut-32 k=2 28 of 31 against 27; ordering by the panels' current height (re-sorted after
  every move) 103 of 153 on table-154 k=4. Group moves (the hinges whose axes lie on one line
  turning their subtrees as one block, tried before or after the single moves) were built
  and measured: on table-154 k=4 such groups exist (20 lines with 2-3 hinges) but, tried
  after the single moves, none was ever free; tried first, 7 fired and the search then
  opened 105 instead of 132, so they are not part of the planner.
- **Two hinges at once** (:func:`_together`, when no single move, parking or repair is
  free): the blocked hinge turns all the way while one hinge near its collision turns at
  the same time, both at a steady rate (a valley opening as its neighbour closes, the way
  an accordion opens; two pieces passing each other), the other hinge ending at its 3D
  angle, folded back to the stack, or 45 or 90 degrees from where it was
  (:meth:`Scene.sweep_together`: the tree cut at the turning hinges falls into pieces, pairs
  across pieces are tested, as the replay does). Measured (session 8): they fire at real
  stalls only -- donut-32 k=2's first root-first search opens 29 of 31 instead of 28 (one
  more hinge), so its restart and plan differ (5568 frames, 38 steps, replayed clean; 93 810
  units in all against 110 024); on table-154 k=4 top first, tried before the repairs, one
  fired (hinge-0116-0113 opening while hinge-0120-0115 folds back from 180 degrees, 121
  frames) within 118 000 units; the plateau of 133 of 153 opened was not measured with them
  to its end. They were rarely reached there: the repairs went on (306 committed at 134
  open, 155 000 units) without a hinge opened beyond the most ever open, so after
  STALL_REPAIRS such repairs in a row the search skips them until one opens (session 9:
  top first with 300 000 units opens 139 of 153, was 134; the planned models plan the same,
  donut-32 k=2 with 78 427 units instead of 93 810).
- **Memo of blocked moves**: a move found blocked is blocked still while its frames and the
  colliding pair's placements relative to the hinge's parent are unchanged (the collision at
  that frame is the same), so it is not tested again (about half the retries on table-154).
  After a move only the memos it may have changed are retested, read from the tree without
  a placement computed: a turned hinge changes a memo exactly when its subtree holds some
  but not all of the carriers the memo depends on (the hinge's parent, the side whose
  reach cuts the frames, the colliding pair). With the broad phase's per-pair bound (a
  moving centre stays on its circle about the axis: only the pairs that can meet are
  tested per frame) this cut the planning CPU by a quarter (table-154 k=4, 17.5 -> 13.4 s)
  to a half (tower-462 k=3, 25.6 -> 13.7 s) with the same plans and refusals.
- **Frames**: a move whose moving bodies reach at most R mm from its axis is cut into equal
  steps between consecutive 45-degree waypoints, as few as keep every point within 1.95 mm
  of its place in the previous frame (R from the corners of each body's box, a bound on every
  point; the spec's limit is 2 mm). Quantising the steps to 90 / 2^m degrees, so that
  congruent hinges at equal angles would share the collision cache, was measured first: the
  hinges of a stacking are almost all of distinct kinds (mountain-34: 33 kinds for 33
  hinges, tower-462: 185 for 461), so it bought no cache hits and up to twice the frames.
- **Collisions**: every frame of a move is tested, coarse to fine (every 2^j-th frame first,
  in batches of 4, 16, 64, ... frames, so a colliding move is usually rejected after a few
  tests), moving x static only: an annulus test about the axis for the whole move, then
  bounding spheres and oriented boxes for the batch's frames at once, then the exact narrow
  phase of :class:`fabkit.motion.collide.Narrow` (> 0.9 mm^3 is a collision; the replay
  check fails above 1 mm^3): a once-per-pair cylinder bound for the two sides of a hinge,
  FCL's disjointness proof for the other pairs, the manifold3d boolean where neither decides.
- **Budget**: work counts frame tests and booleans, never seconds: same input, same plan.

Why not the alternatives (measured on mountain-34 k=2, fdm-pla, 67 bodies):
- all hinges together (the old straight unfolding): first collision at t = 0.083;
- FCL (python-fcl 0.7) mesh-mesh collide on the near pairs of a hinge (knuckles 0.3 mm
  apart along the pin, panel faces 0.3 mm apart in a pile) costs as much as the boolean
  (0.5-1 ms), but on the other near pairs (a few mm apart) 80 us against 600 us: used there,
  as a proof of disjointness (no triangle pair meets, no body inside the other), never for
  volumes;
- OMPL over all hinge angles: 33 to 460 dimensions with a collision test of ~1 ms per pair;
  the tree order gives the structure a sampler would have to discover.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from fabkit.fabrication.assembly import Assembly
from fabkit.kinematics import axis_rotations
from fabkit.motion.collide import (
    BodySet,
    Joint,
    Narrow,
    candidate_triples,
    local_boxes,
    swept_pairs,
)
from fabkit.motion.plan import Blocker, Plan, PlanHinge, PlanStep
from fabkit.motion.tree import HingeTree
from fabkit.motion.upright import unfold_root
from fabkit.progress import SILENT, Progress

STEP_MM = 1.95
"""Largest displacement of any point between two frames (the spec allows 2 mm)."""
PLAN_VOLUME = 0.9
"""mm^3: an intersection above this is a collision for the planner (the replay fails > 1)."""
WAYPOINT = math.pi / 4
"""Parking angles are multiples of 45 degrees."""
DEFAULT_BUDGET = 150_000
"""Work units (frame tests + booleans) for the whole search of one stacking, both orders and
restarts included: 20-40 s of CPU when no plan is found (a unit is one frame's broad phase or
one manifold3d boolean; measured 3.5-7 thousand units per CPU second, the fewer the more
bodies). It was 250 000; fabkit.unfolding gives less to a stacking its plannability forecast
rates far from plannable, and bounds the whole planning step (PLAN_WORK)."""
ROOT_FIRST_BUDGET = 120_000
"""Of the budget, the root-first order and its restarts may use this much; top first (and
its restarts) has the rest. donut-32 k=2 needs 110 024 (its first root-first search stalls
after 93 722 units, the restart with the 3 hinges that blocked in front plans it)."""
RESTARTS = 3
"""Searches after the first, each with the hinges that blocked before moved to the front."""
MAX_REPAIRS = 2
"""Repairs (fold-backs and nudges) per hinge and search (bounds the non-monotone moves)."""
NUDGES = (math.radians(5.0), math.radians(15.0), math.radians(30.0))
"""Small turns of a neighbouring hinge tried to clear a scrape (radians)."""
STALL_REPAIRS = 24
"""Repairs committed since the most hinges ever open in this search grew, after which
repairs stop until it grows again, so that the moves of two hinges at once are reached (a
repair that a later move undoes opens nothing: table-154 k=4 top first spent 155 000 units
on 306 of them at 134 of 153 open, to the end of a 300 000-unit budget; session 9)."""
MAX_TOGETHER = 2
"""Moves of two hinges at once per hinge and search (when no single move or repair is
free; bounds the non-monotone ones)."""
TOGETHER_CANDIDATES = 4
"""Hinges near a blocking collision tried to turn together with the blocked one."""
TOGETHER_TURNS = (math.pi / 4, math.pi / 2)
"""Turns of the other hinge of a move of two at once, besides its 3D and stacked angles."""


class MotionBlocked(Exception):
    """No plan within the budget: ``blockers`` say which hinges could not turn and where."""

    def __init__(self, blockers: list[Blocker], done: int, total: int, plan: Plan) -> None:
        self.blockers = blockers
        self.done = done
        self.total = total
        self.partial = plan
        super().__init__(f"{total - done} of {total} hinges could not be opened")


@dataclass
class _Hit:
    frame: int  # 1-based frame of the move where the collision is
    angle: float  # radians turned from the stacked state there
    a: int
    b: int
    volume: float


@dataclass
class _Search:
    q: np.ndarray
    rows: list[np.ndarray] = field(default_factory=list)
    # per step: ((hinge, angle before, angle after), ...) turning together, first and last row
    steps: list[tuple[tuple[tuple[int, float, float], ...], int, int]] = field(
        default_factory=list)
    work: int = 0


class Scene:
    """The bodies of an assembly, their carriers and the hinge tree, at a configuration q."""

    def __init__(self, asm: Assembly) -> None:
        self.asm = asm
        keys = [b.part for b in asm.bodies]

        def part(key):
            return asm.builder.pin() if key == "pin" else asm.builder.panel(key)

        self.bodies = BodySet(keys, part, local_boxes(keys, part))
        self.t0 = asm.transforms()
        self.carrier = np.array([b.panel for b in asm.bodies], dtype=np.int64)
        ax = asm.axes
        # the search runs on the stacking's tree (root first from its centre: subtrees still
        # folded are compact); the unfolding written out keeps another panel fixed (upright,
        # fabkit.motion.upright). Angles and collisions do not depend on which panel is
        # fixed; a move's frames do: they are cut for the side that turns in the output
        self.tree = rooted_tree(asm, asm.stacking.root)
        self.out_tree = rooted_tree(asm, unfold_root(asm))
        joints = {}
        for a in ax:
            joints[(a.parent, a.child)] = joints[(a.child, a.parent)] = Joint(
                np.asarray(a.point, float), np.asarray(a.direction, float))
        carrier = self.carrier.tolist()
        self.narrow = Narrow(self.bodies, self.t0,
                             lambda i, j: joints.get((carrier[i], carrier[j])))
        # the 3D angle turned from the stacked one: a multiple of 90 degrees by construction
        self.final = np.array([math.radians(90 * round(math.degrees(
            a.folded_angle - a.stacked_angle) / 90)) for a in ax])
        inside = np.zeros((len(ax), asm.stacking.n), bool)
        self.subtrees = self.tree.subtree_panels()
        for h, panels in enumerate(self.subtrees):
            inside[h, panels] = True
        self.parent_hinge = np.full(asm.stacking.n, -1, dtype=np.int64)
        self.parent_hinge[self.tree.child] = np.arange(len(ax))
        self._blocked: dict = {}  # (hinge, in order, target) -> a blocked move (sweep)
        self.inside = inside  # (hinge, panel): the panel turns with the hinge
        self.skipped = 0
        self.moving = [np.flatnonzero(inside[h][self.carrier]) for h in range(len(ax))]
        self.static = [np.flatnonzero(~inside[h][self.carrier]) for h in range(len(ax))]
        flipped = self.out_tree.parent != self.tree.parent
        self.away = [self.static[h] if flipped[h] else self.moving[h] for h in range(len(ax))]
        # the panels a move's frames depend on: the parent's, the carriers of the side away
        self.depends = [np.union1d(self.carrier[self.away[h]], [self.tree.parent[h]])
                        for h in range(len(ax))]
        self.out_subtrees = self.out_tree.subtree_panels()
        lo, hi = self.bodies.box[:, :3], self.bodies.box[:, 3:]
        self.corners = np.stack([np.where(np.array([i & 1, i & 2, i & 4], bool), hi, lo)
                                 for i in range(8)], axis=1)  # (B, 8, 3) local box corners

    def world(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(panel motions (F,4,4), body placements (B,4,4)) at configuration q."""
        m = self.tree.motions(q)
        return m, m[self.carrier] @ self.t0

    def sweep(self, q: np.ndarray, h: int, target: float, sequential: bool,
              search: _Search) -> tuple[list[float], _Hit | None]:
        """Turn hinge h from q[h] to ``target``: the frame angles and the first collision found
        (coarse to fine, or in order when ``sequential``), None if every frame is free."""
        # a move found blocked before is blocked still while its frames and the colliding
        # pair's placements relative to the hinge's parent are the same (the collision at
        # that frame is the same): no test. In order (parking), only when no waypoint lies
        # before that frame (an earlier collision could not make parking possible)
        key = (h, sequential, target)
        got = self._blocked.get(key)
        same = 0 if got is None else self._unmoved(got, h, q)
        if same == 2:
            hit = got[1]
            self.skipped += 1
            return list(got[0]), _Hit(hit.frame, hit.angle, hit.a, hit.b, hit.volume)
        m, w = self.world(q)
        p = int(self.tree.parent[h])
        point = m[p, :3, :3] @ self.tree.point[h] + m[p, :3, 3]
        direc = m[p, :3, :3] @ self.tree.direction[h]
        a = float(q[h])
        angles = self._angles(w, point, direc, self.away[h], a, target)
        if same == 1 and got[0] == angles:
            hit = got[1]
            self.skipped += 1
            got[2] = q.copy()
            return angles, _Hit(hit.frame, hit.angle, hit.a, hit.b, hit.volume)
        hit = self._first_hit(w, point, direc, self.moving[h], self.static[h],
                              [x - a for x in angles], sequential, search)
        if hit is not None:
            hit.angle = angles[hit.frame - 1]
            if not sequential or not any(_on_waypoint(x) for x in angles[:hit.frame - 1]):
                self._blocked[key] = [angles, hit, q.copy()]
        return angles, hit

    def _unmoved(self, got: list, h: int, q: np.ndarray) -> int:
        """How the hinges turned since the memo ``got`` of a blocked move of h was last
        confirmed (at got[2]) left the bodies it depends on: 2 where they were relative to
        one another (h's parent panel, the bodies whose reach cuts the frames, the
        colliding pair), 1 the colliding pair only (the frames are to be compared), 0 moved.
        A hinge moves some of a set of bodies relative to the others exactly when its
        subtree holds some of their carriers but not all (it lies on the tree path between
        two of them); read from the tree, with no placement computed. Cost:
        O(H + changed hinges x panels)."""
        changed = np.flatnonzero(q != got[2])
        if len(changed) == 0:
            return 2
        if h in changed:
            return 0
        hit = got[1]
        pair = [int(self.tree.parent[h]), *self.carrier[[hit.a, hit.b]].tolist()]
        v = self.inside[np.ix_(changed, pair)]
        if (v.any(axis=1) & ~v.all(axis=1)).any():
            return 0
        v = self.inside[np.ix_(changed, self.depends[h])]
        if (v.any(axis=1) & ~v.all(axis=1)).any():
            return 1
        got[2] = q.copy()
        return 2

    def _angles(self, w: np.ndarray, point: np.ndarray, direc: np.ndarray,
                away: np.ndarray, a: float, target: float) -> list[float]:
        """The frame angles of a turn from ``a`` to ``target`` about the world axis (point,
        direc): through every 45-degree waypoint (a parked hinge stops on one), between two
        waypoints as few equal steps as keep every point of the bodies ``away`` (the side that
        turns in the output) within STEP_MM of its place in the frame before."""
        u = direc / np.linalg.norm(direc)
        # R: farthest corner from the axis of a body's box on the side that turns in the
        # output (the side away from its fixed panel)
        wc = (np.einsum("bij,bkj->bki", w[away, :3, :3], self.corners[away])
              + w[away, None, :3, 3])
        rel = wc - point
        radial = np.linalg.norm(rel - (rel @ u)[..., None] * u, axis=-1)
        r_max = float(radial.max())
        span = target - a
        per = max(1, math.ceil(WAYPOINT * r_max / STEP_MM))
        sign = 1.0 if span > 0 else -1.0
        marks = [a] + [sign * WAYPOINT * j for j in range(1, 9)
                       if (sign * WAYPOINT * j - a) * sign > 1e-9
                       and (target - sign * WAYPOINT * j) * sign > 1e-9] + [target]
        angles = []
        for lo, hi in zip(marks, marks[1:], strict=False):
            m = max(1, math.ceil(abs(hi - lo) / WAYPOINT * per))
            angles += [lo + (hi - lo) * j / m for j in range(1, m + 1)]
        angles[-1] = target
        return angles

    def _first_hit(self, w: np.ndarray, point: np.ndarray, direc: np.ndarray,
                   mov: np.ndarray, sta: np.ndarray, turns: list[float], sequential: bool,
                   search: _Search) -> _Hit | None:
        """The first collision found when the bodies ``mov`` turn rigidly by each of ``turns``
        (radians) about the world axis (point, direc) while ``sta`` stay: coarse to fine (or
        in order when ``sequential``), None if every frame is free. ``_Hit.angle`` is the
        turn there."""
        n = len(turns)
        u = direc / np.linalg.norm(direc)
        # broad phase for the whole move: static bodies outside the swept annulus never meet
        cen = np.einsum("bij,bj->bi", w[:, :3, :3], self.bodies.centre) + w[:, :3, 3]
        rad = self.bodies.radius
        relc = cen - point
        axial = relc @ u
        radc = np.linalg.norm(relc - axial[:, None] * u, axis=1)
        lo_a, hi_a = (axial[mov] - rad[mov]).min(), (axial[mov] + rad[mov]).max()
        lo_r, hi_r = (radc[mov] - rad[mov]).min(), (radc[mov] + rad[mov]).max()
        keep = ((axial[sta] + rad[sta] >= lo_a) & (axial[sta] - rad[sta] <= hi_a)
                & (radc[sta] + rad[sta] >= lo_r) & (radc[sta] - rad[sta] <= hi_r))
        sta = sta[keep]
        # and per pair: a moving centre stays on its circle about the axis
        qa, qb = swept_pairs(axial[mov], radc[mov], axial[sta], radc[sta],
                             rad[mov][:, None] + rad[sta][None, :])
        if len(qa) == 0:
            search.work += n  # every frame is free (counted as tested, one unit each)
            return None
        ua, qa = np.unique(qa, return_inverse=True)
        ub, qb = np.unique(qb, return_inverse=True)
        mov, sta, pairs = mov[ua], sta[ub], (qa, qb)  # in order: the same triples
        ks = list(range(1, n + 1))
        if not sequential:
            ks.sort(key=lambda k: (-(k & -k).bit_length(), k))
        w_sta = w[sta]
        rots = axis_rotations(point, direc, np.array(turns))
        w_mov = w[mov]
        # the frames in test order, in batches (a colliding move is usually rejected in the
        # first): per batch, the (frame, moving, static) triples whose boxes meet at once
        for b0, b1 in _batches(n):
            kb = np.array(ks[b0:b1])
            wm = rots[kb - 1][:, None] @ w_mov[None]
            ff, pa, pb = candidate_triples(self.bodies, wm, mov, w_sta[None], sta,
                                            pairs=pairs)
            cut = np.searchsorted(ff, np.arange(len(kb) + 1))  # triples in frame order
            for i, k in enumerate(kb.tolist()):
                before = self.narrow.work
                search.work += 1
                hit = None
                for t in range(cut[i], cut[i + 1]):
                    x, y = int(pa[t]), int(pb[t])
                    v = self.narrow.overlap(int(mov[x]), int(sta[y]), wm[i, x], w_sta[y],
                                            PLAN_VOLUME)
                    if v > PLAN_VOLUME:  # the first collision of the frame decides
                        hit = _Hit(k, turns[k - 1], int(mov[x]), int(sta[y]), v)
                        break
                search.work += self.narrow.work - before
                if hit is not None:
                    return hit
        return None


    def sweep_together(self, q: np.ndarray, q_end: np.ndarray,
                       search: _Search) -> tuple[np.ndarray, _Hit | None]:
        """Turn every hinge where ``q_end`` differs from ``q`` at once, each at a constant
        rate (the angles interpolated linearly): the frame rows (N, H) after q, as few as keep
        every point within STEP_MM of its place in the frame before (in the output's tree),
        and the first collision found, coarse to fine (None if every frame is free).

        The tree cut at the turning hinges falls into pieces whose bodies keep their relative
        placements; only pairs across pieces are tested (as the replay does). Cost per frame:
        the broad phase of the pairs across pieces plus the narrow tests of the near ones."""
        rows = self._rows_together(q, q_end)
        n = len(rows)
        cut = np.abs(q_end - q) > 1e-12
        piece = self.tree.pieces(cut)[self.carrier]
        groups = [np.flatnonzero(piece == g) for g in range(int(piece.max()) + 1)]
        w = self.tree.motions_many(rows)[:, self.carrier] @ self.t0  # (N, B, 4, 4)
        ks = sorted(range(1, n + 1), key=lambda k: (-(k & -k).bit_length(), k))
        for b0, b1 in _batches(n):
            kb = np.array(ks[b0:b1])
            wk = w[kb - 1]
            found: list[tuple[int, int, int]] = []
            for g, ia in enumerate(groups):
                ib = np.concatenate(groups[g + 1:]) if g + 1 < len(groups) else ia[:0]
                if not len(ia) or not len(ib):
                    continue
                ff, pa, pb = candidate_triples(self.bodies, wk[:, ia], ia, wk[:, ib], ib)
                found += zip(ff.tolist(), ia[pa].tolist(), ib[pb].tolist(), strict=True)
            found.sort()
            i = 0
            for f in range(len(kb)):
                before = self.narrow.work
                search.work += 1
                hit = None
                while i < len(found) and found[i][0] == f:
                    _, a, b = found[i]
                    i += 1
                    if hit is not None:
                        continue
                    a, b = min(a, b), max(a, b)
                    k = int(kb[f])
                    v = self.narrow.overlap(a, b, w[k - 1, a], w[k - 1, b], PLAN_VOLUME)
                    if v > PLAN_VOLUME:
                        hit = _Hit(k, float(rows[k - 1][int(np.argmax(cut))]), a, b, v)
                search.work += self.narrow.work - before
                if hit is not None:
                    return rows, hit
        return rows, None

    def _rows_together(self, q: np.ndarray, q_end: np.ndarray) -> np.ndarray:
        """The frames (N, H) of the linear turn from q to q_end (q itself not included), N
        the fewest for which no box corner of a body moves more than STEP_MM between two
        frames in the output's tree (corners bound every point: a rigid motion moves the
        points of a box by convex combinations of its corners' moves). Cost: O(N B)."""
        dq = q_end - q
        m = 1
        while True:
            t = np.arange(m + 1)[:, None] / m
            rows = q[None] + t * dq[None]
            w = self.out_tree.motions_many(rows)[:, self.carrier] @ self.t0
            c = np.einsum("nbij,bkj->nbki", w[..., :3, :3], self.corners) + w[:, :, None, :3, 3]
            step = float(np.linalg.norm(np.diff(c, axis=0), axis=-1).max())
            if step <= STEP_MM:
                break
            m = math.ceil(m * step / STEP_MM * 1.02) + (1 if m == 1 else 0)
        rows[-1] = q_end
        return rows[1:]


def rooted_tree(asm: Assembly, root: int) -> HingeTree:
    """The stacking's hinges as a tree rooted on panel ``root`` (the unfolding's fixed panel,
    :func:`fabkit.motion.upright.unfold_root`): the hinges on the path from ``root`` to the
    stacking's root change parent and child, and their axis direction, so that every angle
    keeps its meaning (R(-d, a) = R(d, a)^-1: the same relative turn seen from the other
    panel). Column order and angles stay the stacking's. Cost: O(F)."""
    ax = asm.axes
    parent = [a.parent for a in ax]
    child = [a.child for a in ax]
    direction = np.stack([np.asarray(a.direction, float) for a in ax])
    by_child = {c: h for h, c in enumerate(child)}
    panel = root
    while panel != asm.stacking.root:
        h = by_child[panel]
        panel = parent[h]
        parent[h], child[h] = child[h], parent[h]
        direction[h] = -direction[h]
    return HingeTree.build(asm.stacking.n, root, parent, child,
                           np.stack([a.point for a in ax]), direction)


def _batches(n: int) -> list[tuple[int, int]]:
    """Batches of a move's n frames in test order: 4, 16, 64, ... frames."""
    out, b0, size = [], 0, 4
    while b0 < n:
        out.append((b0, min(n, b0 + size)))
        b0, size = b0 + size, size * 4
    return out


def _search(scene: Scene, order: list[int], budget: int, progress_cb) -> tuple[_Search, dict]:
    s = _Search(np.zeros(len(scene.final)))
    s.rows.append(s.q.copy())
    rank = {h: i for i, h in enumerate(order)}
    pending = {h for h in order if abs(scene.final[h]) > 1e-12}
    blocked: dict[int, _Hit] = {}
    repairs = together = stale = stale_max = 0
    most = 0  # the most hinges ever open in this search
    while pending and s.work < budget:
        moved = False
        if len(scene.final) - len(pending) > most:
            most, stale = len(scene.final) - len(pending), 0
        for h in sorted(pending, key=rank.__getitem__):
            angles, hit = scene.sweep(s.q, h, float(scene.final[h]), False, s)
            if hit is None:
                _commit(s, h, angles)
                pending.discard(h)
                blocked.pop(h, None)
                moved = True
                break
            blocked[h] = hit
            if s.work >= budget:
                break
        if moved:
            progress_cb(len(scene.final) - len(pending))
            continue
        for h in sorted(pending, key=rank.__getitem__):
            # park: advance to the last free waypoint before the first collision
            if s.work >= budget:
                break
            angles, hit = scene.sweep(s.q, h, float(scene.final[h]), True, s)
            assert hit is not None
            blocked[h] = hit
            a0 = float(s.q[h])
            reach = abs(hit.angle - a0)
            free = [k for k in range(hit.frame - 1)
                    if abs(angles[k] - a0) < reach and _on_waypoint(angles[k])]
            if free:
                _commit(s, h, angles[:free[-1] + 1])
                moved = True
                break
        if moved:
            continue
        if not moved and repairs < MAX_REPAIRS * len(scene.final) and stale < STALL_REPAIRS:
            for h in sorted(pending, key=rank.__getitem__):
                if s.work >= budget:
                    break
                d = _repair(scene, s, h, blocked[h])
                if d is not None:
                    repairs += 1
                    stale += 1
                    stale_max = max(stale_max, stale)
                    if abs(s.q[h] - scene.final[h]) < 1e-12:
                        pending.discard(h)
                        blocked.pop(h, None)
                    pending.add(d)
                    moved = True
                    break
        if not moved and together < MAX_TOGETHER * len(scene.final):
            moved, together = _together_round(scene, s, pending, blocked, rank, budget,
                                              together)
        if not moved:
            break
    return s, {"pending": sorted(pending, key=rank.__getitem__), "blocked": blocked,
               "repairs": repairs, "together": together,
               "stale_max": stale_max}


def _together_round(scene: Scene, s: _Search, pending: set[int], blocked: dict,
                    rank: dict, budget: int, together: int) -> tuple[bool, int]:
    """One round of :func:`_together` over the pending hinges in order: (a move was
    committed, the count of such moves)."""
    for h in sorted(pending, key=rank.__getitem__):
        if s.work >= budget:
            break
        d = _together(scene, s, h, blocked[h])
        if d is not None:
            pending.discard(h)
            blocked.pop(h, None)
            if abs(s.q[d] - scene.final[d]) < 1e-12:
                pending.discard(d)
                blocked.pop(d, None)
            else:
                pending.add(d)
            return True, together + 1
    return False, together


def _path(scene: Scene, panel: int) -> list[int]:
    """Hinges from ``panel`` up to the root, nearest first."""
    out = []
    while panel != scene.tree.root:
        h = int(scene.parent_hinge[panel])
        out.append(h)
        panel = int(scene.tree.parent[h])
    return out


def _repair(scene: Scene, s: _Search, h: int, hit: _Hit) -> int | None:
    """Move one hinge near the collision that blocks h, so that h can turn all the way.

    The candidates are the hinges between the colliding moving body and h (folding them back
    makes h's subtree more compact), between the static body and the hinges the two share
    (folding them back takes the obstacle away) and above h up to that shared part (they turn
    h with its subtree against the obstacle), nearest first. Each opened candidate is
    first tried back by one 45-degree waypoint at a time; then every candidate is *nudged*
    by NUDGES degrees either way (forward towards its own 3D angle, or back): a panel scraping
    its pile neighbour by a cubic millimetre in the first degrees is usually cleared by its
    neighbour turning a few degrees first. Returns the hinge moved (to be finished later)
    after committing both moves (h all the way, or at least to a waypoint past where it was
    stuck), or None with the search state unchanged."""
    cands = _candidates(scene, h, hit)
    for d in cands:
        a = float(s.q[d])
        if abs(a) < 1e-12:
            continue
        sign = 1.0 if a > 0 else -1.0
        backs = [sign * WAYPOINT * j for j in range(int(abs(a) / WAYPOINT + 1e-9), -1, -1)
                 if abs(sign * WAYPOINT * j) < abs(a) - 1e-9]
        for back in backs:
            got = _try(scene, s, h, hit, d, back)
            if got is None:
                break  # folding further back passes the same collision
            if got:
                return d
    for d in cands:
        a, final = float(s.q[d]), float(scene.final[d])
        for nudge in NUDGES:
            for target in (a + math.copysign(nudge, final - a) if abs(final - a) > nudge
                           else None,
                           a - math.copysign(nudge, a) if abs(a) > nudge else None):
                if target is not None and _try(scene, s, h, hit, d, target):
                    return d
    return None


def _candidates(scene: Scene, h: int, hit: _Hit) -> list[int]:
    """The hinges near the collision ``hit`` that blocks h, nearest first: those between
    the colliding moving body and h, those between the static body and the part of the
    tree the two share, and those above h up to that part."""
    mov_path = _path(scene, int(scene.carrier[hit.a]))
    mov_path = mov_path[:mov_path.index(h)] if h in mov_path else []
    sta_full = _path(scene, int(scene.carrier[hit.b]))
    common = set(_path(scene, int(scene.tree.child[h]))) | {h}
    sta_path = [d for d in sta_full if d not in common]
    # and the hinges above h up to where the two bodies' paths meet: they turn h's whole
    # subtree against the static body
    above = [d for d in _path(scene, int(scene.tree.parent[h])) if d not in set(sta_full)]
    return mov_path + sta_path + above


def _together(scene: Scene, s: _Search, h: int, hit: _Hit) -> int | None:
    """Turn h all the way to its 3D angle while one hinge d near the collision that blocks
    it turns at the same time (both at a steady rate: the way an accordion opens, a valley
    opening as its neighbour closes, or two panels passing each other). d is one of the
    first TOGETHER_CANDIDATES of :func:`_candidates`; its end angle is its 3D angle, the
    stacked angle, or TOGETHER_TURNS from where it is, within the range between the two.
    Returns d (committed, to be finished later when not at its 3D angle) or None with the
    search state unchanged. Cost: at most TOGETHER_CANDIDATES x 6 tested moves."""
    for d in _candidates(scene, h, hit)[:TOGETHER_CANDIDATES]:
        a, final = float(s.q[d]), float(scene.final[d])
        lo, hi = min(0.0, final), max(0.0, final)
        targets = [final, 0.0] + [a + sg * t for t in TOGETHER_TURNS for sg in (1.0, -1.0)]
        seen: list[float] = []
        for t in targets:
            if not lo - 1e-12 <= t <= hi + 1e-12 or abs(t - a) < 1e-9 or any(
                    abs(t - x) < 1e-9 for x in seen):
                continue
            seen.append(t)
            q_end = s.q.copy()
            q_end[h], q_end[d] = scene.final[h], t
            rows, bad = scene.sweep_together(s.q, q_end, s)
            if bad is None:
                _commit_rows(s, rows)
                return d
    return None


def _try(scene: Scene, s: _Search, h: int, hit: _Hit, d: int, target: float) -> bool | None:
    """Turn d to ``target``, then h as far as it goes: True (both committed) if h reaches its
    3D angle or a waypoint past where ``hit`` stopped it; False (state restored) if not; None
    if d itself cannot reach ``target``."""
    mark = (s.q.copy(), len(s.rows), len(s.steps))
    angles, bad = scene.sweep(s.q, d, target, False, s)
    if bad is not None:
        return None
    _commit(s, d, angles)
    angles_h, bad_h = scene.sweep(s.q, h, float(scene.final[h]), True, s)
    if bad_h is None:
        _commit(s, h, angles_h)
        return True
    a_h = float(s.q[h])
    free = [k for k in range(bad_h.frame - 1) if _on_waypoint(angles_h[k])
            and abs(angles_h[k] - a_h) > abs(hit.angle - a_h)]
    if free:
        _commit(s, h, angles_h[:free[-1] + 1])
        return True
    s.q, rows, steps = mark
    del s.rows[rows:]
    del s.steps[steps:]
    return False


def _on_waypoint(angle: float) -> bool:
    r = angle / WAYPOINT
    return abs(r - round(r)) < 1e-9 and abs(angle) > 1e-12


def _commit(s: _Search, h: int, angles: list[float]) -> None:
    start = len(s.rows)
    a0 = float(s.q[h])
    for ang in angles:
        s.q[h] = ang
        s.rows.append(s.q.copy())
    s.steps.append((((h, a0, float(s.q[h])),), start, len(s.rows) - 1))


def _commit_rows(s: _Search, rows: np.ndarray) -> None:
    """Commit frames in which several hinges turn together (one step)."""
    start = len(s.rows)
    q0 = s.q.copy()
    for r in rows:
        s.rows.append(np.array(r, float))
    s.q = s.rows[-1].copy()
    moves = tuple((int(h), float(q0[h]), float(s.q[h]))
                  for h in np.flatnonzero(np.abs(s.q - q0) > 1e-12).tolist())
    s.steps.append((moves, start, len(s.rows) - 1))


def plan_unfolding(asm: Assembly, budget: int = DEFAULT_BUDGET,
                   progress: Progress = SILENT, root_first: int = ROOT_FIRST_BUDGET) -> Plan:
    """A collision-free unfolding of ``asm`` from the stacked state to the 3D state.

    Returns a :class:`Plan` (frames in degrees, steps in words). Raises
    :class:`MotionBlocked` with the blocking hinges (of the attempt that opened the most)
    when no order finds one within ``budget`` work units in all (``root_first`` of them at
    most for the root-first order and its restarts). Cost: about (frames x
    candidate pairs) booleans, each 0.1-1 ms; the congruence cache removes repeated
    configurations.
    """
    scene = Scene(asm)
    best = None
    tried = []
    spent = 0
    bfs = list(scene.tree.order)
    rank = {h: i for i, h in enumerate(bfs)}
    level = [p.z for p in asm.poses]
    top = sorted(bfs, key=lambda h: (-level[int(scene.tree.child[h])], rank[h]))
    # root first, restarted with the hinges that blocked it in front (up to RESTARTS times),
    # within ROOT_FIRST_BUDGET; then top first, restarted the same way, in what is left
    for base, order0, cap in (("root first", bfs, min(budget, root_first)),
                              ("top first", top, budget)):
        promoted: list[int] = []
        for _ in range(RESTARTS + 1):
            if spent >= cap:
                break
            order = promoted + [h for h in order0 if h not in promoted]
            name = base if not promoted else f"{base}, {len(promoted)} promoted"
            with progress.step(f"motion plan ({name})", total=len(scene.final)) as advance:
                done = [0]

                def cb(k, advance=advance, done=done):
                    advance(k - done[0])
                    done[0] = k

                s, info = _search(scene, order, cap - spent, cb)
            spent += s.work
            tried.append({"order": name, "work": s.work,
                          "open": len(scene.final) - len(info["pending"])})
            if not info["pending"]:
                plan = _to_plan(scene, s)
                plan.stats.update({"order": name, "work": s.work, "spent": spent,
                                   "tried": tried, "booleans": scene.narrow.booleans})
                return plan
            if best is None or len(info["pending"]) < len(best[1]["pending"]):
                best = (s, info)
            new = [h for h in order0 if h in info["pending"] and h not in promoted]
            if not new:
                break
            promoted = new + promoted  # the hinges that blocked last time go first
    s, info = best[0], best[1]
    blockers = [_blocker(scene, s, h, info["blocked"].get(h)) for h in info["pending"]]
    plan = _to_plan(scene, s)
    plan.stats.update({"order": None, "work": s.work, "spent": spent, "tried": tried})
    raise MotionBlocked(blockers, len(scene.final) - len(info["pending"]), len(scene.final),
                        plan)


def _blocker(scene: Scene, s: _Search, h: int, hit: _Hit | None) -> Blocker:
    names = [b.name for b in scene.asm.bodies]
    hn = hinge_name(scene.asm, h)
    target = math.degrees(scene.final[h])
    if hit is None:
        return Blocker(hn, math.degrees(s.q[h]), target, ("", ""), 0.0)
    return Blocker(hn, math.degrees(hit.angle), target, (names[hit.a], names[hit.b]),
                   hit.volume)


def hinge_name(asm: Assembly, h: int) -> str:
    """``hinge-PPPP-CCCC`` from the two panel names (build-folder.md)."""
    ax = asm.axes[h]
    p, c = asm.bodies[ax.parent].name, asm.bodies[ax.child].name
    return f"hinge-{p.split('-', 1)[1]}-{c.split('-', 1)[1]}"


def _to_plan(scene: Scene, s: _Search) -> Plan:
    asm = scene.asm
    names = [b.name for b in asm.bodies]
    hinges = []
    tree = scene.out_tree
    for h in range(len(asm.axes)):
        p0 = [round(float(x), 6) for x in tree.point[h]]
        p1 = [round(float(x), 6) for x in tree.point[h] + tree.direction[h]]
        hinges.append(PlanHinge(hinge_name(asm, h), names[int(tree.parent[h])],
                                names[int(tree.child[h])], (tuple(p0), tuple(p1))))
    steps = [PlanStep(_describe(scene, *moves[0]) if len(moves) == 1 else
                      _describe_together(scene, moves), start, end)
             for moves, start, end in s.steps]
    frames = np.degrees(np.array(s.rows))
    bodies = [(b.name, names[b.panel]) for b in asm.bodies]
    return Plan(names[tree.root], bodies, hinges, steps, frames,
                {"frames": len(frames), "steps": len(steps)})


def _describe(scene: Scene, h: int, a0: float, a1: float) -> str:
    """The instruction of one move, in words: what turns, about which hinge, how far."""
    asm = scene.asm
    ax = asm.axes[h]
    parent, child_i = int(scene.out_tree.parent[h]), int(scene.out_tree.child[h])
    piles = asm.piles
    pp, pc = int(piles[parent]) + 1, int(piles[child_i]) + 1
    sub = scene.out_subtrees[h]
    turned = abs(math.degrees(a1 - a0))
    moving_piles = sorted({int(piles[i]) + 1 for i in sub.tolist()})
    whole = [k for k in moving_piles
             if int((piles[sub] == k - 1).sum()) == int((piles == k - 1).sum())]
    name = hinge_name(asm, h)
    child = asm.bodies[child_i].name
    if len(sub) == 1:
        what = child
    else:
        what = f"{child} with the {len(sub) - 1} panel{'s' if len(sub) > 2 else ''} on it"
    if whole and pc != pp and pc in whole:
        head = f"Lift pile {pc} off pile {pp}: turn {what} about {name}"
    else:
        head = f"Open {name} (pile {pc}, level {asm.poses[child_i].z}): turn {what}"
    if abs(a1) < abs(a0) - 1e-9:
        return (f"Fold {name} back by {turned:.0f} degrees ({what} turning) to make room; "
                "it is opened again later")
    done = abs(a1 - scene.final[h]) < 1e-9
    if done:
        dihedral = round(math.degrees(ax.folded_angle))
        end = ("until the two panels lie flat" if dihedral == 0 else
               "until the two panels stand at a right angle")
        return f"{head} by {turned:.0f} degrees, {end}"
    return (f"{head} by {turned:.0f} degrees, part way, out of the way "
            f"({abs(math.degrees(scene.final[h] - a1)):.0f} degrees remain for later)")


def _describe_together(scene: Scene, moves: tuple[tuple[int, float, float], ...]) -> str:
    """The instruction of a move of several hinges turning at once, in words."""
    parts = []
    for h, a0, a1 in moves:
        turned = abs(math.degrees(a1 - a0))
        way = "back" if abs(a1) < abs(a0) - 1e-9 else "open"
        parts.append(f"{hinge_name(scene.asm, h)} {way} by {turned:.0f} degrees")
    return ("Turn these hinges together, at a steady rate, so that the panels pass each "
            "other: " + ", ".join(parts))
