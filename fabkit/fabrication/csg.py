"""One description of every part: a small constructive solid geometry (CSG) tree.

Every part kind (panel kinds, the hinge's bodies, coupon bodies) is described ONCE as a tree of
frozen dataclasses -- boxes, prisms (a polygon extruded along its local z), rigid placements,
unions and differences. One evaluator turns a description into a solid: :func:`to_manifold`
(manifold3d meshes: checks, STL, 3MF); the STEP B-rep is read off that mesh
(:func:`fabkit.fabrication.brep.brep_from_mesh`: its planar regions as faces), so the STEP
solid and the checked mesh are the same solid (read back and compared in
tests/test_geometry_once.py); writers only serialise.

Descriptions are hashable (frozen, tuples only), so they are also the natural cache key.
Features are nodes of a part's description: the debossed panel number, for example, is
``Difference(panel, (seven_segment(...),))`` (a seven-segment font made of boxes, so labels
need no font file and are the same solid on every machine).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from manifold3d import CrossSection, Manifold, OpType

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class Box:
    """Axis-aligned box [lo, hi]."""

    lo: Vec3
    hi: Vec3


@dataclass(frozen=True)
class Prism:
    """The simple polygon ``outline`` (counter-clockwise (u, v) points) in the plane w = z0,
    extruded along +w to w = z1."""

    outline: tuple[tuple[float, float], ...]
    z0: float
    z1: float


@dataclass(frozen=True)
class Moved:
    """``node`` placed by the rigid transform ``matrix`` (3x4, row-major, 12 floats)."""

    node: Node
    matrix: tuple[float, ...]


@dataclass(frozen=True)
class Union:
    """Union of ``parts``."""

    parts: tuple[Node, ...]


@dataclass(frozen=True)
class Difference:
    """``base`` minus the union of ``cuts``."""

    base: Node
    cuts: tuple[Node, ...]


Node = Box | Prism | Moved | Union | Difference


def _f(x) -> float:
    # round to 1e-9 mm so equal geometry gives equal (hashable) descriptions
    return round(float(x), 9) + 0.0


def box(lo, hi) -> Box:
    """Box [lo, hi] (three coordinates each)."""
    return Box(tuple(_f(v) for v in lo), tuple(_f(v) for v in hi))


def moved(node: Node, m) -> Moved:
    """``node`` placed by the 4x4 (or 3x4) rigid transform ``m``."""
    a = np.asarray(m, dtype=float)[:3, :4]
    return Moved(node, tuple(_f(v) for v in a.ravel()))


def union(*parts: Node) -> Node:
    """Union of ``parts`` (one part stays itself)."""
    return parts[0] if len(parts) == 1 else Union(tuple(parts))


def difference(base: Node, *cuts: Node) -> Node:
    """``base`` minus ``cuts`` (no cuts: ``base``)."""
    return Difference(base, tuple(cuts)) if cuts else base


def regular_polygon(r: float, segments: int, circumscribed: bool = False) -> tuple:
    """Vertices at angles 2 pi i / n of a regular n-gon inscribed in the circle of radius r
    (or circumscribed about it: every edge tangent to the circle)."""
    rr = r / math.cos(math.pi / segments) if circumscribed else r
    return tuple((_f(rr * math.cos(2 * math.pi * i / segments)),
                  _f(rr * math.sin(2 * math.pi * i / segments))) for i in range(segments))


def clip_outline(outline, v_min: float | None = None, v_max: float | None = None) -> tuple:
    """The convex polygon ``outline`` cut to v_min <= v <= v_max (Sutherland-Hodgman)."""
    pts = [tuple(map(float, p)) for p in outline]
    for bound, keep in ((v_min, lambda v, b: v >= b), (v_max, lambda v, b: v <= b)):
        if bound is None or not pts:
            continue
        out = []
        for k, cur in enumerate(pts):
            prev = pts[k - 1]
            if keep(cur[1], bound) != keep(prev[1], bound):
                f = (bound - prev[1]) / (cur[1] - prev[1])
                out.append((prev[0] + f * (cur[0] - prev[0]), bound))
            if keep(cur[1], bound):
                out.append(cur)
        pts = out
    return tuple((_f(u), _f(v)) for u, v in pts)


def clip_halfplane(outline, a: float, b: float, c: float) -> tuple:
    """The convex polygon ``outline`` cut to the half-plane a u + b v <= c (Sutherland-Hodgman)."""
    pts = [tuple(map(float, p)) for p in outline]
    out = []
    for k, cur in enumerate(pts):
        prev = pts[k - 1]
        dc, dp = a * cur[0] + b * cur[1] - c, a * prev[0] + b * prev[1] - c
        if (dc <= 0) != (dp <= 0):
            f = dp / (dp - dc)
            out.append((prev[0] + f * (cur[0] - prev[0]), prev[1] + f * (cur[1] - prev[1])))
        if dc <= 0:
            out.append(cur)
    return tuple((_f(u), _f(v)) for u, v in out)


def prism_x(outline, x0: float, x1: float, y: float, z: float) -> Moved:
    """A prism along +x from x0 to x1 whose outline (u, v) is drawn in the (y, z) plane around
    (y, z): u along +y, v along +z."""
    m = np.array([[0.0, 0, 1, x0], [1, 0, 0, y], [0, 1, 0, z]])
    return moved(Prism(tuple(outline), 0.0, _f(x1 - x0)), m)


def cylinder_x(x0: float, x1: float, r: float, y: float, z: float, segments: int,
               circumscribed: bool = False) -> Moved:
    """Cylinder of radius r along +x from x0 to x1 through (y, z), as an n-gon prism
    (inscribed in the circle, or circumscribed about it)."""
    return prism_x(regular_polygon(r, segments, circumscribed), x0, x1, y, z)


def rotation_z(degrees: float, about=(0.0, 0.0)) -> np.ndarray:
    """4x4 rotation by ``degrees`` about the vertical line through ``about``."""
    c, s = math.cos(math.radians(degrees)), math.sin(math.radians(degrees))
    m = np.eye(4)
    m[:2, :2] = [[c, -s], [s, c]]
    m[:2, 3] = np.asarray(about, float) - m[:2, :2] @ np.asarray(about, float)
    return m


# --- part labels: a seven-segment font as boxes (issue 11.4) ----------------------------------
SEGMENTS = {"0": "abcdef", "1": "bc", "2": "abdeg", "3": "abcdg", "4": "bcfg", "5": "acdfg",
            "6": "acdefg", "7": "abc", "8": "abcdefg", "9": "abcdfg"}
"""Lit segments of each digit: a top, b upper right, c lower right, d bottom, e lower left,
f upper left, g middle (the usual seven-segment letters)."""

GLYPH_WIDTH = 0.55
"""Digit width / glyph height (at least 3 strokes wide: see :func:`glyph_metrics`)."""
GLYPH_SPACING = 0.25
"""Space between two digits / glyph height (at least one stroke)."""


def glyph_metrics(height: float, stroke: float) -> tuple[float, float]:
    """(digit width, spacing) of the seven-segment font at glyph ``height`` and ``stroke``:
    GLYPH_WIDTH / GLYPH_SPACING times the height, but at least 3 strokes wide (a counter one
    stroke wide between the two verticals) and one stroke apart (a wall one stroke wide
    between two digits)."""
    return max(GLYPH_WIDTH * height, 3 * stroke), max(GLYPH_SPACING * height, stroke)


def text_width(digits: int, height: float, stroke: float) -> float:
    """Width of a number of ``digits`` digits in the font. Cost: O(1)."""
    w, sp = glyph_metrics(height, stroke)
    return digits * w + (digits - 1) * sp


def quarter_turn(lo: tuple[float, float], hi: tuple[float, float], turn: int,
                 about: tuple[float, float]) -> tuple[tuple[float, float], tuple[float, float]]:
    """The rectangle [lo, hi] (x, y) turned by ``turn`` quarter turns counter-clockwise about
    ``about``: (lo, hi) of the turned rectangle, exact (coordinates swapped and mirrored, no
    sines). Cost: O(1)."""
    cx, cy = about
    (x0, y0), (x1, y1) = lo, hi
    for _ in range(turn % 4):  # (x, y) -> (cx - (y - cy), cy + (x - cx))
        x0, y0, x1, y1 = cx - (y1 - cy), cy + (x0 - cx), cx - (y0 - cy), cy + (x1 - cx)
    return (x0, y0), (x1, y1)


def segment_rects(text: str, height: float, stroke: float, origin: tuple[float, float],
                  mirrored: bool = False, turn: int = 0,
                  about: tuple[float, float] = (0.0, 0.0)
                  ) -> list[tuple[tuple[float, float], tuple[float, float]]]:
    """The footprints ((x0, y0), (x1, y1)) of the lit segments of the digits ``text`` in the
    font (:data:`SEGMENTS`, :func:`glyph_metrics`), one per segment in text order, the text's
    box starting at ``origin`` (its lower-left corner), glyphs ``height`` tall with strokes
    ``stroke`` wide; ``mirrored`` and ``turn`` (about ``about``) as in :func:`seven_segment`,
    whose boxes stand on exactly these rectangles. Their union is the whole drawing, so a
    distance to it is the least distance to one of them. Cost: O(len(text))."""
    w, sp = glyph_metrics(height, stroke)
    h, k = height, stroke
    total = text_width(len(text), h, k)
    # (x0, y0, x1, y1) of each segment within a glyph w wide and h tall; the verticals
    # overlap the bars they meet (the union is one groove, no slivers)
    rects = {"a": (0, h - k, w, h), "d": (0, 0, w, k), "g": (0, (h - k) / 2, w, (h + k) / 2),
             "f": (0, (h - k) / 2, k, h), "e": (0, 0, k, (h + k) / 2),
             "b": (w - k, (h - k) / 2, w, h), "c": (w - k, 0, w, (h + k) / 2)}
    out = []
    for i, ch in enumerate(text):
        if ch not in SEGMENTS:
            raise ValueError(f"label {text!r}: only digits have glyphs")
        gx = i * (w + sp)
        for seg in SEGMENTS[ch]:
            x0, y0, x1, y1 = rects[seg]
            x0, x1 = gx + x0, gx + x1
            if mirrored:
                x0, x1 = total - x1, total - x0
            out.append(quarter_turn((origin[0] + x0, origin[1] + y0),
                                    (origin[0] + x1, origin[1] + y1), turn, about))
    return out


def seven_segment(text: str, height: float, stroke: float, origin: tuple[float, float],
                  z0: float, z1: float, mirrored: bool = False, turn: int = 0,
                  about: tuple[float, float] = (0.0, 0.0)) -> Node:
    """The digits ``text`` as the union of their segments (boxes over z0..z1 on
    :func:`segment_rects`), the text's box starting at ``origin`` (its lower-left corner in
    (x, y)), glyphs ``height`` tall with strokes ``stroke`` wide. ``mirrored``: mirror image
    in x about the text box's middle (it then reads correctly from -z, e.g. debossed into a
    face that looks down). ``turn``: the whole text then turned by that many quarter turns
    counter-clockwise about ``about`` (:func:`quarter_turn`; still boxes). Deterministic
    geometry (no font file): the same boxes on every machine, for meshes and STEP alike.
    Cost: O(len(text))."""
    return union(*(box((*lo, z0), (*hi, z1)) for lo, hi in
                   segment_rects(text, height, stroke, origin, mirrored, turn, about)))


def node_bounds(node: Node) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi) of a box that holds the solid of ``node`` (exact for boxes, prisms and their
    rigid placements and unions; a difference: its base's). Cost: O(nodes)."""
    if isinstance(node, Box):
        return np.asarray(node.lo, float), np.asarray(node.hi, float)
    if isinstance(node, Prism):
        uv = np.asarray(node.outline, float)
        return (np.array([*uv.min(axis=0), node.z0]), np.array([*uv.max(axis=0), node.z1]))
    if isinstance(node, Moved):
        lo, hi = node_bounds(node.node)
        m = np.asarray(node.matrix, float).reshape(3, 4)
        corners = np.array([[(hi if i >> a & 1 else lo)[a] for a in range(3)] for i in range(8)])
        w = corners @ m[:, :3].T + m[:, 3]
        return w.min(axis=0), w.max(axis=0)
    if isinstance(node, Union):
        boxes = [node_bounds(p) for p in node.parts]
        return (np.min([b[0] for b in boxes], axis=0), np.max([b[1] for b in boxes], axis=0))
    if isinstance(node, Difference):
        return node_bounds(node.base)
    raise TypeError(f"not a CSG node: {type(node).__name__}")


def pruned(node: Node, lo, hi) -> Node | None:
    """``node`` without the pieces whose boxes (:func:`node_bounds`) miss the box [lo, hi]:
    a description whose solid is the same inside that box (a union's part or a difference's
    cut that misses it changes nothing there), or None when nothing of ``node`` meets it.
    Cost: O(nodes)."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    if isinstance(node, (Box, Prism)):
        a, b = node_bounds(node)
        return node if (a <= hi).all() and (b >= lo).all() else None
    if isinstance(node, Moved):
        a, b = node_bounds(node)
        if not ((a <= hi).all() and (b >= lo).all()):
            return None
        m = np.eye(4)
        m[:3] = np.asarray(node.matrix, float).reshape(3, 4)
        inv = np.linalg.inv(m)
        corners = np.array([[(hi if i >> k & 1 else lo)[k] for k in range(3)] for i in range(8)])
        w = corners @ inv[:3, :3].T + inv[:3, 3]
        inner = pruned(node.node, w.min(axis=0) - 1e-9, w.max(axis=0) + 1e-9)
        if inner is None:
            return None
        return node if inner is node.node else Moved(inner, node.matrix)
    if isinstance(node, Union):
        parts = [q for q in (pruned(p, lo, hi) for p in node.parts) if q is not None]
        return None if not parts else parts[0] if len(parts) == 1 else Union(tuple(parts))
    if isinstance(node, Difference):
        base = pruned(node.base, lo, hi)
        if base is None:
            return None
        cuts = [q for q in (pruned(c, lo, hi) for c in node.cuts) if q is not None]
        return Difference(base, tuple(cuts)) if cuts else base
    raise TypeError(f"not a CSG node: {type(node).__name__}")


# --- evaluator 1: manifold3d ---------------------------------------------------------------
def to_manifold(node: Node, cache: dict | None = None) -> Manifold:
    """The manifold3d solid of ``node``. Cost: one batched boolean per Union/Difference; with
    a ``cache`` (description -> solid, kept by the caller) a Union or Difference met before
    is not evaluated again (descriptions are hashable: equal trees, one solid)."""
    if cache is not None and isinstance(node, (Union, Difference)):
        got = cache.get(node)
        if got is None:
            got = cache[node] = _evaluate(node, cache)
        return got
    return _evaluate(node, cache)


def _flat_union(node: Union) -> Manifold | None:
    """A union of boxes that share one z range (the digits of a label) as the 2D union of
    their rectangles extruded over that range: the same solid, at a fraction of the cost of
    a 3D union of boxes (issue 9.6: one per numbered panel); None for any other union."""
    parts = node.parts
    if not all(isinstance(p, Box) for p in parts):
        return None
    z0, z1 = parts[0].lo[2], parts[0].hi[2]
    if any(p.lo[2] != z0 or p.hi[2] != z1 for p in parts) or not z1 > z0:
        return None
    rects = [CrossSection.square((p.hi[0] - p.lo[0], p.hi[1] - p.lo[1])).translate(
        (p.lo[0], p.lo[1])) for p in parts]
    return Manifold.extrude(CrossSection.batch_boolean(rects, OpType.Add), z1 - z0).translate(
        (0.0, 0.0, z0))


def _evaluate(node: Node, cache: dict | None) -> Manifold:
    if isinstance(node, Box):
        lo, hi = np.asarray(node.lo), np.asarray(node.hi)
        return Manifold.cube(tuple((hi - lo).tolist())).translate(tuple(lo.tolist()))
    if isinstance(node, Prism):
        cs = CrossSection([list(node.outline)])
        return Manifold.extrude(cs, node.z1 - node.z0).translate((0.0, 0.0, node.z0))
    if isinstance(node, Moved):
        m = np.asarray(node.matrix, dtype=float).reshape(3, 4)
        return to_manifold(node.node, cache).transform(np.ascontiguousarray(m))
    if isinstance(node, Union):
        flat = _flat_union(node)
        if flat is not None:
            return flat
        return Manifold.batch_boolean([to_manifold(p, cache) for p in node.parts], OpType.Add)
    if isinstance(node, Difference):
        cut = Manifold.batch_boolean([to_manifold(c, cache) for c in node.cuts], OpType.Add)
        return to_manifold(node.base, cache) - cut
    raise TypeError(f"not a CSG node: {type(node).__name__}")


__all__ = ["SEGMENTS", "Box", "Difference", "Moved", "Node", "Prism", "Union", "box",
           "clip_halfplane", "clip_outline", "cylinder_x", "difference", "glyph_metrics", "moved",
           "node_bounds", "pruned", "quarter_turn", "prism_x", "regular_polygon", "rotation_z",
           "segment_rects", "seven_segment", "text_width", "to_manifold", "union"]
