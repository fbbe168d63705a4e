"""The FDM hinge prints without support (issue 9.5): the pin is one body with the inner panel's
knuckles, printed over the outer panel's blind bore, the inner knuckles clipped to a 45-degree V
on their far side; the outer knuckles hang from their tabs. Measured: no island anywhere, even
on hinges that turn 270 degrees into the shape (whose inner hook sweeps the half-plane under
the axis, so no support may stand there)."""

from __future__ import annotations

import collections

import numpy as np
import pytest
from helpers import strip_stacking

import fabkit.fabrication.parts as parts_mod
from fabkit.checks.printable import check_printable, find_islands
from fabkit.checks.solids import check_folded, check_hinges, check_stacked
from fabkit.fabrication import csg
from fabkit.fabrication.assembly import build_assembly
from fabkit.fabrication.template import load_template
from fabkit.stacking.hamiltonian import hamiltonian_stacking
from fabkit.surface.voxels import surface_from_voxels

MOUNTAIN = [(x, y, 0) for x in range(3) for y in range(3)] + [(1, 1, 1)]


def _sweep(ax) -> int:
    return round(abs(np.degrees(ax.folded_angle - ax.stacked_angle)))


@pytest.fixture(scope="module")
def mountain():
    return hamiltonian_stacking(surface_from_voxels(np.array(MOUNTAIN), "mountain-34"))


def test_no_island_even_where_hinges_turn_270_degrees(mountain):
    """mountain-34 in one pile: 165 floating regions with a separate pin (99 knuckles, 66 pin
    caps), 33 with the capless pin (one inner knuckle per hinge), 11 with cradles (one per
    hinge turning 270 degrees); none with the pin fused into the inner knuckles."""
    asm = build_assembly(mountain, load_template("fdm-pla"))
    sweeps = collections.Counter(_sweep(ax) for ax in asm.axes)
    assert sweeps[270] > 0 and sweeps[180] > 0 and sweeps[90] > 0
    islands, _ = find_islands(asm)
    assert islands == []
    assert len(asm.bodies) == asm.stacking.n  # no separate pin bodies
    assert check_stacked(asm).ok and check_hinges(asm).ok and check_folded(asm).ok


def test_round_inner_knuckles_would_float(mountain, monkeypatch):
    """The V is what makes the inner knuckles print: with the round knuckle (the outer's
    outline) around the fused pin, every inner knuckle over the pile gap starts in mid-air,
    and the FDM printable check fails on them."""
    def round_knuckle(rk, rp, cut, face, segments):
        disc = csg.regular_polygon(rk, segments)
        return (csg.clip_outline(disc, v_min=cut) if face == "front"
                else csg.clip_outline(disc, v_max=cut))

    monkeypatch.setattr(parts_mod, "inner_knuckle_outline", round_knuckle)
    asm = build_assembly(mountain, load_template("fdm-pla"))
    islands, _ = find_islands(asm)
    above = sum(1 for ax in asm.axes if ax.stacked_angle != 0)  # inner panel above the axis
    assert len(islands) == above > 0
    assert {s.feature for s in islands} == {"knuckle"}
    r = check_printable(asm)
    assert r.status == "failed" and r.measured["islands"] == above


def test_the_pin_is_one_body_with_the_inner_panel(mountain):
    """In each hinge's frame the pin rod lies inside its inner panel's body and c_r from the
    outer panel's bore: the hinge check measures both clearances at the template's values."""
    tpl = load_template("fdm-pla")
    asm = build_assembly(mountain, tpl)
    pin = asm.builder.pin()
    tr = asm.transforms()
    frames = asm.hinge_transforms(tr)
    for h in (0, 7, 20):
        ax = asm.axes[h]
        roles = {q: asm.panel_kinds[q][sd].role
                 for q, sd in ((ax.parent, ax.parent_side), (ax.child, ax.child_side))}
        placed = pin.transform(np.ascontiguousarray(frames[h][:3, :4]))
        inner, outer = (asm.world()[q] for q in sorted(roles, key=lambda q: roles[q] != "inner"))
        assert (placed ^ inner).volume() == pytest.approx(placed.volume(), rel=1e-6)
        assert placed.min_gap(outer, 1.0) >= tpl.radial_clearance - 1e-6
    m = check_hinges(asm).measured
    assert m["radial_min_median_max_mm"][0] >= tpl.radial_clearance - 1e-4
    assert m["axial_min_median_max_mm"][0] == pytest.approx(tpl.axial_clearance, abs=1e-4)


def _pair_overlap(asm, steps: int = 24) -> float:
    """Largest overlap volume of the two bodies of a two-panel assembly while its hinge turns
    from the stacked state to the 3D state."""
    worst = 0.0
    for t in np.linspace(0.0, 1.0, steps + 1):
        a, b = asm.world(float(t))[:2]
        worst = max(worst, (a ^ b).volume())
    return worst


def test_a_hinge_turning_270_degrees_turns_freely():
    """The first hinge of the box (all-valley): turns 270 degrees into a convex corner; its
    two panels (pin fused into one) never overlap on the way."""
    from test_exact_axes import FOLDS, box_stacking

    asm = build_assembly(box_stacking(FOLDS["all-valley"]), load_template("fdm-pla"))
    ax = asm.axes[0]
    assert _sweep(ax) == 270
    worst = 0.0
    for t in np.linspace(0.0, 1.0, 37):
        w = asm.world(float(t))
        worst = max(worst, (w[ax.parent] ^ w[ax.child]).volume())
    assert worst < 1e-6


def test_a_valley_pair_turns_freely_and_prints():
    asm = build_assembly(strip_stacking(2, "valley"), load_template("fdm-pla"))
    assert _sweep(asm.axes[0]) == 180
    assert _pair_overlap(asm) < 1e-6
    assert find_islands(asm)[0] == []


def test_the_coupon_prints_without_islands():
    """The clearance coupon carries the same hinge (pin fused into the flap's knuckles):
    nothing of it starts in mid-air, and each flap clears the strip by its clearance."""
    from fabkit.fabrication.assembly import Body
    from fabkit.fabrication.coupon import build_coupon, clearances

    tpl = load_template("fdm-pla")
    values = clearances(tpl, count=3)
    bodies = build_coupon(tpl, values)
    assert [b.name for b in bodies] == ["strip", *(f"flap-c{round(c * 100):02d}"
                                                   for c in values),
                                        "closure-gauge", "closure-clip"]
    asm = build_assembly(strip_stacking(1), tpl)
    for b in bodies:
        asm.builder._meshes[b.name] = b.solid  # the coupon's bodies as hand-made parts
    asm.bodies = [Body(b.name, "panel", i, 0, np.eye(4), b.name) for i, b in enumerate(bodies)]
    found, _ = find_islands(asm)
    assert found == []
    strip = bodies[0]
    for flap, c in zip(bodies[1:-2], values, strict=True):
        assert flap.solid.min_gap(strip.solid, 2.0) == pytest.approx(c, abs=0.01)
