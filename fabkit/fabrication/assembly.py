"""The stacked state as an assembly of bodies: one per panel (its hinge halves included).

:func:`build_assembly` maps a :class:`~fabkit.stacking.model.Stacking` to placed solids:
panel i at ``kinematics.stacked_frame(pose_i)``. Every hinge's pin is one body with the hinge's
inner panel (fabrication.parts); ``hinge_local[h]`` places hinge h's canonical frame (the pin's:
along its axis from the hinge's start) in its parent's frame, for the checks and names. The
folded (3D) state and the straight unfolding are the same bodies moved by
``kinematics.unfold_frames`` (every hinge turned by t * (3D angle - stacked angle)).

Edge-half rule (chirality): a hinge occupies the LEFT half of its edge as seen from its parent
looking outward across the edge, with the stacked state's +z up. Two hinges from opposite piles
on one gap line at one height then never share a half; each cell corner hosts at most one
hinge end of that cell. Within the half, every hinge keeps the template's corner keep-out
(e + r_k + mid_gap) from the panel corner, so hinges of two edges meeting at one mesh vertex
stay apart in the folded state too (parts.PartBuilder.span_start).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from manifold3d import Manifold

from fabkit.fabrication.parts import Label, PartBuilder, SideSpec
from fabkit.fabrication.template import Template
from fabkit.graph import dual_graph
from fabkit.kinematics import HingeAxis, Pose, hinge_axes, poses_of, stacked_frame, unfold_frames
from fabkit.progress import SILENT, Progress
from fabkit.stacking.model import Stacking


@dataclass
class Body:
    """One printed body. ``panel`` is the panel whose frame carries it (itself for a panel)."""

    name: str
    kind: str  # "panel"
    index: int  # panel id
    panel: int
    local: np.ndarray  # 4x4 from the part's frame to the carrying panel's local frame
    part: object  # cache key of the part (a PanelKind)


@dataclass(frozen=True)
class Closure:
    """A cut-edge closure (issue 9.4): panels ``a`` and ``b`` each carry one round knuckle with
    a through bore on their sides ``a_side`` / ``b_side`` at the cut edge's virtual axis (where
    a hinge of the same kind would put it), on the two halves of one hinge span: when the edge
    closes the bores line up and a pin put in by hand (``hinge.pin_diameter``, e.g. a printed
    pin or a length of filament) makes the edge one more hinge -- it closes a loop of the
    shape, which holds it (the paper's four extra hinges). Its geometry is the two panels'
    SideSpecs (Assembly.panel_kinds)."""

    a: int
    b: int
    a_side: int
    b_side: int
    face: str
    dihedral: int

    @property
    def name(self) -> str:
        return f"closure-{self.a:04d}-{self.b:04d}"


@dataclass
class Assembly:
    """Placed bodies of one stacking built with one template."""

    stacking: Stacking
    template: Template
    builder: PartBuilder
    poses: list[Pose]
    frames: np.ndarray  # (F, 4, 4) stacked placements of the panels
    axes: list[HingeAxis]
    bodies: list[Body]
    panel_kinds: list[tuple]
    piles: np.ndarray  # (F,) pile number of each panel (cells sorted by (x, y))
    joined: set = field(default_factory=set)  # body index pairs (lo, hi) joined by a hinge
    hinge_local: list = field(default_factory=list)  # (4, 4) per hinge, in its parent's frame
    closures: list = field(default_factory=list)  # Closure per closed cut edge
    open_cut_edges: int = 0  # cut edges left without a closure (hinge.closures off, or no room)

    def part(self, b: Body) -> Manifold:
        return self.builder.part(b.part)

    def panel_frames(self, t: float = 0.0) -> np.ndarray:
        """(F, 4, 4) panel placements at fraction t of the straight unfolding (0 stacked)."""
        if t == 0.0:
            return self.frames
        return unfold_frames(self.frames, self.axes, self.stacking.root, t)

    def transforms(self, t: float = 0.0, frames: np.ndarray | None = None) -> np.ndarray:
        """(B, 4, 4) placement of every body at fraction t (or for the given panel frames)."""
        fr = self.panel_frames(t) if frames is None else frames
        loc = np.stack([b.local for b in self.bodies])
        own = np.array([b.panel for b in self.bodies])
        return fr[own] @ loc

    def world(self, t: float = 0.0, frames: np.ndarray | None = None) -> list[Manifold]:
        """Every body as a placed Manifold (lazy transforms; cheap)."""
        tr = self.transforms(t, frames)
        return [self.part(b).transform(np.ascontiguousarray(m[:3, :4]))
                for b, m in zip(self.bodies, tr, strict=True)]

    def hinge_name(self, h: int) -> str:
        """``hinge-PPPP-CCCC``: hinge h by its parent's and child's panel numbers."""
        ax = self.axes[h]
        p, c = self.bodies[ax.parent].name, self.bodies[ax.child].name
        return f"hinge-{p.split('-', 1)[1]}-{c.split('-', 1)[1]}"

    def hinge_transforms(self, transforms: np.ndarray | None = None) -> np.ndarray:
        """(H, 4, 4) hinge frames (the canonical pin's) for the body ``transforms`` (default
        the stacked state): x along the axis from the hinge's start."""
        tr = self.transforms() if transforms is None else transforms
        if not self.axes:
            return np.zeros((0, 4, 4))
        own = np.array([ax.parent for ax in self.axes])
        return tr[own] @ np.stack(self.hinge_local)


def _side_specs(st: Stacking, poses: list[Pose], axes: list[HingeAxis]):
    n = st.n
    kinds: list[list[SideSpec | None]] = [[None] * 4 for _ in range(n)]
    parent_spec = []
    for ax in axes:
        half = 1 if poses[ax.parent].f > 0 else 0  # world-left seen from the parent
        # the outer knuckles (both ends, closing the pin's bore) go to the panel below the axis
        # in the print (its axis face up): its knuckles hang from its tab, printable; the
        # other panel carries the pin, printed over the outer bores (parts.PartBuilder)
        up = [(ax.side == "front") == (poses[q].f > 0) for q in (ax.parent, ax.child)]
        parent_outer = up[0] or not up[1]
        ps = SideSpec("outer" if parent_outer else "inner", ax.side, half)
        cs = SideSpec("inner" if parent_outer else "outer", ax.side, 1 - half)
        for panel, side, spec in ((ax.parent, ax.parent_side, ps), (ax.child, ax.child_side, cs)):
            if kinds[panel][side] is not None:
                raise ValueError(f"panel {panel} carries two hinges on side {side}")
            kinds[panel][side] = spec
        parent_spec.append(ps)
    return [tuple(k) for k in kinds], parent_spec


def _segment(frame: np.ndarray, side_frame: np.ndarray, x0: float, x1: float, e: float,
              h: float) -> tuple:
    """(line key, lo, hi, z) of a hinge-like part's axis span in the stacked world: the gap
    line it lies on, its interval along it and its height."""
    a = frame @ side_frame @ np.array([x0, e, h, 1.0])
    b = frame @ side_frame @ np.array([x1, e, h, 1.0])
    along = 0 if abs(b[0] - a[0]) > abs(b[1] - a[1]) else 1
    lo, hi = sorted((float(a[along]), float(b[along])))
    return (along, round(float(a[1 - along]), 4)), lo, hi, float(a[2])


def _clashes(seg: tuple, taken: list, pitch: float, margin: float) -> bool:
    key, lo, hi, z = seg
    return any(k == key and lo2 < hi + margin and hi2 > lo - margin and abs(z2 - z) < pitch - 1e-6
               for k, lo2, hi2, z2 in taken)


CLOSING_STEPS = 48
"""Samples of the straight unfolding at which a closure's knuckles must be clear."""


def _clear_while_closing(pb: PartBuilder, at, first: tuple, second: tuple, kinds) -> bool:
    """Whether a closure's two knuckles (``first`` and ``second``: panel, side, SideSpec) stay
    clear of each other and of the other panel (as built so far) at CLOSING_STEPS samples of
    the straight unfolding (kinematics.unfold_frames) before the closed state. The unfolding
    plan may move otherwise; its replay check has the last word. Cost: 3 small booleans per
    sample."""
    from manifold3d import Manifold

    from fabkit.fabrication import csg

    knuckles = []
    for _, side, spec in (first, second):
        adds, cuts = pb.side_parts(side, spec)
        knuckles.append(csg.to_manifold(csg.difference(csg.union(*adds), *cuts)))
    panels = [pb.part(tuple(kinds[q])) for q, _, _ in (first, second)]
    (a, _, _), (b, _, _) = first, second
    for k in range(CLOSING_STEPS):
        f = at(k / CLOSING_STEPS)
        ta, tb = (np.ascontiguousarray((f[q])[:3, :4]) for q in (a, b))
        ka, kb = knuckles[0].transform(ta), knuckles[1].transform(tb)
        pa, pb_ = panels[0].transform(ta), panels[1].transform(tb)
        for x, y in ((ka, kb), (ka, pb_), (kb, pa)):
            if Manifold.volume(x ^ y) > 1e-3:
                return False
    return True


def _closures(st: Stacking, graph, poses: list[Pose], axes: list[HingeAxis],
              frames: np.ndarray, kinds: list[list], pb: PartBuilder) -> tuple[list, int]:
    """Closures of the cut edges (model edges that are not tree hinges), when the template's
    ``hinge.closures`` is on (:class:`Closure`): a knuckle on each panel's free side at the
    cut edge's virtual axis (on an exact stacking both panels put it on the same line,
    EXACTNESS.md). Placed where both halves print (each panel has the closure's axis face up
    in the stack, so its knuckle hangs from its tab) and neither meets another hinge's span
    on its gap line within a pitch; the other cut edges stay open. Fills ``kinds``; returns
    (closures, open cut edges). Cost: O(E + H) per cut edge."""
    tree = {(min(ax.parent, ax.child), max(ax.parent, ax.child)) for ax in axes}
    cut = sorted((min(u, v), max(u, v)) for u, v in graph.edges
                 if (min(u, v), max(u, v)) not in tree)
    tpl = pb.tpl
    if not tpl.closures or not cut:
        return [], len(cut)
    cache: dict = {}

    def at(t: float) -> np.ndarray:
        if t not in cache:
            cache[t] = unfold_frames(frames, axes, st.root, t)
        return cache[t]

    from fabkit.fabrication.parts import side_frame
    from fabkit.kinematics import axis_face

    face90 = axis_face(graph, [(h.parent, h.child, h.fold) for h in st.hinges])
    e, length, pitch = tpl.offset, tpl.hinge_length, tpl.pitch
    # the hinges' spans: their parent's side, half and axis face
    taken = [_segment(frames[ax.parent], side_frame(ax.parent_side, tpl.edge),
                      pb.span_start(sp.half), pb.span_start(sp.half) + length, e,
                      pb.axis_height(sp.face))
             for ax in axes for sp in (kinds[ax.parent][ax.parent_side],)]
    out, left_open = [], 0
    for u, v in cut:
        data = graph.edges[u, v]
        su, sv = data["sides"][u], data["sides"][v]
        dihedral = int(data["dihedral"])
        face = face90 if abs(dihedral) == 90 else ("front" if poses[u].f > 0 else "back")
        up = [(face == "front") == (poses[q].f > 0) for q in (u, v)]
        if not all(up) or kinds[u][su] is not None or kinds[v][sv] is not None:
            left_open += 1
            continue
        h = pb.axis_height(face)
        placed = None
        for half in ((1, 0) if poses[u].f > 0 else (0, 1)):  # the hook's world-left first
            segs = [_segment(frames[q], side_frame(sd, tpl.edge), pb.span_start(hh),
                             pb.span_start(hh) + length, e, h)
                    for q, sd, hh in ((u, su, half), (v, sv, 1 - half))]
            if not any(_clashes(s, taken, pitch, tpl.axial_clearance) for s in segs):
                placed = half, segs
                break
        if placed is None:
            left_open += 1
            continue
        half, segs = placed
        # each takes the half of the span at its own start: the two halves of one span
        specs = SideSpec("outer", face, half, closure=0), SideSpec("outer", face, 1 - half,
                                                                     closure=0)
        if not _clear_while_closing(pb, at, (u, su, specs[0]), (v, sv, specs[1]), kinds):
            left_open += 1
            continue
        kinds[u][su], kinds[v][sv] = specs
        taken += segs
        out.append(Closure(u, v, su, sv, face, dihedral))
    return out, left_open


def build_assembly(st: Stacking, tpl: Template, progress: Progress = SILENT,
                   builder: PartBuilder | None = None) -> Assembly:
    """Build the bodies of ``st`` in the stacked state. Cost: one boolean per distinct panel
    kind (cached, at most a few dozen) plus O(F) transforms."""
    graph = dual_graph(st.surface)
    poses = poses_of(st.stacked)
    dims = tpl.dimensions()
    hinges = [(h.parent, h.child, h.fold) for h in st.hinges]
    axes = hinge_axes(graph, poses, hinges, dims)
    frames = np.stack([stacked_frame(p, dims) for p in poses])
    kinds, pspecs = _side_specs(st, poses, axes)
    pb = builder or PartBuilder(tpl)
    lists = [list(k) for k in kinds]
    closures, left_open = _closures(st, graph, poses, axes, frames, lists, pb)
    kinds = [tuple(k) for k in lists]
    bodies: list[Body] = []
    # the part of panel i: its kind, and its number N (of panel-N) when labels are on (every
    # labelled panel is its own part; the label layout is sized for the longest number)
    digits = len(str(max(st.n - 1, 0)))
    keys = [(*kinds[i], Label(str(i), digits)) if tpl.labels else kinds[i] for i in range(st.n)]
    if tpl.labels:
        pb.label_layout(digits)  # refuses labels that do not fit before any boolean
    with progress.step("panel parts", total=len(set(keys))) as advance:
        for k in sorted(set(keys), key=repr):
            pb.panel(k)
            advance(1)
    for i in range(st.n):
        bodies.append(Body(f"panel-{i:04d}", "panel", i, i, np.eye(4), keys[i]))
    joined = {(min(ax.parent, ax.child), max(ax.parent, ax.child)) for ax in axes}
    hinge_local = [pb.pin_local(ax.parent_side, spec) for ax, spec in zip(axes, pspecs,
                                                                          strict=True)]
    cells = st.cells()
    uniq = sorted({(int(x), int(y)) for x, y in cells.tolist()})
    pile_of = {c: i for i, c in enumerate(uniq)}
    piles = np.array([pile_of[(int(x), int(y))] for x, y in cells.tolist()], dtype=np.int64)
    return Assembly(st, tpl, pb, poses, frames, axes, bodies, kinds, piles, joined, hinge_local,
                    closures, left_open)
