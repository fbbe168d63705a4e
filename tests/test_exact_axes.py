"""Exact axis placement (issue 9.1, EXACTNESS.md): with every 90-degree hinge's axis on the
stacking's axis face, the thick folded state is the model scaled by P, exactly."""

from __future__ import annotations

import numpy as np
import pytest

from fabkit.checks.shape import check_shape
from fabkit.checks.solids import check_folded, check_stacked
from fabkit.fabrication.assembly import build_assembly
from fabkit.fabrication.template import load_template
from fabkit.graph import dual_graph
from fabkit.kinematics import Pose, axis_face, stack_tree, stacked_corners
from fabkit.stacking.model import Hinge, Stacking
from fabkit.surface.voxels import surface_from_voxels
from fabkit.tree import Tree

# a 2 x 1 x 1 box (10 panels, every edge 90 degrees but the two flat ones in the middle) and a
# Hamiltonian path over it; the folds below are stackings without two panels in one place
BOX_PATH = [4, 0, 1, 3, 2, 7, 8, 5, 6, 9]
V, M, S = "valley", "mountain", "side"
FOLDS = {
    # all 90-degree 180-degree folds valley (a mountain fold only across the flat edge)
    "all-valley": [V, S, V, S, M, V, S, V, S],
    # all mountain: side folds across 90-degree edges must put their axis on the back face
    "all-mountain": [M, S, M, S, V, M, S, M, S],
    # valley and mountain across 90-degree edges: not exact
    "mixed": [V, M, V, M, V, M, V, M, V],
}


def box_stacking(folds: list[str]) -> Stacking:
    surf = surface_from_voxels(np.array([[0, 0, 0], [1, 0, 0]]), "box-2")
    g = dual_graph(surf)
    pairs = zip(BOX_PATH, BOX_PATH[1:], strict=False)
    hinges = [(a, b, f) for (a, b), f in zip(pairs, folds, strict=True)]
    poses = stack_tree(g, Tree.from_hinges(surf.n_faces, BOX_PATH[0], hinges), Pose(0, 0, 0, 0, 1))
    assert len({(p.x, p.y, p.z) for p in poses}) == len(poses)  # one panel per place
    return Stacking(surf, BOX_PATH[0], tuple(Hinge(*h) for h in hinges), stacked_corners(poses))


@pytest.fixture(scope="module")
def tpl():
    return load_template("fdm-pla")


@pytest.mark.parametrize("name,face", [("all-valley", "front"), ("all-mountain", "back")])
def test_an_exact_stacking_folds_exactly_onto_the_scaled_model(tpl, name, face):
    st = box_stacking(FOLDS[name])
    g = dual_graph(st.surface)
    assert axis_face(g, [(h.parent, h.child, h.fold) for h in st.hinges]) == face
    asm = build_assembly(st, tpl)
    for ax, h in zip(asm.axes, st.hinges, strict=True):
        if h.fold != "side" or abs(g.edges[h.parent, h.child]["dihedral"]) == 90:
            assert ax.side == {"valley": "front", "mountain": "back", "side": face}[h.fold]
    r = check_shape(asm)
    m = r.measured
    assert r.ok, r.line()
    # centres within 1e-6 mm of the similarity fit, at scale P, normals exact
    assert m["residual_max_mm"] < 1e-6 and m["normal_max_deg"] < 1e-5
    assert m["scale_mm"] == pytest.approx(tpl.edge + 2 * tpl.offset, abs=1e-6)
    # every panel's mid-plane g/2 + t/2 from the surface
    assert abs(m["reference_offset_mm"]) == pytest.approx(tpl.gap / 2 + tpl.thickness / 2,
                                                          abs=1e-6)
    # cut edges meet; hinged edges too
    assert m["cut_edges"] == 20 - 9  # 20 model edges, 9 tree hinges
    assert m["cut_edge_max_mm"] < 1e-6 and m["hinged_edge_max_mm"] < 1e-6
    # and the thick stacked and folded states stay clean
    assert check_stacked(asm).ok and check_folded(asm).ok


def test_a_mixed_stacking_is_off_by_about_a_pitch(tpl):
    st = box_stacking(FOLDS["mixed"])
    asm = build_assembly(st, tpl)
    r = check_shape(asm)
    assert not r.ok
    pitch = tpl.thickness + tpl.gap
    assert r.measured["cut_edge_max_mm"] > pitch / 2
    assert r.measured["residual_max_mm"] > 0.5


def test_side_folds_follow_the_axis_face_not_the_face_that_is_up(tpl):
    """The all-mountain stacking with its side folds' axes on the front face instead of the
    axis face (back) misses the model: the axis face is what makes it exact."""
    from fabkit.kinematics import hinge_axes, unfold_frames

    asm = build_assembly(box_stacking(FOLDS["all-mountain"]), tpl)
    g = dual_graph(asm.stacking.surface)
    hinges = [(h.parent, h.child, h.fold) for h in asm.stacking.hinges]
    dims = tpl.dimensions()
    good = unfold_frames(asm.frames, hinge_axes(g, asm.poses, hinges, dims), asm.stacking.root,
                         1.0)
    assert check_shape(asm, good).ok
    up = unfold_frames(asm.frames, hinge_axes(g, asm.poses, hinges, dims, face="front"),
                       asm.stacking.root, 1.0)
    bad = check_shape(asm, up)
    assert not bad.ok and bad.measured["cut_edge_max_mm"] > 1.0


def test_hinge_side_rules():
    from fabkit.kinematics import hinge_side

    assert hinge_side("valley", "back") == "front" and hinge_side("mountain", "front") == "back"
    for face in ("front", "back"):  # side folds across 90-degree edges: the axis face
        assert hinge_side("side", face, 90, 1) == face == hinge_side("side", face, -90, -1)
    # flat side folds are exact on either face: the face that is up, so they print on top
    assert hinge_side("side", "back", 0, 1) == "front"
    assert hinge_side("side", "front", 0, -1) == "back"
