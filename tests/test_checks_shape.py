"""The shape check: it passes an exact folded state and fails wrong ones (issue 9.2, 13.5)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from helpers import strip_stacking

from fabkit.checks.shape import SHAPE_TOL_MM, check_shape, fit_similarity
from fabkit.exchange.stacking_json import read_stacking
from fabkit.fabrication.assembly import build_assembly
from fabkit.fabrication.template import load_template
from fabkit.graph import dual_graph
from fabkit.kinematics import Pose, stack_tree, stacked_corners
from fabkit.stacking.model import Hinge, Stacking
from fabkit.surface.voxels import surface_from_voxels
from fabkit.tree import Tree

DATA = Path(__file__).parent / "data"


@pytest.fixture(scope="module")
def tpl():
    return load_template("fdm-pla")


def cube_stacking(leaf_fold: str = "valley") -> Stacking:
    """A unit cube in 3 piles whose 90-degree hinges all have their axis on the front face:
    bottom, east and west side by side facing up (two side folds), each with one valley child
    on top of it (north, top, south). ``leaf_fold="mountain"`` puts the top under the east
    panel instead: its axis then lies on the back face, which mixes the two."""
    surf = surface_from_voxels(np.array([(0, 0, 0)]), "cube")
    face = {tuple(v): i for i, v in enumerate(surf.normals().tolist())}
    b, t = face[(0, 0, -1)], face[(0, 0, 1)]
    w, e = face[(-1, 0, 0)], face[(1, 0, 0)]
    s, n = face[(0, -1, 0)], face[(0, 1, 0)]
    hinges = [(b, w, "side"), (b, e, "side"), (b, n, "valley"), (e, t, leaf_fold),
              (w, s, "valley")]
    poses = stack_tree(dual_graph(surf), Tree.from_hinges(surf.n_faces, b, hinges),
                       Pose(0, 0, 0, 0, 1))
    return Stacking(surf, b, tuple(Hinge(*h) for h in hinges), stacked_corners(poses))


def test_an_exact_configuration_passes(tpl):
    r = check_shape(build_assembly(cube_stacking(), tpl))
    m = r.measured
    assert r.ok, r.line()
    assert m["residual_max_mm"] < 1e-6 and m["cut_edge_max_mm"] < 1e-6
    assert m["normal_max_deg"] < 1e-3 and m["hinged_edge_max_mm"] < 1e-6
    assert m["scale_mm"] == pytest.approx(tpl.edge + 2 * tpl.offset)
    # every panel's mid-plane half a thickness and half a gap behind the surface (front axes)
    assert m["reference_offset_mm"] == pytest.approx(-(tpl.thickness + tpl.gap) / 2)
    assert m["cut_edges"] == 12 - 5


def test_a_flat_strip_passes(tpl):
    r = check_shape(build_assembly(strip_stacking(3, "side"), tpl))
    assert r.ok and r.measured["cut_edges"] == 0, r.line()


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_a_panel_moved_by_1_mm_fails(tpl, axis):
    asm = build_assembly(cube_stacking(), tpl)
    frames = asm.panel_frames(1.0).copy()
    frames[2, axis, 3] += 1.0
    r = check_shape(asm, frames)
    assert not r.ok
    assert r.measured["cut_edge_max_mm"] > SHAPE_TOL_MM or r.measured["residual_max_mm"] > 0.5
    assert any("panel-0002" in w for w in r.worst)


def test_a_panel_turned_by_a_degree_fails_on_normals(tpl):
    asm = build_assembly(cube_stacking(), tpl)
    frames = asm.panel_frames(1.0).copy()
    a = np.radians(1.0)
    rot = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    centre = frames[4, :3, :3] @ np.array([tpl.edge / 2, tpl.edge / 2, tpl.thickness / 2]) \
        + frames[4, :3, 3]
    frames[4, :3, :3] = rot @ frames[4, :3, :3]
    frames[4, :3, 3] = centre - frames[4, :3, :3] @ np.array(
        [tpl.edge / 2, tpl.edge / 2, tpl.thickness / 2])
    r = check_shape(asm, frames)
    assert not r.ok and r.measured["normal_max_deg"] > 0.5


def test_mixing_front_and_back_axes_fails_by_about_a_pitch(tpl):
    r = check_shape(build_assembly(cube_stacking("mountain"), tpl))
    assert not r.ok
    assert r.measured["cut_edge_max_mm"] > tpl.pitch / 2


def test_mountain_34_k2_as_main_stacked_it_fails_by_about_15_mm(tpl):
    """The solver's mountain-34 k=2 stacking before the exactness constraint (main 81545e1):
    its 90-degree hinges mix valley (front axis) and mountain (back axis) folds."""
    st = read_stacking(DATA / "mountain-34-k2-mixed.stacking.json")
    r = check_shape(build_assembly(st, tpl))
    m = r.measured
    assert not r.ok
    assert 10 < m["residual_max_mm"] < 25 and 10 < m["cut_edge_max_mm"] < 30
    assert m["cut_edges"] == 35 and m["cut_edges_over_tol"] >= 20


def test_the_fit_recovers_a_known_similarity():
    rng = np.random.default_rng(3)
    m = rng.normal(size=(40, 3)) * 5
    n = rng.normal(size=(40, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    q *= np.sign(np.linalg.det(q))
    c = (61.0 * m - 2.5 * n) @ q.T + [4.0, -7.0, 2.0]
    r, lam, delta, t = fit_similarity(m, n, c, n @ q.T)
    assert lam == pytest.approx(61.0) and delta == pytest.approx(-2.5)
    assert np.allclose(r, q) and np.allclose(t, [4.0, -7.0, 2.0])


def test_run_checks_fails_on_a_failed_shape_check(tpl):
    """The shape check is enforced: a stacking that mixes valley and mountain across
    90-degree corners is built as it is, and its failed shape check fails the build."""
    from fabkit.checks import run

    asm = build_assembly(read_stacking(DATA / "mountain-34-k2-mixed.stacking.json"), tpl)
    results = run.run_checks(asm, motion=False, folded=False)
    shape = next(r for r in results if r.name == "shape")
    assert not shape.ok and shape.fails and shape in run.failed(results)
    report = run.ChecksReport(results, "m", "t", {})
    assert report.lines()[-1].startswith("failed: ") and "shape" in report.lines()[-1]
    assert any(s.startswith("try: shape:") for s in report.lines())


def test_the_fit_of_a_flat_model_turned_in_its_plane():
    """All normals equal (a flat model): the in-plane turn comes from the centres alone, and
    a start far from it must not collapse the scale (panel-81 at k=2 once fitted lambda 0)."""
    m = np.array([(x + 0.5, y + 0.5, 0.0) for x in range(9) for y in range(9)])
    n = np.tile([0.0, 0.0, 1.0], (len(m), 1))
    q = np.array([[0.0, 1, 0], [-1, 0, 0], [0, 0, 1]])
    c = (63.4 * m) @ q.T + [10.0, 20.0, 134.125]
    for kw in ({"scale": 63.4}, {"prior": (63.4, 0.0)}):
        r, lam, _, t = fit_similarity(m, n, c, n @ q.T, **kw)
        fitted = (lam * m) @ r.T + t
        assert lam == pytest.approx(63.4) and np.abs(fitted - c).max() < 1e-9
