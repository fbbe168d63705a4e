"""Collision tests of rigid bodies moving in groups: bounding spheres, oriented boxes, booleans.

A motion moves some bodies together (the subtree of a turning hinge) while the rest stays. Only
pairs across groups can change, so every test here is *moving x static*:

1. spheres: each part's bounding sphere (centre and radius of its local box), vectorised;
2. oriented boxes: the separating-axis test on the two parts' local boxes (15 axes),
   vectorised over the surviving pairs;
3. the exact manifold3d boolean intersection volume of the two parts, cached by
   (part a, part b, relative placement rounded to 1e-6 mm): congruent configurations (the
   same hinge at the same angle anywhere in the model) are measured once.

Cost per frame: O(|moving| x |static|) float operations for step 1, a few dozen boxes for
step 2 and a handful of booleans (0.1-0.3 ms each for 900-triangle panels) for step 3.
"""

from __future__ import annotations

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


class Narrow:
    """Exact intersection volume of two placed parts (manifold3d), cached by congruence."""

    def __init__(self, bodies: BodySet) -> None:
        self.bodies = bodies
        self.cache: dict = {}
        self.booleans = 0
        self._parts: dict = {}

    def _part(self, key) -> Manifold:
        rk = repr(key)
        m = self._parts.get(rk)
        if m is None:
            m = self._parts[rk] = self.bodies.part(key)
        return m

    def volume(self, a: int, b: int, ta: np.ndarray, tb: np.ndarray) -> float:
        ka, kb = self.bodies.keys[a], self.bodies.keys[b]
        rel = np.linalg.solve(ta, tb)
        ck = (repr(ka), repr(kb), tuple(np.round(rel[:3], 6).ravel().tolist()))
        got = self.cache.get(ck)
        if got is None:
            self.booleans += 1
            mb = self._part(kb).transform(np.ascontiguousarray(rel[:3, :4]))
            got = float((self._part(ka) ^ mb).volume())
            self.cache[ck] = got
        return got


def candidate_pairs(bodies: BodySet, ta: np.ndarray, ia: np.ndarray, tb: np.ndarray,
                    ib: np.ndarray, margin: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Pairs (indices into ia, ib) of bodies placed by ta (A,4,4), tb (B,4,4) whose bounding
    spheres and then oriented boxes meet. Cost O(A B) for the spheres."""
    ca = np.einsum("aij,aj->ai", ta[:, :3, :3], bodies.centre[ia]) + ta[:, :3, 3]
    cb = np.einsum("bij,bj->bi", tb[:, :3, :3], bodies.centre[ib]) + tb[:, :3, 3]
    ra, rb = bodies.radius[ia], bodies.radius[ib]
    d2 = ((ca[:, None, :] - cb[None, :, :]) ** 2).sum(-1)
    near = d2 <= (ra[:, None] + rb[None, :] + margin) ** 2
    pa, pb = np.nonzero(near)
    if len(pa) == 0:
        return pa, pb
    ok = obb_overlap(ta[pa, :3, :3], ca[pa], bodies.half[ia][pa],
                     tb[pb, :3, :3], cb[pb], bodies.half[ib][pb], margin)
    return pa[ok], pb[ok]
