"""The printable check: does every layer of the stacked state rest on something? (issue 9.5)

The stacked state is printed as it stands, with the closure clips standing beside it
(Assembly.printed), so it is sliced at the template's layer height h
(``process.layer_height``), layer L being [z0 + L h, z0 + (L + 1) h] above the bed z0 (the
lowest body) and sliced at its middle. A connected region of one body in one layer is an
**island** when it rests on none of:

- the bed (layer 0);
- the same body's region in the layer below, within a 45-degree overhang (that region grown by
  h * tan(45) = h horizontally);
- other material at most two empty layers below (any body in layers L-1, L-2 or L-3: the
  interface that stacked panels already print over).

Per island: its body, its area and the air under it (down to the nearest material or the
bed, mm). An island fails the check for FDM templates; powder-bed templates (``sls-nylon``)
hold their parts in powder, so there it is a finding. Regions that are supported but overhang
their support by more than 45 degrees are not islands (they print attached, as overhangs).

Speed: every body's local z axis is the world's +-z in the stacked state, so a body's slices
are its part's slices at heights fixed by (part, facing, height modulo h) -- sliced once per
such key (manifold3d ``Manifold.slice``) with the own-layer support worked out there; the
support that other bodies give is measured once per congruent pair configuration (like
collide.PairMeter). Every numbered panel is its own part, but its number cuts only a few
layers at its back face: its other layers are its kind's without the number (sliced once per
kind and key), and only the layers the number can reach are sliced on the panel itself.
CrossSection booleans throughout (rasterising was slower: see
docs/fabrication-benchmarks.md).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from manifold3d import CrossSection, JoinType, OpType

from fabkit.checks.collide import candidate_pairs, world_aabbs
from fabkit.checks.solids import CheckResult, local_boxes
from fabkit.errors import InputError
from fabkit.fabrication.assembly import Assembly
from fabkit.progress import SILENT, Progress

AREA_TOL = 1e-3  # mm^2: regions (and supporting overlaps) smaller than this are ignored
OVERHANG_DEG = 45.0
EMPTY_LAYERS = 2  # other material up to this many empty layers below still supports
LISTED = 200  # islands listed one by one in checks.json (most air under them first)
AIR_SCAN_BODIES = 256  # work budget: bodies looked at per island when measuring its air
REACH_EPS = 1e-5  # mm: a layer this close to where a panel's number can cut is sliced anew


@dataclass
class _Key:
    """Slices of one part at one facing and layer phase: shared by congruent bodies."""

    layers: list[CrossSection]  # world-up order, in the part's local xy
    comps: list[list[CrossSection]]  # connected regions of each layer
    own: list[list[bool]]  # whether each region rests on the layer below (45 deg overhang)
    parts: list | None = None  # what the footprint joins (sections or _Keys; None: the layers)
    _shadow: CrossSection | None = None

    @property
    def shadow(self) -> CrossSection:
        """The union of all layers (the part's footprint), joined when first asked for (only
        bodies under an island are)."""
        if self._shadow is None:
            parts = [p.shadow if isinstance(p, _Key) else p
                     for p in (self.layers if self.parts is None else self.parts)]
            self._shadow = (CrossSection.batch_boolean(parts, OpType.Add) if parts
                            else CrossSection())
        return self._shadow


@dataclass
class Island:
    body: int
    layer: int
    z_mm: float  # bottom of the floating layer above the bed
    area_mm2: float
    air_mm: float | None  # None: nothing found within the work budget (more than air_min)
    air_min_mm: float
    feature: str


DEFAULT_LAYER_MM = {"fdm": 0.2, "powder-bed": 0.1}
"""Layer height when a template (e.g. an older run folder's template.json) has none."""


def layer_height(asm: Assembly) -> float:
    """The template's process.layer_height (mm), or the process's default when the template
    has no such field; InputError if it is not a positive number below 10 mm."""
    proc = asm.template.fields.get("process", {})
    if "layer_height" not in proc:
        return DEFAULT_LAYER_MM["powder-bed" if asm.template.powder_bed else "fdm"]
    h = proc["layer_height"]
    if not isinstance(h, (int, float)) or isinstance(h, bool) or not 0 < h < 10:
        raise InputError(f"template {asm.template.name}: process.layer_height = {h}: must be "
                         "a layer height in mm (0 < h < 10)")
    return float(h)


def _affine2(m: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(np.concatenate([m[:2, :2], m[:2, 3:4]], axis=1))


class _Slicer:
    """Slices of the stacked bodies at one layer height, cached by (part, facing, phase)."""

    def __init__(self, asm: Assembly, h: float, bodies: list, transforms: np.ndarray) -> None:
        self.asm, self.h, self.tr, self.bodies = asm, h, transforms, bodies
        self.cache: dict[tuple, _Key] = {}
        self.kinds: dict[tuple, _Key] = {}  # numbered panels' kinds without the number
        self.rest: dict[tuple, _Key] = {}  # a kind's layers a number misses (their union)
        self.sliced = 0  # Manifold.slice calls
        self._belows: dict = {}  # id(layer) -> [layer, its regions, its grown regions]
        self.bracketing = asm.builder.brackets_pay({repr(b.part): b.part for b in bodies}
                                                   .values())
        self.grow = h * math.tan(math.radians(OVERHANG_DEG))
        boxes = world_aabbs(local_boxes(asm, bodies), transforms)
        self.boxes = boxes
        self.z0 = float(boxes[:, 2].min())
        self.first = np.empty(len(bodies), np.int64)
        self.count = np.empty(len(bodies), np.int64)
        self.keys: list[tuple] = []
        self.rot2 = np.ascontiguousarray(transforms[:, :2, :2])  # local xy -> world xy
        self.t2 = np.ascontiguousarray(transforms[:, :2, 3])
        for i, b in enumerate(bodies):
            m = transforms[i]
            if abs(abs(m[2, 2]) - 1) > 1e-9:
                raise ValueError(f"{b.name}: its local z is not vertical in the stacked state")
            lo, hi = (boxes[i, 2] - self.z0) / h - 0.5, (boxes[i, 5] - self.z0) / h - 0.5
            first, last = math.floor(lo) + 1, math.ceil(hi) - 1
            self.first[i], self.count[i] = first, max(0, last - first + 1)
            f = 1.0 if m[2, 2] > 0 else -1.0
            # local height of world layer L: f (z0 + (L + 0.5) h - tz); the phase fixes it
            base = f * (self.z0 + (first + 0.5) * h - m[2, 3])
            self.keys.append((repr(b.part), f, round(base, 6), int(self.count[i])))

    def key(self, i: int) -> _Key:
        k = self.keys[i]
        got = self.cache.get(k)
        if got is None:
            got = self._slice(i, k)
            self.cache[k] = got
        return got

    def _slice(self, i: int, k: tuple) -> _Key:
        """Body i's slices at key ``k``. A numbered panel's layers are its kind's without
        the number (PartBuilder.bracket, sliced once per kind and key) except those whose
        height lies where the number can cut (PartBuilder.label_reach): only these are
        sliced on the numbered part itself, and their regions and the next layer's support
        worked out again (a plane that misses the digits cuts both solids alike)."""
        pb = self.asm.builder
        key = self.bodies[i].part
        _, f, base, n = k
        heights = [base + f * j * self.h for j in range(n)]
        br = pb.bracket(key) if self.bracketing else None
        if br is None:
            return self._key_of(self._cut(pb.part(key), heights))
        kk = (repr(br[0]), f, base, n)
        like = self.kinds.get(kk)
        if like is None:
            like = self.kinds[kk] = self._key_of(self._cut(pb.part(br[0]), heights))
        reach = pb.label_reach(key)
        redo = [] if reach is None else [j for j, z in enumerate(heights)
                                         if reach[0] - REACH_EPS <= z <= reach[1] + REACH_EPS]
        if not redo:
            return like
        part = pb.part(key)
        layers = list(like.layers)
        for j in redo:
            layers[j] = self._cut(part, [heights[j]])[0]
        key = self._key_of(layers, like, set(range(n)) - set(redo))
        key.parts = [self._rest(kk, like, tuple(redo))] + [layers[j] for j in redo]
        return key

    def _rest(self, kk: tuple, like: _Key, redo: tuple) -> _Key:
        """A kind's layers that a number misses (once per kind, key and set of layers the
        number reaches): their union is its ``shadow``, joined when first needed."""
        got = self.rest.get((kk, redo))
        if got is None:
            got = self.rest[kk, redo] = _Key([sec for j, sec in enumerate(like.layers)
                                              if j not in redo], [], [])
        return got

    def _cut(self, part, heights: list[float]) -> list[CrossSection]:
        self.sliced += len(heights)
        return [part.slice(z) for z in heights]

    def _key_of(self, layers: list[CrossSection], like: _Key | None = None,
                same: set[int] = frozenset()) -> _Key:
        """The slice key of ``layers``: each layer's regions and whether each rests on the
        layer below, taken from ``like`` for the layers in ``same`` (the same sections;
        the support too when the layer below is the same as well)."""
        comps, own = [], []
        below = None
        for j, sec in enumerate(layers):
            if j in same:
                cs = like.comps[j]
            else:
                cs = ([c for c in sec.decompose() if c.area() > AREA_TOL]
                      if not sec.is_empty() else [])
            if j in same and (j == 0 or j - 1 in same):
                own.append(like.own[j])
            else:
                own.append([below is not None and self._rests(c, below) for c in cs])
            comps.append(cs)
            below = sec if not sec.is_empty() else None
        return _Key(layers, comps, own)

    def _rests(self, comp: CrossSection, below: CrossSection) -> bool:
        """Whether ``comp`` rests on ``below`` within the overhang angle: it overlaps the
        region below grown by h tan(45) (the plain overlap first: it settles most regions
        without the costlier offset)."""
        got = self._belows.get(id(below))
        if got is None or got[0] is not below:
            got = self._belows[id(below)] = [below, _parts(below), None]
        box = tuple(comp.bounds())
        if _surely_overlaps(comp.area(), box, got[1]) or _overlap(comp, got[1], box) > AREA_TOL:
            return True
        if got[2] is None:
            got[2] = _parts(below.offset(self.grow, JoinType.Miter, 2.0))
        return (_surely_overlaps(comp.area(), box, got[2])
                or _overlap(comp, got[2], box) > AREA_TOL)

    def place(self, i: int) -> np.ndarray:
        """2x3 affine from body i's local xy to the world's."""
        return np.concatenate([self.rot2[i], self.t2[i][:, None]], axis=1)

    def relative(self, i: int, js: np.ndarray) -> np.ndarray:
        """(len(js), 2, 3) affines from each body j's local xy into body i's local xy."""
        ri = self.rot2[i].T  # rotations and reflections: the inverse is the transpose
        rot = np.einsum("ab,nbc->nac", ri, self.rot2[js])
        tr = (self.t2[js] - self.t2[i]) @ ri.T
        return np.ascontiguousarray(np.concatenate([rot, tr[:, :, None]], axis=2))


def _parts(sec: CrossSection) -> list[tuple[CrossSection, tuple, float]]:
    """The connected regions of ``sec`` (disjoint) with their bounds and areas."""
    return [(c, tuple(c.bounds()), c.area()) for c in sec.decompose()]


def _overlap(comp: CrossSection, parts: list, box: tuple) -> float:
    """Area of ``comp`` inside the section of ``parts`` (its disjoint regions, :func:`_parts`):
    summed over the regions whose bounds meet ``box`` (comp's; the others miss it)."""
    x0, y0, x1, y1 = box
    return sum((comp ^ c).area() for c, (a0, b0, a1, b1), _ in parts
               if a0 <= x1 and x0 <= a1 and b0 <= y1 and y0 <= b1)


SURE_MARGIN = 1e-2
"""mm^2: how far above AREA_TOL a lower bound on an overlap must be to settle it without the
boolean (a CrossSection area is off by far less: 1e-8 mm per mm of outline)."""


def _surely_overlaps(area: float, box: tuple, parts: list) -> bool:
    """Whether a region of area ``area`` and bounds ``box`` surely overlaps the section of
    ``parts`` (:func:`_parts`) by more than AREA_TOL, from areas and bounds alone: inside the
    common box I of the region's box and a part's box B, the region covers at least its area
    less its box outside I, the part likewise, so they share at least
    area + a - |box| - |B| + |I|. Settles a region standing on the same outline one layer
    down (a prism's next slice, a knuckle's, a panel's under its digits) without a boolean;
    False says nothing."""
    x0, y0, x1, y1 = box
    need = AREA_TOL + SURE_MARGIN
    own = area - (x1 - x0) * (y1 - y0)
    for _, (a0, b0, a1, b1), a in parts:
        w, h = min(x1, a1) - max(x0, a0), min(y1, b1) - max(y0, b0)
        if w > 0 and h > 0 and own + a - (a1 - a0) * (b1 - b0) + w * h > need:
            return True
    return False


def _rel_key(rel: np.ndarray) -> tuple:
    return tuple(np.round(rel, 6).ravel().tolist())


def _feature(asm: Assembly, comp: CrossSection) -> str:
    """What an island is part of, from where it lies in the body's local frame."""
    x0, y0, x1, y1 = comp.bounds()
    s = asm.template.edge
    inside = x0 >= -1e-6 and y0 >= -1e-6 and x1 <= s + 1e-6 and y1 <= s + 1e-6
    return "panel" if inside else "knuckle"


def find_islands(asm: Assembly, progress: Progress = SILENT) -> tuple[list[Island], dict]:
    """Every island of the stacked state at the template's layer height, and work counters.

    Cost: one slice per (part, facing, phase) key and layer, CrossSection booleans per distinct
    pair configuration of bodies within 3 layers of each other, and per island a scan down for
    the air under it (at most AIR_SCAN_BODIES bodies). Islands are listed by (layer, body).
    """
    h = layer_height(asm)
    bodies, tr = asm.printed()
    sl = _Slicer(asm, h, bodies, tr)
    nb = len(bodies)
    with progress.step("printable slices", total=nb) as advance:
        for i in range(nb):
            sl.key(i)
            if i % 64 == 63:
                advance(64)
    # candidates: regions that do not rest on their own layer below (the bed comes last: the
    # list depends on the slice key alone, so congruent bodies share the pair cache)
    cand: dict[int, list[tuple[int, int]]] = {}
    for i in range(nb):
        k = sl.key(i)
        for j, flags in enumerate(k.own):
            for c, ok in enumerate(flags):
                if not ok:
                    cand.setdefault(i, []).append((j, c))
    # support from other material (any body, L-1 .. L-1-EMPTY_LAYERS), per pair configuration
    reach = (EMPTY_LAYERS + 1) * h + 1e-6
    pairs = candidate_pairs(sl.boxes, reach)
    supported: set[tuple[int, int, int]] = set()
    pair_cache: dict[tuple, frozenset] = {}
    evaluated = 0
    below = {i: [] for i in cand}
    for a, b in pairs.tolist():
        if a in cand:
            below[a].append(b)
        if b in cand:
            below[b].append(a)
    for i in cand:
        below[i].append(i)  # its own layers L-2, L-3 (a bridge over its own hole)
    with progress.step("printable support", total=len(cand)) as advance:
        for i, regions in cand.items():
            ki = sl.key(i)
            js = np.array(below[i], np.int64)
            rels = sl.relative(i, js)
            for j2, rel in zip(js.tolist(), rels, strict=True):
                off = int(sl.first[j2] - sl.first[i])
                ck = (sl.keys[i], sl.keys[j2], off, i == j2, _rel_key(rel))
                got = pair_cache.get(ck)
                if got is None:
                    evaluated += 1
                    got = _supports(ki, sl.key(j2), rel, off, regions, own=(i == j2))
                    pair_cache[ck] = got
                supported.update((i, j, c) for j, c in got)
            advance(1)
    air_cache: dict[tuple, int | bool] = {}
    islands = []
    with progress.step("printable islands"):
        for i, regions in sorted(cand.items()):
            ki = sl.key(i)
            for j, c in regions:
                if (i, j, c) in supported or sl.first[i] + j == 0:  # other material, the bed
                    continue
                comp = ki.comps[j][c]
                layer = int(sl.first[i] + j)
                air, air_min = _air(sl, i, j, c, air_cache)
                islands.append(Island(i, layer, layer * h, float(comp.area()), air, air_min,
                                      "closure" if bodies[i].kind == "closure"
                                      else _feature(asm, comp)))
    islands.sort(key=lambda s: (s.layer, s.body))
    work = {"distinct_slice_keys": len(sl.cache),
            "slices": int(sum(len(k.layers) for k in sl.cache.values())),
            "sliced": sl.sliced,
            "candidate_regions": int(sum(len(r) for r in cand.values())),
            "distinct_pair_configurations": evaluated,
            "layers": int((sl.first + sl.count).max()) if nb else 0}
    return islands, work


def _supports(ki: _Key, kj: _Key, rel: np.ndarray, off: int, regions, own: bool) -> frozenset:
    """Which candidate regions (j, c) of body i rest on body j's material 1..1+EMPTY_LAYERS
    layers below them. ``rel`` maps j's local xy into i's; ``off`` = first layer of j minus
    first layer of i. For i itself (``own``) only layers 2.. below count (1 is the overhang)."""
    out = []
    placed: dict[int, tuple] = {}  # body j's layer lj in i's frame: (box, area) as one part
    for j, c in regions:
        comp = ki.comps[j][c]
        area, box = comp.area(), tuple(comp.bounds())
        for d in range(2 if own else 1, EMPTY_LAYERS + 2):
            lj = j - d - off  # index into body j's layers
            if not 0 <= lj < len(kj.layers) or kj.layers[lj].is_empty():
                continue
            if lj not in placed:
                placed[lj] = (None, _placed_box(kj.layers[lj].bounds(), rel),
                              kj.layers[lj].area() * abs(np.linalg.det(rel[:, :2])))
            if (_surely_overlaps(area, box, [placed[lj]])
                    or (comp ^ kj.layers[lj].transform(rel)).area() > AREA_TOL):
                out.append((j, c))
                break
    return frozenset(out)


def _placed_box(bounds, rel: np.ndarray) -> tuple:
    """The bounds (x0, y0, x1, y1) of the box ``bounds`` mapped by the 2x3 affine ``rel``
    (they hold what the box held)."""
    x0, y0, x1, y1 = bounds
    corners = np.array([[x0, y0], [x1, y0], [x0, y1], [x1, y1]]) @ rel[:, :2].T + rel[:, 2]
    lo, hi = corners.min(axis=0), corners.max(axis=0)
    return (float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1]))


def _air(sl: _Slicer, i: int, j: int, c: int, cache: dict) -> tuple[float | None, float]:
    """(air, lower bound): mm from the bottom of body i's region (j, c) down to the nearest
    material under it (or the bed); (None, bound) when AIR_SCAN_BODIES bodies did not settle
    it. Bodies are looked at from the highest down; whether (and in which of its layers) a
    body lies under the region is cached per congruent configuration (``cache``)."""
    h = sl.h
    ki = sl.key(i)
    comp = ki.comps[j][c]
    layer = int(sl.first[i] + j)
    x0, y0, x1, y1 = comp.transform(sl.place(i)).bounds()
    bx = sl.boxes
    zbot = sl.z0 + layer * h
    sel = np.flatnonzero((bx[:, 0] < x1) & (bx[:, 3] > x0) & (bx[:, 1] < y1) & (bx[:, 4] > y0)
                         & (bx[:, 2] < zbot))
    tops = np.minimum(sl.first[sel] + sl.count[sel] - 1, layer - 1)
    order = np.lexsort((sel, -tops))
    sel, tops = sel[order], tops[order]
    rels = sl.relative(i, sel)
    best = -1  # highest layer with material under the region (-1: the bed)
    for n, (b, top) in enumerate(zip(sel.tolist(), tops.tolist(), strict=True)):
        if top <= best:
            break
        if n >= AIR_SCAN_BODIES:
            return None, (layer - 1 - top) * h
        first = int(sl.first[b])
        rk = _rel_key(rels[n])
        # under the region at all (its footprint; the height does not matter), then where
        sk = (sl.keys[i], j, c, sl.keys[b], rk)
        under = cache.get(sk)
        if under is None:
            under = (comp ^ sl.key(b).shadow.transform(rels[n])).area() > AREA_TOL
            cache[sk] = under
        if not under:
            continue
        ck = (sl.keys[i], j, c, sl.keys[b], first - layer, rk)
        hit = cache.get(ck)
        if hit is None:
            hit = _highest_under(comp, sl.key(b), rels[n], top - first)
            cache[ck] = hit
        if hit >= 0:
            best = max(best, first + hit)
    air = (layer - 1 - best) * h
    return air, air


def _highest_under(comp: CrossSection, kb: _Key, rel: np.ndarray, top: int) -> int:
    """The highest of body b's layers 0..top whose material lies under ``comp`` (-1: none)."""
    for lb in range(min(top, len(kb.layers) - 1), -1, -1):
        sec = kb.layers[lb]
        if not sec.is_empty() and (comp ^ sec.transform(rel)).area() > AREA_TOL:
            return lb
    return -1


def check_printable(asm: Assembly, progress: Progress = SILENT) -> CheckResult:
    """The printable check (see the module doc): islands of the stacked state, their bodies,
    area and air; failed on any island for FDM templates, a finding for powder-bed ones.
    Cost: see :func:`find_islands`."""
    t0 = time.perf_counter()
    islands, work = find_islands(asm, progress)
    names = [b.name for b in asm.printed()[0]]
    process = str(asm.template.fields.get("template", {}).get("process", "FDM"))
    fdm = not asm.template.powder_bed
    by_feature: dict[str, int] = {}
    for s in islands:
        by_feature[s.feature] = by_feature.get(s.feature, 0) + 1
    airs = [s.air_mm if s.air_mm is not None else s.air_min_mm for s in islands]
    worst = []
    ranked = sorted(islands, key=lambda s: (-(s.air_mm if s.air_mm is not None
                                              else s.air_min_mm), s.layer, s.body))
    for s in ranked[:20]:
        air = f"{s.air_mm:.3g} mm" if s.air_mm is not None else f"more than {s.air_min_mm:.3g} mm"
        worst.append(f"{names[s.body]} ({s.feature}): {s.area_mm2:.3g} mm^2 floating "
                     f"at z = {s.z_mm:.4g} mm over {air} of air")
    listed = [{"body": names[s.body], "feature": s.feature, "z_mm": s.z_mm,
               "area_mm2": s.area_mm2, "air_mm": s.air_mm, "air_at_least_mm": s.air_min_mm}
              for s in ranked[:LISTED]]
    measured = {
        "layer_height_mm": layer_height(asm), "process": process,
        "islands": len(islands), "island_bodies": len({s.body for s in islands}),
        "islands_by_feature": dict(sorted(by_feature.items())),
        "island_area_max_mm2": max((s.area_mm2 for s in islands), default=0.0),
        "air_max_mm": max(airs, default=0.0),
        "island_list": {"most_air_first": listed, "of": len(islands)},  # a dict: not in line()
        **work,
    }
    return CheckResult("printable", not islands, measured, worst, fails=fdm,
                       seconds=time.perf_counter() - t0)
