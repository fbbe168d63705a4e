"""Broad and narrow phase for pairs of placed bodies (manifold3d booleans and min_gap).

Broad phase: world AABBs (the part's local box through its placement), sweep-and-prune along
x, then y/z interval tests, vectorised: O(B log B + candidates).

Narrow phase for one candidate pair: ``min_gap`` up to a search length; when the surfaces come
within ``touch`` of each other, or one box contains the other (a body could sit wholly inside
the other without the surfaces meeting), the exact boolean intersection volume too. Surfaces
apart by more than ``touch`` with neither box inside the other cannot overlap, so the boolean
is not needed there.

Congruence cache: a pair's result depends only on the two parts and their relative placement.
Pairs are keyed by (part a, part b, T_a^-1 T_b rounded to 1e-6 mm) and measured once; a
regular stacking has few distinct pair configurations, so large models stay fast.

Bracketing: every numbered panel is its own part, so no two pairs of numbered panels are
congruent. A part with a ``bracket`` (outer, inner: part(inner) <= part <= part(outer) as point
sets; fabrication.parts.PartBuilder.bracket, the kind without its number and with the whole
label region cut out) is measured on both bounds, which are shared by the kind: removing
material only widens a gap and shrinks an overlap, so the pair's gap lies between the outer
and the inner pair's and its overlap between the inner and the outer pair's. When the two
agree (within BRACKET_TOL) that is the pair's measure; otherwise the pair itself is measured.
A ``coarse`` bracket (PartBuilder.coarse_bracket: bounds that do not depend on the closure
sockets' halves either) is tried first, then the bracket, then the pair itself (issue 11.7).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from manifold3d import Manifold

VOLUME_TOL = 1e-3  # mm^3: boolean overlap volume counted as no overlap (touching faces)
GAP_TOL = 1e-4  # mm: measured gap may fall this far below the target (floating point)
BRACKET_TOL = 1e-9  # mm, mm^3: bounds that agree this closely fix a bracketed pair's measure


def world_aabbs(local: np.ndarray, transforms: np.ndarray) -> np.ndarray:
    """(B, 6) world boxes [min xyz, max xyz] of local boxes (B, 6) under (B, 4, 4) placements."""
    lo, hi = local[:, :3], local[:, 3:]
    corners = np.stack([np.where(np.array([i & 1, i & 2, i & 4], bool), hi, lo)
                        for i in range(8)], axis=1)  # (B, 8, 3)
    w = np.einsum("bij,bkj->bki", transforms[:, :3, :3], corners) + transforms[:, None, :3, 3]
    return np.concatenate([w.min(axis=1), w.max(axis=1)], axis=1)


def candidate_pairs(boxes: np.ndarray, margin: float) -> np.ndarray:
    """(P, 2) index pairs i < j whose boxes come within ``margin``; sweep-and-prune on x."""
    b = len(boxes)
    if b < 2:
        return np.zeros((0, 2), np.int64)
    order = np.argsort(boxes[:, 0], kind="stable")
    bx = boxes[order]
    starts = bx[:, 0]
    out = []
    for k in range(b - 1):
        stop = np.searchsorted(starts, bx[k, 3] + margin, side="right")
        if stop <= k + 1:
            continue
        cand = np.arange(k + 1, stop)
        o = bx[cand]
        ok = ((o[:, 1] <= bx[k, 4] + margin) & (o[:, 4] >= bx[k, 1] - margin)
              & (o[:, 2] <= bx[k, 5] + margin) & (o[:, 5] >= bx[k, 2] - margin))
        if ok.any():
            j = order[cand[ok]]
            i = np.full(len(j), order[k])
            out.append(np.stack([np.minimum(i, j), np.maximum(i, j)], axis=1))
    if not out:
        return np.zeros((0, 2), np.int64)
    pairs = np.concatenate(out)
    return pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]


def _contains(a: np.ndarray, b: np.ndarray) -> bool:
    return bool((a[:3] <= b[:3]).all() and (a[3:] >= b[3:]).all())


@dataclass
class PairMeasure:
    gap: float  # min_gap, capped at the search length
    overlap: float  # boolean intersection volume (0 when not needed: surfaces apart)


class PairMeter:
    """Measures pairs of placed parts, with the congruence cache. ``part(key)`` -> Manifold;
    ``bracket(key)`` -> (outer, inner) part keys or None (module doc: bracketing). Counters:
    ``evaluated`` distinct configurations measured, ``booleans`` intersection volumes,
    ``bracketed`` pairs settled by their bounds (``coarse`` of them on the coarse bounds),
    ``unbracketed`` pairs whose bounds disagreed (measured themselves). ``coarse(key)`` ->
    (outer, inner), None (no such bounds) or False (skip the coarse bounds for a pair with
    this part)."""

    def __init__(self, part: Callable[[object], Manifold], search: float, touch: float,
                 bracket: Callable[[object], tuple | None] | None = None,
                 coarse: Callable[[object], tuple | None | bool] | None = None) -> None:
        self.part = part
        self.search = search
        self.touch = touch
        self.bracket = bracket
        self.coarse_bracket = coarse
        self.cache: dict = {}
        self.evaluated = 0
        self.booleans = 0
        self.bracketed = 0
        self.coarse = 0
        self.unbracketed = 0

    def measure(self, key_a, key_b, ta: np.ndarray, tb: np.ndarray) -> PairMeasure:
        rel = np.linalg.solve(ta, tb)
        rk = tuple(np.round(rel[:3], 6).ravel().tolist())
        tried = False
        for level in (self.coarse_bracket, self.bracket):
            if level is None:
                continue
            ba, bb = level(key_a), level(key_b)
            if ba is False or bb is False or (ba is None and bb is None):
                continue
            if level is self.coarse_bracket and self.bracket is not None:
                # a part without coarse bounds: its bracket (shared by its kind), if any
                ba, bb = ba or self.bracket(key_a), bb or self.bracket(key_b)
            tried = True
            oa, ia = ba or (key_a, key_a)
            ob, ib = bb or (key_b, key_b)
            outer = self._measure(oa, ob, rel, rk)
            inner = self._measure(ia, ib, rel, rk)
            if (abs(outer.gap - inner.gap) <= BRACKET_TOL
                    and abs(outer.overlap - inner.overlap) <= BRACKET_TOL):
                self.bracketed += 1
                self.coarse += level is self.coarse_bracket
                return outer
        self.unbracketed += tried
        return self._measure(key_a, key_b, rel, rk)

    def _measure(self, key_a, key_b, rel: np.ndarray, rk: tuple) -> PairMeasure:
        ck = (repr(key_a), repr(key_b), rk)
        got = self.cache.get(ck)
        if got is not None:
            return got
        self.evaluated += 1
        ma = self.part(key_a)
        mb = self.part(key_b).transform(np.ascontiguousarray(rel[:3, :4]))
        gap = float(ma.min_gap(mb, self.search))
        overlap = 0.0
        nested = False
        if gap > self.touch:
            ba = np.array(ma.bounding_box())
            bb = np.array(mb.bounding_box())
            nested = _contains(ba, bb) or _contains(bb, ba)
        if gap <= self.touch or nested:
            self.booleans += 1
            overlap = float((ma ^ mb).volume())
            if overlap > VOLUME_TOL:
                gap = 0.0
        res = PairMeasure(gap, overlap)
        self.cache[ck] = res
        return res


def measure_pairs(meter: PairMeter, keys: Sequence, transforms: np.ndarray, pairs: np.ndarray,
                  advance: Callable[[float], None] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(gaps, overlaps) arrays for every pair."""
    gaps = np.empty(len(pairs))
    vols = np.empty(len(pairs))
    for n, (i, j) in enumerate(pairs.tolist()):
        r = meter.measure(keys[i], keys[j], transforms[i], transforms[j])
        gaps[n], vols[n] = r.gap, r.overlap
        if advance is not None and n % 256 == 255:
            advance(256)
    return gaps, vols
