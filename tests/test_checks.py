"""manifold3d checks: they hold on a good product and fail on wrong ones."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import strip_stacking
from manifold3d import Manifold

from fabkit.checks.collide import candidate_pairs
from fabkit.checks.run import checks_dict, failed, run_checks
from fabkit.checks.solids import (
    check_folded,
    check_hinges,
    check_solids,
    check_stacked,
)
from fabkit.fabrication.assembly import build_assembly
from fabkit.fabrication.template import load_template
from fabkit.stacking.hamiltonian import hamiltonian_stacking
from fabkit.stacking.model import Stacking
from fabkit.surface.voxels import surface_from_voxels

L3 = [(0, 0, 0), (1, 0, 0), (0, 1, 0)]


@pytest.fixture(scope="module")
def tpl():
    return load_template("fdm-pla")


@pytest.fixture()
def l14(tpl):
    return build_assembly(hamiltonian_stacking(surface_from_voxels(np.array(L3), "l-14")), tpl)


@pytest.fixture(scope="module")
def l14_exact(tpl):
    """l-14 in 2 piles, exact (one pile of l-14 has no exact stacking): passes every check,
    the shape check included (the hamiltonian one-pile ``l14`` misses the shape)."""
    from fabkit.stacking.solver import solve_tree_stacking
    from fabkit.surface.models import model

    return build_assembly(solve_tree_stacking(model("l-14"), 2, seed=0, exact=True), tpl)


def test_good_product_passes_every_check(l14_exact):
    l14 = l14_exact
    results = run_checks(l14)
    assert not failed(results), [r.line() for r in results]
    names = [r.name for r in results]
    assert names == ["solids", "stacked", "hinge clearance", "folded", "shape", "printable"]
    hinge = results[2].measured
    assert hinge["radial_min_median_max_mm"][0] >= 0.3 - 1e-4
    assert hinge["axial_min_median_max_mm"][0] == pytest.approx(0.3, abs=1e-4)
    st = results[1].measured
    assert st["overlapping"] == 0 and st["min_gap_joined_mm"] >= 0.3 - 1e-4
    d = checks_dict(results, l14)
    assert d["ok"] and d["checks"][0]["name"] == "solids"


def test_bridges_between_three_piles_pass(tpl):
    asm = build_assembly(strip_stacking(3, "side"), tpl)
    results = run_checks(asm)
    assert not failed(results)


def _slide_inner_panel(asm, h: int, by: float) -> int:
    """Slide hinge h's inner panel (its knuckles and fused pin) along the hinge axis by ``by``
    mm in its own frame (Body.local); returns its body index."""
    ax = asm.axes[h]
    inner = next(q for q, sd in ((ax.parent, ax.parent_side), (ax.child, ax.child_side))
                 if asm.panel_kinds[q][sd].role == "inner")
    d = np.linalg.solve(asm.frames[inner][:3, :3], ax.direction / np.linalg.norm(ax.direction))
    shift = np.eye(4)
    shift[:3, 3] = by * d
    asm.bodies[inner].local = asm.bodies[inner].local @ shift
    return inner


def test_pin_moved_into_its_neighbouring_knuckle_fails(l14):
    _slide_inner_panel(l14, 0, l14.template.knuckle_length / 2)  # into the outer knuckles
    r = check_stacked(l14)
    assert not r.ok and r.measured["overlapping"] >= 1
    assert not check_hinges(l14).ok


def test_panel_moved_into_the_gap_fails(l14):
    below = int(np.argsort([p.z for p in l14.poses])[-3])  # two levels down: not hinged to top
    l14.frames[below, 2, 3] += l14.template.pitch + l14.template.gap / 2
    r = check_stacked(l14)
    assert not r.ok
    assert r.measured["too_close"] + r.measured["overlapping"] >= 1
    assert r.worst and "panel" in r.worst[0]


@pytest.mark.parametrize("field", ["hinge.radial_clearance=0", "hinge.axial_clearance=0"])
def test_zero_clearance_fails(field):
    tpl0 = load_template("fdm-pla", [field], validate=False)
    asm = build_assembly(hamiltonian_stacking(surface_from_voxels(np.array(L3), "l-14")), tpl0)
    results = run_checks(asm, motion=False, folded=False)
    bad = {r.name for r in failed(results)}
    assert "hinge clearance" in bad or "stacked" in bad
    h = results[2]
    assert not h.ok and h.worst


def test_two_panels_on_one_level_fail(tpl):
    st = strip_stacking(3, "side")
    stacked = st.stacked.copy()
    stacked[2] = stacked[0]  # panel 2 now lies on panel 0: same cell, same level
    bad = Stacking(st.surface, st.root, st.hinges, stacked)
    asm = build_assembly(bad, tpl)
    r = check_stacked(asm)
    assert not r.ok and r.measured["overlapping"] >= 1
    assert any("panel-0000 x panel-0002" in w for w in r.worst)


def test_folded_state_is_measured(l14):
    f = check_folded(l14)
    assert f.ok and "lattice_mismatch" in f.measured


def test_pin_moved_into_its_knuckles_fails_the_folded_check(l14):
    """The folded check fails when a hinge part reaches into another body in the 3D state:
    here an inner panel slid along its hinge's axis, its knuckles and pin into the outer
    panel's knuckles (they move with their panels when folding)."""
    inner = _slide_inner_panel(l14, 0, l14.template.knuckle_length / 2)
    r = check_folded(l14)
    assert not r.ok and r.measured["overlapping"] >= 1
    assert any(l14.bodies[inner].name in w for w in r.worst)


def test_broad_phase_finds_exactly_the_touching_boxes():
    boxes = np.array([[0, 0, 0, 1, 1, 1], [1.05, 0, 0, 2, 1, 1], [5, 5, 5, 6, 6, 6],
                      [0.5, 0.5, 0.5, 0.7, 0.7, 0.7]], float)
    assert candidate_pairs(boxes, 0.0).tolist() == [[0, 3]]
    assert candidate_pairs(boxes, 0.1).tolist() == [[0, 1], [0, 3]]


# ---------------------------------------------------------------- negative tests: motion, solids


def test_solids_fail_on_an_empty_part(l14):
    real = l14.part
    bad = l14.bodies[3].part  # one panel kind (with its hinge halves) made empty
    l14.part = lambda b: Manifold() if b.part == bad else real(b)
    r = check_solids(l14)
    first = next(b.name for b in l14.bodies if b.part == bad)
    assert not r.ok and any(w.startswith(first) and "volume 0" in w for w in r.worst)


@pytest.mark.parametrize("scale", [(1.5, 1, 1), (-1, 1, 1)])
def test_solids_fail_on_a_placement_that_is_no_rigid_motion(l14, scale):
    """A stretched or mirrored body placement is no rigid motion of its part."""
    b = l14.bodies[3]
    b.local = b.local @ np.diag([*scale, 1.0])
    r = check_solids(l14)
    assert not r.ok and r.worst == ["a placement is not a rigid motion"]


def test_solids_pass_on_the_good_product(l14):
    r = check_solids(l14)
    assert r.ok and r.worst == [] and r.measured["min_volume_mm3"] > 0


def _without_seconds(report) -> dict:
    d = report.to_dict()
    for c in d["checks"]:
        c.pop("seconds")
    return d


def test_checks_in_two_processes_report_the_same(l14_exact, monkeypatch):
    """Above PARALLEL_BODIES bodies the checks run in two forked processes (printable apart):
    the report is the one the checks give in one process, in CHECKS order; and a failure
    found in the second process fails the report just the same."""
    import fabkit.checks.run as run

    one = run.run_report(l14_exact, workers=1)
    monkeypatch.setattr(run, "PARALLEL_BODIES", 1)
    two = run.run_report(l14_exact, workers=2)
    assert _without_seconds(two) == _without_seconds(one)
    assert [r.name for r in two.results] == [r.name for r in one.results]
    monkeypatch.setattr(run, "CHECKS", [_island_check if c is run._printable else c
                                        for c in run.CHECKS])
    monkeypatch.setattr(run, "APART", (_island_check,))
    got = run.run_report(l14_exact, workers=2)
    assert got.status == "failed" and [r.name for r in got.failed] == ["printable"]
    assert [r.name for r in got.results] == [r.name for r in one.results]


def _island_check(_asm, _o):
    """A printable check that finds an island (run in the second process)."""
    from fabkit.checks.solids import CheckResult

    return CheckResult("printable", False, {"islands": 1}, ["panel-0000: an island"])


def test_a_folded_check_measured_on_numbered_panels_is_not_reused():
    """measured_on_bounds: only a pair check that settled every pair with a numbered panel on
    its bracket bounds (or a build without numbers) holds after the numbered panels are
    rebuilt; one that measured a numbered panel itself (unbracketed, or no bracketing at
    all) runs again."""
    from fabkit.checks.solids import CheckResult, measured_on_bounds

    def r(**m):
        return CheckResult("folded", True, m)

    assert measured_on_bounds(r(bracketed=5, unbracketed=0), labels=True)
    assert not measured_on_bounds(r(bracketed=5, unbracketed=1), labels=True)
    assert not measured_on_bounds(r(bracketed=0, unbracketed=0), labels=True)
    assert measured_on_bounds(r(bracketed=0, unbracketed=0), labels=False)
    assert not measured_on_bounds(r(pairs=3), labels=False)
