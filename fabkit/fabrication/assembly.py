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
    return Assembly(st, tpl, pb, poses, frames, axes, bodies, kinds, piles, joined, hinge_local)
