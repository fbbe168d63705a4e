"""Clearance coupon: the template's hinge at a range of clearances, on one printable strip.

One base strip carries n samples along its front edge; each sample is the product's hinge in
its side-fold (bridge) position -- tabs from the leaves' top faces to an axis g/2 above them and
e beyond each leaf, knuckles cut flat at the tab, the pin one body with the flap's (inner)
knuckles, turning in the strip's bore that the end knuckles close (fabrication.parts) -- with
radial and axial clearance both set to that sample's value. Each flap carries its clearance in
hundredths of a millimetre as embossed digits in the panel numbers' seven-segment font
(csg.seven_segment, :func:`embossed`), at least 5 strokes tall, a millimetre (or
Template.min_wall) from the flap's sides: at small-panel hinge scale (issue 11.3, knuckles
scaled to 17-30 mm panels) a hinge is 4.6-7 mm long, shorter than two such digits with their
walls (7.8 mm), and the flap is then that wide, its hinge centred under it. The sample at the
template's own value has a notch in the strip in front of it.

With ``hinge.closures`` on, the coupon also carries the closure fit test: a plate with the
product's socket at a range of closure clearances and the product's clip (closure_gauge).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from manifold3d import Manifold

from fabkit.errors import InputError
from fabkit.fabrication.csg import (
    Node,
    box,
    clip_outline,
    cylinder_x,
    difference,
    prism_x,
    regular_polygon,
    seven_segment,
    text_width,
    to_manifold,
    union,
)
from fabkit.fabrication.parts import SEAM, inner_knuckle_outline
from fabkit.fabrication.template import Template


@dataclass
class CouponBody:
    """One coupon body: its name and its one description (``solid`` is its mesh)."""

    name: str
    node: Node
    solid: Manifold = field(init=False, repr=False)

    def __post_init__(self) -> None:
        self.solid = to_manifold(self.node)


def embossed(text: str, x0: float, y0: float, z0: float, room: float, stroke: float,
             height: float = 6.0, relief: float = 0.6) -> Node:
    """The digits ``text`` standing ``relief`` mm on the face z = z0, the text box's lower-left
    corner at (x0, y0): the panel numbers' font (csg.seven_segment, strokes ``stroke`` wide),
    glyphs ``height`` tall, or the tallest that fit ``room`` mm of width (the font's width
    grows with the height, not in proportion below 5.5 strokes: csg.glyph_metrics), but at
    least 5 strokes (:func:`digits_width`: the room a caller must give). Cost: O(len(text))."""
    n = len(text)
    if text_width(n, height, stroke) > room:
        lo, hi = 5 * stroke, height  # the tallest height whose text fits (bisection)
        for _ in range(50):
            mid = (lo + hi) / 2
            lo, hi = (mid, hi) if text_width(n, mid, stroke) <= room else (lo, mid)
        height = lo
    return seven_segment(text, height, stroke, (x0, y0), z0, z0 + relief)


def digits_width(digits: int, stroke: float) -> float:
    """The least width (mm) of ``digits`` embossed digits (:func:`embossed`: 5 strokes tall,
    the least glyph that keeps an 8's counters). Cost: O(1)."""
    return text_width(digits, 5 * stroke, stroke)


def clearances(tpl: Template, count: int = 7, step: float = 0.05) -> list[float]:
    """count clearances centred on the template's radial clearance, spaced step, all > 0."""
    c = tpl.radial_clearance
    vals = [round(c + (i - count // 2) * step, 4) for i in range(count)]
    vals = [v for v in vals if v > 0.0]
    if not vals:
        raise InputError("--step: every clearance of the coupon would be <= 0; use a smaller step")
    return vals


def build_coupon(tpl: Template, values: list[float], depth: float = 16.0) -> list[CouponBody]:
    """The strip and one flap (its pin fused to its knuckles) per clearance in ``values`` (mm).
    Cost: O(n) booleans."""
    t, g, e = tpl.thickness, tpl.gap, tpl.offset
    rp, nseg, n = tpl.pin_radius, tpl.segments, tpl.knuckles
    kl, cap = tpl.knuckle_length, tpl.cap_length
    wall = float(tpl.get("hinge.wall"))
    rk = max(tpl.knuckle_radius, rp + max(values) + wall)
    h = t + g / 2
    at = min(t, rk - g / 2 - 0.4)
    # knuckles cut flat where the tab starts, keeping the wall under the widest bore
    cut = min(t - at, h - rp - max(values) - wall)
    outline = clip_outline(regular_polygon(rk, nseg), v_min=cut - h)
    inner = inner_knuckle_outline(rk, rp, cut - h, "front", nseg)
    ov = 2.0
    margin = 3.0
    edge_wall = max(1.0, tpl.min_wall)  # digits to the flap's sides
    x = margin
    strip_adds, strip_bores = [], []
    bodies: list[CouponBody] = []
    notch_x = None
    for c in values:
        length = 2 * (cap + c) + n * kl + (n - 1) * c
        label = f"{round(c * 100):02d}"
        # the flap holds its digits: at small-panel hinge scale (issue 11.3) a hinge is
        # 4.6-7 mm long, shorter than two digits (5.8 mm at 5 strokes) and their walls, so the
        # flap is then wider than its hinge, the hinge centred under it (beyond the hinge the
        # flap starts e from the axis, as over it, and sweeps clear of the strip)
        span = max(length, digits_width(len(label), tpl.label_stroke) + 2 * edge_wall)
        xh = x + (span - length) / 2  # the hinge's start
        flap_adds = []
        k0 = xh + cap + c
        for k in range(n):
            l0, l1 = k0 + k * (kl + c), k0 + k * (kl + c) + kl
            # the end knuckles close the bore (as on the product's hinge: parts.PartBuilder)
            l0, l1 = (xh if k == 0 else l0), (xh + length if k == n - 1 else l1)
            if k % 2 == 0:
                strip_adds += [prism_x(outline, l0, l1, 0.0, h),
                               box((l0, -e - ov, cut - SEAM), (l1, 0.0, t))]
            else:
                flap_adds += [prism_x(inner, l0, l1, 0.0, h),
                              box((l0, 0.0, cut - SEAM), (l1, e + ov, t))]
        strip_bores.append(cylinder_x(xh + cap, xh + length - cap, rp + c, 0.0, h, nseg,
                                      circumscribed=True))
        pin = cylinder_x(xh + cap + c, xh + length - cap - c, rp, 0.0, h, nseg)
        flap = box((x, e, 0.0), (x + span, e + depth, t))
        digits = embossed(label, x + edge_wall, e + depth - 8.0, t, span - 2 * edge_wall,
                          tpl.label_stroke)
        bodies.append(CouponBody(f"flap-c{label}", union(flap, *flap_adds, pin, digits)))
        if abs(c - tpl.radial_clearance) < 1e-9:
            notch_x = xh + length / 2
        x += span + margin
    strip = box((0.0, -e - depth, 0.0), (x, -e, t))
    cuts = list(strip_bores)
    if notch_x is not None:
        cuts.append(box((notch_x - 1.0, -e - depth - 1, t - 1.0), (notch_x + 1.0, -e - depth + 3,
                                                                   t + 1)))
    body = difference(union(strip, *strip_adds), *cuts)
    out = [CouponBody("strip", body), *bodies]
    if tpl.closures:
        out += closure_gauge(tpl, closure_clearances(tpl), -e - depth - margin)
    return out


def closure_clearances(tpl: Template, count: int = 5, step: float = 0.05) -> list[float]:
    """``count`` closure clearances ``step`` apart centred on hinge.closure_clearance, all
    > 0 and at most a quarter peg (what the template accepts)."""
    c = tpl.closure_clearance
    vals = [round(c + (i - count // 2) * step, 4) for i in range(count)]
    return [v for v in vals if 0 < v <= tpl.closure_peg / 4 + 1e-9]


def closure_gauge(tpl: Template, values: list[float], y1: float) -> list[CouponBody]:
    """The closure fit test (issue 9.4): a plate (below y = ``y1``) with one socket per
    clearance in ``values`` -- the product's socket (peg + 2 c wide, clip width + 2 c long,
    half the panel deep) opening up, its clearance in 1/100 mm embossed beside it -- and the
    product's flat-edge clip standing beside the plate (PartBuilder.clip_node, the same
    description as the build's clips): push its peg into each socket and take the clearance
    that holds. Cost: O(n) boxes, one boolean."""
    from fabkit.fabrication.csg import moved
    from fabkit.fabrication.parts import ClipKind, PartBuilder

    t = tpl.thickness
    pt, width, depth = tpl.closure_peg, tpl.closure_width, tpl.closure_depth
    room = width + 2 * max(values)
    y0 = y1 - room - 14.0
    x, slots, digits = 3.0, [], []
    for c in values:
        label = f"{round(c * 100):02d}"
        w = max(pt + 2 * c, 2 * 3.0 + 1.2)  # room for the two digits under it
        sx = x + (w - (pt + 2 * c)) / 2
        slots.append(box((sx, y1 - 3.0 - width - 2 * c, t - depth),
                         (sx + pt + 2 * c, y1 - 3.0, t + 1.0)))
        digits.append(embossed(label, x, y0 + 2.0, t, w, tpl.label_stroke))
        x += w + 3.0
    plate = difference(union(box((0.0, y0, 0.0), (x, y1, t)), *digits), *slots)
    pb = PartBuilder(tpl)
    kind = ClipKind(0, "front")
    clip = pb.clip_node(kind)
    b = pb.part(kind).bounding_box()
    place = ((1.0, 0, 0, x + 5.0 - b[0]), (0, 1.0, 0, y0 - b[1]), (0, 0, 1.0, -b[2]))
    return [CouponBody("closure-gauge", plate), CouponBody("closure-clip", moved(clip, place))]
