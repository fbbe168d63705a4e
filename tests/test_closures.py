"""Cut-edge closures (issue 9.4): on every model edge that is not a tree hinge, a clip printed
beside the stack and pressed, once unfolded, into a socket in each panel's back face. The
stacked and printable checks cover the clips printed, the folded check engaged (and fails on a
clip that misses its socket)."""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import pytest
from manifold3d import Manifold

from fabkit.checks.printable import find_islands
from fabkit.checks.solids import check_folded, check_solids, check_stacked, closure_engagement
from fabkit.fabrication.assembly import build_assembly
from fabkit.fabrication.parts import ClipKind, PartBuilder, Socket
from fabkit.fabrication.template import load_template
from fabkit.graph import dual_graph

OFF = ["hinge.closures=false"]


@lru_cache(maxsize=4)
def _stacking(name: str, k: int):
    from fabkit.stacking.solver import solve_tree_stacking
    from fabkit.surface.models import model

    return solve_tree_stacking(model(name), k, seed=0, exact=True)


def _cut_edges(st) -> int:
    return dual_graph(st.surface).number_of_edges() - len(st.hinges)


@lru_cache(maxsize=2)
def _closed(name: str = "mountain-34", k: int = 2):
    return build_assembly(_stacking(name, k), load_template("fdm-pla"))


def test_closures_are_on_by_default_on_every_cut_edge():
    asm = _closed()
    assert load_template("fdm-pla").closures and load_template("sls-nylon").closures
    assert len(asm.closures) == _cut_edges(asm.stacking) and asm.open_cut_edges == 0
    names = [c.name for c in asm.closures]
    assert all(n.startswith("closure-") for n in names) and len(set(names)) == len(names)
    assert {c.dihedral for c in asm.closures} == {0, 90, -90}  # flat, convex and concave
    for c in asm.closures:
        assert isinstance(asm.panel_kinds[c.a][c.a_side], Socket)
        assert isinstance(asm.panel_kinds[c.b][c.b_side], Socket)
    # loose parts: not among the stack's bodies (the unfolding does not carry them)
    assert len(asm.bodies) == asm.stacking.n
    assert [b.name for b in asm.printed()[0][asm.stacking.n:]] == names


def test_clips_print_beside_the_stack_and_engage():
    asm = _closed()
    assert check_solids(asm).ok
    assert check_stacked(asm).ok  # printed: no overlap, gaps kept, clips included
    islands, _ = find_islands(asm)
    assert islands == []
    f = check_folded(asm)
    assert f.ok and f.measured["closures"] == len(asm.closures)
    assert f.measured["closure_offset_max_mm"] < 1e-6  # engaged exactly
    # each clip's pegs are inside both panels' slabs (in their sockets), on every kind
    s, t = asm.template.edge, asm.template.thickness
    slab = Manifold.cube((s, s, t))
    bodies, tr = asm.closed()
    n = asm.stacking.n
    for i, c in enumerate(asm.closures):
        clip = asm.part(bodies[n + i]).transform(np.ascontiguousarray(tr[n + i][:3, :4]))
        for q in (c.a, c.b):
            inside = (clip ^ slab.transform(np.ascontiguousarray(tr[q][:3, :4]))).volume()
            assert inside > 50.0, (c.name, q, inside)


def test_clips_stand_on_the_bed_outside_the_stack():
    asm = _closed()
    bodies, tr = asm.printed()
    n = asm.stacking.n
    stack_hi = max(float((tr[i] @ [0, 0, 0, 1])[0]) for i in range(n))
    z0 = min(asm.part(b).transform(np.ascontiguousarray(m[:3, :4])).bounding_box()[2]
             for b, m in zip(bodies[:n], tr[:n], strict=True))
    for b, m in zip(bodies[n:], tr[n:], strict=True):
        box = asm.part(b).transform(np.ascontiguousarray(m[:3, :4])).bounding_box()
        assert abs(box[2] - z0) < 1e-9 and box[0] > stack_hi
        assert np.allclose(m[:3, :3], np.eye(3))  # standing: its profile flat, z along the edge


def test_closure_map_is_the_exact_closed_edge():
    """The map from panel b's edge coordinates to a's (PartBuilder.closure_map) is what the
    exact folded state gives on every cut edge, and it is an involution."""
    from fabkit.fabrication.parts import side_frame

    asm = _closed()
    pb, s = asm.builder, asm.template.edge
    fr = asm.panel_frames(1.0)
    for c in asm.closures:
        got = (np.linalg.inv(fr[c.a] @ side_frame(c.a_side, s)) @ fr[c.b]
               @ side_frame(c.b_side, s))
        want = pb.closure_map(c.dihedral, c.face)
        assert np.allclose(got, want, atol=1e-9), c.name
        assert np.allclose(want @ want, np.eye(4), atol=1e-12)


def test_a_clip_that_misses_fails_the_folded_check():
    """Tampered: panel b of one closure moved 1 mm along its edge normal in the 3D state; its
    socket is then 1 mm from the clip's peg and the folded check fails, naming the closure."""
    asm = build_assembly(_stacking("mountain-34", 2), load_template("fdm-pla"))
    c = asm.closures[0]
    fr = asm.panel_frames(1.0).copy()
    fr[c.b][:3, 3] += fr[c.b][:3, 2]  # 1 mm along b's normal
    off = closure_engagement(asm, fr)[0]
    assert abs(off - 1.0) < 1e-6
    asm.panel_frames = lambda t=0.0, _fr=fr, _orig=asm.panel_frames: _fr if t == 1.0 else _orig(t)
    r = check_folded(asm)
    assert not r.ok and any(w.startswith(f"{c.name}: not engaged") for w in r.worst)


def test_a_clip_of_the_wrong_kind_collides_in_the_folded_check():
    """Tampered: a flat edge's clip given a convex one's geometry: engaged on panel a, its
    second peg lies inside panel a's neighbour's way -- the folded check reports overlaps."""
    asm = build_assembly(_stacking("mountain-34", 2), load_template("fdm-pla"))
    c = next(c for c in asm.closures if c.dihedral == 0)
    c.part = ClipKind(-90, c.face)
    r = check_folded(asm)
    assert not r.ok and any(c.name in w and "overlap" in w for w in r.worst)


def test_closures_off():
    st = _stacking("mountain-34", 2)
    asm = build_assembly(st, load_template("fdm-pla", OFF))
    assert asm.closures == [] and asm.open_cut_edges == _cut_edges(st)
    assert not any(isinstance(x, Socket) for k in asm.panel_kinds for x in k)
    assert check_folded(asm).measured["closures"] == 0


@pytest.mark.parametrize("key, value", [("hinge.closure_width", -1.0),
                                        ("hinge.closure_clearance", 1.0)])
def test_closure_sizes_that_do_not_work_are_refused(key, value):
    from fabkit.errors import InputError

    with pytest.raises(InputError, match="closure"):
        load_template("fdm-pla", [f"{key}={value}"])


def test_small_panels_get_short_clips_and_solid_bosses():
    """A 36 mm panel with a 3 mm frame: the clip is shortened to the edge's middle and the
    socket keeps a wall in a boss; l-14 builds and folds with every clip."""
    tpl = load_template("fdm-pla", ["panel.edge=36", "panel.frame_width=3",
                                    "hinge.closure_width=60"])
    assert tpl.closure_width == pytest.approx(tpl.closure_room) and tpl.closure_width < 60
    pb = PartBuilder(tpl)
    assert pb.socket_boss(0) is not None
    plain, sock = pb.part((None,) * 4), pb.part((Socket(), None, None, None))
    assert sock.volume() > plain.volume()  # the boss is more than the slot takes
    st = _stacking("l-14", 2)
    asm = build_assembly(st, tpl)
    assert len(asm.closures) == _cut_edges(st) and check_folded(asm).ok


def test_the_clip_prints_as_one_profile():
    """Every layer of a clip standing on its end face is the same profile: its slices at the
    bottom, middle and top have one region of one area."""
    pb = PartBuilder(load_template("fdm-pla"))
    for kind in (ClipKind(0, "front"), ClipKind(90, "front"), ClipKind(-90, "front"),
                 ClipKind(90, "back"), ClipKind(-90, "back")):
        m = pb.part(kind)
        z0, z1 = m.bounding_box()[2], m.bounding_box()[5]
        areas = [m.slice(z).area() for z in (z0 + 0.1, (z0 + z1) / 2, z1 - 0.1)]
        assert len(m.slice((z0 + z1) / 2).decompose()) == 1, kind
        assert max(areas) - min(areas) < 1e-6, kind


def test_cut_edges_that_do_not_close_stay_open():
    """A one-pile Hamiltonian stacking of l-14 mixes valley and mountain across 90-degree
    corners (not exact): the cut edges whose panels miss each other get no clip, the others do,
    and the folded check passes on the clips it has."""
    from fabkit.stacking.hamiltonian import hamiltonian_stacking
    from fabkit.surface.models import model

    st = hamiltonian_stacking(model("l-14"))
    asm = build_assembly(st, load_template("fdm-pla"))
    assert 0 < asm.open_cut_edges and len(asm.closures) + asm.open_cut_edges == _cut_edges(st)
    assert check_folded(asm).ok


def test_the_coupon_carries_the_closure_fit_test():
    """fabkit coupon (closures on): the product's clip and a plate with its socket at a range
    of clearances; the clip's peg fits each socket with that clearance on both sides."""
    from fabkit.fabrication.coupon import build_coupon, clearances, closure_clearances

    tpl = load_template("fdm-pla")
    values = closure_clearances(tpl)
    assert tpl.closure_clearance in values and len(values) == 5
    bodies = {b.name: b for b in build_coupon(tpl, clearances(tpl, count=3))}
    gauge, clip = bodies["closure-gauge"].solid, bodies["closure-clip"].solid
    assert gauge.min_gap(clip, 2.0) > 1.0  # side by side on the bed
    assert clip.volume() == pytest.approx(PartBuilder(tpl).part(ClipKind(0, "front")).volume())
    widths = sorted(round(tpl.closure_peg + 2 * c, 6) for c in values)
    z = tpl.thickness - tpl.closure_depth / 2
    full = Manifold.cube((1e3, 1e3, 1e-3)).translate((-500, -500, z))
    cut_area = sum(w * (tpl.closure_width + (w - tpl.closure_peg)) for w in widths)
    solid_area = (gauge ^ full).volume() / 1e-3
    plate_area = (Manifold.hull(gauge) ^ full).volume() / 1e-3
    assert plate_area - solid_area == pytest.approx(cut_area, rel=1e-6)
    assert not load_template("fdm-pla", OFF).closures
    assert "closure-clip" not in {b.name for b in build_coupon(load_template("fdm-pla", OFF),
                                                                 [0.3])}


def test_a_clip_beside_another_voxels_hinge_steps_around_its_line():
    """Two voxels meeting only along an edge: on each half of it one voxel's edge is a tree
    hinge and the other's a cut edge. The plain L of that clip reaches the virtual axis, where
    the other voxel's knuckles turn (poly500 --subdivide 2 failed the folded check so: 32
    clip x panel overlaps); the stepped clip keeps PartBuilder.axis_keepout from the line, and
    the shape folds with every clip engaged. Tampered: the plain clip back -- overlaps."""
    from dataclasses import replace

    from helpers import edge_contact_stacking

    asm = build_assembly(edge_contact_stacking(), load_template("fdm-pla"))
    g = dual_graph(asm.stacking.surface)
    tree = {(min(h.parent, h.child), max(h.parent, h.child)) for h in asm.stacking.hinges}
    shared = {(min(u, v), max(u, v)) for u, v, d in g.edges(data=True) if "ends" in d}
    assert len(shared) == 4 and len(shared & tree) == 2  # a hinge and a clip on each half
    stepped = [c for c in asm.closures if c.part.stepped]
    assert {(c.a, c.b) for c in stepped} == shared - tree
    assert len(asm.closures) == _cut_edges(asm.stacking) and asm.open_cut_edges == 0
    pb = asm.builder
    for c in stepped:
        assert pb.clip_axis_room(c.part) >= pb.axis_keepout() - 1e-9
        assert pb.clip_axis_room(replace(c.part, stepped=False)) < 1e-9
    f = check_folded(asm)
    assert f.ok, f.worst
    assert f.measured["stepped_closures"] == len(stepped) and f.measured["overlapping"] == 0
    for c in stepped:
        c.part = replace(c.part, stepped=False)
    r = check_folded(asm)
    assert not r.ok
    assert {w.split(": ")[0].split(" x ")[1] for w in r.worst} == {c.name for c in stepped}


def test_the_stepped_clip_is_one_locked_profile():
    """The stepped clip still prints as one profile (one region, every layer alike), with
    both pegs where the plain clip has them (the same socket fit and the same lock)."""
    pb = PartBuilder(load_template("fdm-pla"))
    plain, kind = ClipKind(90, "back"), ClipKind(90, "back", stepped=True)
    assert pb.clip_steps(kind) and not pb.clip_steps(ClipKind(-90, "back", stepped=True))
    m = pb.part(kind)
    z0, z1 = m.bounding_box()[2], m.bounding_box()[5]
    assert len(m.slice((z0 + z1) / 2).decompose()) == 1 and m.genus() == 0
    areas = [m.slice(z).area() for z in (z0 + 0.1, (z0 + z1) / 2, z1 - 0.1)]
    assert max(areas) - min(areas) < 1e-6
    pegs = [b for b in pb.clip_boxes(plain) if b[0][2] > -1 or b[0][1] > 6.6]
    assert len(pegs) == 2
    for lo, hi in pegs:  # the pegs (into a's socket, w > 0; into b's, n > e) are unchanged
        assert any(np.allclose(lo, a) and np.allclose(hi, b) for a, b in pb.clip_boxes(kind))


def _overhang(m: Manifold, dz: float = 0.1) -> float:
    """The largest area (mm^2) of a layer of ``m`` standing as it is that lies more than 45
    degrees out from the layer dz below it (0: every layer rests on the one below)."""
    z0, z1 = m.bounding_box()[2], m.bounding_box()[5]
    worst, below, z = 0.0, None, z0 + dz / 2
    while z < z1:
        layer = m.slice(z)
        if below is not None:
            worst = max(worst, (layer - below.offset(dz + 1e-4)).area())
        below, z = layer, z + dz
    return worst


@pytest.mark.parametrize("dihedral", [0, 90, -90])
def test_half_socket_clips_engage_and_print_on_their_plates(dihedral):
    """A clip whose sockets take half their side (beside a panel number, PartBuilder.
    socket_half) at 17 mm: each peg lies in its own panel's half socket, the clearance from
    its sides, and the clip standing on its end is one body whose every layer rests on the
    one below within 45 degrees -- a peg that starts above the end has a chamfered underside.
    Drawn as plain boxes (no chamfer), a peg that starts above the end is a ledge over air."""
    from fabkit.fabrication import csg
    from fabkit.printers import with_edge

    pb = PartBuilder(with_edge("fdm-pla", [], 17.0, 4))
    c = pb.tpl.closure_clearance
    for face in ("front", "back"):
        g = pb.closure_map(dihedral, face)
        for halves in ((1, 0), (0, 1), (1, 1), (0, 0)):
            kind = ClipKind(dihedral, face, False, *halves)
            boxes = pb.clip_boxes(kind)
            for (lo, hi), m, half in ((boxes[0], np.eye(4), halves[0]),
                                      (boxes[len(boxes) // 2], g, halves[1])):
                a, b = (m @ [*lo, 1.0])[:3], (m @ [*hi, 1.0])[:3]  # in its own panel's frame
                slo, shi = pb.socket_box(half=half)
                plo, phi = np.minimum(a, b), np.maximum(a, b)
                assert (plo[:2] >= slo[:2] + c - 1e-9).all()
                assert (phi[:2] <= shi[:2] - c + 1e-9).all()
                assert phi[2] == pytest.approx(shi[2] - c)
            clip = pb.part(kind)
            assert len(clip.decompose()) == 1 and _overhang(clip) < 1e-6, (face, halves)
            flat = csg.to_manifold(csg.union(*(csg.box((lo[1], -hi[2], lo[0]),
                                                       (hi[1], -lo[2], hi[0]))
                                               for lo, hi in boxes)))
            ledge = halves[0] == 1 or halves[1] == 0  # a peg starts above the lower end
            assert (_overhang(flat) > 1.0) == ledge, (face, halves)


def test_powder_bed_half_pegs_are_plain_boxes_that_fit_15_mm_panels():
    """In a powder bed (sls-nylon) the powder holds a peg that starts above the clip's end,
    so its half peg is a plain box and needs only its own thickness of edge: 15 mm panels
    (the template's smallest, issue 11.3) take half sockets beside their numbers. The FDM
    rule (a chamfer, the peg a wall longer than it stands off) would refuse them: the same
    template with process FDM is refused (since the label layout keeps a wall from the
    sockets, already by its numbers' layout: FDM keeps its stroke)."""
    from fabkit.errors import InputError
    from fabkit.fabrication import csg
    from fabkit.fabrication.parts import Label
    from fabkit.printers import with_edge

    sls = PartBuilder(with_edge("sls-nylon", [], 15.0, 3))
    assert sls.tpl.powder_bed and not PartBuilder(with_edge("fdm-pla", [], 17.0, 4)).tpl.powder_bed
    halves = {sls.socket_half(side, Label("888", 3, turn))
              for side in range(4) for turn in range(4)}
    assert halves & {0, 1}, "a three-digit number at 15 mm leaves no whole socket"
    kind = ClipKind(0, "front", False, 1, 0)  # both pegs start above the end it stands on
    boxes = sls.clip_boxes(kind)
    flat = csg.to_manifold(csg.union(*(csg.box((lo[1], -hi[2], lo[0]), (hi[1], -lo[2], hi[0]))
                                       for lo, hi in boxes)))
    assert sls.part(kind).volume() == pytest.approx(flat.volume(), rel=1e-9)  # no chamfer
    fdm_rule = sls.tpl.closure_depth - sls.tpl.closure_clearance + sls.tpl.min_wall
    lo, hi = sls.socket_box(clearance=False, half=1)
    assert sls.tpl.closure_peg <= hi[0] - lo[0] < fdm_rule  # fits as a box, not chamfered
    with pytest.raises(InputError, match="closure socket"):  # beside a number, or its layout
        fdm = PartBuilder(with_edge("sls-nylon", ["template.process=FDM"], 15.0, 3))
        for side in range(4):
            for turn in range(4):
                fdm.socket_half(side, Label("888", 3, turn))
