"""Solid parts: lightened panels with hooks and knuckles, and the one pin part of every hinge.

Every part is a manifold3d ``Manifold`` in its own local frame, built once per distinct kind
and placed by rigid transforms (kinematics.stacked_frame / unfold_frames).

Panel local frame (kinematics): vertex 0 at the origin, vertex 1 at (s, 0, 0), vertex 3 at
(0, s, 0), front towards +w; the slab is [0, s]^2 x [0, t]. Side a runs vertex a -> a + 1.
Each hinged side carries a :class:`SideSpec`: the panel's role (parent or child), the face the
axis lies beyond (front: w = t + g/2, back: w = -g/2; always e outward from the edge) and the
half of the edge the hinge occupies (1: the half towards vertex a + 1, 0: towards vertex a).
Within its half the hinge keeps the template's corner keep-out K = e + r_k + mid_gap from the
panel corner (Template.corner_keepout) and mid_gap / 2 from the edge's middle, centred in
between: in the folded state the hinges of two edges that meet at one mesh vertex can have
perpendicular axes crossing near that corner, and K keeps their pins and knuckles apart.

The hinge (the same part on every edge, whatever its stacked fold or 3D angle):
``cap | c_a | knuckle 0 | c_a | knuckle 1 | ... | knuckle N-1 | c_a | cap`` along the axis,
N odd; the parent owns the even knuckles (both ends), the child the odd ones. A knuckle is a
ring of outer radius r_k around a bore of radius r_p + c_r, carried by a hook (tab) from the
panel's face to the axis. The pin (radius r_p, end caps of radius r_k outside the knuckle
stack) is a separate body. Bores are polygons circumscribed about their circle and pins
inscribed in theirs, so the printed clearance is never below the nominal one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from manifold3d import Manifold, OpType

from fabkit.fabrication.template import Template

ROLES = ("parent", "child")


@dataclass(frozen=True)
class SideSpec:
    """What one side of a panel carries: role in its hinge, axis face, edge half."""

    role: str  # "parent" or "child"
    face: str  # "front" or "back"
    half: int  # 1: the half towards vertex a + 1; 0: towards vertex a


PanelKind = tuple  # (SideSpec | None,) * 4


def _m34(m: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(np.asarray(m, dtype=float)[:3, :4])


def box(lo, hi) -> Manifold:
    """Axis-aligned box [lo, hi]."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    return Manifold.cube(tuple(hi - lo)).translate(tuple(lo))


def cylinder_x(x0: float, x1: float, r: float, y: float, z: float, segments: int) -> Manifold:
    """Cylinder of radius r along +x from x0 to x1, axis through (y, z) (inscribed polygon)."""
    c = Manifold.cylinder(x1 - x0, r, r, segments)
    m = np.array([[0.0, 0, 1, x0], [1, 0, 0, y], [0, 1, 0, z]])
    return c.transform(m)


def side_frame(side: int, s: float) -> np.ndarray:
    """4x4 from edge coordinates (lambda along side a, n outward, w) to the panel's local frame."""
    verts = np.array([[0, 0], [s, 0], [s, s], [0, s]], dtype=float)
    a, b = verts[side], verts[(side + 1) % 4]
    d = (b - a) / s
    n = np.array([d[1], -d[0]])
    m = np.eye(4)
    m[:2, 0] = d
    m[:2, 1] = n
    m[:2, 3] = a
    return m


class PartBuilder:
    """Builds and caches the parts of one template. Cost: one boolean per new kind."""

    def __init__(self, tpl: Template) -> None:
        self.tpl = tpl
        self.s, self.t, self.g, self.e = tpl.edge, tpl.thickness, tpl.gap, tpl.offset
        self.nseg = tpl.segments
        self._kinds: dict[PanelKind, Manifold] = {}
        self._pin: Manifold | None = None
        self._pin_parts: tuple[Manifold, Manifold] | None = None

    # --- layout along an edge --------------------------------------------------------------
    def axis_height(self, face: str) -> float:
        return self.t + self.g / 2 if face == "front" else -self.g / 2

    def span_start(self, half: int) -> float:
        """lambda of the hinge's start (its first cap) on a side, for the given half: clear of
        the corner keep-out (Template.span_start)."""
        return self.tpl.span_start(half)

    def knuckle_ranges(self, half: int) -> list[tuple[float, float]]:
        tp = self.tpl
        x = self.span_start(half) + tp.cap_length + tp.axial_clearance
        out = []
        for _ in range(tp.knuckles):
            out.append((x, x + tp.knuckle_length))
            x += tp.knuckle_length + tp.axial_clearance
        return out

    def pin_local(self, side: int, spec: SideSpec) -> np.ndarray:
        """4x4 placing the canonical pin (along +x from 0) on ``side`` of a panel with ``spec``."""
        f = side_frame(side, self.s)
        d, n = f[:3, 0], f[:3, 1]
        m = np.eye(4)
        m[:3, 0], m[:3, 1], m[:3, 2] = d, n, np.cross(d, n)
        m[:3, 3] = f[:3, :3] @ np.array([self.span_start(spec.half), self.e,
                                          self.axis_height(spec.face)]) + f[:3, 3]
        return m

    # --- parts -----------------------------------------------------------------------------
    def slab(self) -> Manifold:
        s, t, tp = self.s, self.t, self.tpl
        slab = box((0, 0, 0), (s, s, t))
        if not tp.lightened:
            return slab
        fw, rw = float(tp.get("panel.frame_width")), float(tp.get("panel.rib_width"))
        pocket = box((fw, fw, -1), (s - fw, s - fw, t + 1))
        if rw > 0:
            length = s * math.sqrt(2)
            rib = box((-length / 2, -rw / 2, -2), (length / 2, rw / 2, t + 2))
            ribs = Manifold.batch_boolean(
                [rib.rotate((0, 0, 45)), rib.rotate((0, 0, -45))], OpType.Add
            ).translate((s / 2, s / 2, 0))
            pocket = pocket - ribs
        return slab - pocket

    def side_solids(self, side: int, spec: SideSpec) -> tuple[list[Manifold], Manifold]:
        """(hooks + knuckles to add, bore to subtract) of one hinged side, in the local frame."""
        tp = self.tpl
        e, t = self.e, self.t
        h = self.axis_height(spec.face)
        rk, at = tp.knuckle_radius, tp.tab_thickness
        ov = min(2.0, float(tp.get("panel.frame_width")) / 2) if tp.lightened else 2.0
        w0, w1 = (t - at, t) if spec.face == "front" else (0.0, at)
        own = 0 if spec.role == "parent" else 1
        adds = []
        for k, (l0, l1) in enumerate(self.knuckle_ranges(spec.half)):
            if k % 2 != own:
                continue
            adds.append(cylinder_x(l0, l1, rk, e, h, self.nseg))
            adds.append(box((l0, -ov, w0), (l1, e, w1)))
        l0 = self.span_start(spec.half)
        rb = tp.bore_radius / math.cos(math.pi / self.nseg)
        bore = cylinder_x(l0 - 0.5, l0 + tp.hinge_length + 0.5, rb, e, h, self.nseg)
        f = _m34(side_frame(side, self.s))
        return [a.transform(f) for a in adds], bore.transform(f)

    def panel(self, kind: PanelKind) -> Manifold:
        """The panel body of ``kind`` (slab or frame, hooks, knuckles, bores), cached."""
        got = self._kinds.get(kind)
        if got is not None:
            return got
        adds, bores = [self.slab()], []
        for side, spec in enumerate(kind):
            if spec is None:
                continue
            a, b = self.side_solids(side, spec)
            adds += a
            bores.append(b)
        body = Manifold.batch_boolean(adds, OpType.Add)
        if bores:
            body = body - Manifold.batch_boolean(bores, OpType.Add)
        self._kinds[kind] = body
        return body

    def pin_parts(self) -> tuple[Manifold, Manifold]:
        """(shaft, caps) of the canonical pin, along +x from 0 to the hinge length."""
        if self._pin_parts is None:
            tp = self.tpl
            length, cap = tp.hinge_length, tp.cap_length
            shaft = cylinder_x(cap * 0.5, length - cap * 0.5, tp.pin_radius, 0, 0, self.nseg)
            caps = Manifold.batch_boolean(
                [cylinder_x(0, cap, tp.knuckle_radius, 0, 0, self.nseg),
                 cylinder_x(length - cap, length, tp.knuckle_radius, 0, 0, self.nseg)],
                OpType.Add)
            self._pin_parts = (shaft, caps)
        return self._pin_parts

    def pin(self) -> Manifold:
        """The canonical pin body (shaft + both caps), cached."""
        if self._pin is None:
            self._pin = Manifold.batch_boolean(list(self.pin_parts()), OpType.Add)
        return self._pin

    @property
    def kinds_built(self) -> int:
        return len(self._kinds)
