"""Collision tests of rigid bodies moving in groups: bounding spheres, oriented boxes, exact.

A motion moves some bodies together (the subtree of a turning hinge) while the rest stays. Only
pairs across groups can change, so every test here is *moving x static*:

1. spheres: each part's bounding sphere (centre and radius of its local box), vectorised over
   every frame of a move at once;
2. oriented boxes: the separating-axis test on the two parts' local boxes (15 axes),
   vectorised over the surviving (frame, pair) triples;
3. :class:`Narrow`: is the intersection volume above the limit? Exactly decided by the
   cheapest proof that holds -- a once-per-pair cylinder bound for the two bodies of a hinge
   (valid at every angle), FCL's triangle test for the others (disjoint surfaces and no
   nesting: volume 0), else the manifold3d boolean, cached by relative placement.

Cost per frame: O(|moving| x |static|) float operations for step 1, a few dozen boxes for
step 2; step 3 is one boolean per hinge pair per plan plus 50-100 us per other near pair, and
a boolean (0.3-1 ms for 900-triangle panels) only where the surfaces do meet.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from manifold3d import Manifold


@dataclass
class BodySet:
    """Parts of placed bodies: ``keys[b]`` the part's cache key, ``part(key)`` its Manifold in
    its own frame, ``box`` (B, 6) its local [min xyz, max xyz]."""

    keys: list
    part: Callable[[object], Manifold]
    box: np.ndarray

    @property
    def centre(self) -> np.ndarray:
        return (self.box[:, :3] + self.box[:, 3:]) / 2

    @property
    def half(self) -> np.ndarray:
        return (self.box[:, 3:] - self.box[:, :3]) / 2

    @property
    def radius(self) -> np.ndarray:
        return np.linalg.norm(self.half, axis=1)


def local_boxes(keys: Sequence, part: Callable[[object], Manifold]) -> np.ndarray:
    """(B, 6) local bounding boxes, one boolean-free query per distinct part."""
    cache: dict = {}
    out = np.empty((len(keys), 6))
    for i, k in enumerate(keys):
        rk = repr(k)
        if rk not in cache:
            cache[rk] = np.array(part(k).bounding_box(), dtype=float)
        out[i] = cache[rk]
    return out


def obb_overlap(ra: np.ndarray, ca: np.ndarray, ha: np.ndarray,
                rb: np.ndarray, cb: np.ndarray, hb: np.ndarray, margin: float = 0.0) -> np.ndarray:
    """Separating-axis test of P oriented box pairs: rotations (P,3,3) (columns = box axes),
    world centres (P,3), half extents (P,3). True where the boxes (grown by ``margin``) meet."""
    ha = ha + margin
    r = np.einsum("pji,pjk->pik", ra, rb)  # a's axes against b's
    t = np.einsum("pji,pj->pi", ra, cb - ca)  # b's centre in a's frame
    ar = np.abs(r) + 1e-9
    sep = np.zeros(len(r), bool)
    for i in range(3):  # a's axes
        sep |= np.abs(t[:, i]) > ha[:, i] + (hb * ar[:, i, :]).sum(1)
    for j in range(3):  # b's axes
        sep |= np.abs((t * r[:, :, j]).sum(1)) > (ha * ar[:, :, j]).sum(1) + hb[:, j]
    for i in range(3):  # cross products
        i1, i2 = (i + 1) % 3, (i + 2) % 3
        for j in range(3):
            j1, j2 = (j + 1) % 3, (j + 2) % 3
            lhs = np.abs(t[:, i2] * r[:, i1, j] - t[:, i1] * r[:, i2, j])
            rhs = (ha[:, i1] * ar[:, i2, j] + ha[:, i2] * ar[:, i1, j]
                   + hb[:, j1] * ar[:, i, j2] + hb[:, j2] * ar[:, i, j1])
            sep |= lhs > rhs
    return ~sep


@dataclass(frozen=True)
class Joint:
    """The hinge between two bodies' carriers: in the stacked frame, the relative motion of
    the two bodies is a rotation about the line through ``point`` along ``direction``."""

    point: np.ndarray
    direction: np.ndarray


class Narrow:
    """Does the intersection of two placed parts exceed ``limit`` mm^3? Exact answers, from
    the cheapest proof that holds (the volume itself from manifold3d when nothing cheaper
    decides):

    1. **Joined pairs** (bodies on the two panels of one hinge, whose relative motion is a
       rotation about that hinge's axis, the pin and the knuckles turning about it): the
       split certificate of :meth:`_split`, once per pair -- cut at a radius between the
       hinge and the panels, the hinge pieces are bounded at *every* angle by booleans with
       prisms about the axis per common axial slab (rotation keeps cylinders and slabs), and
       per frame only the first body's panel part, away from the knuckles, is tested with FCL
       against the other body. No frame of the pair needs a boolean unless that meets.
    2. **Other pairs**: FCL's triangle-level collision test (``python-fcl``, OBB-RSS trees
       built once per part). No triangle pair meeting and neither body's probe vertex inside
       the other's box means the solids are disjoint (volume 0) -- no boolean. On far pairs
       it costs 50-100 us against 500-1000 us for the boolean (on whole joined pairs, whose
       knuckles are 0.3 mm apart all along, it would cost as much as the boolean: hence 1.).
    3. Otherwise the manifold3d boolean intersection volume, cached by (part a, part b,
       relative placement rounded to 1e-6 mm): congruent configurations are measured once.

    ``t0[b]``: body b's part frame -> stacked frame (identity when the parts are given in
    stacked coordinates); ``joint(a, b)``: the :class:`Joint` of the two bodies' carriers, or
    None."""

    def __init__(self, bodies: BodySet, t0: np.ndarray | None = None,
                 joint: Callable[[int, int], Joint | None] | None = None,
                 use_fcl: bool = True) -> None:
        self.bodies = bodies
        n = len(bodies.keys)
        self.t0 = np.tile(np.eye(4), (n, 1, 1)) if t0 is None else np.asarray(t0, float)
        self.joint = joint or (lambda _a, _b: None)
        self.cache: dict = {}
        self.booleans = 0
        self.fcl_tests = 0
        self.certified = 0
        self.interval_hits = 0  # joined pairs answered by a turn interval proved apart
        self.touch_hits = 0  # other pairs answered by a placement tested before
        self._touched: dict = {}
        self._parts: dict = {}
        self._fcl: dict = {}
        self._fcl_obj: dict = {}
        self._probe: dict = {}
        self._splits: dict = {}
        self._use_fcl = use_fcl and _fcl is not None
        self._rk = [repr(k) for k in bodies.keys]

    @property
    def work(self) -> int:
        """The work units of the tests asked so far (the planner's budget counts them):
        booleans and FCL tests, and each test answered from :meth:`_touching`'s memory as the
        FCL test it stands for, so that a search reaches the same point within a budget as
        without the memory."""
        return self.booleans + self.fcl_tests + self.touch_hits

    def _part(self, key) -> Manifold:
        rk = repr(key)
        m = self._parts.get(rk)
        if m is None:
            m = self._parts[rk] = self.bodies.part(key)
        return m

    def volume(self, a: int, b: int, ta: np.ndarray, tb: np.ndarray) -> float:
        """The exact intersection volume (mm^3) of parts a and b placed by ta, tb (boolean)."""
        ka, kb = self.bodies.keys[a], self.bodies.keys[b]
        rel = relative(ta, tb)
        ck = (self._rk[a], self._rk[b], tuple(np.round(rel[:3], 6).ravel().tolist()))
        got = self.cache.get(ck)
        if got is None:
            self.booleans += 1
            mb = self._part(kb).transform(np.ascontiguousarray(rel[:3, :4]))
            got = float((self._part(ka) ^ mb).volume())
            self.cache[ck] = got
        return got

    def overlap(self, a: int, b: int, ta: np.ndarray, tb: np.ndarray, limit: float) -> float:
        """The exact intersection volume when it exceeds ``limit``; otherwise a bound on it
        that is at most ``limit`` (0.0 when the solids are proved apart)."""
        j = self.joint(a, b)
        if j is not None:
            if a > b:
                a, b, ta, tb = b, a, tb, ta
            split = self._split(a, b, ta, tb, j) if self._use_fcl else None
            if split is not None and split.bound <= limit and self._far_apart(split, b, ta, tb):
                self.certified += 1
                return split.bound
            return self.volume(a, b, ta, tb)
        if self._use_fcl and not self._touching(a, b, ta, tb):
            return 0.0
        return self.volume(a, b, ta, tb)

    def _touching(self, a: int, b: int, ta: np.ndarray, tb: np.ndarray) -> bool:
        """:meth:`_touch`, remembered per (part a, part b, relative placement rounded to
        1e-9 mm: the same placement recomputed by another chain of motions): the planner
        tests the same placements again and again (donut-32 k=2: 52 486 tests of 5 481
        placements; mountain-34 k=2: 10 264 of 8 424). A hit counts in ``touch_hits`` (and
        :attr:`work`), not in ``fcl_tests``. Cost: one relative placement, and the test on a
        placement not seen before."""
        rel = relative(ta, tb)
        key = (self._rk[a], self._rk[b], tuple(np.round(rel[:3], 9).ravel().tolist()))
        got = self._touched.get(key)
        if got is None:
            got = self._touched[key] = self._touch(a, b, ta, tb, rel)
        else:
            self.touch_hits += 1
        return got

    def _split(self, a: int, b: int, ta: np.ndarray, tb: np.ndarray, j: Joint) -> _Split | None:
        """The joined pair's split certificate (computed once per pair, valid at every angle
        of the joint), or None when no radius separates the hinge from the panels.

        The relative motion of a and b is a rotation about the joint's axis, which maps every
        cylinder about the axis and every slab across it onto itself. Cut a by a prism P about
        the axis (circumscribed about the circle of radius r0) into a_near (inside, within the
        radius r1 of its farthest vertex) and a_far (outside). At every angle
        vol(a ^ b) = vol(a_near ^ b_near) + vol(a_far ^ b), b_near = b inside the prism about
        the circle r1. The first term is bounded once: per pair of connected pieces of a_near
        and b_near whose axial extents overlap, cut both to the common slab; the piece whose
        farthest vertex is at radius r stays in the circle r at every angle, so the other's
        volume inside the prism about it bounds their intersection. The second term is tested
        per frame (FCL on a_far, far from the hinge: cheap), the boolean where FCL cannot
        decide. Cost once per pair: 4-12 booleans."""
        key = (a, b)
        if key in self._splits:
            return self._splits[key]
        self._splits[key] = None
        u = j.direction / np.linalg.norm(j.direction)
        inv = np.linalg.inv(self.t0[a])
        p = inv[:3, :3] @ j.point + inv[:3, 3]
        d = inv[:3, :3] @ u
        frame = _axis_frame(p, d)  # axis coordinates -> a's part frame
        to_axis = np.linalg.inv(frame)
        rel = relative(ta, tb)  # b's part frame -> a's part frame, now
        ma = self._part(self.bodies.keys[a]).transform(np.ascontiguousarray(to_axis[:3, :4]))
        mb = self._part(self.bodies.keys[b]).transform(
            np.ascontiguousarray((to_axis @ rel)[:3, :4]))
        va = np.asarray(ma.to_mesh64().vert_properties, float)[:, :3]
        vb = np.asarray(mb.to_mesh64().vert_properties, float)[:, :3]
        lo = min(va[:, 2].min(), vb[:, 2].min()) - 1.0
        hi = max(va[:, 2].max(), vb[:, 2].max()) + 1.0
        for r0 in _split_radii(va, vb):
            self.booleans += 2
            prism = _prism(r0, lo, hi)
            a_near, a_far = ma ^ prism, ma - prism
            if a_near.is_empty():
                continue
            r1 = float(_radii(a_near).max())
            self.booleans += 1
            b_near = mb ^ _prism(r1, lo, hi)
            bound = self._near_bound(a_near, b_near, lo, hi)
            if bound is None:
                continue
            far = a_far.transform(np.ascontiguousarray(frame[:3, :4]))
            got = _Split(bound, far, _fcl_model(far) if self._use_fcl else None,
                         _component_probes(far), np.array(far.bounding_box(), float),
                         frame, rel, [], shells=self._shells(mb, to_axis @ rel, r1, lo, hi))
            self._splits[key] = got
            return got
        return None

    def _near_bound(self, a_near: Manifold, b_near: Manifold, lo: float,
                    hi: float) -> float | None:
        """The bound of :meth:`_split` on vol(a_near ^ b_near) at every angle (axis = z),
        or None when it exceeds the pieces' budget (the radius does not separate them)."""
        pa = [(c, *_z_extent(c)) for c in a_near.decompose()]
        pb = [(c, *_z_extent(c)) for c in b_near.decompose()]
        total = 0.0
        for ca, a0, a1 in pa:
            for cb, b0, b1 in pb:
                z0, z1 = max(a0, b0), min(a1, b1)
                if z1 <= z0:
                    continue  # axial extents apart: never meet, at any angle
                slab = Manifold.cube([2 * _BIG, 2 * _BIG, z1 - z0]).translate(
                    [-_BIG, -_BIG, z0])
                self.booleans += 2
                sa, sb = ca ^ slab, cb ^ slab
                if sa.is_empty() or sb.is_empty():
                    continue
                ra, rb = float(_radii(sa).max()), float(_radii(sb).max())
                self.booleans += 1
                if ra <= rb:
                    v = float((sb ^ _prism(ra, lo, hi)).volume())
                else:
                    v = float((sa ^ _prism(rb, lo, hi)).volume())
                total += v
                if total > _NEAR_LIMIT:
                    return None
        return total

    def _far_apart(self, split: _Split, b: int, ta: np.ndarray, tb: np.ndarray) -> bool:
        """True when ``split.far`` (placed by ta) and body b (placed by tb) are proved apart:
        by an interval of the pair's turn proved before, or by :meth:`_touch_far`, and then
        FCL's distances d_i between ``far`` and the pieces of b cut at a radius about the
        axis (:meth:`_shells`, each piece's points within r_i of the axis) prove the
        interval of turns within min d_i / r_i about this one (a point at radius r moves at
        most r x turn; surfaces that do not meet keep the solids apart and neither inside
        the other, as at the tested turn). The piece near the axis moves slowly and the
        far one is far: the interval is wider than d / (b's reach) of b whole (mountain-34
        k=2: 2788 distance queries for the plan and its replay instead of 4628). Cost: no
        test inside a known interval, else one FCL collision and a distance query per
        piece (two)."""
        phi = split.turn(relative(ta, tb))
        if split.known_free(phi):
            self.interval_hits += 1
            return True
        if self._touch_far(split, b, ta, tb):
            return False
        if split.model is None or not split.shells:
            return True
        oa = split.placed(ta)
        tf = _fcl.Transform(tb[:3, :3], tb[:3, 3])
        w = math.inf
        for obj, reach in split.shells:
            self.fcl_tests += 1
            obj.setTransform(tf)
            d = float(_fcl.distance(oa, obj, _fcl.DistanceRequest(), _fcl.DistanceResult()))
            if d <= 1e-6:
                return True  # apart (tested above), but no interval proved
            w = min(w, d / reach)
        w *= 0.999
        split.add_free(phi - w, phi + w)
        return True

    def _shells(self, mb: Manifold, to_b: np.ndarray, r1: float, lo: float,
                hi: float) -> list:
        """The pieces of body b of a joined pair for :meth:`_far_apart`: b cut by the prism
        about the axis at SHELL_FACTOR x r1 (r1: the radius of the first body's pieces near
        the axis), or b whole when it reaches no farther. ``mb``: b in axis coordinates,
        ``to_b``: b's part frame -> axis coordinates. Returns (FCL object in b's part frame,
        the piece's farthest radius: at a vertex, as the radius is convex) per non-empty
        piece. Cost: two booleans and an OBB-RSS tree per piece, once per pair."""
        if not self._use_fcl:
            return []
        back = np.ascontiguousarray(np.linalg.inv(to_b)[:3, :4])
        rb = float(_radii(mb).max())
        cut = SHELL_FACTOR * r1
        if cut >= rb:
            pieces = [(mb, rb)]
        else:
            self.booleans += 2
            prism = _prism(cut, lo, hi)
            pieces = [(m, float(_radii(m).max())) for m in (mb ^ prism, mb - prism)
                      if not m.is_empty()]
        out = []
        for m, reach in pieces:
            model = _fcl_model(m.transform(back))
            if model is None or reach <= 0:
                return []  # every piece of b must be bounded, or no interval is
            out.append((_fcl.CollisionObject(model, _fcl.Transform()), reach))
        return out

    def _touch_far(self, split: _Split, b: int, ta: np.ndarray, tb: np.ndarray) -> bool:
        """False when ``split.far`` (a's part outside the hinge prism, placed by ta) and body
        b (placed by tb) are proved disjoint (FCL and the nesting probes, as :meth:`_touch`)."""
        if split.model is None:
            return False  # a has nothing outside the prism: the bound is the whole answer
        self.fcl_tests += 1
        oa = split.placed(ta)
        ob = self._fcl_object(b)
        ob.setTransform(_fcl.Transform(tb[:3, :3], tb[:3, 3]))
        if _fcl.collide(oa, ob, _FCL_REQUEST, _fcl.CollisionResult()):
            return True
        rel = relative(tb, ta)  # a's part frame -> b's
        q = split.probes @ rel[:3, :3].T + rel[:3, 3]
        box = self.bodies.box[b]
        if len(q) and ((q >= box[:3]) & (q <= box[3:])).all(axis=1).any():
            return True
        rel = relative(ta, tb)
        q = self._probes(b) @ rel[:3, :3].T + rel[:3, 3]
        return bool(((q >= split.box[:3]) & (q <= split.box[3:])).all(axis=1).any())

    def _touch(self, a: int, b: int, ta: np.ndarray, tb: np.ndarray,
               rel_ab: np.ndarray | None = None) -> bool:
        """False when the two placed parts are proved disjoint: FCL finds no triangle pair
        meeting and neither part has a vertex of a component inside the other's box (so
        neither can sit wholly inside the other). ``rel_ab``: ``relative(ta, tb)`` when
        known."""
        if rel_ab is None:
            rel_ab = relative(ta, tb)
        self.fcl_tests += 1
        oa, ob = self._fcl_object(a), self._fcl_object(b)
        oa.setTransform(_fcl.Transform(ta[:3, :3], ta[:3, 3]))
        ob.setTransform(_fcl.Transform(tb[:3, :3], tb[:3, 3]))
        if _fcl.collide(oa, ob, _FCL_REQUEST, _fcl.CollisionResult()):
            return True
        for x, y, rel in ((a, b, relative(tb, ta)), (b, a, rel_ab)):
            q = self._probes(x) @ rel[:3, :3].T + rel[:3, 3]
            box = self.bodies.box[y]
            if ((q >= box[:3]) & (q <= box[3:])).all(axis=1).any():
                return True
        return False

    def _fcl_object(self, i: int):
        """Body i's FCL object (its own, so that a pair of equal parts has two); the OBB-RSS
        tree is built once per part."""
        obj = self._fcl_obj.get(i)
        if obj is None:
            rk = self._rk[i]
            model = self._fcl.get(rk)
            if model is None:
                model = self._fcl[rk] = _fcl_model(self._part(self.bodies.keys[i]))
            obj = self._fcl_obj[i] = _fcl.CollisionObject(model, _fcl.Transform())
        return obj

    def _probes(self, i: int) -> np.ndarray:
        rk = self._rk[i]
        got = self._probe.get(("p", rk))
        if got is None:
            got = _component_probes(self._part(self.bodies.keys[i]))
            self._probe[("p", rk)] = got
        return got


def relative(ta: np.ndarray, tb: np.ndarray) -> np.ndarray:
    """``ta^-1 tb`` for rigid 4x4 motions (the transpose inverts the rotation)."""
    out = np.empty((4, 4))
    rt = ta[:3, :3].T
    out[:3, :3] = rt @ tb[:3, :3]
    out[:3, 3] = rt @ (tb[:3, 3] - ta[:3, 3])
    out[3] = (0.0, 0.0, 0.0, 1.0)
    return out


_SEGMENTS = 64
"""Sides of the prisms about a hinge axis (circumscribed about their circle)."""
_BIG = 1.0e4
"""mm: half-width of the slabs across an axis (beyond any body)."""
SHELL_FACTOR = 3.0
"""A joined pair's second body is cut for its turn intervals at this many times the radius
of the first body's pieces near the axis (:meth:`Narrow._shells`; measured on mountain-34
k=2: 1.5 -> 3480, 3 -> 2788, 6 -> 4766 distance queries, 4628 uncut)."""
_NEAR_LIMIT = 0.05
"""mm^3: largest bound of the hinge pieces' intersection a split certificate accepts."""


@dataclass
class _Split:
    """A joined pair's certificate (:meth:`Narrow._split`): ``bound`` on the intersection of
    the pieces near the axis at every angle; ``far``, the first body's part outside the
    axis prism (its part frame), with its FCL model, nesting probes and box."""

    bound: float
    far: Manifold
    model: object
    probes: np.ndarray
    box: np.ndarray
    frame: np.ndarray  # axis coordinates (the axis is z) -> a's part frame
    rel0: np.ndarray  # b's part frame -> a's part frame when the split was made
    free: list  # (lo, hi) turns of b about the axis from rel0 proved apart from ``far``
    obj: object = None  # the FCL object of ``far``, made on first use
    shells: list = field(default_factory=list)  # (FCL object, farthest radius) per piece of b
    _x0: np.ndarray | None = None  # rel0's rotation turned back onto the frame's x (turn)

    def placed(self, ta: np.ndarray):
        """The FCL object of ``far`` (made once, its OBB-RSS tree built once) placed by ta."""
        if self.obj is None:
            self.obj = _fcl.CollisionObject(self.model, _fcl.Transform())
        self.obj.setTransform(_fcl.Transform(ta[:3, :3], ta[:3, 3]))
        return self.obj

    def turn(self, rel: np.ndarray) -> float:
        """The angle (radians, -pi..pi) b has turned about the axis from ``rel0`` to ``rel``
        (the pair's relative motion is a rotation about the axis): the image of the axis
        frame's x under the turn, in that frame (the frame is orthonormal: its inverse is
        its transpose). Cost: one 3 x 3 product with a vector."""
        if self._x0 is None:
            self._x0 = self.rel0[:3, :3].T @ self.frame[:3, 0]
        v = rel[:3, :3] @ self._x0
        f = self.frame
        return float(math.atan2(f[0, 1] * v[0] + f[1, 1] * v[1] + f[2, 1] * v[2],
                                f[0, 0] * v[0] + f[1, 0] * v[1] + f[2, 0] * v[2]))

    def add_free(self, lo: float, hi: float) -> None:
        """Record the open turn interval (lo, hi) as proved apart: ``free`` stays sorted
        and disjoint (intervals that overlap are merged; ones that only touch are not, their
        common end is not proved). Cost: O(log n) search plus the merge."""
        i = bisect.bisect_left(self.free, (lo, hi))
        j = i
        if i > 0 and self.free[i - 1][1] > lo:  # the one before overlaps
            i -= 1
        while j < len(self.free) and self.free[j][0] < hi:
            j += 1
        if i < j:
            lo, hi = min(lo, self.free[i][0]), max(hi, self.free[j - 1][1])
        self.free[i:j] = [(lo, hi)]

    def known_free(self, phi: float) -> bool:
        """Whether ``phi`` lies in a turn interval proved apart (either way round). Cost:
        O(log n) for n intervals."""
        free = self.free
        for x in (phi, phi - 2 * math.pi, phi + 2 * math.pi):
            i = bisect.bisect_left(free, (x,)) - 1
            if i >= 0 and x < free[i][1]:
                return True
        return False


def _axis_frame(point: np.ndarray, direction: np.ndarray) -> np.ndarray:
    """4x4 from axis coordinates (the axis is z, through the origin) to the given frame."""
    u = direction / np.linalg.norm(direction)
    helper = np.eye(3)[int(np.argmin(np.abs(u)))]
    x = np.cross(helper, u)
    x /= np.linalg.norm(x)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = x, np.cross(u, x), u, point
    return m


def _prism(radius: float, z0: float, z1: float) -> Manifold:
    """The prism about the z axis circumscribed about the circle ``radius``, z0..z1."""
    r = radius / math.cos(math.pi / _SEGMENTS) + 1e-6
    return Manifold.cylinder(z1 - z0, r, r, _SEGMENTS).translate([0.0, 0.0, z0])


def _radii(m: Manifold) -> np.ndarray:
    """Distances of m's vertices from the z axis (the largest bounds every point of m)."""
    v = np.asarray(m.to_mesh64().vert_properties, float)[:, :3]
    return np.hypot(v[:, 0], v[:, 1])


def _z_extent(m: Manifold) -> tuple[float, float]:
    """(min z, max z) of a connected solid: its projection on the axis, exactly."""
    v = np.asarray(m.to_mesh64().vert_properties, float)[:, 2]
    return float(v.min()), float(v.max())


def _split_radii(va: np.ndarray, vb: np.ndarray, tries: int = 3) -> list[float]:
    """Radii to cut a joined pair at: the middles of the widest gaps between the two bodies'
    vertex radii about the axis (the hinge's knuckles and pin inside, the panels outside),
    widest first, within a quarter of the smaller body's reach."""
    ra, rb = np.hypot(va[:, 0], va[:, 1]), np.hypot(vb[:, 0], vb[:, 1])
    reach = 0.25 * min(ra.max(), rb.max())
    r = np.unique(np.round(np.concatenate([ra, rb]), 4))
    r = r[r <= reach]
    if len(r) < 2:
        return []
    gaps = np.diff(r)
    best = np.argsort(-gaps, kind="stable")[:tries]
    return [float((r[i] + r[i + 1]) / 2) for i in best if gaps[i] >= 0.2]


def _fcl_model(m: Manifold):
    """An FCL BVH model of m (None without python-fcl or for an empty m)."""
    if _fcl is None or m.is_empty():
        return None
    mesh = m.to_mesh64()
    model = _fcl.BVHModel()
    v = np.asarray(mesh.vert_properties, float)[:, :3]
    t = np.asarray(mesh.tri_verts, np.int64)
    model.beginModel(len(v), len(t))
    model.addSubModel(v, t)
    model.endModel()
    return model


def _component_probes(m: Manifold) -> np.ndarray:
    """One vertex of every connected component of m (the nesting probes)."""
    return np.array([np.asarray(c.to_mesh64().vert_properties, float)[0, :3]
                     for c in m.decompose()]).reshape(-1, 3)


try:  # python-fcl: the disjointness test of far pairs (the boolean decides without it)
    import fcl as _fcl

    _FCL_REQUEST = _fcl.CollisionRequest()
except ImportError:  # pragma: no cover - a dependency; the boolean alone stays exact
    _fcl = None
    _FCL_REQUEST = None


def candidate_triples(bodies: BodySet, ta: np.ndarray, ia: np.ndarray, tb: np.ndarray,
                      ib: np.ndarray, margin: float = 0.0, chunk: int = 4_000_000,
                      pairs: tuple[np.ndarray, np.ndarray] | None = None,
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(frame, index into ia, index into ib) triples whose bounding spheres and then oriented
    boxes meet, for bodies ia placed by ta (F, A, 4, 4) and ib by tb (F, B, 4, 4) (or
    (1, B, 4, 4): not moving), every frame at once, in (frame, ia, ib) order. ``pairs``: the
    only (index into ia, index into ib) pairs that may meet, in (ia, ib) order (a bound for
    the whole motion, :func:`swept_pairs`); the triples are the same as without it, found
    in O(F P) instead of O(F A B). Cost O(F A B) (or O(A B + F P)) float operations, in chunks
    of about ``chunk`` sphere tests."""
    f_n = len(ta)
    ca = np.einsum("faij,aj->fai", ta[..., :3, :3], bodies.centre[ia]) + ta[..., :3, 3]
    cb = np.einsum("fbij,bj->fbi", tb[..., :3, :3], bodies.centre[ib]) + tb[..., :3, 3]
    if pairs is None:
        reach = bodies.radius[ia][:, None] + bodies.radius[ib][None, :] + margin
        step = max(1, chunk // max(1, len(ia) * len(ib)))
    else:
        qa, qb = pairs
        reach = bodies.radius[ia][qa] + bodies.radius[ib][qb] + margin
        step = max(1, chunk // max(1, len(qa)))
    out_f, out_a, out_b = [], [], []
    for f0 in range(0, f_n, step):
        f1 = min(f_n, f0 + step)
        cbs = cb[f0:f1] if len(cb) > 1 else cb
        if pairs is None:
            d2 = ((ca[f0:f1, :, None, :] - cbs[:, None, :, :]) ** 2).sum(-1)
            ff, pa, pb = np.nonzero(d2 <= reach[None] ** 2)
        else:
            d2 = ((ca[f0:f1][:, qa] - cbs[:, qb]) ** 2).sum(-1)
            ff, pp = np.nonzero(d2 <= reach[None] ** 2)
            pa, pb = qa[pp], qb[pp]
        if len(ff) == 0:
            continue
        ff = ff + f0
        fb = ff if len(tb) > 1 else np.zeros_like(ff)
        ok = obb_overlap(ta[ff, pa, :3, :3], ca[ff, pa], bodies.half[ia][pa],
                         tb[fb, pb, :3, :3], cb[fb, pb], bodies.half[ib][pb], margin)
        out_f.append(ff[ok])
        out_a.append(pa[ok])
        out_b.append(pb[ok])
    if not out_f:
        z = np.zeros(0, np.int64)
        return z, z, z
    return np.concatenate(out_f), np.concatenate(out_a), np.concatenate(out_b)


def swept_pairs(axial_a: np.ndarray, radial_a: np.ndarray, axial_b: np.ndarray,
                radial_b: np.ndarray, reach: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The pairs (i, j), in (i, j) order, of spheres a_i turning about an axis and fixed
    spheres b_j that can meet at some angle: a centre at axial coordinate z and distance r
    from the axis stays on the circle (z, r), whose nearest point to a fixed centre (z', r')
    is hypot(z - z', r - r') away, so a pair farther apart than ``reach[i, j]`` (the sum of
    the radii) never meets. Cost O(A B)."""
    d2 = (axial_a[:, None] - axial_b[None]) ** 2 + (radial_a[:, None] - radial_b[None]) ** 2
    return np.nonzero(d2 <= (reach + 1e-6) ** 2)
