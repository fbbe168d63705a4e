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

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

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
       rotation about that hinge's axis, the pin and the knuckles turning about it): the body
       nearer the axis stays, at every angle, inside the cylinder about the axis of its
       largest vertex radius (circumscribed polygon, over its axial extent). One boolean of
       the other body with that cylinder, once per pair, bounds the intersection at *every*
       angle: at most ``limit`` there means no frame of the pair needs a boolean.
    2. **Other pairs**: FCL's triangle-level collision test (``python-fcl``, OBB-RSS trees
       built once per part). No triangle pair meeting and neither body's probe vertex inside
       the other's box means the solids are disjoint (volume 0) -- no boolean. On far pairs
       it costs 50-100 us against 500-1000 us for the boolean; on joined pairs, whose
       knuckles are 0.3 mm apart all along, it costs as much as the boolean, so those go to
       the boolean directly.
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
        self._parts: dict = {}
        self._fcl: dict = {}
        self._fcl_obj: dict = {}
        self._probe: dict = {}
        self._cert: dict = {}
        self._use_fcl = use_fcl and _fcl is not None
        self._rk = [repr(k) for k in bodies.keys]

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
            v = self._certificate(a, b, ta, tb, j)
            if v <= limit:
                self.certified += 1
                return v
            return self.volume(a, b, ta, tb)
        if self._use_fcl and not self._touch(a, b, ta, tb):
            return 0.0
        return self.volume(a, b, ta, tb)

    def _certificate(self, a: int, b: int, ta: np.ndarray, tb: np.ndarray, j: Joint) -> float:
        """A bound, valid at every angle of the joint, on the intersection volume of a and b:
        the volume of the farther body inside the nearer body's enclosing cylinder."""
        key = (a, b) if a < b else (b, a)
        got = self._cert.get(key)
        if got is not None:
            return got
        u = j.direction / np.linalg.norm(j.direction)
        ext = []
        for i in (a, b):
            # the joint axis in i's part frame; the vertices' radii and axial extent about it
            inv = np.linalg.inv(self.t0[i])
            p = inv[:3, :3] @ j.point + inv[:3, 3]
            d = inv[:3, :3] @ u
            v = self._vertices(i)
            rel = v - p
            z = rel @ d
            r = np.linalg.norm(rel - z[:, None] * d, axis=1)
            ext.append((float(r.max()), float(z.min()), float(z.max()), p, d))
        near, far = (0, 1) if ext[0][0] <= ext[1][0] else (1, 0)
        tn, tf = (ta, tb)[near], (ta, tb)[far]
        r, z0, z1, p, d = ext[near]
        cyl = _cylinder(p, d, r / math.cos(math.pi / _SEGMENTS) + 1e-4, z0 - 1e-4, z1 + 1e-4)
        rel = relative(tf, tn)  # near's part frame -> far's part frame
        self.booleans += 1
        got = float((self._part(self.bodies.keys[(a, b)[far]])
                     ^ cyl.transform(np.ascontiguousarray(rel[:3, :4]))).volume())
        self._cert[key] = got
        return got

    def _vertices(self, i: int) -> np.ndarray:
        rk = repr(self.bodies.keys[i])
        got = self._probe.get(("v", rk))
        if got is None:
            got = np.asarray(self._part(self.bodies.keys[i]).to_mesh64().vert_properties,
                             float)[:, :3]
            self._probe[("v", rk)] = got
        return got

    def _touch(self, a: int, b: int, ta: np.ndarray, tb: np.ndarray) -> bool:
        """False when the two placed parts are proved disjoint: FCL finds no triangle pair
        meeting and neither part has a vertex of a component inside the other's box (so
        neither can sit wholly inside the other)."""
        self.fcl_tests += 1
        oa, ob = self._fcl_object(a), self._fcl_object(b)
        oa.setTransform(_fcl.Transform(ta[:3, :3], ta[:3, 3]))
        ob.setTransform(_fcl.Transform(tb[:3, :3], tb[:3, 3]))
        if _fcl.collide(oa, ob, _FCL_REQUEST, _fcl.CollisionResult()):
            return True
        for x, y, tx, ty in ((a, b, ta, tb), (b, a, tb, ta)):
            rel = relative(ty, tx)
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
            rk = repr(self.bodies.keys[i])
            model = self._fcl.get(rk)
            if model is None:
                mesh = self._part(self.bodies.keys[i]).to_mesh64()
                model = _fcl.BVHModel()
                v = np.asarray(mesh.vert_properties, float)[:, :3]
                t = np.asarray(mesh.tri_verts, np.int64)
                model.beginModel(len(v), len(t))
                model.addSubModel(v, t)
                model.endModel()
                self._fcl[rk] = model
            obj = self._fcl_obj[i] = _fcl.CollisionObject(model, _fcl.Transform())
        return obj

    def _probes(self, i: int) -> np.ndarray:
        rk = repr(self.bodies.keys[i])
        got = self._probe.get(("p", rk))
        if got is None:
            comps = self._part(self.bodies.keys[i]).decompose()
            got = np.array([np.asarray(c.to_mesh64().vert_properties, float)[0, :3]
                            for c in comps]).reshape(-1, 3)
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
"""Sides of the polygon of the enclosing cylinders (circumscribed: radius / cos(pi / n))."""


def _cylinder(point: np.ndarray, direction: np.ndarray, radius: float, z0: float,
              z1: float) -> Manifold:
    """The polygonal cylinder about the line (point, direction): axial range z0..z1 from
    point, the polygon's corners at ``radius``."""
    u = direction / np.linalg.norm(direction)
    helper = np.eye(3)[int(np.argmin(np.abs(u)))]
    x = np.cross(helper, u)
    x /= np.linalg.norm(x)
    y = np.cross(u, x)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2] = x, y, u
    m[:3, 3] = point + u * z0
    return Manifold.cylinder(z1 - z0, radius, radius, _SEGMENTS).transform(
        np.ascontiguousarray(m[:3, :4]))


try:  # python-fcl: the disjointness test of far pairs (the boolean decides without it)
    import fcl as _fcl

    _FCL_REQUEST = _fcl.CollisionRequest()
except ImportError:  # pragma: no cover - a dependency; the boolean alone stays exact
    _fcl = None
    _FCL_REQUEST = None


def candidate_triples(bodies: BodySet, ta: np.ndarray, ia: np.ndarray, tb: np.ndarray,
                      ib: np.ndarray, margin: float = 0.0,
                      chunk: int = 4_000_000) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(frame, index into ia, index into ib) triples whose bounding spheres and then oriented
    boxes meet, for bodies ia placed by ta (F, A, 4, 4) and ib by tb (F, B, 4, 4) (or
    (1, B, 4, 4): not moving), every frame at once. Cost O(F A B) float operations, in chunks
    of about ``chunk`` sphere tests."""
    f_n = len(ta)
    ca = np.einsum("faij,aj->fai", ta[..., :3, :3], bodies.centre[ia]) + ta[..., :3, 3]
    cb = np.einsum("fbij,bj->fbi", tb[..., :3, :3], bodies.centre[ib]) + tb[..., :3, 3]
    reach = bodies.radius[ia][:, None] + bodies.radius[ib][None, :] + margin
    step = max(1, chunk // max(1, len(ia) * len(ib)))
    out_f, out_a, out_b = [], [], []
    for f0 in range(0, f_n, step):
        f1 = min(f_n, f0 + step)
        cbs = cb[f0:f1] if len(cb) > 1 else cb
        d2 = ((ca[f0:f1, :, None, :] - cbs[:, None, :, :]) ** 2).sum(-1)
        ff, pa, pb = np.nonzero(d2 <= reach[None] ** 2)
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
