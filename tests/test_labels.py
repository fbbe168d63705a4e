"""Part labels (issue 11.4): every panel carries its number debossed on its hidden (back) face,
in a seven-segment font of boxes, legible at 20 mm panels with a 0.4 mm nozzle."""

from __future__ import annotations

import csv
import dataclasses

import numpy as np
import pytest
from helpers import strip_stacking

from fabkit.checks.printable import find_islands
from fabkit.errors import InputError
from fabkit.fabrication import csg
from fabkit.fabrication.assembly import build_assembly
from fabkit.fabrication.parts import Label, PartBuilder
from fabkit.fabrication.template import load_template

PLAIN = (None,) * 4


def _deboss(tpl, text: str, digits: int):
    """(labelled panel, the same panel unlabelled) meshes of a plain panel."""
    pb = PartBuilder(tpl)
    return pb.part((*PLAIN, Label(text, digits))), pb.part(PLAIN)


def test_every_panel_carries_its_own_number():
    asm = build_assembly(strip_stacking(12, "valley"), load_template("fdm-pla"))
    panels = [b for b in asm.bodies if b.kind == "panel"]
    assert [b.part[4].text for b in panels] == [str(b.index) for b in panels]
    assert [b.name for b in panels] == [f"panel-{int(b.part[4].text):04d}" for b in panels]
    assert {b.part[4].digits for b in panels} == {2}  # sized for the longest number, 11
    assert len({repr(b.part) for b in panels}) == 12  # each its own part


def test_labels_off_share_parts_by_kind():
    asm = build_assembly(strip_stacking(12, "valley"),
                         load_template("fdm-pla", ["label.enabled=false"]))
    panels = [b for b in asm.bodies if b.kind == "panel"]
    assert all(len(b.part) == 4 for b in panels)
    assert len({repr(b.part) for b in panels}) < 12


@pytest.mark.parametrize("name", ["fdm-pla", "sls-nylon"])
def test_deboss_is_on_the_back_face_and_as_deep_as_the_template_says(name):
    tpl = load_template(name, ["panel.lightened=false"])  # solid: the deboss alone differs
    lab, plain = _deboss(tpl, "80", 2)
    lay = PartBuilder(tpl).label_layout(2)
    t = tpl.thickness
    removed = plain.volume() - lab.volume()
    assert removed > 0
    # all the removed material lies between the back face (w = 0) and the deboss depth
    cut = plain - lab
    lo, hi = np.array(cut.bounding_box()).reshape(2, 3)
    assert lo[2] >= -1e-6 and hi[2] <= lay.depth + 1e-6
    assert lay.depth == tpl.label_depth
    # the front face is untouched: the slices near it are the same
    assert abs(lab.slice(t - 0.1).area() - plain.slice(t - 0.1).area()) < 1e-6
    assert lab.slice(lay.depth / 2).area() < plain.slice(lay.depth / 2).area() - 1.0
    # the segments of "80": 7 + 6 of the font's boxes, each stroke wide, depth deep
    w, _ = csg.glyph_metrics(lay.height, lay.stroke)
    k, h = lay.stroke, lay.height
    seg = {"a": w * k, "d": w * k, "g": w * k, "b": k * (h + k) / 2, "c": k * (h + k) / 2,
           "e": k * (h + k) / 2, "f": k * (h + k) / 2}
    # the union of overlapping boxes: bars and verticals share k x k corners
    area_8 = sum(seg.values()) - 10 * k * k
    area_0 = sum(v for s, v in seg.items() if s != "g") - 4 * k * k
    assert removed == pytest.approx((area_8 + area_0) * lay.depth, rel=1e-6)


@pytest.mark.parametrize("name", ["fdm-pla", "sls-nylon"])
def test_a_lightened_panel_keeps_a_solid_pad_under_its_number(name):
    tpl = load_template(name)
    lab, plain = _deboss(tpl, "8", 3)
    lay = PartBuilder(tpl).label_layout(3)
    mid = tpl.thickness / 2
    c = tpl.edge / 2
    square = csg.to_manifold(csg.box((c - lay.pad / 2 + 0.01,) * 2 + (mid - 0.1,),
                                     (c + lay.pad / 2 - 0.01,) * 2 + (mid + 0.1,)))
    assert (lab ^ square).volume() == pytest.approx(square.volume(), rel=1e-6)  # solid pad
    assert (plain ^ square).volume() < 0.8 * square.volume()  # the pocket of an unlabelled one


def test_text_reads_from_outside_the_back_face():
    """Mirrored: seen from -w (x flipped), the first digit is on the left."""
    tpl = load_template("fdm-pla", ["panel.lightened=false"])
    lab, plain = _deboss(tpl, "17", 2)
    cut = plain - lab
    # a "1" has no top bar; a "7" has one: seen from -w, the left glyph is at larger local x
    lay = PartBuilder(tpl).label_layout(2)
    top = cut.slice(lay.depth / 2)
    s = tpl.edge
    bars = [(x0, x1) for x0, y0, x1, y1 in (c.bounds() for c in top.decompose())
            if y1 > lay.origin[1] + lay.height - 1e-6 and (x1 - x0) > 2 * lay.stroke]
    assert len(bars) == 1  # only the 7 has a top bar
    x0, x1 = bars[0]
    assert (x0 + x1) / 2 < s / 2  # the 7, read second, lies at smaller local x (mirrored)


def test_legible_at_20_mm_with_a_04_mm_nozzle():
    """Stroke >= 2 nozzle widths, glyphs >= 5 strokes, depth >= 3 layers, and four digits (an
    800-panel build) still fit a 20 mm panel inside its hooks."""
    tpl = load_template("fdm-pla", ["panel.edge=20", "panel.thickness=4.4", "hinge.knuckles=3"],
                        validate=False)
    pb = PartBuilder(tpl)
    for digits in (1, 2, 3, 4):
        lay = pb.label_layout(digits)
        assert lay.stroke >= 2 * 0.4
        assert lay.height >= 5 * lay.stroke
        assert lay.depth >= 3 * 0.2 - 1e-9
        assert lay.origin[0] >= pb.tab_reach() + lay.stroke - 1e-9
        assert lay.origin[0] + lay.width <= tpl.edge - pb.tab_reach() - lay.stroke + 1e-9


def test_labels_that_do_not_fit_are_refused_with_advice_that_works():
    tpl = load_template("fdm-pla", ["panel.edge=12"], validate=False)
    with pytest.raises(InputError, match="label.enabled=false"):
        PartBuilder(tpl).label_layout(4)
    with pytest.raises(InputError, match="label.height"):
        load_template("fdm-pla", ["label.height=-1"])
    with pytest.raises(InputError, match="label.depth"):
        load_template("fdm-pla", ["label.depth=6.0"])  # leaves no floor under it
    with pytest.raises(InputError, match="label.stroke"):
        load_template("fdm-pla", ["label.stroke=0.5"])  # under two nozzle widths
    off = load_template("fdm-pla", ["panel.edge=12", "label.enabled=false"], validate=False)
    assert not off.labels


def test_template_without_a_label_section_builds_without_labels():
    """An older run folder's template.json (no [label]) rebuilds the geometry it had."""
    from fabkit.fabrication.template import template_from_fields

    tpl = load_template("fdm-pla")
    fields = {k: v for k, v in tpl.fields.items() if k != "label"}
    old = template_from_fields(fields)
    assert not old.labels


def test_deboss_facing_down_prints_without_islands():
    """In a pile facings alternate, so half the numbers face down: the grooves bridge and the
    glyph counters rest on the label pad of the panel below (every panel has one, of one
    size). Tampered so that the panel below has no pad, the counters float over its pocket
    and the check finds them."""
    st = strip_stacking(4, "valley")
    tpl = load_template("fdm-pla", ["label.height=6"])
    asm = build_assembly(st, tpl)
    downs = [i for i, p in enumerate(asm.poses) if p.f > 0 and p.z > 0]
    assert downs == [2]  # panel 2 faces up: its number (back face) faces down onto panel 1
    islands, _ = find_islands(asm)
    assert not [s for s in islands if s.feature == "panel"]

    class OddWithoutPad(PartBuilder):  # even panels: an 8 by the rim, over the pocket below
        def label_nodes(self, label):
            if int(label.text) % 2:
                return None, None
            pad, glyphs = super().label_nodes(Label("8", 1))
            down = np.eye(4)
            down[1, 3] = -15.0
            return csg.moved(pad, down), csg.moved(glyphs, down)

    bad = build_assembly(st, tpl, builder=OddWithoutPad(tpl))
    islands, _ = find_islands(bad)
    assert {bad.bodies[s.body].name for s in islands if s.feature == "panel"} == {"panel-0002"}


def _loose(n: int):
    """A surface of ``n`` unit quads that share no edge (no hinges, no cut edges)."""
    from fabkit.surface.quad import QuadSurface

    verts = [(3 * i + x, y, 0) for i in range(n) for x, y in ((0, 0), (1, 0), (1, 1), (0, 1))]
    return QuadSurface(f"loose-{n}", np.array(verts),
                       np.arange(4 * n).reshape(n, 4))


def _back_to_back(pairs, o_low: int, o_high: int, n: int = 10):
    """A stacking of ``n`` loose panels where each (low, high) of ``pairs`` shares one cell
    back to back, as a mountain fold stacks them: ``low`` at level 0 with its back face
    (its number) up, orientation ``o_low``, ``high`` at level 1 with its back face down,
    ``o_high``; every other panel alone in its own cell, back down on the bed."""
    from fabkit.kinematics import Pose, stacked_corners
    from fabkit.stacking.model import Stacking

    poses: list = [None] * n
    for cell, (low, high) in enumerate(pairs):
        poses[low] = Pose(2 * cell, 0, 0, o_low, -1)
        poses[high] = Pose(2 * cell, 0, 1, o_high, 1)
    cell = len(pairs)
    for i in range(n):
        if poses[i] is None:
            poses[i], cell = Pose(2 * cell, 0, 0, 0, 1), cell + 1
    return Stacking(_loose(n), 0, (), stacked_corners(poses))


# each number with a counter (0, 6, 8, 9) face down over one that faces up, and the reverse
PAIRS = ((1, 8), (3, 0), (5, 6), (7, 9), (2, 4))


@pytest.mark.parametrize("edge", [17.0, 20.0])
def test_numbers_back_to_back_leave_no_floating_counter(edge):
    """Issue 9.5 (table-1964 on prusa-mk4: the counter of panel-0286's number over
    panel-0285's groove): two panels back to back, at every pair of orientations, each
    pair's numbers lie in opposite halves of the cell, so no glyph counter of the number that
    faces down floats over the groove of the one below. With both numbers centred over each
    other (the placement before the fix) the same stacks print 0.6-1.9 mm^2 islands, one
    stroke wide (glyphs of 5 strokes, the least: larger panels have wider counters), and
    the check finds them."""
    from fabkit.printers import with_edge

    tpl = with_edge("fdm-pla", [], edge, 1)

    class Centred(PartBuilder):  # both numbers in the panel's middle, as before the fix
        def label_nodes(self, label):
            lay = self.label_layout(label.digits)
            pad, glyphs = super().label_nodes(Label(label.text, label.digits, 0))
            up = np.eye(4)
            up[1, 3] = (tpl.edge - lay.height) / 2 - lay.origin[1]
            return pad, csg.moved(glyphs, up)

    caught = set()
    for o_low in range(4):
        for o_high in range(4):
            st = _back_to_back(PAIRS, o_low, o_high)
            islands, _ = find_islands(build_assembly(st, tpl))
            assert islands == [], (o_low, o_high)
            if (o_low, o_high) not in ((0, 0), (0, 2)):
                continue
            bad = build_assembly(st, tpl, builder=Centred(tpl))
            caught |= {bad.bodies[s.body].name for s in find_islands(bad)[0]}
    assert caught == {"panel-0000", "panel-0006", "panel-0008", "panel-0009"}


def test_label_turn_puts_a_face_down_number_in_the_other_half():
    """At every stacked pose (4 orientations, 2 facings) the number lies in the cell's -y
    half when its face looks down and in the +y half when it looks up, inside the label pad
    and the label region; a frame that is no stacked panel's is refused."""
    from fabkit.fabrication.parts import label_turn
    from fabkit.kinematics import Pose, stacked_frame

    tpl = load_template("fdm-pla")
    pb, dims = PartBuilder(tpl), tpl.dimensions()
    lay = pb.label_layout(3)
    region = csg.node_bounds(pb.label_region(3))
    for f in (1, -1):
        for o in range(4):
            frame = stacked_frame(Pose(0, 0, 0, o, f), dims)
            label = Label("808", 3, label_turn(frame))
            pad, glyphs = pb.label_nodes(label)
            lo, hi = csg.node_bounds(glyphs)
            assert (region[0] <= lo).all() and (hi <= region[1]).all()
            assert (csg.node_bounds(pad)[0][:2] <= lo[:2]).all()
            corners = np.array([[x, y, 0.0, 1.0] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])])
            y = (corners @ frame.T)[:, 1] - dims.offset  # in the cell
            mid = tpl.edge / 2
            if f > 0:  # back face (the number) down
                assert y.max() <= mid + 1e-9 and y.min() < mid - lay.height + 1e-6, (o, f)
            else:
                assert y.min() >= mid - 1e-9 and y.max() > mid + lay.height - 1e-6, (o, f)
    with pytest.raises(ValueError, match="stacked panel frame"):
        label_turn(np.eye(4) * 0.5)


def test_bom_lists_the_number_on_every_panel(build_run):
    rows = list(csv.DictReader(open(build_run / "bom.csv")))
    panels = [r for r in rows if r["kind"] == "panel"]
    assert panels and all(r["label"] == str(int(r["part"].split("-")[1])) for r in panels)
    assert all(r["label"] == "" for r in rows if r["kind"] != "panel")


def _tree_numbers(st, az=-58.0, el=28.0):
    """(scene, numbered panels, screen quad of every panel) of ``tree.png``'s numbers."""
    from fabkit.report.pictures import _model_scene, _panel_numbers
    from fabkit.report.scene import view_matrix

    view = view_matrix(az, el)
    tint = np.full((st.n, 3), 0.9)
    scene, depth, visible = _model_scene(st, view, tint, False)
    before = len(scene.polys)
    done = _panel_numbers(scene, st, depth, visible, tint)
    quads = scene.project(st.surface.corners().astype(float))[..., :2]
    glyphs = list(zip(scene.polys[before:], scene.depth[before:], strict=True))
    return done, quads, glyphs, depth


def _inside(pts, quad) -> bool:
    """Every point of ``pts`` inside the convex screen quad ``quad``."""
    sign = None
    for a, b in zip(quad, np.roll(quad, -1, axis=0), strict=True):
        cross = (b[0] - a[0]) * (pts[:, 1] - a[1]) - (b[1] - a[1]) * (pts[:, 0] - a[0])
        s = np.sign(cross[np.abs(cross) > 1e-12])
        if len(s) == 0:
            continue
        if not (np.all(s == s[0]) and (sign is None or s[0] == sign)):
            return False
        sign = s[0]
    return True


def test_tree_picture_numbers_each_panel_on_itself_with_its_own_number():
    """tree.png writes N on panel N (the number debossed on panel-N, the BOM's label): each
    glyph lies inside its own panel's screen image and is sorted with that panel (hidden with
    it); a glyph moved onto the neighbouring panel is caught."""
    st = strip_stacking(12, "valley")
    done, quads, glyphs, depth = _tree_numbers(st, el=70.0)
    assert done == set(range(12))
    panel_of = {float(d): i for i, d in enumerate(depth)}
    seen = set()
    for poly, d in glyphs:
        i = panel_of[d]
        seen.add(i)
        assert _inside(poly, quads[i]), i
    assert seen == done
    poly, d = glyphs[0]
    i = panel_of[d]
    other = i + 1 if i + 1 < st.n else i - 1
    moved = poly + (quads[other].mean(axis=0) - quads[i].mean(axis=0))
    assert not _inside(moved, quads[i])


def test_tree_picture_leaves_numbers_off_when_too_small_to_read():
    from fabkit.report.pictures import MIN_NUMBER_PX, TREE_AXES_PX

    n = int(TREE_AXES_PX[0] / MIN_NUMBER_PX * 6)  # a strip whose panels are a few pixels
    done, _, glyphs, _ = _tree_numbers(strip_stacking(n, "valley"), az=-90.0, el=0.0)
    assert done == set() and glyphs == []


def test_unfolding_guide_names_the_panels_by_their_numbers():
    """The guide's steps (unfold.json, the report) name panels panel-N whose debossed label
    and BOM label are N (motion owns the guide text; this pins the numbering)."""
    import re

    from fabkit.export.bom import bom_rows
    from fabkit.motion import plan_unfolding

    asm = build_assembly(strip_stacking(4, "valley"), load_template("fdm-pla"))
    plan = plan_unfolding(asm)
    label = {r["part"]: r["label"] for r in bom_rows(asm)}
    named = [m for s in plan.steps for m in re.findall(r"panel-(\d+)", s.text)]
    assert named
    assert all(label[f"panel-{m}"] == str(int(m)) for m in named)


def _slots(pb: PartBuilder, halves, grow: float):
    """The sockets of the four sides (``halves``: Socket.half each) as one solid, every slot
    ``grow`` mm larger on every side (its L-infinity neighbourhood)."""
    from fabkit.fabrication.parts import side_frame

    boxes = []
    for side, half in enumerate(halves):
        lo, hi = pb.socket_box(half=half)
        box = csg.box(tuple(lo - [grow, grow, 1.0]), tuple(hi + grow))
        boxes.append(csg.moved(box, side_frame(side, pb.s)))
    return csg.to_manifold(csg.union(*boxes))


@pytest.mark.parametrize("edge", [17.0, 18.0, 20.0])
@pytest.mark.parametrize("name", ["fdm-pla", "sls-nylon"])
def test_no_socket_cuts_a_number_or_comes_within_a_wall_of_it(name, edge):
    """At the smallest panels (17-20 mm) a four-digit text box ends 2.2-3.7 mm from the edges
    its ends face, and a closure socket reaches 3.5 mm in: the socket beside a number takes
    the half of its side away from it (PartBuilder.socket_half). With a socket on every side,
    at every turn, the grooves of 8888 (every segment) meet neither the sockets nor the
    sockets grown by Template.min_wall (two perimeters; grown as boxes, so the Euclidean wall
    is at least that), and the numbered panel's deboss removes the whole groove (no socket
    took any of it). The whole slots (the geometry before) cut the end digits at 17-18 mm
    (10-23 % of the groove) and leave 0.2 mm at 20 mm."""
    from fabkit.fabrication.parts import Socket
    from fabkit.printers import with_edge

    tpl = with_edge(name, [], edge, 4)
    pb, wall = PartBuilder(tpl), tpl.min_wall
    inside = csg.to_manifold(csg.box((0, 0, 0), (edge, edge, tpl.thickness)))
    for turn in range(4):
        label = Label("8888", 4, turn)
        grooves = csg.to_manifold(pb.label_nodes(label)[1]) ^ inside
        halves = [pb.socket_half(side, label) for side in range(4)]
        assert sum(h is not None for h in halves) == 2  # the two sides the text's ends face
        for grow in (0.0, wall - 1e-6):
            assert (grooves ^ _slots(pb, halves, grow)).volume() < 1e-9, (turn, grow)
        pad = pb.label_nodes(label)[0]  # the body the number is cut from keeps the pad

        def removed(sockets, label=label, pad=pad):
            return (csg.to_manifold(pb.panel_body(sockets, pad)).volume()
                    - pb.part((*sockets, label)).volume())

        assert removed(tuple(Socket(h) for h in halves)) == pytest.approx(grooves.volume(),
                                                                          abs=1e-6)
        # the geometry before: whole slots
        assert (grooves ^ _slots(pb, [None] * 4, wall - 1e-6)).volume() > 0.01
        cut = (grooves ^ _slots(pb, [None] * 4, 0.0)).volume() / grooves.volume()
        assert cut > 0.05 if edge < 20 else cut == 0.0
        assert removed((Socket(),) * 4) < grooves.volume() * (0.95 if edge < 20 else 1.001)


def _old_rule_halves(pb: PartBuilder, side: int, label: Label) -> bool:
    """68733ae's rule: a socket halved when the build's whole text box (``label.digits``
    wide, at the label's turn) came within Template.min_wall of the whole slot."""
    lay, s = pb.label_layout(label.digits), pb.s
    x0, y0 = lay.origin
    box = csg.quarter_turn((x0, y0), (x0 + lay.width, y0 + lay.height), label.turn,
                           (s / 2, s / 2))
    return pb.socket_gap(side, None, box) < pb.tpl.min_wall - 1e-9


@pytest.mark.parametrize("name", ["fdm-pla", "sls-nylon"])
def test_a_socket_halves_only_where_the_panels_own_glyphs_need_it(name):
    """Issue 11.7: a socket halves only where a glyph the panel prints (its own digits at its
    turn, PartBuilder.glyph_rects) comes within Template.min_wall of the whole slot. The old
    rule measured the build's whole text box, so numbers shorter than the longest (7, 42 in a
    build of three-digit numbers) and a 1 at the text's end (mirrored, 100's 1 lies at the
    +x end, its two strokes on the inner side) halved sockets they leave a wall from: on
    table-154 k=4 at 17 mm, 102 of 155 clips where 22 need it. 888 still halves at both
    ends, 100 at its 0's end. With the sockets socket_half gives, the grooves meet neither
    the slots nor the slots grown by the wall; whole sockets beside 888 come within it, and
    beside 8888 (four digits, 17 mm) they cut the groove: the deboss removes less of the
    panel than the groove is."""
    from fabkit.fabrication.parts import Socket
    from fabkit.printers import with_edge

    edge, digits = 17.0, 3
    tpl = with_edge(name, [], edge, digits)
    pb, wall = PartBuilder(tpl), tpl.min_wall
    inside = csg.to_manifold(csg.box((0, 0, 0), (edge, edge, tpl.thickness)))
    texts = ("7", "42", "100", "888")
    saved = 0
    for text in texts:
        for turn in range(4):
            label = Label(text, digits, turn)
            grooves = csg.to_manifold(pb.label_nodes(label)[1]) ^ inside
            halves = [pb.socket_half(side, label) for side in range(4)]
            old = [_old_rule_halves(pb, side, label) for side in range(4)]
            assert sum(old) == 2  # the old rule: both sides the text box's ends face
            assert all(o or h is None for o, h in zip(old, halves, strict=True))
            saved += sum(o and h is None for o, h in zip(old, halves, strict=True))
            need = sum(h is not None for h in halves)
            if text in ("7", "42"):
                assert need == 0, (text, turn)  # shorter than the build's longest number
            elif text == "100":
                assert need == 1, (text, turn)  # the 0's end only
            else:
                assert need == 2, (text, turn)  # every 8 reaches both ends
            for grow in (0.0, wall - 1e-6):
                assert (grooves ^ _slots(pb, halves, grow)).volume() < 1e-9, (text, turn)
            if need:  # the tampered panel: whole sockets beside this number
                assert (grooves ^ _slots(pb, [None] * 4, wall - 1e-6)).volume() > 1e-3
    assert saved >= 4 * (len(texts) - 1)
    if name == "fdm-pla":  # a number cut by whole sockets: the deboss misses part of it
        label = Label("8888", 4, 0)
        pb4 = PartBuilder(with_edge(name, [], edge, 4))
        grooves = csg.to_manifold(pb4.label_nodes(label)[1]) ^ inside
        pad = pb4.label_nodes(label)[0]
        whole = (Socket(),) * 4
        removed = (csg.to_manifold(pb4.panel_body(whole, pad)).volume()
                   - pb4.part((*whole, label)).volume())
        assert removed < 0.95 * grooves.volume()
        halves = tuple(Socket(pb4.socket_half(side, label)) for side in range(4))
        removed = (csg.to_manifold(pb4.panel_body(halves, pad)).volume()
                   - pb4.part((*halves, label)).volume())
        assert removed == pytest.approx(grooves.volume(), abs=1e-6)


def test_the_coupon_numbers_its_flaps_in_the_panel_numbers_font():
    """The clearance coupon's digits are the panel numbers' drawing (csg.seven_segment, the
    template's label stroke), embossed 0.6 mm: what a flap has above its top face is that
    text, 6 mm tall where it fits."""
    from fabkit.fabrication.coupon import build_coupon

    tpl = load_template("fdm-pla")
    flap = {b.name: b for b in build_coupon(tpl, [0.3])}["flap-c30"].solid
    t = tpl.thickness
    y0 = tpl.offset + 16.0 - 8.0  # the text box's lower edge (the knuckles are far below)
    top = flap ^ csg.to_manifold(csg.box((-1e3, y0 - 0.5, t), (1e3, 1e3, t + 1)))
    want = csg.to_manifold(csg.seven_segment("30", 6.0, tpl.label_stroke, (0, 0), 0.0, 0.6))
    assert top.volume() == pytest.approx(want.volume(), abs=1e-6)
    size = [np.subtract(*np.array(m.bounding_box()).reshape(2, 3)[::-1]) for m in (top, want)]
    assert np.allclose(size[0], size[1])


@pytest.mark.parametrize("name", ["fdm-pla", "sls-nylon"])
def test_every_coupon_flap_holds_its_digits_at_every_panel_edge_the_template_accepts(name):
    """Issue 9.5: at small-panel hinge scale (printers.with_edge: knuckles scaled with the
    panel) a coupon hinge is 4.6-7 mm long, shorter than two digits at 5 strokes (5.8 mm),
    and the flap was as long as its hinge, so its digits stood past its ends. At every edge
    the template accepts from 15 to 60 mm, what stands on each flap's top face (its digits)
    lies inside the flap's slab with Template.min_wall to spare on every side, at least 5
    strokes tall; the flaps stay apart. On the old geometry (a flap as long as its hinge) the
    digits overhang: at 15 mm they start 2.6 mm in and end 0.8 mm from a 7.6 mm flap's end
    (fdm-pla), past a 7 mm one (sls-nylon), and at 17 mm a 4.6 mm flap holds 5.8 mm."""
    from fabkit.fabrication.coupon import build_coupon, clearances
    from fabkit.printers import with_edge

    seen = set()
    for edge in (15.0, 16.0, 17.0, 18.0, 20.0, 22.0, 25.0, 30.0, 40.0, 60.0):
        try:
            tpl = with_edge(name, [], edge, 2)
        except InputError:
            continue
        seen.add(edge)
        values = clearances(tpl)
        bodies = {b.name: b.solid for b in build_coupon(tpl, values)}
        t, e, wall, k = tpl.thickness, tpl.offset, tpl.min_wall, tpl.label_stroke
        y0 = e + 16.0 - 8.0 - 0.5  # below the digits, far above the knuckles
        spans = []
        for c in values:
            flap = bodies[f"flap-c{round(c * 100):02d}"]
            slab = np.array((flap ^ csg.to_manifold(csg.box((-1e3, y0, 0.0), (1e3, 1e3, t))))
                            .bounding_box())
            top = np.array((flap ^ csg.to_manifold(csg.box((-1e3, y0, t + 1e-6),
                                                           (1e3, 1e3, t + 5))))
                           .bounding_box())
            assert top[3] - top[0] > 0 and top[4] - top[1] >= 5 * k - 1e-9, (edge, c)
            assert top[0] >= slab[0] + wall - 1e-9 and top[3] <= slab[3] - wall + 1e-9, \
                (edge, c, top, slab)
            assert top[4] <= slab[4] - wall + 1e-9, (edge, c)
            spans.append((slab[0], slab[3]))
        assert all(b[0] - a[1] >= 1.0 for a, b in zip(spans, spans[1:], strict=False)), edge
    assert {17.0, 20.0, 60.0} <= seen and (name == "fdm-pla" or 15.0 in seen)


def _socket_wall(pb: PartBuilder, label: Label) -> float:
    """The least wall (mm, in the back face) between ``label``'s glyphs and the sockets of a
    panel with a closure on every side, each socket halved as :meth:`socket_half` says."""
    rects = pb.glyph_rects(label)
    return min(pb.socket_gaps(side, pb.socket_half(side, label), rects) for side in range(4))


@pytest.mark.parametrize("name, edge", [("sls-nylon", e) for e in
                                        (15.0, 16.0, 17.0, 18.0, 19.0, 20.0)]
                         + [("fdm-pla", 20.0)])
def test_every_number_keeps_a_wall_from_every_socket(name, edge):
    """Issue 11.3: at 15-16 mm sls-nylon panels a number's far side (5 strokes of 0.8 mm, 4.0
    mm under the middle line) lay 3.5 mm from the edge it faces, exactly where a closure
    socket reaches: groove and slot touched with no wall (19 of 34 numbers of mountain-34
    at 15 mm). In a powder bed the derived stroke now thins to fit (PartBuilder.label_layout,
    parts.POWDER_LEAST_STROKE). At every edge and digit count the template accepts, every
    number (all of up to 2 digits, samples of 3 and 4) at every turn keeps Template.min_wall from
    every socket (a closure on every side, halved as socket_half says), and the label stays
    legible by the template's rule (5 strokes, the stroke at least two perimeters in FDM,
    POWDER_LEAST_STROKE in a powder bed, inside the hooks). Fails on 555971e at 15 mm (wall
    0) and 16 mm (0.5 mm)."""
    from fabkit.fabrication.parts import POWDER_LEAST_STROKE
    from fabkit.printers import with_edge

    seen = 0
    for digits in (1, 2, 3, 4):
        try:
            tpl = with_edge(name, [], edge, digits)
        except InputError:
            assert digits == 4 and edge < 17, (name, edge, digits)
            continue
        pb, wall = PartBuilder(tpl), tpl.min_wall
        lay = pb.label_layout(digits)
        least = POWDER_LEAST_STROKE if tpl.powder_bed else wall
        assert lay.stroke >= least - 1e-9 and lay.height >= 5 * lay.stroke - 1e-9
        assert lay.stroke == (tpl.label_stroke if edge >= 17 else pytest.approx(lay.stroke))
        assert lay.origin[0] >= pb.tab_reach() + lay.stroke - 1e-9
        texts = ([str(n) for n in range(10 ** digits)] if digits < 3
                 else [str(n) for n in range(0, 10 ** digits, 7 if digits == 3 else 53)]
                 + ["8" * digits, "1" + "0" * (digits - 1)])
        for text in texts:
            for turn in range(4):
                label = Label(text, digits, turn)
                got = _socket_wall(pb, label)
                assert got >= wall - 1e-9, (name, edge, text, turn, got)
                seen += 1
        if edge < 17:  # the old layout (5 strokes of 0.8 mm under the middle line) fails
            w0 = csg.text_width(digits, 4.0, 0.8)
            old = PartBuilder(tpl)
            old._layouts[digits] = dataclasses.replace(
                lay, height=4.0, stroke=0.8, width=w0, origin=((edge - w0) / 2, edge / 2 - 4.0))
            assert _socket_wall(old, Label("8" * digits, digits, 0)) < wall - 0.2
        if edge < 17:  # the geometry too: the grooves meet no socket grown by the wall
            label = Label("8" * digits, digits, 0)
            halves = [pb.socket_half(side, label) for side in range(4)]
            inside = csg.to_manifold(csg.box((0, 0, 0), (edge, edge, tpl.thickness)))
            grooves = csg.to_manifold(pb.label_nodes(label)[1]) ^ inside
            assert (grooves ^ _slots(pb, halves, wall - 1e-6)).volume() < 1e-9
    assert seen


def test_sls_numbers_that_cannot_thin_to_fit_are_refused():
    """A stroke the user gives (label.stroke) is kept, and FDM keeps its two perimeters: where
    5 such strokes do not fit between the middle line and a wall from the closure sockets
    (15-16 mm panels) the layout is refused in one line naming what to change; with_edge
    names the smallest panel that builds (17 mm)."""
    from fabkit.printers import edge_overrides, with_edge

    tpl = with_edge("sls-nylon", [], 15.0, 2)
    given = load_template("sls-nylon", [*edge_overrides("sls-nylon", [], 15.0, 2),
                                        "label.stroke=0.8"])
    assert tpl.label_stroke == given.label_stroke == 0.8
    assert PartBuilder(tpl).label_layout(2).stroke == 0.64
    with pytest.raises(InputError, match="closure sockets.*label.enabled=false"):
        PartBuilder(given).label_layout(2)
    for edge in (15.0, 16.0):
        with pytest.raises(InputError, match="--panel 17"):
            with_edge("fdm-pla", [], edge, 2)
