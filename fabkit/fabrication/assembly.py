"""The stacked state as an assembly of bodies: one per panel, one pin per hinge.

:func:`build_assembly` maps a :class:`~fabkit.stacking.model.Stacking` to placed solids:
panel i at ``kinematics.stacked_frame(pose_i)``, hinge h's pin in its parent's frame. The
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
    kind: str  # "panel" or "pin"
    index: int  # panel id, or hinge index
    panel: int
    local: np.ndarray  # 4x4 from the part's frame to the carrying panel's local frame
    part: object  # cache key of the part (PanelKind or "pin")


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

    def pin_body(self, h: int) -> int:
        return self.stacking.n + h


def _cradle_hinges(axes: list[HingeAxis], poses: list[Pose], tpl: Template) -> set[int]:
    """Hinges whose outer panel gets cradles (parts.PartBuilder.cradles): 180-degree folds whose
    inner panel turns at most 180 degrees into the 3D state, with no hinge hanging in the one
    pitch below them on the same stretch of the same cell boundary line. Cost: O(H log H)."""
    if not tpl.cradles:
        return set()
    e, length, p = tpl.offset, tpl.hinge_length, tpl.pitch
    spans: dict[tuple, list] = {}
    seg = []
    for h, ax in enumerate(axes):
        d = ax.direction / np.linalg.norm(ax.direction)
        along = 0 if abs(d[0]) > 0.5 else 1
        half = 1 if poses[ax.parent].f > 0 else 0
        a0 = ax.point[along] + d[along] * (e + tpl.span_start(half))
        lo, hi = sorted((a0, a0 + d[along] * length))
        key = (along, round(float(ax.point[1 - along]), 6))
        spans.setdefault(key, []).append((lo, hi, float(ax.point[2]), h))
        seg.append((key, lo, hi, float(ax.point[2])))
    out = set()
    for h, ax in enumerate(axes):
        if ax.stacked_angle == 0 or abs(ax.folded_angle - ax.stacked_angle) > np.pi + 1e-9:
            continue
        key, lo, hi, z = seg[h]
        below = any(o != h and lo2 < hi and hi2 > lo and z - 1.5 * p < z2 < z - 1e-6
                    for lo2, hi2, z2, o in spans[key])
        if not below:
            out.add(h)
    return out


def _side_specs(st: Stacking, poses: list[Pose], axes: list[HingeAxis], tpl: Template):
    n = st.n
    cradle = _cradle_hinges(axes, poses, tpl)
    kinds: list[list[SideSpec | None]] = [[None] * 4 for _ in range(n)]
    parent_spec = []
    for h, ax in enumerate(axes):
        half = 1 if poses[ax.parent].f > 0 else 0  # world-left seen from the parent
        # the outer knuckles (both ends, closing the pin's bore) go to the panel below the axis
        # in the print (its axis face up): its knuckles hang from its tab, printable; the
        # other panel's knuckles start under its own first layer (parts.PartBuilder)
        up = [(ax.side == "front") == (poses[q].f > 0) for q in (ax.parent, ax.child)]
        parent_outer = up[0] or not up[1]
        ps = SideSpec("outer" if parent_outer else "inner", ax.side, half,
                      parent_outer and h in cradle)
        cs = SideSpec("inner" if parent_outer else "outer", ax.side, 1 - half,
                      not parent_outer and h in cradle)
        for panel, side, spec in ((ax.parent, ax.parent_side, ps), (ax.child, ax.child_side, cs)):
            if kinds[panel][side] is not None:
                raise ValueError(f"panel {panel} carries two hinges on side {side}")
            kinds[panel][side] = spec
        parent_spec.append(ps)
    return [tuple(k) for k in kinds], parent_spec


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
    kinds, pspecs = _side_specs(st, poses, axes, tpl)
    pb = builder or PartBuilder(tpl)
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
    joined = set()
    for h, (ax, spec) in enumerate(zip(axes, pspecs, strict=True)):
        bi = st.n + h
        bodies.append(Body(f"hinge-{ax.parent:04d}-{ax.child:04d}", "pin", h, ax.parent,
                           pb.pin_local(ax.parent_side, spec), "pin"))
        joined.add((min(ax.parent, ax.child), max(ax.parent, ax.child)))
        joined.add((ax.parent, bi))
        joined.add((ax.child, bi))
    cells = st.cells()
    uniq = sorted({(int(x), int(y)) for x, y in cells.tolist()})
    pile_of = {c: i for i, c in enumerate(uniq)}
    piles = np.array([pile_of[(int(x), int(y))] for x, y in cells.tolist()], dtype=np.int64)
    return Assembly(st, tpl, pb, poses, frames, axes, bodies, kinds, piles, joined)
