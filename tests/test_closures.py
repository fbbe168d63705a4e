"""Cut-edge closures (issue 9.4): on model edges that are not tree hinges, a round knuckle with
a through bore on each panel, on the two halves of one hinge span at the edge's virtual axis;
closed, the bores line up for a pin put in by hand, which makes the edge one more hinge and
closes a loop of the shape. The stacked check covers them printed, the folded check engaged,
the printable check layer by layer."""

from __future__ import annotations

import dataclasses
from functools import lru_cache

import numpy as np
import pytest

from fabkit.checks.printable import find_islands
from fabkit.checks.solids import check_folded, check_stacked, closure_engagement
from fabkit.fabrication import csg
from fabkit.fabrication.assembly import build_assembly
from fabkit.fabrication.template import load_template
from fabkit.graph import dual_graph

ON = ["hinge.closures=true"]


@lru_cache(maxsize=2)
def _stacking(name: str, k: int):
    from fabkit.stacking.solver import solve_tree_stacking
    from fabkit.surface.models import model

    return solve_tree_stacking(model(name), k, seed=0, exact=True)


def _cut_edges(st) -> int:
    return dual_graph(st.surface).number_of_edges() - len(st.hinges)


@pytest.fixture()
def closed():
    return build_assembly(_stacking("mountain-34", 2), load_template("fdm-pla", ON))


def test_closures_print_and_engage(closed):
    asm = closed
    assert len(asm.closures) > 0
    assert len(asm.closures) + asm.open_cut_edges == _cut_edges(asm.stacking)
    names = [c.name for c in asm.closures]
    assert all(n.startswith("closure-") for n in names) and len(set(names)) == len(names)
    for c in asm.closures:
        assert asm.panel_kinds[c.a][c.a_side].closure == 0
        assert asm.panel_kinds[c.b][c.b_side].closure == 0
    assert check_stacked(asm).ok  # printed: no overlap, gaps kept
    assert find_islands(asm)[0] == []  # printable layer by layer
    f = check_folded(asm)
    assert f.ok and f.measured["closures"] == len(asm.closures)
    assert f.measured["closure_offset_max_mm"] < 1e-6  # engaged exactly


def test_a_pin_goes_through_both_knuckles(closed):
    """Closed, one rod of the hinge's pin diameter along the span clears both panels by the
    radial clearance: the hand-put pin fits through both bores."""
    asm = closed
    tp = asm.template
    rod = csg.to_manifold(csg.cylinder_x(-1.0, tp.hinge_length + 1.0, tp.pin_radius, 0, 0,
                                         tp.segments))
    frames = asm.panel_frames(1.0)
    world = asm.world(1.0)
    for c in asm.closures:
        fa = frames[c.a] @ asm.builder.pin_local(c.a_side, asm.panel_kinds[c.a][c.a_side])
        placed = rod.transform(np.ascontiguousarray(fa[:3, :4]))
        for q in (c.a, c.b):
            assert placed.min_gap(world[q], 1.0) >= tp.radial_clearance - 1e-6, c.name


def test_closures_are_off_by_default():
    st = _stacking("mountain-34", 2)
    asm = build_assembly(st, load_template("fdm-pla"))
    assert asm.closures == [] and asm.open_cut_edges == _cut_edges(st)
    assert check_folded(asm).measured["closures"] == 0


def test_a_closure_that_would_not_engage_fails_the_folded_check(closed):
    """Tampered: panel b's knuckle moved to the other half of its edge (its geometry with it):
    in the 3D state its bore is nowhere near panel a's, and the folded check says so."""
    asm = closed
    c = asm.closures[0]
    spec = asm.panel_kinds[c.b][c.b_side]
    kind = list(asm.panel_kinds[c.b])
    kind[c.b_side] = dataclasses.replace(spec, half=1 - spec.half)
    asm.panel_kinds[c.b] = tuple(kind)
    asm.bodies[c.b].part = tuple(kind)
    off = closure_engagement(asm, asm.panel_frames(1.0))[0]
    assert off[1] > 1.0
    r = check_folded(asm)
    assert not r.ok and any(w.startswith(f"{c.name}: not engaged") for w in r.worst)
