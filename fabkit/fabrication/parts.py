"""Solid parts: lightened panels with hooks and knuckles, and the one pin part of every hinge.

Every part kind is described once (:mod:`fabkit.fabrication.csg`) in its own local frame; its
manifold3d mesh (checks, STL, 3MF; the STEP B-rep is read off it, fabkit.fabrication.brep) is
evaluated from that description once per distinct kind and placed by rigid transforms
(kinematics.stacked_frame / unfold_frames).

Panel local frame (kinematics): vertex 0 at the origin, vertex 1 at (s, 0, 0), vertex 3 at
(0, s, 0), front towards +w; the slab is [0, s]^2 x [0, t]. Side a runs vertex a -> a + 1.
Each hinged side carries a :class:`SideSpec`: the panel's role in its hinge (outer: the two end
knuckles, inner: the ones between), the face the axis lies beyond (front: w = t + g/2, back:
w = -g/2; always e outward from the edge) and the half of the edge the hinge occupies (1: the
half towards vertex a + 1, 0: towards vertex a). Within its half the hinge keeps the
template's corner keep-out K = e + r_k + mid_gap from the panel corner (Template.corner_keepout)
and mid_gap / 2 from the edge's middle, centred in between: in the folded state the hinges of
two edges that meet at one mesh vertex can have perpendicular axes crossing near that corner,
and K keeps their pins and knuckles apart.

The hinge (the same part on every edge, whatever its stacked fold or 3D angle), along the axis:
``outer knuckle 0 | c_a | knuckle 1 | c_a | ... | outer knuckle N-1``, N odd; the outer panel
owns the even knuckles (both ends), the inner panel the odd ones. Every knuckle is carried by a
hook (tab) from the panel's axis face to the axis and cut flat where the tab starts (the plane
w = t - a_t for the front face, so that a wall of at least ``hinge.wall`` stays under the bore).
The outer panel is the one below the axis in the stacked print (fabrication.assembly): its
knuckles hang from their tabs in every layer. Its bore (radius r_p + c_r) is blind: the end
knuckles close it over ``hinge.cap_length``.

The pin (radius r_p, c_a short of both closed bore ends) is one body with the INNER panel's
knuckles (issue 9.5): the inner panel usually lies above the axis, and a separate pin or a knuckle
around it would start in mid-air over the pile gap -- under the axis of a hinge that turns 270
degrees into the shape nothing may stand, since the inner hook sweeps that half-plane. Fused, the
pin prints over the outer panel's bore bottoms (c_r below it, an interface like the gap between
stacked panels) and the inner knuckles over the pin: their far side (away from the tab) is
clipped to a 45-degree V that leaves the pin at its equator (:func:`inner_knuckle_outline`), so
every layer of them rests on the one below. The pin turns in the outer panel's bore only.
Bores are polygons circumscribed about their circle and pins inscribed in theirs, so the printed
clearance is never below the nominal one.

Part labels (issue 11.4): with ``label.enabled`` every panel carries its number (the N of
``panel-N``) debossed into its back face (local w = 0), mirrored so that it reads from outside
that face. The back face is the hidden one: every surface is oriented with its fronts outward
(closed) or up (open; fabkit.surface.orient), and the folded state offsets every panel to one
side of the surface with its front along the model's front normal (kinematics, EXACTNESS.md 1),
so the back faces look into the shape (closed) or down (open). The digits are a seven-segment
font of boxes (csg.seven_segment) inside the hinge tabs, in one half of the panel: the text box
is centred across and has its top on the panel's middle line, then the whole text is turned
by quarter turns about the panel centre (:attr:`Label.turn`, :func:`label_turn`) so that in the
stacked state a number whose face looks down lies in the cell's -y half and one whose face
looks up in its +y half. Two panels back to back (a mountain fold: the lower one's back looks
up, the upper one's down) therefore never have their numbers over each other: every glyph
counter of the downward number (the inside of a 0, 6, 8, 9, each one stroke wide at small
panels) prints over the solid face of the panel below, 0.3 mm (the stacking gap) down, never
over that panel's own groove, where it would start as a floating island 0.9 mm over air
(issue 9.5; table-1964 on prusa-mk4, session 8). Moving the numbers apart keeps the glyphs
whole, which stencil breaks in the counters could not: at 20 mm panels a counter is one stroke
wide, so a printable break removes the segment and turns an 8 into an H or a 9. A lightened
panel gets a solid square label pad of one size for the whole build, centred, that holds the
text box at every turn, so in the stacked state the pads of a pile sit on one another and a
deboss that faces down prints over the pad below (printable check), its grooves as short
bridges.

Closure sockets beside numbers: at the smallest panels (17-20 mm) a four-digit text box ends
2.2-3.7 mm from the two sides its ends face, and a closure socket (issue 9.4) reaches 3.5 mm in,
open at the same back face, so a whole socket would cut the end digit's outer stroke (17-18 mm)
or leave a wall under two perimeters (20 mm). The text box ends on the side's middle line, so a
socket that the panel's own glyphs (its digits at its turn, segment by segment; not the build's
whole text box: a shorter number or an end digit like 1 or 7 often leaves the slot's reach
empty) come within Template.min_wall of takes only the half of its side away from the number,
starting Template.min_wall past the middle (:attr:`Socket.half`,
:meth:`PartBuilder.socket_half`), and the clip's peg is as short; the panel across the cut edge
takes the same stretch of the edge when its own number leaves it free
(:meth:`PartBuilder.closure_halves`), else the half its number needs, and a peg that then starts
above the end the clip stands on is chamfered at 45 degrees underneath
(:meth:`PartBuilder.clip_node`). Not chosen: a label that fits between whole sockets (four
digits only from about 22 mm), a narrower peg (two walls still reach 2.7 mm in), moving numbers
(they must stay in their halves, above).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from manifold3d import Manifold, Mesh64

from fabkit.errors import InputError
from fabkit.fabrication import csg
from fabkit.fabrication.csg import Node
from fabkit.fabrication.template import Template
from fabkit.progress import SILENT, Progress

PARALLEL_PANELS = 256
"""Numbered panels from which PartBuilder.evaluate uses worker processes (fewer: one)."""
POWDER_LEAST_STROKE = 0.6
"""The thinnest panel-number stroke (mm) in a powder bed, where a derived stroke thins to fit
between the closure sockets (PartBuilder.label_layout; the templates have no feature-size
field below process.min_wall): a groove is a slot (PA12 SLS guides: 0.5 mm and up), the
counters between grooves are walls standing on the groove floor (PA12 supported walls: 0.6
mm), and 5 strokes (3.0 mm) stay above the 2 mm least text height of those guides. At least
process.min_gap too (a gap that does not fuse shut)."""


def _mesh_batch(builder: PartBuilder, keys: list) -> list[tuple[np.ndarray, np.ndarray]]:
    """The meshes of the numbered panels ``keys`` (a worker's share of
    PartBuilder.evaluate): each evaluated from its description, its body from the cache."""
    out = []
    for k in keys:
        node = builder.describe(k)
        m = csg.to_manifold(node, builder._evaluated)
        builder._evaluated.pop(node, None)  # kept as its rebuilt mesh, not twice
        mesh = m.to_mesh64()
        out.append((np.array(mesh.vert_properties, dtype=np.float64)[:, :3].copy(),
                    np.array(mesh.tri_verts, dtype=np.int64)))
    return out


@dataclass(frozen=True)
class SideSpec:
    """What one side of a panel carries: role in its hinge, axis face, edge half."""

    role: str  # "outer" (the end knuckles) or "inner"
    face: str  # "front" or "back"
    half: int  # 1: the half towards vertex a + 1; 0: towards vertex a


@dataclass(frozen=True)
class Socket:
    """What a side on a cut edge carries when closures are on (issue 9.4): the socket of a
    closure clip, a blind slot in the panel's back face at the middle of the side
    (:meth:`PartBuilder.socket_node`). ``half``: None, the slot spans the clip's length; 0 or
    1, only its end in the half of the side towards vertex a (0) or a + 1 (1), which keeps a
    minimum wall from the panel's number where the text's end faces the side
    (:meth:`PartBuilder.socket_half`)."""

    half: int | None = None


@dataclass(frozen=True)
class ClipKind:
    """The part key of a cut-edge closure clip: the edge's model ``dihedral`` (0, +90 convex,
    -90 concave) and the stacking's axis ``face`` (where the cut edge's virtual axis lies;
    "front" for flat edges, where it makes no difference). ``stepped``: the L steps around
    the edge line, :meth:`PartBuilder.axis_keepout` away from it, for a cut edge on a model
    edge the surface duplicates (two voxels meeting only along it), where the other voxel's
    hinge turns about the same line (:meth:`PartBuilder.clip_boxes`). ``a_half`` / ``b_half``:
    the :attr:`Socket.half` of panel a's and panel b's sockets (each in its own panel's edge
    coordinates), whose pegs are as short (:meth:`PartBuilder.closure_halves`)."""

    dihedral: int
    face: str
    stepped: bool = False
    a_half: int | None = None
    b_half: int | None = None


@dataclass(frozen=True)
class Label:
    """The number debossed on one panel: ``text`` (its digits), ``digits``, the digit count
    the build's label layout is sized for (the longest number of the build), and ``turn``,
    the quarter turns (counter-clockwise in the panel's local frame, about its centre) of the
    text box from the panel's lower half (:func:`label_turn`: the half of the stacked cell
    that the panel's facing gives)."""

    text: str
    digits: int
    turn: int = 0


def label_turn(frame: np.ndarray) -> int:
    """The :attr:`Label.turn` of a panel whose local frame goes to the stacked state by the
    4x4 ``frame`` (kinematics.stacked_frame): the one that puts its number in the cell's -y
    half when its back face (local w = 0, the number's face) looks down (frame[2, 2] > 0),
    in the +y half when it looks up. Panels back to back are always one of each, so their
    numbers lie in disjoint halves (module doc). Cost: O(1)."""
    want = -1.0 if frame[2, 2] > 0 else 1.0
    m = np.asarray(frame, dtype=float)[:2, :2]
    for turn, down in enumerate(((0.0, -1.0), (1.0, 0.0), (0.0, 1.0), (-1.0, 0.0))):
        d = m @ np.array(down)  # the text box's side of the panel, in the stacked cell
        if abs(d[0]) < 1e-9 and abs(d[1] - want) < 1e-9:
            return turn
    raise ValueError("not a stacked panel frame (its local x, y must be the cell's axes)")


@dataclass(frozen=True)
class LabelLayout:
    """Sizes of the build's panel numbers (mm): glyph height, stroke width, deboss depth, the
    text box's lower-left corner for a number of ``digits`` digits at turn 0 (centred across,
    its top on the panel's middle line), its width, and the side of the solid square pad
    centred under every turn of it (0 for solid panels)."""

    digits: int
    height: float
    stroke: float
    depth: float
    origin: tuple[float, float]
    width: float
    pad: float


@dataclass(frozen=True)
class Bracket:
    """The part key of a bound of numbered panels (:meth:`PartBuilder.bracket`): the
    ``body``-th distinct panel body that numbers are cut from, without its number, or with
    ``carved`` the same body less the whole region the numbers are cut in. As point sets,
    carved <= every numbered panel cut from that body <= the body: what is measured alike on
    both bounds is measured so on each of those panels, with booleans per body instead of per
    number. ``coarse`` (:meth:`PartBuilder.coarse_bracket`): the ``body``-th bound that
    does not depend on the sockets' halves either (outer: no socket bores, every socket's boss
    whole; carved: no bosses, every socket bored whole, the number's region cut)."""

    body: int
    carved: bool = False
    coarse: bool = False


PanelKind = tuple  # (SideSpec | Socket | None,) * 4, optionally followed by a Label
PIN = "pin"  # the part key of the canonical pin rod (fused into the inner panel; measuring piece)
SEAM = 0.05  # mm: how far a tab reaches past its knuckle's flat (coplanar unions leave slivers)
CLIP_FRAME = np.array([[0.0, 0, 1, 0], [1, 0, 0, 0], [0, -1, 0, 0], [0, 0, 0, 1]])
"""4x4 from a clip's own frame (x = n, y = -w, z = lambda: the profile in xy, extruded along
z) to its panel's edge coordinates (lambda, n, w); with the edge frame (a reflection) it is a
rigid placement."""


def inner_knuckle_outline(knuckle_radius: float, pin_radius: float, cut: float, face: str,
                          segments: int) -> tuple:
    """The inner (pin-carrying) knuckle's outline in the (n, w) plane around the axis: the
    disc of radius r_k cut flat at the tab (v = ``cut``, relative to the axis) and, on its far
    side, clipped to the 45-degree V |u| + |v| <= r_p through the pin's equator, so that, the
    far side down in the print, each layer rests on the one below it and the lowest is the fused
    pin's. Back face: the mirror image (v -> -v)."""
    disc = csg.regular_polygon(knuckle_radius, segments)
    sgn = 1.0 if face == "front" else -1.0
    out = (csg.clip_outline(disc, v_min=cut) if face == "front"
           else csg.clip_outline(disc, v_max=cut))
    # the V: sgn v <= r_p - |u|, i.e. the half-planes sgn v + u <= r_p and sgn v - u <= r_p
    for a in (1.0, -1.0):
        out = csg.clip_halfplane(out, a, sgn, pin_radius)
    return out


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
        self._layouts: dict[int, LabelLayout] = {}  # digits -> label_layout
        self._meshes: dict = {}
        self._evaluated: dict = {}  # sub-descriptions' solids (a kind's panel without its number)
        self._bodies: dict = {}  # (sides, pad) -> the panel's description without its number
        self._boxes: dict = {}  # part key -> bounding box (bounds)
        self._bracket: dict = {}  # part key -> (outer, inner) Bracket keys or None
        self._coarse: dict = {}  # part key -> coarse_bracket
        self._coarse_ids: dict = {}  # (sides without halves, pad, region) -> coarse body id
        self._bodies_cut: dict = {}  # (body, region) -> its number in Bracket keys
        self._bracket_nodes: dict = {}  # Bracket -> its description
        self._regions: dict = {}  # outer Bracket -> the region its numbers are cut in
        self._reach: dict = {}  # outer Bracket -> heights where numbers can cut (label_reach)
        self._near: dict = {}  # (part key, box) -> (id, solid) of the pruned part (near)
        self._near_ids: dict = {}  # pruned description -> its id
        self._near_solids: dict = {}  # id -> solid
        self._arrays: dict = {}  # numbered panel -> its mesh as evaluated (evaluate)
        self._slots: dict = {}  # (side, half) -> a socket's rectangle in the back face

    # --- labels ---------------------------------------------------------------------------
    def tab_reach(self) -> float:
        """How far a hook (tab) reaches into the panel from its edge (mm)."""
        tp = self.tpl
        return min(2.0, float(tp.get("panel.frame_width")) / 2) if tp.lightened else 2.0

    def label_layout(self, digits: int) -> LabelLayout:
        """The build's label sizes for numbers of up to ``digits`` digits. The glyph height is
        label.height, or derived as 0.15 s but at least 5 strokes (each half of an 8 keeps a
        counter one stroke tall), at most what fits the panel inside its tabs with a stroke of
        margin, the text across and two text heights (both halves, module doc) along, and
        (hinge.closures) its far side (the bottom at turn 0) Template.min_wall past a closure
        socket's reach (:meth:`socket_reach`: the text box's top is on the middle line, so the
        glyphs keep the wall from every socket of the sides the text faces; the sockets of the
        sides its ends face halve, :meth:`socket_half`). In a powder bed a derived stroke
        (label.stroke = 0) thins to what fits that, down to :data:`POWDER_LEAST_STROKE` (15-16
        mm sls-nylon panels: 0.64-0.74 mm); FDM keeps its stroke (two perimeters). InputError
        when not even 5 strokes fit (what to do instead). Cost: O(1), cached per digit count."""
        got = self._layouts.get(digits)
        if got is None:
            got = self._layouts[digits] = self._label_layout(digits)
        return got

    def socket_reach(self) -> float:
        """How far a closure socket's slot reaches into the panel from its edge (mm: inset,
        half a peg and the clearance; :meth:`socket_box`), 0 without closures."""
        return float(-self.socket_box()[0][1]) if self.tpl.closures else 0.0

    def _label_layout(self, digits: int) -> LabelLayout:
        tp = self.tpl
        k, s = tp.label_stroke, self.s
        # the glyphs' room between the middle line and the socket's reach, a wall from it
        side_room = (math.floor((s / 2 - self.socket_reach() - tp.min_wall) * 100 + 1e-6) / 100
                     if tp.closures else math.inf)
        if tp.powder_bed and float(tp.fields.get("label", {}).get("stroke", 0.0)) <= 0 \
                and 5 * k > side_room + 1e-9:
            least_k = max(POWDER_LEAST_STROKE, float(tp.fields["process"].get("min_gap", 0.0)))
            k = max(math.floor(side_room / 5 * 100 + 1e-6) / 100, least_k)
        room = s - 2 * (self.tab_reach() + k)
        lo, hi = 0.0, max(room, 0.0)  # largest height whose text fits the room (bisection)
        for _ in range(60):
            mid = (lo + hi) / 2
            lo, hi = (mid, hi) if csg.text_width(digits, mid, k) <= room else (lo, mid)
        fit = min(math.floor(min(lo, room / 2) * 100) / 100, side_room)
        least = 5 * k
        given = float(tp.fields.get("label", {}).get("height", 0.0))
        want = given if given > 0 else max(least, 0.15 * s)
        if fit < least - 1e-9 or (given > 0 and given > fit + 1e-9) or 0 < given < least:
            have = f"{fit:.3g} mm" if fit > 0 else "no room"
            raise InputError(
                f"template {tp.name}: label: panel numbers of {digits} digit"
                f"{'s' * (digits != 1)} need glyphs {given or least:.3g} mm tall (at least 5 "
                f"strokes of {k:g} mm) but a {s:g} mm panel leaves {have} inside its hooks"
                f"{' and a wall from its closure sockets' * tp.closures}; "
                "use larger panels (--panel / panel.edge), a thinner stroke (label.stroke, "
                "not under two nozzle widths), or --set label.enabled=false")
        height = min(want, fit)
        width = csg.text_width(digits, height, k)
        pad = (max(width, 2 * height) + 2 * k) if tp.lightened else 0.0
        origin = (csg._f((s - width) / 2), csg._f(s / 2 - height))
        return LabelLayout(digits, csg._f(height), k, tp.label_depth, origin,
                           csg._f(width), csg._f(pad))

    def label_region(self, digits: int) -> Node:
        """The box (local frame) that holds the glyphs of every number of up to ``digits``
        digits at every turn (:meth:`label_nodes`: the text box, from w = -1 to the deboss
        depth): the centred square its turns span, 1e-6 mm larger on every side."""
        lay, m = self.label_layout(digits), 1e-6
        half = max(lay.width / 2, lay.height) + m
        c = self.s / 2
        return csg.box((c - half, c - half, -1.0 - m), (c + half, c + half, lay.depth + m))

    def label_nodes(self, label: Label) -> tuple[Node | None, Node]:
        """(pad to keep out of the pocket or None, glyphs to cut) of ``label`` in the panel's
        local frame: the digits centred in the build's text box (``label.digits`` wide),
        debossed from the back face w = 0 to w = depth, mirrored to read from -w and turned
        by ``label.turn`` quarter turns about the panel centre (the pad is the same at every
        turn)."""
        lay = self.label_layout(label.digits)
        s, t = self.s, self.t
        pad: Node | None = None
        if lay.pad > 0:
            a = (s - lay.pad) / 2
            # past both faces, as the ribs: it is cut out of the pocket (no coplanar faces)
            pad = csg.box((a, a, -2), (a + lay.pad, a + lay.pad, t + 2))
        glyphs = csg.seven_segment(label.text, lay.height, lay.stroke, self._text_origin(label),
                                   -1.0, lay.depth, mirrored=True, turn=label.turn,
                                   about=(s / 2, s / 2))
        return pad, glyphs

    def _text_origin(self, label: Label) -> tuple[float, float]:
        """The lower-left corner (turn 0) of ``label``'s own digits, centred in the build's
        text box."""
        lay = self.label_layout(label.digits)
        w = csg.text_width(len(label.text), lay.height, lay.stroke)
        return lay.origin[0] + (lay.width - w) / 2, lay.origin[1]

    def glyph_rects(self, label: Label) -> list[tuple[tuple[float, float], tuple[float, float]]]:
        """The footprints ((x0, y0), (x1, y1), local frame) of the segments of ``label`` as
        :meth:`label_nodes` cuts them (mirrored, at its turn): the glyphs actually printed on
        the panel, whose grooves stand on exactly these rectangles (csg.segment_rects).
        Cost: O(len(label.text))."""
        lay, s = self.label_layout(label.digits), self.s
        return csg.segment_rects(label.text, lay.height, lay.stroke, self._text_origin(label),
                                 mirrored=True, turn=label.turn, about=(s / 2, s / 2))

    # --- layout along an edge --------------------------------------------------------------
    def axis_height(self, face: str) -> float:
        return self.t + self.g / 2 if face == "front" else -self.g / 2

    def span_start(self, half: int) -> float:
        """lambda of the hinge's start (its first cap) on a side, for the given half: clear of
        the corner keep-out (Template.span_start)."""
        return self.tpl.span_start(half)

    def knuckle_ranges(self, half: int) -> list[tuple[float, float]]:
        """lambda ranges of the N knuckles on a side; the two end knuckles also take the room
        of the closed bore ends (cap_length + c_a each), so the hinge spans hinge_length."""
        tp = self.tpl
        x0 = self.span_start(half)
        x = x0 + tp.cap_length + tp.axial_clearance
        out = []
        for _ in range(tp.knuckles):
            out.append((x, x + tp.knuckle_length))
            x += tp.knuckle_length + tp.axial_clearance
        out[0] = (x0, out[0][1])
        out[-1] = (out[-1][0], x0 + tp.hinge_length)
        return out

    def knuckle_cut(self, face: str) -> float:
        """Local height w where knuckles and tabs stop towards the panel: the tab's inner face,
        lowered if needed to keep ``hinge.wall`` under the bore (front face: knuckles above it;
        back face: the mirror image, below it)."""
        tp = self.tpl
        wall = float(tp.get("hinge.wall"))
        h = self.axis_height("front")
        cut = min(self.t - tp.tab_thickness, h - tp.bore_radius - wall)
        return cut if face == "front" else self.t - cut

    def axis_local(self, spec: SideSpec) -> np.ndarray:
        """4x4 placing the canonical pin (along +x from 0) on a side with ``spec``, in edge
        coordinates (side_frame)."""
        m = np.eye(4)
        m[:3, 3] = (self.span_start(spec.half), self.e, self.axis_height(spec.face))
        return m

    def pin_local(self, side: int, spec: SideSpec) -> np.ndarray:
        """4x4 placing the canonical pin (along +x from 0) on ``side`` of a panel with ``spec``:
        the hinge's frame in that panel's local frame."""
        f = side_frame(side, self.s)
        d, n = f[:3, 0], f[:3, 1]
        m = np.eye(4)
        m[:3, 0], m[:3, 1], m[:3, 2] = d, n, np.cross(d, n)
        m[:3, 3] = f[:3, :3] @ np.array([self.span_start(spec.half), self.e,
                                          self.axis_height(spec.face)]) + f[:3, 3]
        return m

    # --- descriptions ----------------------------------------------------------------------
    def slab(self, pad: Node | None = None, bosses: tuple[Node, ...] = ()) -> Node:
        """The panel slab [0, s]^2 x [0, t], a frame with two diagonal ribs when lightened (and
        the label ``pad`` and the closure sockets' ``bosses`` left solid)."""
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
        keep = ((pad,) if pad is not None else ()) + tuple(bosses)
        if keep:
            pocket = csg.difference(pocket, *keep)
        return csg.difference(slab, pocket)

    def side_parts(self, side: int, spec: SideSpec) -> tuple[list[Node], list[Node]]:
        """(hooks + knuckles (+ the fused pin) to add, the bore to subtract) of one hinged side,
        in the local frame: the outer panel's knuckles are round with a blind bore, the inner
        panel's carry the pin (module doc)."""
        tp = self.tpl
        e, t = self.e, self.t
        h = self.axis_height(spec.face)
        cut = self.knuckle_cut(spec.face)
        ov = self.tab_reach()
        # the tab reaches SEAM past the knuckle's flat: no coplanar faces to union
        w0, w1 = (cut - SEAM, t) if spec.face == "front" else (0.0, cut + SEAM)
        f = side_frame(side, self.s)
        if spec.role == "outer":
            disc = csg.regular_polygon(tp.knuckle_radius, self.nseg)
            outline = (csg.clip_outline(disc, v_min=cut - h) if spec.face == "front"
                       else csg.clip_outline(disc, v_max=cut - h))
        else:
            outline = inner_knuckle_outline(tp.knuckle_radius, tp.pin_radius, cut - h,
                                            spec.face, self.nseg)
        own = 0 if spec.role == "outer" else 1
        adds: list[Node] = []
        for k, (l0, l1) in enumerate(self.knuckle_ranges(spec.half)):
            if k % 2 != own:
                continue
            adds.append(csg.prism_x(outline, l0, l1, e, h))
            adds.append(csg.box((l0, -ov, w0), (l1, e, w1)))
        l0 = self.span_start(spec.half)
        if spec.role == "inner":
            adds.append(csg.moved(self.pin_node(), self.axis_local(spec)))
            return [csg.moved(a, f) for a in adds], []
        l0 += tp.cap_length  # blind: the end knuckles close it
        l1 = l0 + tp.hinge_length - 2 * tp.cap_length
        bore = csg.cylinder_x(l0, l1, tp.bore_radius, e, h, self.nseg, circumscribed=True)
        return [csg.moved(a, f) for a in adds], [csg.moved(bore, f)]

    # --- cut-edge closures (issue 9.4) -------------------------------------------------------
    def closure_map(self, dihedral: int, face: str) -> np.ndarray:
        """4x4 from panel b's edge coordinates (lambda, n, w of its side on the cut edge) to
        panel a's, when the cut edge is closed exactly (EXACTNESS.md 1): b is a's mirror across
        the virtual axis (lambda -> s - lambda, n -> 2e - n) turned about that axis (n = e,
        w = axis_height(face)) by -dihedral. The same map takes a's to b's (an involution).
        Cost: O(1)."""
        s, e, h = self.s, self.e, self.axis_height(face)
        phi = -math.radians(dihedral)
        c, sn = round(math.cos(phi), 12), round(math.sin(phi), 12)
        flip = np.array([[-1.0, 0, 0, s], [0, -1, 0, 2 * e], [0, 0, 1, 0], [0, 0, 0, 1]])
        rot = np.array([[1.0, 0, 0, 0], [0, c, -sn, e - c * e + sn * h],
                        [0, sn, c, h - sn * e - c * h], [0, 0, 0, 1]])
        return rot @ flip

    def closure_sizes(self) -> tuple[float, float, float, float, float, float]:
        """(lambda0, lambda1, inset, peg, depth, clearance) of the closures: the clip's span
        along the edge (closure_width, centred), its pegs' distance from the edge into the
        panel (the middle of a lightened panel's frame), peg and plate thickness, socket depth
        (half the panel) and the clearance around a peg in its socket (Template)."""
        tp = self.tpl
        half = tp.closure_width / 2
        return (self.s / 2 - half, self.s / 2 + half, tp.closure_inset, tp.closure_peg,
                tp.closure_depth, tp.closure_clearance)

    def socket_box(self, clearance: bool = True,
                   half: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(lo, hi) of a socket in edge coordinates (lambda, n, w): the slot in the back face
        w = 0 that a clip's peg enters, ``clearance`` around the peg (False: the peg's own
        box, less its tip clearance). ``half`` (:attr:`Socket.half`): only the slot's end in
        that half of the side, starting a minimum wall (Template.min_wall) past the side's
        middle, the line a panel number's text box ends on (:meth:`label_layout`)."""
        l0, l1, ins, peg, depth, c = self.closure_sizes()
        k = c if clearance else 0.0
        lo = np.array([l0 - k, -(ins + peg / 2 + k), 0.0 if clearance else -c])
        hi = np.array([l1 + k, -(ins - peg / 2 - k), depth if clearance else depth - c])
        if half is not None:
            m = self.s / 2 + self.tpl.min_wall + c - k  # the slot's end: a wall past the middle
            if half == 1:
                lo[0] = m
            else:
                hi[0] = self.s - m
        return lo, hi

    def socket_half(self, side: int, label: Label) -> int | None:
        """The :attr:`Socket.half` of a socket on ``side`` of a panel numbered ``label``: None
        when the whole slot (:meth:`socket_box`) keeps Template.min_wall (two perimeters) from
        every glyph the panel prints (its own digits at its turn, segment by segment:
        :meth:`glyph_rects`, :func:`label_turn`), else the half of the side away from the
        build's text box (:meth:`label_layout`; the box holds the glyphs and ends on the
        side's middle, so that half keeps the wall; at 17-20 mm a four-digit text box reaches
        within 2.2-3.7 mm of the edges its ends face, and a whole slot 3.5 mm in would cut the
        end digit's stroke). A number shorter than the build's longest, or whose end digit
        leaves the slot's reach empty (a 1, the open corners of a 4 or a 7), keeps its whole
        socket: halves only where a glyph needs one, so fewer distinct bodies and clips.
        InputError when that half is shorter than a peg is thick. Cost: O(len(label.text))."""
        lay, s, wall = self.label_layout(label.digits), self.s, self.tpl.min_wall
        if self.socket_gaps(side, None, self.glyph_rects(label)) >= wall - 1e-9:
            return None
        x0, y0 = lay.origin
        box = csg.quarter_turn((x0, y0), (x0 + lay.width, y0 + lay.height), label.turn,
                               (s / 2, s / 2))
        f = side_frame(side, s)
        mid = (np.array(box[0]) + box[1]) / 2 - f[:2, 3]
        half = 0 if float(f[:2, 0] @ mid) > s / 2 else 1
        lo, hi = self.socket_box(clearance=False, half=half)
        # a peg as long as it is thick, and (FDM) its tip a wall long under the chamfer
        # (clip_node); in a powder bed the peg prints as a plain box
        need = self.tpl.closure_peg
        if not self.tpl.powder_bed:
            need = max(need, hi[2] - lo[2] + SEAM + wall)
        if hi[0] - lo[0] < need - 1e-9:
            raise InputError(
                f"template {self.tpl.name}: hinge.closures: a closure socket beside a panel "
                f"number needs {need:g} mm of edge past the number but a "
                f"{s:g} mm panel leaves {max(hi[0] - lo[0], 0):.3g} mm; use larger panels, "
                "a wider clip (hinge.closure_width) or --set label.enabled=false")
        return half

    def socket_gap(self, side: int, half: int | None, box) -> float:
        """The distance (mm, in the back face's plane) from the socket of ``side`` (``half``:
        :meth:`socket_box`) to the rectangle ``box`` ((x0, y0), (x1, y1), local frame); the
        two are both open at the back face, so this is the wall between them. Cost: O(1)."""
        return self.socket_gaps(side, half, [box])

    def socket_gaps(self, side: int, half: int | None, boxes) -> float:
        """The least :meth:`socket_gap` from the socket of ``side`` to the rectangles
        ``boxes`` (inf for none). Cost: O(len(boxes)), the slot's rectangle cached."""
        key = (side, half)
        slot = self._slots.get(key)
        if slot is None:
            lo, hi = self.socket_box(half=half)
            f = side_frame(side, self.s)
            pts = np.array([(f @ [a, b, 0.0, 1.0])[:2] for a in (lo[0], hi[0])
                            for b in (lo[1], hi[1])])
            slot = self._slots[key] = (pts.min(axis=0), pts.max(axis=0))
        if not len(boxes):
            return math.inf
        r = np.asarray(boxes, dtype=float)  # (n, 2, 2): lo, hi of each rectangle
        d = np.maximum(np.maximum(r[:, 0] - slot[1], slot[0] - r[:, 1]), 0.0)
        return float(np.hypot(d[:, 0], d[:, 1]).min())

    @staticmethod
    def closure_halves(a_half: int | None, b_half: int | None) -> tuple[int | None, int | None]:
        """(a_half, b_half) of a clip (:class:`ClipKind`) whose panels' sockets need the halves
        given (:meth:`socket_half`; None: either): when one needs a half, the other takes the
        same stretch of the edge (b's edge coordinates run the other way: lambda -> s -
        lambda), so both pegs span one range and the clip keeps one profile. Cost: O(1)."""
        if a_half is None and b_half is not None:
            a_half = 1 - b_half
        elif b_half is None and a_half is not None:
            b_half = 1 - a_half
        return a_half, b_half

    def socket_boss(self, side: int, half: int | None = None) -> Node | None:
        """The solid kept around ``side``'s socket (``half``: :meth:`socket_box`) in a
        lightened panel whose frame is too narrow to hold it with a minimum wall (local frame;
        past both faces like the ribs, cut out of the pocket), or None when the frame holds
        it."""
        tp = self.tpl
        lo, hi = self.socket_box(half=half)
        wall = tp.closure_peg / 3
        if not tp.lightened or -(lo[1] - wall) <= float(tp.get("panel.frame_width")) + 1e-9:
            return None
        box = csg.box((lo[0] - wall, lo[1] - wall, -2.0), (hi[0] + wall, 1.0, self.t + 2.0))
        return csg.moved(box, side_frame(side, self.s))

    def socket_node(self, side: int, half: int | None = None) -> Node:
        """The socket of ``side`` to subtract from the panel (local frame): the slot of
        :meth:`socket_box` (``half``), open through the back face."""
        lo, hi = self.socket_box(half=half)
        lo = lo - [0.0, 0.0, 1.0]  # through the back face (no coplanar faces)
        return csg.moved(csg.box(tuple(lo), tuple(hi)), side_frame(side, self.s))

    def axis_keepout(self) -> float:
        """mm around a hinge axis that its knuckles take (r_k) plus the gap kept between
        two hinges of one line (Template.mid_gap): the room a stepped clip leaves about a
        duplicated edge line (:meth:`clip_boxes`)."""
        return self.tpl.knuckle_radius + self.tpl.mid_gap

    def clip_axis_room(self, kind: ClipKind) -> float:
        """The least distance (mm) across the edge, in (n, w), from the cut edge's virtual
        axis (n = e, w = axis_height(face); where a hinge of another voxel meeting this one
        only along the edge turns) to the clip of ``kind`` engaged. Cost: O(1)."""
        axis = np.array([self.e, self.axis_height(kind.face)])
        return min(float(np.linalg.norm(np.maximum(np.maximum(lo[1:] - axis, axis - hi[1:]),
                                                   0.0)))
                   for lo, hi in self.clip_boxes(kind))

    def clip_steps(self, kind: ClipKind) -> bool:
        """Whether a stepped clip of ``kind`` can be built (:meth:`clip_boxes`): a convex
        edge (an edge two voxels share only: each voxel's sheet turns convex there), with
        room for the step's bar between the peg and the keep-out. Cost: O(1)."""
        _l0, _l1, ins, peg, _depth, _c = self.closure_sizes()
        return kind.dihedral == 90 and self.e - self.axis_keepout() - peg >= -(ins + peg / 2)

    def clip_boxes(self, kind: ClipKind) -> list[tuple[np.ndarray, np.ndarray]]:
        """The clip of ``kind`` as boxes (lo, hi) in panel a's edge coordinates (lambda, n,
        w), engaged: on each panel a peg in its socket (:meth:`socket_box` of the kind's
        ``a_half`` / ``b_half``, less the clearance; the first box of each panel's half) and
        a plate under the back face (``clearance`` below it, one peg thickness), the two
        plates joined across the cut edge -- straight for a flat edge, an L around the inside of
        the corner for +-90 degrees (panel b's half is a's mapped by
        :meth:`closure_map`, which keeps boxes axis-aligned). ``kind.stepped`` (a convex edge,
        :meth:`clip_steps`): each plate stops :meth:`axis_keepout` short of the virtual axis
        and a bar, one peg thick, turns it towards the other plate's, so the corner of the L
        steps around a disc of that radius about the axis (a hinge of the voxel beyond the
        duplicated edge turns there). Cost: O(1)."""
        l0, l1, ins, peg, _depth, c = self.closure_sizes()
        g = self.closure_map(kind.dihedral, kind.face)
        bar = None
        if kind.dihedral == 0:
            reach = self.e + SEAM  # the two plates meet mid-gap
        elif kind.stepped:
            if not self.clip_steps(kind):
                raise ValueError(f"no stepped clip for {kind}")
            reach = self.e - self.axis_keepout()
            # the bar down to the far side of its own image (g maps n to constant w)
            low = min(float((g @ [l0, n, -c, 1.0])[2]) for n in (reach - peg, reach))
            bar = (np.array([l0, reach - peg, low]), np.array([l1, reach, -c]))
        else:  # to the far side of the other plate's band (which g maps to constant n)
            reach = max(float((g @ [l0, 0.0, w, 1.0])[1]) for w in (-c, -c - peg))
        pegs = [self.socket_box(clearance=False, half=h) for h in (kind.a_half, kind.b_half)]
        own = [(np.array([l0, -(ins + peg / 2), -c - peg]), np.array([l1, reach, -c]))]
        if bar is not None:
            own.append(bar)
        out = [(pegs[0][0] - [0, 0, SEAM], pegs[0][1]), *own]
        for lo, hi in [(pegs[1][0] - [0, 0, SEAM], pegs[1][1]), *own]:
            a = (g @ [*lo, 1.0])[:3]
            b = (g @ [*hi, 1.0])[:3]
            out.append((np.minimum(a, b), np.maximum(a, b)))
        return out

    def clip_node(self, kind: ClipKind) -> Node:
        """The one description of a clip of ``kind`` in its own frame (:data:`CLIP_FRAME`:
        x = n, y = -w, z = lambda of a's edge coordinates): the union of :meth:`clip_boxes`,
        printed standing on its end face lambda = lambda0. With whole pegs (no
        :attr:`Socket.half`) a prism along z, every layer the same profile (no overhang); a
        peg that starts above that end (a half socket's) has its underside chamfered at 45
        degrees, rising from its plate to its tip, so it prints on the plate below it as a
        45-degree overhang rather than a ledge over air (:meth:`_chamfered_peg`); not in a
        powder bed (Template.powder_bed), where the powder holds it and the chamfer would
        only lengthen the half peg past what a 15 mm panel leaves beside its number."""
        boxes = self.clip_boxes(kind)
        g = self.closure_map(kind.dihedral, kind.face)
        # the first box of each panel's half is its peg, which meets its plate towards -w
        towards = {0: np.array([0.0, 0.0, -1.0]), len(boxes) // 2: g[:3, :3] @ [0.0, 0.0, -1.0]}
        l0 = self.closure_sizes()[0]
        parts = []
        for i, (lo, hi) in enumerate(boxes):
            clo, chi = (lo[1], -hi[2], lo[0]), (hi[1], -lo[2], hi[0])
            if i in towards and lo[0] > l0 + 1e-9 and not self.tpl.powder_bed:
                t = towards[i]
                parts.append(self._chamfered_peg(clo, chi, (float(t[1]), float(-t[2]))))
            else:
                parts.append(csg.box(clo, chi))
        return csg.union(*parts)

    @staticmethod
    def _chamfered_peg(lo, hi, towards: tuple[float, float]) -> Node:
        """The peg box [lo, hi] of a clip's frame (z up as printed) with its underside cut at
        45 degrees: at its plate (the (x, y) direction ``towards``, one axis) it starts at
        lo z, at its tip as many mm higher as the peg stands off the plate. Cost: O(1)."""
        ax = 0 if abs(towards[0]) > 0.5 else 1
        ua, ut = (hi[ax], lo[ax]) if towards[ax] > 0 else (lo[ax], hi[ax])
        z0, z1 = lo[2], hi[2]
        pts = [(ua, z0), (ut, z0 + abs(ut - ua)), (ut, z1), (ua, z1)]
        if sum(a[0] * b[1] - b[0] * a[1] for a, b in zip(pts, pts[1:] + pts[:1], strict=True)) < 0:
            pts.reverse()  # counter-clockwise in (u, v)
        if ax == 1:  # outline in (y, z), along x
            return csg.prism_x(pts, lo[0], hi[0], 0.0, 0.0)
        m = np.array([[1.0, 0, 0, 0], [0, 0, -1, hi[1]], [0, 1, 0, 0]])  # (x, z), along y
        return csg.moved(csg.Prism(tuple(pts), 0.0, csg._f(hi[1] - lo[1])), m)

    def clip_local(self, side: int) -> np.ndarray:
        """4x4 placing a clip's frame on ``side`` of its panel a (local frame), engaged: the
        side's edge frame composed with :data:`CLIP_FRAME` (a rigid motion; the edge frame
        itself is a reflection)."""
        return side_frame(side, self.s) @ CLIP_FRAME

    def panel_node(self, kind: PanelKind) -> Node:
        """Description of the panel body of ``kind``: slab or frame, hooks, knuckles, bores,
        and the debossed number when ``kind`` ends with a :class:`Label` -- cut last, from
        the same panel without it, so that every numbered panel of one kind shares that
        panel's evaluation (:meth:`part`: one small boolean per number)."""
        label = kind[4] if len(kind) > 4 else None
        pad, glyphs = self.label_nodes(label) if label is not None else (None, None)
        body = self.panel_body(kind[:4], pad)
        return body if glyphs is None else csg.difference(body, glyphs)

    def panel_body(self, sides: tuple, pad: Node | None) -> Node:
        """Description of a panel with the four side specs ``sides`` and no number (the label
        ``pad`` left solid when lightened), cached: shared by every numbered panel of the
        kind."""
        body = self._bodies.get((sides, pad))
        if body is None:  # described once per kind (and pad), shared by its numbered panels
            body = self._bodies[sides, pad] = self._body(sides, pad, "given")
        return body

    def _body(self, sides: tuple, pad: Node | None, sockets: str) -> Node:
        """:meth:`panel_body`'s description with the sockets ``sockets``: "given" (each
        Socket's half), "solid" (no bores, every boss whole: contains every choice of halves)
        or "bored" (no bosses, every slot whole: contained in every choice)."""
        bosses = tuple(b for a, spec in enumerate(sides) if isinstance(spec, Socket)
                       and sockets != "bored"
                       for b in (self.socket_boss(a, spec.half if sockets == "given" else None),)
                       if b is not None)
        adds, bores = [self.slab(pad, bosses)], []
        for side, spec in enumerate(sides):
            if spec is None:
                continue
            if isinstance(spec, Socket):
                if sockets != "solid":
                    bores.append(self.socket_node(side, spec.half if sockets == "given"
                                                  else None))
                continue
            a, b = self.side_parts(side, spec)
            adds += a
            bores += b
        return csg.difference(csg.union(*adds), *bores)

    @staticmethod
    def numbered(key) -> bool:
        """Whether part ``key`` is a numbered panel (a PanelKind ending with a Label)."""
        return isinstance(key, tuple) and len(key) > 4 and isinstance(key[4], Label)

    def bracket(self, key) -> tuple[Bracket, Bracket] | None:
        """(outer, inner) part keys with part(inner) <= part(key) <= part(outer) as point
        sets, for a numbered panel whose description is a body less its digits: the body,
        and the body less the region the digits are cut in (the build's label box when it
        holds them, as it does for every number of the layout, so that the panels of one
        kind share both; else the box of the digits themselves); None for any other part.
        Cost: O(description) once per key."""
        if key in self._bracket:
            return self._bracket[key]
        got = None
        node = self.describe(key) if self.numbered(key) else None
        if isinstance(node, csg.Difference):
            lo, hi = csg.node_bounds(csg.union(*node.cuts))
            region = self.label_region(key[4].digits)
            if not ((csg.node_bounds(region)[0] <= lo).all()
                    and (hi <= csg.node_bounds(region)[1]).all()):
                region = csg.box(lo - 1e-6, hi + 1e-6)
            n = self._bodies_cut.setdefault((node.base, region), len(self._bodies_cut))
            outer, inner = Bracket(n), Bracket(n, carved=True)
            self._bracket_nodes[outer] = node.base
            self._bracket_nodes[inner] = csg.difference(node.base, region)
            self._regions[outer] = region
            got = (outer, inner)
        self._bracket[key] = got
        return got

    def coarse_bracket(self, key) -> tuple[Bracket, Bracket] | None | bool:
        """Bounds of a numbered panel with closure sockets that hold whatever its sockets'
        halves (:meth:`socket_half`) and its number: (outer, inner) part keys, outer the
        panel without socket bores (every socket's boss whole), inner with every slot bored
        whole, no bosses and the number's region (:meth:`bracket`) cut, so inner <= part(key)
        <= outer as point sets and the panels of one kind share them across halves (issue
        11.7: halves split a kind into many bodies). False for a closure clip (its pegs
        engage sockets: socket-free bounds never agree there), None for any other part.
        Cost: O(description) once per key, bounds described once per (kind, pad, region)."""
        if isinstance(key, ClipKind):
            return False
        got = self._coarse.get(key)
        if got is None and key not in self._coarse:
            br = self.bracket(key)
            if br is not None and any(isinstance(sp, Socket) for sp in key[:4]):
                sides = tuple(Socket() if isinstance(sp, Socket) else sp for sp in key[:4])
                pad, region = self.label_nodes(key[4])[0], self._regions[br[0]]
                n = self._coarse_ids.setdefault((sides, pad, region), len(self._coarse_ids))
                got = (Bracket(n, coarse=True), Bracket(n, carved=True, coarse=True))
                if got[0] not in self._bracket_nodes:
                    self._bracket_nodes[got[0]] = self._body(sides, pad, "solid")
                    self._bracket_nodes[got[1]] = csg.difference(
                        self._body(sides, pad, "bored"), region)
            self._coarse[key] = got
        return got

    def brackets_pay(self, keys) -> bool:
        """Whether measuring on :meth:`bracket` bounds pays for the parts ``keys``: their
        numbered panels are cut from at most half as many distinct bodies (on a small model
        every panel is its own kind, and the bounds would only double the work)."""
        outer = [b[0] for b in (self.bracket(k) for k in keys) if b is not None]
        return len(outer) >= 2 * len(set(outer)) > 0

    def bounds(self, key) -> np.ndarray:
        """(6,) bounding box (min xyz, max xyz) of part ``key`` in its frame, cached. A
        numbered panel's is its body's when both bounds of :meth:`bracket` have the same box
        (its digits then reach no extreme), so numbered panels need no boolean here."""
        got = self._boxes.get(key)
        if got is None:
            br = self.bracket(key)
            if br is not None:
                outer, inner = (self.bounds(k) for k in br)
                if np.array_equal(outer, inner):
                    got = outer
            if got is None:
                got = np.array(self.part(key).bounding_box(), dtype=float)
            self._boxes[key] = got
        return got

    def label_reach(self, key) -> tuple[float, float] | None:
        """(lo, hi): the local heights w between which a numbered panel ``key`` can differ
        from its body without the number (the digits remove material only inside their
        region, so only inside the body's solid there: the box of that intersection); None
        when it differs nowhere or ``key`` has no :meth:`bracket`. Cost: one boolean per
        body."""
        br = self.bracket(key)
        if br is None:
            return None
        outer = br[0]
        if outer not in self._reach:
            inside = self.part(outer) ^ csg.to_manifold(self._regions[outer])
            box = inside.bounding_box()
            self._reach[outer] = None if inside.is_empty() else (float(box[2]), float(box[5]))
        return self._reach[outer]

    def near(self, key, lo, hi) -> tuple[int, Manifold]:
        """(an id, the solid) of part ``key`` pruned to the box [lo, hi] of its frame
        (csg.pruned: the same solid inside the box; a numbered panel's digits prune away
        when their region misses it). Equal pruned descriptions get one id and one solid,
        so parts that differ only far from the box (other sides, numbers) are measured
        there once. Cost: O(description) per (part, box), one boolean per distinct pruned
        description."""
        lo, hi = tuple(map(float, lo)), tuple(map(float, hi))
        br = self.bracket(key)
        if br is not None:
            a, b = csg.node_bounds(self._regions[br[0]])
            if (a > np.array(hi)).any() or (b < np.array(lo)).any():
                key = br[0]  # the number lies outside the box: its body is the same there
        ck = (key, lo, hi)
        got = self._near.get(ck)
        if got is None:
            node = csg.pruned(self.describe(key), lo, hi)
            nid = self._near_ids.setdefault(node, len(self._near_ids))
            if nid not in self._near_solids:
                self._near_solids[nid] = (Manifold() if node is None
                                          else csg.to_manifold(node, self._evaluated))
            got = self._near[ck] = (nid, self._near_solids[nid])
        return got

    def pin_range(self) -> tuple[float, float]:
        """The pin's span along the canonical axis: c_a short of both closed bore ends."""
        tp = self.tpl
        a = tp.cap_length + tp.axial_clearance
        return a, tp.hinge_length - a

    def pin_node(self) -> Node:
        """The canonical pin: one rod of radius r_p over :meth:`pin_range`."""
        x0, x1 = self.pin_range()
        return csg.cylinder_x(x0, x1, self.tpl.pin_radius, 0, 0, self.nseg)

    def pin_nodes(self) -> tuple[Node, Node]:
        """(middle, ends): measuring pieces of the canonical pin (one capless rod in the blind
        bore) for the hinge check. The middle (the rod less 0.5 mm each end) meets the bore at
        the radial clearance; the ends (discs of radius r_p / 2 on the rod's end faces) meet the
        closed bore ends at the axial clearance, and nothing nearer."""
        x0, x1 = self.pin_range()
        r, n = self.tpl.pin_radius, self.nseg
        end = min(0.5, (x1 - x0) / 4)
        middle = csg.cylinder_x(x0 + end, x1 - end, r, 0, 0, n)
        ends = csg.union(csg.cylinder_x(x0, x0 + 0.05, r / 2, 0, 0, n),
                         csg.cylinder_x(x1 - 0.05, x1, r / 2, 0, 0, n))
        return middle, ends

    def describe(self, key) -> Node:
        """The one description of part ``key`` (a PanelKind or PIN), cached."""
        got = self._nodes.get(key)
        if got is None:
            got = (self.pin_node() if key == PIN else self.clip_node(key)
                   if isinstance(key, ClipKind) else self._bracket_nodes[key]
                   if isinstance(key, Bracket) else self.panel_node(key))
            self._nodes[key] = got
        return got

    # --- meshes ----------------------------------------------------------------------------
    def part(self, key) -> Manifold:
        """The manifold3d mesh of part ``key`` (evaluated from :meth:`describe`), cached."""
        got = self._meshes.get(key)
        if got is None:
            got = csg.to_manifold(self.describe(key), self._evaluated)
            self._meshes[key] = got
        return got

    def panel(self, kind: PanelKind) -> Manifold:
        """The panel body of ``kind``, cached."""
        return self.part(kind)

    def pin(self) -> Manifold:
        """The canonical pin body (one capless rod), cached."""
        return self.part(PIN)

    def pin_parts(self) -> tuple[Manifold, Manifold]:
        """(middle, ends) of the canonical pin as meshes (the hinge check measures each)."""
        if "pin_parts" not in self._meshes:
            self._meshes["pin_parts"] = tuple(csg.to_manifold(n) for n in self.pin_nodes())
        return self._meshes["pin_parts"]

    def evaluate(self, keys, workers: int = 1, progress: Progress = SILENT) -> None:
        """Evaluate the numbered panels among ``keys`` (each its own boolean: its body less its
        digits) in up to ``workers`` processes (fabkit.parallel.ordered_map; from
        :data:`PARALLEL_PANELS` panels on). Every numbered panel, whatever ``workers``, is
        then the manifold rebuilt from its mesh, and :meth:`mesh_arrays` is that mesh as
        evaluated, so checks and files do not depend on the worker count. Cost: one boolean
        per numbered panel, split over the workers."""
        from fabkit.parallel import ordered_map

        todo = [k for k in dict.fromkeys(keys) if self.numbered(k) and k not in self._arrays]
        if not todo:
            return
        for k in todo:  # the bodies the digits are cut from: once here, inherited by workers
            node = self.describe(k)
            base = node.base if isinstance(node, csg.Difference) else node
            csg.to_manifold(base, self._evaluated).num_tri()
        batches = [todo[i:i + 32] for i in range(0, len(todo), 32)]
        workers = workers if len(todo) >= PARALLEL_PANELS else 1
        with progress.step("numbered panels", total=len(todo)) as advance:
            for batch, got in zip(batches, ordered_map(
                    _mesh_batch, batches, workers=workers, shared=self, fork=True,
                    on_result=lambda r: advance(len(r))), strict=True):
                for k, (v, t) in zip(batch, got, strict=True):
                    self._arrays[k] = (v, t)
                    self._meshes[k] = Manifold(Mesh64(vert_properties=v,
                                                      tri_verts=t.astype(np.uint64)))

    def mesh_arrays(self, key) -> tuple[np.ndarray, np.ndarray] | None:
        """(vertices (V, 3) float64, triangles (T, 3) int64) of part ``key`` as evaluated by
        :meth:`evaluate`, or None when it was not."""
        return self._arrays.get(key)

    @property
    def kinds_built(self) -> int:
        return sum(1 for k in self._meshes if isinstance(k, tuple))
