"""Solid parts: lightened panels with hooks and knuckles, and the one pin part of every hinge.

Every part kind is described once (:mod:`fabkit.fabrication.csg`) in its own local frame; the
manifold3d mesh (checks, STL, 3MF) and the build123d solid (STEP) are both evaluated from that
description, built once per distinct kind and placed by rigid transforms
(kinematics.stacked_frame / unfold_frames).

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

from dataclasses import dataclass

import numpy as np
from manifold3d import Manifold

from fabkit.fabrication import csg
from fabkit.fabrication.csg import Node
from fabkit.fabrication.template import Template


@dataclass(frozen=True)
class SideSpec:
    """What one side of a panel carries: role in its hinge, axis face, edge half."""

    role: str  # "parent" or "child"
    face: str  # "front" or "back"
    half: int  # 1: the half towards vertex a + 1; 0: towards vertex a


PanelKind = tuple  # (SideSpec | None,) * 4
PIN = "pin"  # the part key of the hinge's pin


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
    """Describes (:meth:`describe`) and meshes (:meth:`part`) the parts of one template, caching
    both per part key (a PanelKind or PIN). Cost: one boolean per new kind."""

    def __init__(self, tpl: Template) -> None:
        self.tpl = tpl
        self.s, self.t, self.g, self.e = tpl.edge, tpl.thickness, tpl.gap, tpl.offset
        self.nseg = tpl.segments
        self._nodes: dict = {}
        self._meshes: dict = {}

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

    # --- descriptions ----------------------------------------------------------------------
    def slab(self) -> Node:
        """The panel slab [0, s]^2 x [0, t], a frame with two diagonal ribs when lightened."""
        s, t, tp = self.s, self.t, self.tpl
        slab = csg.box((0, 0, 0), (s, s, t))
        if not tp.lightened:
            return slab
        fw, rw = float(tp.get("panel.frame_width")), float(tp.get("panel.rib_width"))
        pocket = csg.box((fw, fw, -1), (s - fw, s - fw, t + 1))
        if rw > 0:
            length = s * 2 ** 0.5
            rib = csg.box((s / 2 - length / 2, s / 2 - rw / 2, -2),
                          (s / 2 + length / 2, s / 2 + rw / 2, t + 2))
            pocket = csg.difference(pocket, *(csg.moved(rib, csg.rotation_z(a, (s / 2, s / 2)))
                                              for a in (45, -45)))
        return csg.difference(slab, pocket)

    def side_parts(self, side: int, spec: SideSpec) -> tuple[list[Node], Node]:
        """(hooks + knuckles to add, bore to subtract) of one hinged side, in the local frame."""
        tp = self.tpl
        e, t = self.e, self.t
        h = self.axis_height(spec.face)
        rk, at = tp.knuckle_radius, tp.tab_thickness
        ov = min(2.0, float(tp.get("panel.frame_width")) / 2) if tp.lightened else 2.0
        w0, w1 = (t - at, t) if spec.face == "front" else (0.0, at)
        own = 0 if spec.role == "parent" else 1
        adds: list[Node] = []
        for k, (l0, l1) in enumerate(self.knuckle_ranges(spec.half)):
            if k % 2 != own:
                continue
            adds.append(csg.cylinder_x(l0, l1, rk, e, h, self.nseg))
            adds.append(csg.box((l0, -ov, w0), (l1, e, w1)))
        l0 = self.span_start(spec.half)
        bore = csg.cylinder_x(l0 - 0.5, l0 + tp.hinge_length + 0.5, tp.bore_radius, e, h,
                              self.nseg, circumscribed=True)
        f = side_frame(side, self.s)
        return [csg.moved(a, f) for a in adds], csg.moved(bore, f)

    def panel_node(self, kind: PanelKind) -> Node:
        """Description of the panel body of ``kind``: slab or frame, hooks, knuckles, bores."""
        adds, bores = [self.slab()], []
        for side, spec in enumerate(kind):
            if spec is None:
                continue
            a, b = self.side_parts(side, spec)
            adds += a
            bores.append(b)
        return csg.difference(csg.union(*adds), *bores)

    def pin_nodes(self) -> tuple[Node, Node]:
        """(shaft, caps) of the canonical pin, along +x from 0 to the hinge length."""
        tp = self.tpl
        length, cap, rk = tp.hinge_length, tp.cap_length, tp.knuckle_radius
        shaft = csg.cylinder_x(cap * 0.5, length - cap * 0.5, tp.pin_radius, 0, 0, self.nseg)
        caps = csg.union(csg.cylinder_x(0, cap, rk, 0, 0, self.nseg),
                         csg.cylinder_x(length - cap, length, rk, 0, 0, self.nseg))
        return shaft, caps

    def describe(self, key) -> Node:
        """The one description of part ``key`` (a PanelKind or PIN), cached."""
        got = self._nodes.get(key)
        if got is None:
            got = csg.union(*self.pin_nodes()) if key == PIN else self.panel_node(key)
            self._nodes[key] = got
        return got

    # --- meshes ----------------------------------------------------------------------------
    def part(self, key) -> Manifold:
        """The manifold3d mesh of part ``key`` (evaluated from :meth:`describe`), cached."""
        got = self._meshes.get(key)
        if got is None:
            got = csg.to_manifold(self.describe(key))
            self._meshes[key] = got
        return got

    def panel(self, kind: PanelKind) -> Manifold:
        """The panel body of ``kind``, cached."""
        return self.part(kind)

    def pin(self) -> Manifold:
        """The canonical pin body (shaft + both caps), cached."""
        return self.part(PIN)

    def pin_parts(self) -> tuple[Manifold, Manifold]:
        """(shaft, caps) of the canonical pin as meshes (the hinge check measures each)."""
        if "pin_parts" not in self._meshes:
            self._meshes["pin_parts"] = tuple(csg.to_manifold(n) for n in self.pin_nodes())
        return self._meshes["pin_parts"]

    @property
    def kinds_built(self) -> int:
        return sum(1 for k in self._meshes if isinstance(k, tuple))
