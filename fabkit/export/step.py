"""STEP export: the same parts as exact B-rep solids (build123d / OpenCascade).

Every distinct part (panel kind, pin) is built once with exact boxes and cylinders, mirroring
fabkit.fabrication.parts (bores here are true circles of radius r_p + c_r), and every body is a
located instance of it, named like the mesh bodies in its assembly occurrence (NAUO); bodies of
one kind share one PRODUCT (whose name is that of one of them). The assembly is
model -> pile-N -> bodies, each pile coloured. Cost: one OCC boolean per distinct part plus
O(bodies) for the writer.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from build123d import Color, Compound, Location, Plane, Solid, export_step
from OCP.gp import gp_Trsf

from fabkit.fabrication.assembly import Assembly
from fabkit.fabrication.parts import PanelKind, PartBuilder, SideSpec, side_frame

# colour per pile (RGB 0..1), cycled; hinges are drawn grey
PILE_COLOURS = ((0.89, 0.40, 0.16), (0.18, 0.49, 0.80), (0.30, 0.69, 0.29), (0.60, 0.31, 0.64),
                (0.97, 0.75, 0.15), (0.35, 0.75, 0.80), (0.85, 0.33, 0.55), (0.55, 0.45, 0.30))
HINGE_COLOUR = (0.55, 0.55, 0.58)


def pile_colour_hex(pile: int) -> str:
    r, g, b = PILE_COLOURS[pile % len(PILE_COLOURS)]
    return "#{:02X}{:02X}{:02X}".format(*(round(255 * c) for c in (r, g, b)))


def location(m: np.ndarray) -> Location:
    """build123d Location of a rigid 4x4 transform."""
    t = gp_Trsf()
    m = np.asarray(m, float)
    t.SetValues(*m[0, :4].tolist(), *m[1, :4].tolist(), *m[2, :4].tolist())
    return Location(t)


def _box(lo, hi) -> Solid:
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    return Solid.make_box(*(hi - lo).tolist(), Plane(origin=tuple(lo.tolist())))


def _cyl(start, direction, r: float, length: float) -> Solid:
    d = np.asarray(direction, float)
    x = np.cross(d, [0, 0, 1.0]) if abs(d[2]) < 0.9 else np.array([1.0, 0, 0])
    return Solid.make_cylinder(r, length, Plane(origin=tuple(np.asarray(start, float).tolist()),
                                                x_dir=tuple(x.tolist()),
                                                z_dir=tuple(d.tolist())))


class StepParts:
    """Exact solids of one template's parts, cached by the same keys as PartBuilder."""

    def __init__(self, pb: PartBuilder) -> None:
        self.pb = pb
        self.tpl = pb.tpl
        self._cache: dict[str, Solid] = {}

    def _edge_box(self, side: int, lo, hi) -> Solid:
        f = side_frame(side, self.pb.s)
        c = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                      for z in (lo[2], hi[2])])
        w = c @ f[:3, :3].T + f[:3, 3]
        return _box(w.min(axis=0), w.max(axis=0))

    def _edge_cyl(self, side: int, l0: float, l1: float, r: float, n: float, w: float) -> Solid:
        f = side_frame(side, self.pb.s)
        start = f[:3, :3] @ np.array([l0, n, w]) + f[:3, 3]
        return _cyl(start, f[:3, 0], r, l1 - l0)

    def slab(self) -> Solid:
        tp, s, t = self.tpl, self.pb.s, self.pb.t
        slab = _box((0, 0, 0), (s, s, t))
        if not tp.lightened:
            return slab
        fw, rw = float(tp.get("panel.frame_width")), float(tp.get("panel.rib_width"))
        pocket = _box((fw, fw, -1), (s - fw, s - fw, t + 1))
        if rw > 0:
            length = s * math.sqrt(2)
            for ang in (45, -45):
                rib = _box((-length / 2, -rw / 2, -2), (length / 2, rw / 2, t + 2))
                rib = rib.moved(Location((s / 2, s / 2, 0), (0, 0, ang)))
                pocket = pocket - rib
        return slab - pocket

    def _side(self, side: int, spec: SideSpec):
        pb, tp = self.pb, self.tpl
        e, t = pb.e, pb.t
        h = pb.axis_height(spec.face)
        at = tp.tab_thickness
        ov = min(2.0, float(tp.get("panel.frame_width")) / 2) if tp.lightened else 2.0
        w0, w1 = (t - at, t) if spec.face == "front" else (0.0, at)
        own = 0 if spec.role == "parent" else 1
        adds = []
        for k, (l0, l1) in enumerate(pb.knuckle_ranges(spec.half)):
            if k % 2 == own:
                adds.append(self._edge_cyl(side, l0, l1, tp.knuckle_radius, e, h))
                adds.append(self._edge_box(side, (l0, -ov, w0), (l1, e, w1)))
        l0 = pb.span_start(spec.half)
        bore = self._edge_cyl(side, l0 - 0.5, l0 + tp.hinge_length + 0.5, tp.bore_radius, e, h)
        return adds, bore

    def panel(self, kind: PanelKind) -> Solid:
        k = repr(kind)
        if k not in self._cache:
            body = self.slab()
            bores = []
            adds = []
            for side, spec in enumerate(kind):
                if spec is not None:
                    a, b = self._side(side, spec)
                    adds += a
                    bores.append(b)
            if adds:
                body = body.fuse(*adds)
            if bores:
                body = body.cut(*bores)
            solids = body.solids()
            self._cache[k] = solids[0] if len(solids) == 1 else body
        return self._cache[k]

    def pin(self) -> Solid:
        if "pin" not in self._cache:
            tp = self.tpl
            length, cap = tp.hinge_length, tp.cap_length
            shaft = _cyl((cap * 0.5, 0, 0), (1, 0, 0), tp.pin_radius, length - cap)
            c0 = _cyl((0, 0, 0), (1, 0, 0), tp.knuckle_radius, cap)
            c1 = _cyl((length - cap, 0, 0), (1, 0, 0), tp.knuckle_radius, cap)
            self._cache["pin"] = shaft.fuse(c0, c1).solids()[0]
        return self._cache["pin"]

    def get(self, key) -> Solid:
        return self.pin() if key == "pin" else self.panel(key)


def step_assembly(asm: Assembly, transforms: np.ndarray, parts: StepParts,
                  label: str) -> Compound:
    """model -> pile-N -> named bodies (located copies of the cached exact parts)."""
    by_pile: dict[int, list] = {}
    for b, m in zip(asm.bodies, transforms, strict=True):
        pile = int(asm.piles[b.panel])
        # located copies share their part's B-rep: the STEP file holds each distinct part once
        # (one PRODUCT per part kind) and names every body in its assembly occurrence
        # (NEXT_ASSEMBLY_USAGE_OCCURRENCE). Unique copies would cost ~25x file size and memory.
        shape = parts.get(b.part).moved(location(m))
        shape.label = b.name
        rgb = HINGE_COLOUR if b.kind == "pin" else PILE_COLOURS[pile % len(PILE_COLOURS)]
        shape.color = Color(*rgb)
        by_pile.setdefault(pile, []).append(shape)
    piles = []
    for pile in sorted(by_pile):
        c = Compound(children=by_pile[pile], label=f"pile-{pile}",
                     color=Color(*PILE_COLOURS[pile % len(PILE_COLOURS)]))
        piles.append(c)
    return Compound(children=piles, label=label)


def write_step(path: Path, asm: Assembly, transforms: np.ndarray, parts: StepParts,
               label: str) -> int:
    """Write the assembly as STEP (AP214 via build123d, fixed timestamp); returns the solids."""
    comp = step_assembly(asm, transforms, parts, label)
    export_step(comp, str(path), timestamp="2020-01-01T00:00:00")
    return len(asm.bodies)


__all__ = ["StepParts", "pile_colour_hex", "step_assembly", "write_step"]
