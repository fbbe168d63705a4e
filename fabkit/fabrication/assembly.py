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

Cut-edge closures (issue 9.4, ``hinge.closures``): every cut edge that closes in the 3D state
gets a socket in both panels and a loose clip (:class:`Closure`), which is not one of
:attr:`Assembly.bodies` (the unfolding never carries it): :meth:`Assembly.printed` adds the
clips standing beside the stack, :meth:`Assembly.closed` adds them engaged in the shape.

Plate joints (issue 11.1): a build on several plates of whole piles prints each tree hinge
between two plates (``joints``) as a cut edge with a closure clip instead: it stays in
:attr:`Assembly.axes` (the kinematics: the folded state, the unfolding and its plan are
those of the whole tree), but no panel carries its knuckles or pin, it is not
:attr:`Assembly.joined`, and :meth:`Assembly.printed_hinges` leaves it out. Each plate's
bodies are printed moved by :attr:`Assembly.plate_moves` (fabkit.printers.lay_out_plates).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from manifold3d import Manifold

from fabkit.fabrication.parts import ClipKind, Label, PartBuilder, SideSpec, Socket, label_turn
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
class Closure:
    """A cut-edge closure (issue 9.4): a clip that joins panels ``a`` and ``b`` across the
    model edge between their sides ``a_side`` / ``b_side`` that is no tree hinge. The clip is
    a loose body (``closure-AAAA-BBBB``), printed standing beside the stack on the same bed
    (``bed``: its world placement as printed) and pressed, once the shape is unfolded, into a
    socket in each panel's back face (parts.Socket), which stays hidden (inside a closed
    shape, underneath an open one). Its two pegs are at a right angle on a 90-degree edge, so
    the clip can leave neither socket while the other holds: the edge is locked; on a flat
    edge the push fit holds it. ``engaged``: its placement in a's local frame when engaged
    (PartBuilder.clip_local). Its geometry is ``part`` (PartBuilder.clip_node)."""

    a: int
    b: int
    a_side: int
    b_side: int
    face: str
    dihedral: int
    part: ClipKind
    engaged: np.ndarray
    bed: np.ndarray = field(default_factory=lambda: np.eye(4))
    joint: bool = False  # a tree hinge between two plates, printed as this clip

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
    open_cut_edges: int = 0  # cut edges left without a closure (hinge.closures off)
    joints: frozenset = frozenset()  # (lo, hi) panel pairs: tree hinges printed as clips
    plate_moves: np.ndarray | None = None  # (F, 4, 4) per panel, its plate's move as printed
    _unfolded: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    def printed_hinges(self) -> list[int]:
        """Indices into :attr:`axes` of the hinges printed as hinges (all but the plate
        ``joints``, which print as closure clips). Cost: O(H)."""
        if not self.joints:
            return list(range(len(self.axes)))
        return [h for h, ax in enumerate(self.axes)
                if (min(ax.parent, ax.child), max(ax.parent, ax.child)) not in self.joints]

    def part(self, b: Body) -> Manifold:
        return self.builder.part(b.part)

    def panel_frames(self, t: float = 0.0) -> np.ndarray:
        """(F, 4, 4) panel placements at fraction t of the straight unfolding (0 stacked)."""
        if t == 0.0:
            return self.frames
        got = self._unfolded.get(float(t))
        if got is None:  # made once per t (the checks, files and pictures all ask for t = 1)
            got = self._unfolded[float(t)] = unfold_frames(self.frames, self.axes,
                                                           self.stacking.root, t)
            got.flags.writeable = False
        return got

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

    def closure_bodies(self) -> list[Body]:
        """The closure clips as bodies (kind "closure", carried by panel a when engaged),
        numbered after the panels. They are loose parts: not in :attr:`bodies` (the stack and
        its unfolding), printed beside the stack (:meth:`printed`) and engaged in the shape
        (:meth:`closed`)."""
        return [Body(c.name, "closure", len(self.bodies) + i, c.a, c.engaged, c.part)
                for i, c in enumerate(self.closures)]

    def printed(self) -> tuple[list[Body], np.ndarray]:
        """(bodies, (B, 4, 4) placements) of everything on the bed as printed: the stacked
        bodies (each moved onto its plate by :attr:`plate_moves` when the build has several
        plates of piles) and the closure clips beside them."""
        tr = self.transforms()
        if self.plate_moves is not None:
            own = np.array([b.panel for b in self.bodies])
            tr = self.plate_moves[own] @ tr
        if not self.closures:
            return list(self.bodies), tr
        return (self.bodies + self.closure_bodies(),
                np.concatenate([tr, np.stack([c.bed for c in self.closures])]))

    def closed(self, frames: np.ndarray | None = None) -> tuple[list[Body], np.ndarray]:
        """(bodies, placements) of the shape with every closure engaged: the bodies at the
        panel ``frames`` (default the 3D state) and each clip on its panel a."""
        fr = self.panel_frames(1.0) if frames is None else frames
        tr = self.transforms(frames=fr)
        if not self.closures:
            return list(self.bodies), tr
        clips = np.stack([fr[c.a] @ c.engaged for c in self.closures])
        return self.bodies + self.closure_bodies(), np.concatenate([tr, clips])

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


def _side_specs(st: Stacking, poses: list[Pose], axes: list[HingeAxis],
                joints: frozenset = frozenset()):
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
        parent_spec.append(ps)
        if (min(ax.parent, ax.child), max(ax.parent, ax.child)) in joints:
            continue  # a plate joint: its sides take a closure's sockets (_closures)
        for panel, side, spec in ((ax.parent, ax.parent_side, ps), (ax.child, ax.child_side, cs)):
            if kinds[panel][side] is not None:
                raise ValueError(f"panel {panel} carries two hinges on side {side}")
            kinds[panel][side] = spec
    return [tuple(k) for k in kinds], parent_spec


CLIP_SPACING = 5.0
"""mm between two clips, and between the clips and the stack, on the bed."""


def closure_offset(pb: PartBuilder, frames: np.ndarray, a: int, b: int, a_side: int,
                   b_side: int, dihedral: int, face: str) -> float:
    """How far (mm) panel b's socket sits from where a clip engaged on panel a puts its peg,
    at the panel ``frames``: the largest distance between the socket's corners placed by b's
    frame and by the exact closed edge (PartBuilder.closure_map from a's frame). 0 when the
    cut edge closes exactly; the peg enters while it is within the closure clearance.
    Cost: O(1)."""
    from fabkit.fabrication.parts import side_frame

    lo, hi = pb.socket_box()
    corners = np.array([[(hi if i & m else lo)[j] for j, m in enumerate((1, 2, 4))] + [1.0]
                        for i in range(8)]).T
    fa = frames[a] @ side_frame(a_side, pb.s)
    fb = frames[b] @ side_frame(b_side, pb.s)
    want = fa @ pb.closure_map(dihedral, face) @ corners
    return float(np.linalg.norm((fb @ corners - want)[:3], axis=0).max())


def _closures(st: Stacking, graph, axes: list[HingeAxis], frames: np.ndarray,
              kinds: list[list], pb: PartBuilder, joints: frozenset = frozenset(),
              labels: list[Label] | None = None) -> tuple[list[Closure], int]:
    """Closures of the cut edges (model edges that are not tree hinges) when the template's
    ``hinge.closures`` is on: a socket on each panel's side (``kinds`` filled with
    parts.Socket) and a clip (:class:`Closure`) of the edge's dihedral and the stacking's
    axis face, on every cut edge that closes in the 3D state (:func:`closure_offset` within
    the closure clearance: every cut edge of an exact stacking, EXACTNESS.md; a stacking
    whose folds mix leaves some open, and its shape check fails). Edges of another dihedral
    than 0 / +-90 stay open. A cut edge on a model edge the surface duplicates (two voxels
    meeting only along it: graph ``ends``) whose plain clip would come within
    PartBuilder.axis_keepout of the line, where the other voxel's hinge may turn, gets a
    stepped clip (parts.ClipKind ``stepped``), or stays open when none fits the template.
    The plate ``joints`` (tree hinges between two plates) close so too (``Closure.joint``).
    With the panels' ``labels``, a socket that would come within a minimum wall of its
    panel's number takes only the half of its side away from it, and the clip's pegs are
    as short (parts.PartBuilder.socket_half / closure_halves). Returns (closures, open cut
    edges), in edge order. Cost: O(E) plus one straight unfolding."""
    tree = {(min(ax.parent, ax.child), max(ax.parent, ax.child)) for ax in axes} - joints
    cut = sorted((min(u, v), max(u, v)) for u, v in graph.edges
                 if (min(u, v), max(u, v)) not in tree)
    if not pb.tpl.closures or not cut:
        return [], len(cut)
    from fabkit.kinematics import axis_face

    face90 = axis_face(graph, [(h.parent, h.child, h.fold) for h in st.hinges])
    folded = unfold_frames(frames, axes, st.root, 1.0)
    out, left_open = [], 0
    for u, v in cut:
        data = graph.edges[u, v]
        su, sv = data["sides"][u], data["sides"][v]
        dihedral = int(round(float(data["dihedral"])))
        face = face90 if dihedral else "front"
        kind = ClipKind(dihedral, face)
        if ("ends" in data and dihedral in (0, 90, -90)
                and pb.clip_axis_room(kind) < pb.axis_keepout() - 1e-9):
            kind = ClipKind(dihedral, face, stepped=True)
            if not pb.clip_steps(kind):
                kind = None
        if (kind is None or dihedral not in (0, 90, -90) or kinds[u][su] is not None
                or kinds[v][sv] is not None or closure_offset(
                    pb, folded, u, v, su, sv, dihedral, face) > pb.tpl.closure_clearance):
            left_open += 1
            continue
        halves = (None, None) if labels is None else pb.closure_halves(
            pb.socket_half(su, labels[u]), pb.socket_half(sv, labels[v]))
        kinds[u][su], kinds[v][sv] = Socket(halves[0]), Socket(halves[1])
        kind = replace(kind, a_half=halves[0], b_half=halves[1])
        out.append(Closure(u, v, su, sv, face, dihedral, kind, pb.clip_local(su),
                           joint=(u, v) in joints))
    return out, left_open


def _lay_out_clips(closures: list[Closure], pb: PartBuilder, lo: np.ndarray,
                   hi: np.ndarray) -> None:
    """Place the clips on the bed beside the stack (``lo``, ``hi``: the stacked bodies' world
    box): each standing on its end face (its frame's z up, its profile flat), in
    columns along +y from the stack's lowest y, CLIP_SPACING beyond its highest x and apart,
    a new column when one would pass the stack's highest y. Fills ``bed``; deterministic.
    Cost: O(closures)."""
    if not closures:
        return
    # the clip's frame has its profile in xy and the edge along z: it stands as it is
    x, y, column = hi[0] + CLIP_SPACING, lo[1], 0.0
    for c in closures:
        b = np.array(pb.part(c.part).bounding_box())
        w, d = b[3] - b[0], b[4] - b[1]  # bed x and y extent
        if y > lo[1] and y + d > hi[1]:
            x, y, column = x + column + CLIP_SPACING, lo[1], 0.0
        m = np.eye(4)
        m[:3, 3] = (x - b[0], y - b[1], lo[2] - b[2])
        c.bed = m
        y += d + CLIP_SPACING
        column = max(column, w)


def build_assembly(st: Stacking, tpl: Template, progress: Progress = SILENT,
                   builder: PartBuilder | None = None,
                   joints: frozenset = frozenset()) -> Assembly:
    """Build the bodies of ``st`` in the stacked state. ``joints``: (lo, hi) panel pairs of
    tree hinges printed as closure clips (plate joints, fabkit.printers.plate_joints);
    ValueError when one is no tree hinge or the template has no closures. Cost: one boolean
    per distinct panel kind (cached, at most a few dozen) plus O(F) transforms."""
    graph = dual_graph(st.surface)
    poses = poses_of(st.stacked)
    dims = tpl.dimensions()
    hinges = [(h.parent, h.child, h.fold) for h in st.hinges]
    axes = hinge_axes(graph, poses, hinges, dims)
    frames = np.stack([stacked_frame(p, dims) for p in poses])
    joints = frozenset(joints)
    tree = {(min(ax.parent, ax.child), max(ax.parent, ax.child)) for ax in axes}
    if joints and (not tpl.closures or not joints <= tree):
        raise ValueError("plate joints need closures (hinge.closures) and tree hinges")
    kinds, pspecs = _side_specs(st, poses, axes, joints)
    pb = builder or PartBuilder(tpl)
    # the number N (of panel-N) of panel i when labels are on (every labelled panel is its
    # own part; the label layout is sized for the longest number, the number turned into the
    # half of the cell its facing gives: parts.label_turn)
    digits = len(str(max(st.n - 1, 0)))
    labels = [Label(str(i), digits, label_turn(frames[i])) for i in range(st.n)] \
        if tpl.labels else None
    if tpl.labels:
        pb.label_layout(digits)  # refuses labels that do not fit before any boolean
    lists = [list(k) for k in kinds]
    closures, left_open = _closures(st, graph, axes, frames, lists, pb, joints, labels)
    kinds = [tuple(k) for k in lists]
    bodies: list[Body] = []
    keys = [(*kinds[i], labels[i]) if labels else kinds[i] for i in range(st.n)]
    with progress.step("panel parts", total=len(set(keys))) as advance:
        for k in sorted(set(keys), key=repr):
            pb.panel(k)
            advance(1)
    for i in range(st.n):
        bodies.append(Body(f"panel-{i:04d}", "panel", i, i, np.eye(4), keys[i]))
    joined = tree - joints
    hinge_local = [pb.pin_local(ax.parent_side, spec) for ax, spec in zip(axes, pspecs,
                                                                          strict=True)]
    cells = st.cells()
    uniq = sorted({(int(x), int(y)) for x, y in cells.tolist()})
    pile_of = {c: i for i, c in enumerate(uniq)}
    piles = np.array([pile_of[(int(x), int(y))] for x, y in cells.tolist()], dtype=np.int64)
    asm = Assembly(st, tpl, pb, poses, frames, axes, bodies, kinds, piles, joined, hinge_local,
                   closures, left_open, joints)
    if closures:
        local = {repr(k): pb.bounds(k) for k in keys}  # numbered panels: their kind's box
        tr = asm.transforms()
        corners = np.array([[(b[3:] if i & m else b[:3])[j] for j, m in enumerate((1, 2, 4))]
                            for b in (local[repr(k)] for k in keys) for i in range(8)])
        pts = np.einsum("bij,bj->bi", np.repeat(tr[:, :3, :3], 8, axis=0), corners) \
            + np.repeat(tr[:, :3, 3], 8, axis=0)
        _lay_out_clips(closures, pb, pts.min(axis=0), pts.max(axis=0))
    return asm
